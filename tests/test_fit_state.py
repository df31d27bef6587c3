"""FitState: merging is associative and commutative, any reduction tree gives the model one
fit gives (when the parts are covered alike), the state pickles small, and states that
cannot merge say why."""

import pickle

import numpy as np
import primitives as pm
import pytest
from _helpers import model_arrays
from primitives import persistence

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
        # the same model file, byte for byte
        assert persistence.to_bytes(m) == persistence.to_bytes(one)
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
    # two sets of segment statistics and an arc length per segment, a start and a noise
    # floor per sequence: what the state holds grows with the segments, never with the frames
    assert s.nbytes == segments * (2 * (1 + d + d * d) + 1) * 8 + len(X) * 2 * d * 8
    assert len(blob) < 1.5 * s.nbytes + 20_000
    back = pickle.loads(blob)
    assert model_arrays(pm.PrimitiveLearner.from_state(back)) == model_arrays(m)
    assert "sequences" in repr(s) and s.nbytes > 0
    # pickled column-wise: every statistic comes back exactly, chains of unlabelled states too
    for state in (s, pm.PrimitiveLearner(**COVER).fit(X).fit_state()):
        back = pickle.loads(pickle.dumps(state))
        assert (back.estimator, back.params, back.outer) == (state.estimator, state.params, state.outer)
        assert [q.digest() for q in back.sequences] == [q.digest() for q in state.sequences]
        for q, r in zip(back.sequences, state.sequences):
            for f in ("n", "means", "scatter", "shape_n", "shape_means", "shape_scatter", "arcs", "start"):
                assert (
                    getattr(q, f).tobytes() == getattr(r, f).tobytes()
                    and getattr(q, f).shape == getattr(r, f).shape
                )
            assert (q.chain is None) == (r.chain is None) == (state.sequences[0].label is not None)
            if q.chain is not None:
                assert all(q.chain[k].tobytes() == r.chain[k].tobytes() for k in r.chain)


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
    assert persistence.to_bytes(m) == persistence.to_bytes(one)


@pytest.mark.parametrize("labelled", [True, False])
def test_the_model_file_does_not_depend_on_the_order_of_the_data(labelled):
    """Defaults everywhere: a fit of the same data in another order, and partial_fit in
    chunks with the covering of one fit, write the same bytes; the sequences are stored in
    canonical order, so a loaded model lists its training paths in that order."""
    X, y = pm.datasets.two_curves(n_per_curve=6, random_state=1)
    y = list(y) if labelled else None
    one = pm.PrimitiveLearner().fit(X, y)
    perm = np.random.default_rng(0).permutation(len(X))
    shuffled = pm.PrimitiveLearner().fit([X[i] for i in perm], None if y is None else [y[i] for i in perm])
    assert persistence.to_bytes(shuffled) == persistence.to_bytes(one)
    chunked = pm.PrimitiveLearner(**one.fit_state().covering())
    for a, b in ((0, 5), (5, 9), (9, 12)):
        chunked.partial_fit(X[a:b], None if y is None else y[a:b])
    assert persistence.to_bytes(chunked) == persistence.to_bytes(
        pm.PrimitiveLearner(**one.fit_state().covering()).fit(X, y)
    )
    loaded = persistence.from_bytes(persistence.to_bytes(one))
    assert sorted(map(tuple, loaded.paths_)) == sorted(map(tuple, one.paths_))
    assert list(loaded.predict(X)) == list(one.predict(X))


def test_a_merged_noise_floor_is_the_median_of_all_sequences():
    X, y = pm.datasets.two_curves(n_per_curve=6, random_state=1)
    cover = dict(alpha=20.0, noise=3.0, segment_frames=10)
    one = pm.PrimitiveLearner(**cover).fit(X, y)
    parts = [pm.PrimitiveLearner(**cover).fit(X[a:b], y[a:b]).fit_state() for a, b in ((0, 3), (3, 12))]
    merged = sum(parts)
    floors = np.array([s.floor for s in merged.sequences])
    assert merged.covering_state["noise_floor"] == list(np.median(floors, axis=0))
    assert merged.covering_state["noise_floor"] == one.fit_state().covering_state["noise_floor"]
    # the core's own median, with an even number of sequences (12): the same bits
    assert one.fit_state_.noise_floor == pm.PrimitiveLearner.from_state(merged).fit_state_.noise_floor


def test_equal_numbers_and_prediction_settings_do_not_block_a_merge():
    X, y = pm.datasets.two_curves(n_per_curve=6, random_state=1)
    a = pm.PrimitiveLearner(alpha=20, noise=3, segment_frames=10).fit(X[:6], y[:6]).fit_state()
    b = pm.PrimitiveLearner(alpha=20.0, noise=3.0, segment_frames=10, verbose=True, beam=50.0)
    merged = a + b.fit(X[6:], y[6:]).fit_state()
    assert merged.n_sequences == len(X)


def _same_state(a, b):
    assert a.estimator == b.estimator and a.params == b.params and a.outer == b.outer
    assert repr(sorted(a.covering_state.items())) == repr(sorted(b.covering_state.items()))
    assert [s.digest() for s in a.sequences] == [s.digest() for s in b.sequences]


def test_statistics_alone_are_the_fitted_models_state():
    """What a map task returns (the covering and segment statistics, no model built) is the
    state of the fitted model, for derived and given coverings, scalar signals (velocity
    features) and object-context demonstrations; unlabelled data builds the model (its types
    come from it)."""
    X, y = pm.datasets.two_curves(n_per_curve=6, random_state=1)
    for learner in (pm.PrimitiveLearner(), pm.PrimitiveLearner(**COVER)):
        _same_state(
            learner.fit_state_of(X, y), pm.PrimitiveLearner(**learner.get_params()).fit(X, y).fit_state()
        )
        assert not hasattr(learner, "model_"), "the learner is not changed"
    _same_state(pm.PrimitiveLearner(**COVER).fit_state_of(X), pm.PrimitiveLearner(**COVER).fit(X).fit_state())
    scalar = [x[:, :1] for x in X]
    _same_state(
        pm.PrimitiveLearner().fit_state_of(scalar, y), pm.PrimitiveLearner().fit(scalar, y).fit_state()
    )
    data = pm.datasets.tabletop(simple={"pr": 4, "pf": 4}, complex={}, random_state=2)
    demos, labels = list(data.X), list(data.y)
    for ocl in (
        pm.ObjectContextLearner(rate=100.0),
        pm.ObjectContextLearner(learner=pm.PrimitiveLearner(alpha=30.0), rate=100.0),
    ):
        fitted = pm.ObjectContextLearner(**ocl.get_params(deep=False)).fit(demos, labels)
        _same_state(ocl.fit_state_of(demos, labels), fitted.fit_state())
