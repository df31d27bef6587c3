"""Fitting and recognising on a real 2-worker Dask LocalCluster and a local Ray: the model is
the one fit gives with the same covering (bit for bit), predictions equal serial ones, in
input order, and a bad recording becomes an error row."""

import numpy as np
import primitives as pm
import pytest
from _helpers import model_arrays
from primitives import distributed as pd


@pytest.fixture(scope="module")
def data():
    X, y = pm.datasets.two_curves(n_per_curve=8, random_state=3)
    return list(X), [str(v) for v in y]


@pytest.fixture(scope="module")
def client():
    distributed = pytest.importorskip("distributed", reason="the dask extra is part of the test extras")
    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    )
    c = distributed.Client(cluster)
    yield c
    c.close()
    cluster.close()


def test_dask_fit_and_predict(client, data, tmp_path):
    import dask.bag as db

    X, y = data
    bag = db.from_sequence(list(zip(X, y)), npartitions=4)
    m = pd.fit_dask(bag)
    # the covering of the first partition, then one fit of everything with it
    first = pm.PrimitiveLearner().fit(X[:4], y[:4]).fit_state().covering()
    one = pm.PrimitiveLearner(**first).fit(X, y)
    assert model_arrays(m) == model_arrays(one)
    # a given covering is used as given
    given = pm.PrimitiveLearner(**first)
    assert model_arrays(pd.fit_dask(bag, given)) == model_arrays(one)
    assert given.get_params() == pm.PrimitiveLearner(**first).get_params(), "the template is not changed"
    # recognition in input order, a bad recording as an error row
    items = X[:5] + [np.full((10, 2), np.nan)] + X[5:]
    out = pd.predict_dask(m, db.from_sequence(items, npartitions=3))
    serial = list(m.predict(X))
    assert isinstance(out[5], pd.RecordingError) and out[5].index == 5 and "NaN" in out[5].error
    assert out[:5] + out[6:] == serial
    # files read on the workers
    paths = []
    for i, x in enumerate(X):
        p = tmp_path / f"{y[i]}_{i:02d}.npy"
        np.save(p, x)
        paths.append((str(p), y[i]))
    assert model_arrays(pd.fit_dask(db.from_sequence(paths, npartitions=4))) == model_arrays(m)


def test_ray_fit_and_predict(data):
    ray = pytest.importorskip("ray", reason="the ray extra is part of the test extras")
    X, y = data
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        m = pd.fit_ray(list(zip(X, y)), parts=4)
        first = pm.PrimitiveLearner().fit(X[:4], y[:4]).fit_state().covering()
        assert model_arrays(m) == model_arrays(pm.PrimitiveLearner(**first).fit(X, y))
        out = pd.predict_ray(m, X + ["/no/such/file.csv"], parts=3)
        assert out[:-1] == list(m.predict(X))
        assert isinstance(out[-1], pd.RecordingError) and out[-1].index == len(X)
    finally:
        ray.shutdown()


def test_without_ray_running_the_error_says_so(data):
    ray = pytest.importorskip("ray", reason="the ray extra is part of the test extras")
    assert not ray.is_initialized()
    with pytest.raises(pm.InvalidInputError, match=r"call ray.init\(\) first"):
        pd.predict_ray(None, data[0])


def test_dask_object_context(client):
    import dask.bag as db

    data = pm.datasets.tabletop(simple={"pr": 4, "pf": 4}, complex={}, random_state=2)
    demos = list(data.X)
    template = pm.ObjectContextLearner(learner=pm.PrimitiveLearner(), rate=100.0)
    m = pd.fit_dask(db.from_sequence(demos, npartitions=2), template)
    cov = (
        pm.ObjectContextLearner(rate=100.0)
        .fit(demos[:4], [d.label for d in demos[:4]])
        .fit_state()
        .covering()
    )
    one = pm.ObjectContextLearner(rate=100.0, velocity_threshold=cov.pop("velocity_threshold"), **cov).fit(
        demos, [d.label for d in demos]
    )
    assert model_arrays(m.object_learner_) == model_arrays(one.object_learner_)
    assert pd.predict_dask(m, db.from_sequence(demos, npartitions=3)) == list(one.predict(demos))


def test_dask_scalar_signals_share_the_velocity_scale(client):
    import dask.bag as db

    rng = np.random.default_rng(7)
    X, y = [], []
    for i in range(12):
        t = np.linspace(0, 1, 70 + 3 * i)
        up = np.where(t < 0.5, t, 1 - t) * 2
        for name, sig in (("rise-fall", up), ("fall-rise", 1 - up)):
            X.append((sig * (1 + 0.3 * (i % 3)) + 0.01 * rng.normal(size=t.size))[:, None])
            y.append(name)
    m = pd.fit_dask(db.from_sequence(list(zip(X, y)), npartitions=4))
    first = pm.PrimitiveLearner().fit(X[:6], y[:6]).fit_state().covering()
    assert "velocity_scale" in first
    assert model_arrays(m) == model_arrays(pm.PrimitiveLearner(**first).fit(X, y))
    # a covering given without the velocity scale: the first partition's is used for all
    given = {k: v for k, v in first.items() if k != "velocity_scale"}
    assert model_arrays(
        pd.fit_dask(db.from_sequence(list(zip(X, y)), npartitions=4), pm.PrimitiveLearner(**given))
    ) == model_arrays(m)
