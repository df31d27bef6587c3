"""Fitting and recognising on a real 2-worker Dask LocalCluster and a local Ray: the model is
the one fit gives with the same covering (bit for bit: the same model file bytes), predictions and the events of
recorded streams equal serial ones, in input order, a bad recording becomes an error row,
and a worker killed while it works changes nothing."""

import os

import numpy as np
import primitives as pm
import pytest
from _helpers import model_arrays
from primitives import distributed as pd
from primitives.persistence import to_bytes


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


def test_dask_fit_and_predict(client, data, tmp_path, capsys):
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
    assert to_bytes(pd.fit_dask(bag, given)) == to_bytes(one), "the same model file"
    assert model_arrays(pd.fit_dask(bag, given, progress=True)) == model_arrays(one)
    assert given.get_params() == pm.PrimitiveLearner(**first).get_params(), "the template is not changed"
    # recognition in input order, a bad recording as an error row
    items = X[:5] + [np.full((10, 2), np.nan)] + X[5:]
    out = pd.predict_dask(m, db.from_sequence(items, npartitions=3))
    serial = list(m.predict(X))
    assert isinstance(out[5], pd.RecordingError) and out[5].index == 5 and "NaN" in out[5].error
    assert out[:5] + out[6:] == serial
    # the same with a progress bar of the partitions
    assert pd.predict_dask(m, db.from_sequence(X, npartitions=3), progress=True) == serial
    assert "predict_dask" in capsys.readouterr().err
    # files read on the workers
    paths = []
    for i, x in enumerate(X):
        p = tmp_path / f"{y[i]}_{i:02d}.npy"
        np.save(p, x)
        paths.append((str(p), y[i]))
    assert model_arrays(pd.fit_dask(db.from_sequence(paths, npartitions=4))) == model_arrays(m)


def test_ray_fit_and_predict(data, chess_streams, capsys):
    ray = pytest.importorskip("ray", reason="the ray extra is part of the test extras")
    X, y = data
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        m = pd.fit_ray(list(zip(X, y)), parts=4)
        first = pm.PrimitiveLearner().fit(X[:4], y[:4]).fit_state().covering()
        assert model_arrays(m) == model_arrays(pm.PrimitiveLearner(**first).fit(X, y))
        given = pd.fit_ray(list(zip(X, y)), pm.PrimitiveLearner(**first), parts=4)
        assert to_bytes(given) == to_bytes(pm.PrimitiveLearner(**first).fit(X, y)), "the same model file"
        out = pd.predict_ray(m, X + ["/no/such/file.csv"], parts=3)
        assert out[:-1] == list(m.predict(X))
        assert pd.predict_ray(m, X, parts=3, progress=True) == list(m.predict(X))
        assert "predict_ray" in capsys.readouterr().err
        assert isinstance(out[-1], pd.RecordingError) and out[-1].index == len(X)
        # recorded streams: every one's events those of recognising it alone
        model, streams = chess_streams
        got = pd.stream_ray(model, streams + [np.zeros((5, 3))], parts=3, options={"beam": 500.0})
        assert got[:-1] == [_alone(model, x, beam=500.0) for x in streams]
        assert isinstance(got[-1], pd.RecordingError) and "dimension" in got[-1].error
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


# ---------------------------------------------------------------------------- streams
def _alone(model, rec, **options):
    """The events of one recorded stream recognised by itself, as a user does."""
    r = model.stream(**options)
    if isinstance(rec, pm.Demonstration):
        return r.push(rec.hand, rec.obj) + r.close()
    return r.push(rec) + r.close()


@pytest.fixture(scope="module")
def chess_streams():
    X, y = pm.datasets.chess_moves()
    model = pm.PrimitiveLearner(grouping="equal").fit(X, y)
    rng = np.random.default_rng(5)
    # recordings of one to four moves in a row
    streams = [np.concatenate([X[i] for i in rng.integers(0, len(X), size=1 + k % 4)]) for k in range(10)]
    return model, streams


