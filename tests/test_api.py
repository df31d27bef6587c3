"""The public contract of PrimitiveLearner (the public API)."""

import pickle

import numpy as np
import primitives as pm
import pytest
import scipy.sparse
from sklearn.base import clone


def test_fitted_attributes(curves_model, two_curves):
    m = curves_model
    X, _ = two_curves
    d = X[0].shape[1]
    assert m.n_states_ == m.means_.shape[0]
    assert m.means_.shape == (m.n_states_, d)
    assert m.covars_.shape == (m.n_states_, d, d)
    for c in m.covars_:
        np.testing.assert_allclose(c, c.T)
        assert np.all(np.linalg.eigvalsh(c) > 0)
    assert scipy.sparse.issparse(m.transmat_)
    rows = np.asarray(m.transmat_.sum(axis=1)).ravel()
    np.testing.assert_allclose(rows, 1.0, atol=1e-12)
    np.testing.assert_allclose(m.startprob_.sum(), 1.0, atol=1e-12)
    assert set(m.primitives_) == {"p1", "p2", "p3"}
    assert all(isinstance(s, tuple) for s in m.primitives_.values())
    assert len(m.paths_) == len(X)
    assert list(m.classes_) == ["curve1", "curve2"]
    assert isinstance(m.graph_, pm.PrimitiveGraph)
    assert isinstance(m.grammar_, pm.Grammar)
    # every state belongs to exactly one primitive
    states = [s for p in m.primitives_.values() for s in p]
    assert sorted(states) == list(range(m.n_states_))


def test_transform_predict_score_segment_decode(curves_model, two_curves):
    m = curves_model
    X, y = two_curves
    assert m.transform(X) == m.paths_
    assert list(m.predict(X)) == list(y)
    assert list(m.predict(X, strict=True)) == list(y)
    assert m.score(X, y) == 1.0
    segs = m.segment(X[0])
    assert [s.name for s in segs] == list(m.paths_[0])
    assert segs[0].start == 0 and segs[-1].stop == len(X[0])
    assert all(a.stop == b.start for a, b in zip(segs[:-1], segs[1:]))
    lp, states = m.decode(X[0])
    assert np.isfinite(lp)
    assert states.shape == (len(X[0]),) and states.dtype.kind == "i"
    assert m.startprob_[states[0]] > 0
    T = m.transmat_.toarray()
    assert all(T[a, b] > 0 for a, b in zip(states[:-1], states[1:])), "path follows the model"
    # canonical state order is topological: the path never goes back
    assert np.all(np.diff(states) >= 0)


def test_predict_without_labels_gives_class_ids(two_curves):
    X, _ = two_curves
    m = pm.PrimitiveLearner().fit(X)
    assert sorted(m.predict(X)) == ["c1", "c2"]


def test_lengths_like_hmmlearn(two_curves, curves_model):
    X, y = two_curves
    m = pm.PrimitiveLearner().fit(np.vstack(X), y, lengths=[len(x) for x in X])
    assert m.paths_ == curves_model.paths_
    np.testing.assert_array_equal(m.means_, curves_model.means_)


def test_get_params_and_clone():
    m = pm.PrimitiveLearner(alpha=3.0, merge="moment", grouping="equal")
    p = m.get_params()
    assert p["alpha"] == 3.0 and p["merge"] == "moment" and p["grouping"] == "equal"
    c = clone(m)
    assert c.get_params() == p
    assert not hasattr(c, "model_")


def test_not_fitted():
    with pytest.raises(pm.NotFittedError):
        pm.PrimitiveLearner().predict([np.zeros((3, 2))])


def test_pickle_round_trip(curves_model, two_curves):
    X, y = two_curves
    back = pickle.loads(pickle.dumps(curves_model))
    assert back.paths_ == curves_model.paths_
    np.testing.assert_array_equal(back.means_, curves_model.means_)
    assert list(back.predict(X)) == list(curves_model.predict(X))
    assert back.grammar_ == curves_model.grammar_


def test_deterministic(chess):
    X, y = chess
    a = pm.PrimitiveLearner().fit(X, y)
    b = pm.PrimitiveLearner().fit(X, y)
    np.testing.assert_array_equal(a.means_, b.means_)
    assert a.paths_ == b.paths_
    assert a.grammar_.to_string() == b.grammar_.to_string()


def test_sampled_augmentation_is_seeded(two_curves):
    X, _ = two_curves
    a = pm.PrimitiveLearner(n_augment=3, random_state=7).fit(X)
    b = pm.PrimitiveLearner(n_augment=3, random_state=7).fit(X)
    np.testing.assert_array_equal(a.means_, b.means_)
    assert len(a.primitives_) == 3


