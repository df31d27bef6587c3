"""``n_jobs=`` on the estimators (joblib worker processes on one machine): the results equal
one process's, errors name the same recording, and the setting is a scikit-learn parameter
that changes neither the model nor the fit state."""

import os

import numpy as np
import primitives as pm
import pytest
from _helpers import model_arrays, model_doc, model_file
from primitives import persistence
from sklearn.base import clone


@pytest.fixture(scope="module")
def tabletop():
    data = pm.datasets.tabletop(simple={"pr": 4, "pl": 4, "mf": 4}, complex={"pr-mf": 3}, random_state=6)
    simple = [d for d in data.X if "-" not in d.label]
    return simple, list(data.X)


def test_primitive_learner_n_jobs_equals_one_process(chess, chess_model):
    X, y = chess
    par = clone(chess_model).set_params(n_jobs=2).fit(X, y)
    assert model_arrays(par) == model_arrays(chess_model), "n_jobs does not change the model"
    rng = np.random.default_rng(1)
    test = [x + rng.normal(0, 1.0, x.shape) for x in X]
    for kw in ({}, {"strict": True}, {"method": "approximate"}):
        assert list(par.predict(test, **kw)) == list(chess_model.predict(test, **kw)), kw
    assert par.transform(test) == chess_model.transform(test)
    assert par.transform(test, strict=True) == chess_model.transform(test, strict=True)
    assert par.score(test, y) == chess_model.score(test, y)
    # one (sum T, d) array with lengths=, as in hmmlearn
    lengths = [len(x) for x in test[:9]]
    assert list(par.predict(np.concatenate(test[:9]), lengths)) == list(chess_model.predict(test[:9]))
    # a bad sequence is named by its place in the whole input, before any worker starts
    with pytest.raises(pm.InvalidInputError, match="sequence 5"):
        par.predict(test[:5] + [np.zeros((10, 3))] + test[5:])


def test_object_context_n_jobs_equals_one_process(tabletop):
    simple, demos = tabletop
    one = pm.ObjectContextLearner(rate=100.0).fit(simple, [d.label for d in simple])
    par = pm.ObjectContextLearner(rate=100.0, n_jobs=2).fit(simple, [d.label for d in simple])
    assert model_arrays(par.object_learner_) == model_arrays(one.object_learner_)
    assert list(par.predict(demos)) == list(one.predict(demos))
    assert list(par.predict(demos, method="approximate")) == list(one.predict(demos, method="approximate"))
    assert par.transform(demos) == one.transform(demos)
    # a demonstration in the second worker's chunk is named by its place in the whole input
    still = pm.Demonstration(demos[0].hand, np.repeat(demos[0].obj[:1], len(demos[0].obj), axis=0))
    bad = demos[:-1] + [still] + demos[-1:]
    with pytest.raises(pm.InvalidInputError) as serial:
        one.predict(bad)
    with pytest.raises(pm.InvalidInputError) as parallel:
        par.predict(bad)
    assert str(parallel.value) == str(serial.value) and f"demonstration {len(demos) - 1}:" in str(
        serial.value
    )
    # the composed form: a template's n_jobs applies to the object-space learner's act parts
    comp = pm.ObjectContextLearner(learner=pm.PrimitiveLearner(n_jobs=2), rate=100.0)
    comp.fit(simple, [d.label for d in simple])
    assert list(comp.predict(demos)) == list(one.predict(demos))


@pytest.mark.parametrize("bad", [0, 1.5, "2", True])
def test_n_jobs_is_a_validated_sklearn_parameter(chess, chess_model, bad):
    X, y = chess
    m = clone(chess_model)
    assert m.get_params()["n_jobs"] is None
    assert clone(pm.PrimitiveLearner(n_jobs=-1)).get_params()["n_jobs"] == -1
    assert pm.ObjectContextLearner(n_jobs=2).get_params()["n_jobs"] == 2
    with pytest.raises(pm.InvalidInputError, match="n_jobs"):
        pm.PrimitiveLearner(n_jobs=bad).fit(X, y)
    fitted = clone(chess_model).fit(X[:24], y[:24])
    fitted.set_params(n_jobs=bad)  # stored as given; checked when it is used
    with pytest.raises(pm.InvalidInputError, match="n_jobs"):
        fitted.predict(X[:3])


def test_n_jobs_changes_no_fit_state_and_old_files_load(chess, tmp_path):
    X, y = pm.datasets.two_curves(n_per_curve=6, random_state=1)
    cover = dict(alpha=20.0, noise=3.0, segment_frames=10)
    a = pm.PrimitiveLearner(n_jobs=2, **cover).fit(X[:6], y[:6]).fit_state()
    b = pm.PrimitiveLearner(**cover).fit(X[6:], y[6:]).fit_state()
    merged = pm.PrimitiveLearner.from_state(a + b)
    assert model_arrays(merged) == model_arrays(pm.PrimitiveLearner(**cover).fit(X, y))
    # ObjectContextLearner states whose own and whose template's n_jobs differ
    data = pm.datasets.tabletop(simple={"pr": 4, "pf": 4}, complex={}, random_state=2)
    demos, labels = list(data.X), list(data.y)
    kw = dict(rate=100.0, velocity_threshold=40.0)
    inner = dict(alpha=30.0, noise=2.0, segment_frames=12)
    parts = [
        pm.ObjectContextLearner(learner=pm.PrimitiveLearner(n_jobs=j, **inner), n_jobs=j, **kw)
        .fit(demos[i::2], labels[i::2])
        .fit_state()
        for i, j in ((0, 2), (1, None))
    ]
    joined = pm.ObjectContextLearner.from_state(sum(parts))
    one = pm.ObjectContextLearner(learner=pm.PrimitiveLearner(n_jobs=2, **inner), n_jobs=2, **kw)
    assert model_arrays(joined.object_learner_) == model_arrays(one.fit(demos, labels).object_learner_)
    X, y = chess
    cover = pm.PrimitiveLearner().fit(X, y).fit_state().covering()
    # saved as given; a file written before the parameter existed loads with the default
    m = pm.PrimitiveLearner(n_jobs=2, **cover).fit(X, y)
    m.save(tmp_path / "m.prim")
    assert pm.load(tmp_path / "m.prim").n_jobs == 2
    doc = model_doc(m)
    del doc["params"]["n_jobs"]
    old = persistence.from_bytes(model_file(doc))
    assert old.n_jobs is None and list(old.predict(X)) == list(m.predict(X))
    fixtures = os.path.join(os.path.dirname(__file__), "fixtures")
    assert pm.load(os.path.join(fixtures, "tabletop_ocl_v3.prim")).n_jobs is None