def test_dask_streams_equal_each_stream_alone(client, chess_streams, tmp_path):
    import dask.bag as db

    model, streams = chess_streams
    serial = [_alone(model, x) for x in streams]
    assert all(any(e.kind == "action" for e in ev) for ev in serial)
    bad = tmp_path / "broken.npy"
    bad.write_bytes(b"not an array")
    items = streams[:4] + [str(bad)] + streams[4:]
    got = pd.stream_dask(model, db.from_sequence(items, npartitions=3))
    assert got[:4] + got[5:] == serial
    assert isinstance(got[4], pd.RecordingError) and got[4].index == 4
    # files read on the workers, options passed to every recogniser
    paths = []
    for i, x in enumerate(streams):
        np.save(tmp_path / f"s{i}.npy", x)
        paths.append(str(tmp_path / f"s{i}.npy"))
    assert pd.stream_dask(model, db.from_sequence(paths, npartitions=4), options={"beam": 200.0}) == [
        _alone(model, x, beam=200.0) for x in streams
    ]
    with pytest.raises(pm.InvalidInputError, match="p_continue"):
        pd.stream_dask(model, db.from_sequence(paths), options={"p_continue": 2.0})


def test_joblib_streams_and_object_context(chess_streams):
    model, streams = chess_streams
    assert pd.stream_joblib(model, streams, n_jobs=2) == [_alone(model, x) for x in streams]
    assert pd.stream_joblib(model, streams[:3], n_jobs=None) == [_alone(model, x) for x in streams[:3]]
    # an object-context model: every demonstration a stream of (hand, obj) frames
    data = pm.datasets.tabletop(simple={"pr": 3, "ml": 3}, complex={"pr-ml": 2}, random_state=4)
    ocl = pm.ObjectContextLearner(rate=100.0).fit([d for d in data.X if "-" not in d.label], None)
    demos = list(data.X)
    got = pd.stream_joblib(ocl, demos + [(demos[0].hand, demos[0].obj)], n_jobs=2)
    assert got == [_alone(ocl, d) for d in demos] + [_alone(ocl, demos[0])]
    assert sum(e.kind == "action" for e in got[-2]) >= 1
    with pytest.raises(pm.InvalidInputError, match="fitted PrimitiveLearner"):
        pd.stream_joblib("model.prim", streams)


# ---------------------------------------------------------------------------- a killed worker
def _dies_once(item, marker):
    """The item itself; the first call anywhere (a marker file says so) ends its worker
    process as a crash does, without cleaning up."""
    if not os.path.exists(marker):
        open(marker, "w").close()
        os._exit(1)
    return item


def test_dask_task_retried_after_its_worker_dies(client, data, tmp_path):
    import dask.bag as db

    X, y = data
    before = set(client.scheduler_info()["workers"])
    # fit: a partition's worker dies while it maps; the partition is fitted again elsewhere
    bag = db.from_sequence(list(zip(X, y)), npartitions=4).map(_dies_once, str(tmp_path / "fit"))
    first = pm.PrimitiveLearner().fit(X[:4], y[:4]).fit_state().covering()
    m = pd.fit_dask(bag, pm.PrimitiveLearner(**first))
    assert (tmp_path / "fit").exists(), "a worker was killed"
    one = pm.PrimitiveLearner(**first).fit(X, y)
    assert model_arrays(m) == model_arrays(one)
    assert to_bytes(m) == to_bytes(one)
    # predict: the same with the model already shipped to the worker that dies
    bag = db.from_sequence(X, npartitions=4).map(_dies_once, str(tmp_path / "predict"))
    assert pd.predict_dask(m, bag) == list(one.predict(X))
    assert (tmp_path / "predict").exists()
    client.wait_for_workers(2, timeout=30)
    assert set(client.scheduler_info()["workers"]) != before, "the killed workers were replaced"