@pytest.mark.parametrize("merge", ["fusion", "mixture", "moment"])
@pytest.mark.parametrize("covering", ["arclength", "equal"])
def test_every_variant_fits_the_two_curves(two_curves, merge, covering):
    X, y = two_curves
    m = pm.PrimitiveLearner(merge=merge, covering=covering).fit(X, y)
    assert m.score(X, y) == 1.0
    assert m.paths_[0][0] == m.paths_[1][0], "the head is shared"


def test_float32_and_int_input(two_curves):
    X, y = two_curves
    m = pm.PrimitiveLearner().fit([x.astype(np.float32) for x in X], y)
    assert len(m.primitives_) == 3
    assert list(m.predict([np.round(X[0]).astype(int)])) == [y[0]]


def test_graph_dot(curves_model):
    dot = curves_model.graph_.to_dot()
    assert dot.startswith("digraph")
    assert '"p1" -> "p2"' in dot and '"p1" -> "p3"' in dot


def test_cli_demo(capsys):
    from primitives.cli import main

    assert main(["demo", "--study", "two_curves"]) == 0
    out = capsys.readouterr().out
    assert "3 primitives" in out and "S ->" in out


def test_single_sequence_as_nested_lists(curves_model, two_curves):
    x = two_curves.X[0]
    lp, states = curves_model.decode(x.tolist())
    assert lp == curves_model.decode(x)[0]
    assert curves_model.segment(x.tolist()) == curves_model.segment(x)


def test_majority_label_and_ties():
    from primitives.classes import group_paths

    classes, of = group_paths([("a",), ("a",), ("a",), ("b",), ("b",)], "equal", ["x", "y", "x", "z", "w"])
    assert classes[of[("a",)]].label == "x"
    assert classes[of[("b",)]].label == "w"  # 1-1 tie: alphabetical


def test_cli_tabletop_demo_writes_report_and_figures(tmp_path, capsys):
    from primitives.cli import main

    assert main(["demo", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "Table 5.2" in out and "| exact |" in out
    for f in ("report.md", "object_states.png", "segmentation.png", "primitive_graph.png"):
        assert (tmp_path / f).stat().st_size > 0


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")
def test_ctrl_c_interrupts_a_long_fit_and_leaves_the_model_unchanged(curves_model, two_curves):
    import copy
    import os
    import signal
    import threading

    rng = np.random.default_rng(0)
    X = [np.cumsum(rng.normal(size=(300, 2)), axis=0) for _ in range(3000)]  # many seconds to fit
    m = copy.deepcopy(curves_model)
    before = m.means_.copy()
    # CPython drops a KeyboardInterrupt raised inside a garbage-collector callback ("Exception
    # ignored in ..."), so one SIGINT that lands there is lost, as a user's first Ctrl-C would be.
    # Keep pressing until one is seen, and ignore the presses that arrive after it.
    seen = threading.Event()

    def on_sigint(signum, frame):
        if not seen.is_set():
            raise KeyboardInterrupt

    def press():
        while not seen.wait(0.3):
            os.kill(os.getpid(), signal.SIGINT)

    previous = signal.signal(signal.SIGINT, on_sigint)
    presser = threading.Thread(target=press, daemon=True)
    presser.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            try:
                m.fit(X)
            finally:
                seen.set()
    finally:
        seen.set()
        presser.join()
        signal.signal(signal.SIGINT, previous)
    np.testing.assert_array_equal(m.means_, before)
    assert list(m.predict(two_curves.X)) == list(two_curves.y)


def test_path_prior_options(two_curves):
    X, y = two_curves
    a = pm.PrimitiveLearner(path_prior="grammar", probabilities="counts").fit(X, y)
    b = pm.PrimitiveLearner(path_prior="none").fit(X, y)
    assert list(a.predict(X)) == list(b.predict(X)) == list(y)
    # the reported score is the likelihood either way
    assert a.score(X, y) == b.score(X, y) == 1.0
    with pytest.raises(pm.InvalidInputError, match="path_prior"):
        pm.PrimitiveLearner(path_prior="uniform").fit(X, y)


def test_error_classes_separate_input_outcomes_limits_and_bugs():
    # model outcomes and resource limits are InvalidInputErrors too (what those calls raised
    # before they had classes of their own); a bare PrimitivesError is the library's bug
    for cls in (pm.NoPathError, pm.ResourceLimitError):
        assert issubclass(cls, pm.InvalidInputError) and issubclass(cls, ValueError)
    assert not issubclass(pm.PrimitivesError, ValueError)
    assert set(pm.errors.__all__) <= set(pm.__all__)
