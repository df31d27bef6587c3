"""FitState: merging is associative and commutative, any reduction tree gives the model one
fit gives (when the parts are covered alike), the state pickles small, and states that
cannot merge say why."""

import pickle

import numpy as np
import primitives as pm
import pytest
from _helpers import model_arrays

COVER = dict(alpha=20.0, noise=3.0, segment_frames=10)


@pytest.mark.parametrize("labelled", [True, False])
def test_any_reduction_tree_gives_the_model_of_one_fit(labelled):
    X, y = pm.datasets.two_curves(n_per_curve=6, random_state=1)
    y = list(y) if labelled else None
    one = pm.PrimitiveLearner(**COVER).fit(X, y)
    parts = [(0, 3), (3, 5), (5, 9), (9, 12)]
    states = [
        pm.PrimitiveLearner(**COVER).fit(X[a:b], None if y is None else y[a:b]).fit_state() for a, b in parts
    ]
    trees = [
        sum(states),
        pm.FitState.merge(pm.FitState.merge(states[3], states[1]), pm.FitState.merge(states[0], states[2])),
        states[2] + (states[0] + (states[3] + states[1])),
    ]
    for tree in trees:
        assert tree.n_sequences == len(X)
        m = pm.PrimitiveLearner.from_state(tree)
        assert model_arrays(m) == model_arrays(one)
        assert list(m.predict(X)) == list(one.predict(X))
        assert sorted(m.paths_) == sorted(one.paths_)
    # the merged state is the same value whatever the tree
    assert [s.digest() for s in trees[0].sequences] == [s.digest() for s in trees[1].sequences]
    # and a learner's own state rebuilds it
    assert model_arrays(pm.PrimitiveLearner.from_state(one.fit_state())) == model_arrays(one)


def test_the_state_pickles_small_and_holds_no_frames():
    X, y = pm.datasets.two_curves(n_per_curve=6, random_state=1)
    m = pm.PrimitiveLearner(**COVER).fit(X, y)
    s = m.fit_state()
    blob = pickle.dumps(s)
    d = X[0].shape[1]
    segments = sum(len(q.n) for q in s.sequences)
    # two sets of segment statistics and an arc length per segment, a start per sequence:
    # what the state holds grows with the segments, never with the frames
    assert s.nbytes == segments * (2 * (1 + d + d * d) + 1) * 8 + len(X) * d * 8
    assert len(blob) < 1.5 * s.nbytes + 20_000
    back = pickle.loads(blob)
    assert model_arrays(pm.PrimitiveLearner.from_state(back)) == model_arrays(m)
    assert "sequences" in repr(s) and s.nbytes > 0


def test_states_that_cannot_merge_say_why():
    X, y = pm.datasets.two_curves(n_per_curve=6, random_state=1)
    a = pm.PrimitiveLearner(**COVER).fit(X[:6], y[:6]).fit_state()
    with pytest.raises(pm.InvalidInputError, match="parameters differ: alpha"):
        a + pm.PrimitiveLearner(**dict(COVER, alpha=10.0)).fit(X[6:], y[6:]).fit_state()
    with pytest.raises(pm.InvalidInputError, match="one state has labels and the other not"):
        a + pm.PrimitiveLearner(**COVER).fit(X[6:]).fit_state()
    # defaults derive the covering from each part's data: the error tells how to align them
    d1 = pm.PrimitiveLearner().fit(X[:6], y[:6]).fit_state()
    rng = np.random.default_rng(0)
    d2 = pm.PrimitiveLearner().fit([x * 3 + rng.normal(size=x.shape) for x in X[6:]], y[6:]).fit_state()
    with pytest.raises(
        pm.InvalidInputError, match=r"covered differently .*set_params\(\*\*state.covering\(\)\)"
    ):
        d1 + d2
    # ... and following it makes them merge, into the model one fit with that covering gives
    cover = d1.covering()
    parts = [pm.PrimitiveLearner(**cover).fit(X[a:b], y[a:b]).fit_state() for a, b in ((0, 6), (6, 12))]
    one = pm.PrimitiveLearner(**cover).fit(X, y)
    assert model_arrays(pm.PrimitiveLearner.from_state(sum(parts))) == model_arrays(one)
    with pytest.raises(pm.InvalidInputError, match='pooling="type"'):
        pm.PrimitiveLearner(pooling="none").fit(X, y).fit_state()
    with pytest.raises(pm.InvalidInputError, match="expected the FitState of a PrimitiveLearner"):
        pm.PrimitiveLearner.from_state("not a state")


def test_object_context_states_merge_to_one_fit():
    data = pm.datasets.tabletop(simple={"pr": 4, "pf": 4}, complex={}, random_state=2)
    demos, y = list(data.X), list(data.y)
    kw = dict(rate=100.0, velocity_threshold=40.0, alpha=30.0, noise=2.0, segment_frames=12)
    one = pm.ObjectContextLearner(**kw).fit(demos, y)
    a = pm.ObjectContextLearner(**kw).fit(demos[::2], y[::2]).fit_state()
    b = pm.ObjectContextLearner(**kw).fit(demos[1::2], y[1::2]).fit_state()
    m = pm.ObjectContextLearner.from_state(b + a)
    assert model_arrays(m.object_learner_) == model_arrays(one.object_learner_)
    assert list(m.predict(demos)) == list(one.predict(demos))
    assert m.velocity_threshold_ == one.velocity_threshold_


def test_equal_numbers_and_prediction_settings_do_not_block_a_merge():
    X, y = pm.datasets.two_curves(n_per_curve=6, random_state=1)
    a = pm.PrimitiveLearner(alpha=20, noise=3, segment_frames=10).fit(X[:6], y[:6]).fit_state()
    b = pm.PrimitiveLearner(alpha=20.0, noise=3.0, segment_frames=10, verbose=True, beam=50.0)
    merged = a + b.fit(X[6:], y[6:]).fit_state()
    assert merged.n_sequences == len(X)
