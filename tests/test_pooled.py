"""The pooled model's own rules: what a given scale fixes, what the first call of partial_fit
fixes, how paths several types share are decided, and the parameters it validates."""

import warnings

import numpy as np
import primitives as pm
import pytest
from _helpers import model_arrays
from primitives import persistence


def _line(direction, n, rng, length=10.0, rest=0):
    t = np.linspace(0, 1, n)[:, None]
    x = t * length * np.asarray(direction, dtype=float)
    x = np.vstack([x, np.repeat(x[-1:], rest, 0)])
    return x + 0.05 * rng.normal(size=x.shape)


@pytest.mark.parametrize("covering", ["arclength", "equal"])
def test_a_given_segment_frames_is_kept_and_caps_dwelling_at_twice_it(two_curves, covering):
    X, y = two_curves
    m = pm.PrimitiveLearner(segment_frames=40, covering=covering).fit(X, y)
    assert m.fit_state_.segment_frames == 40
    assert m.fit_state_.granularity == 1.0, "a scale the user gives is not searched"
    if covering == "arclength":
        assert m.fit_state_.max_frames == 80


def test_the_dwelling_cap_does_not_come_from_the_first_chunk():
    """A first chunk of short motions and a second of long rests: the cap is twice the given
    segment_frames either way, so the chunked model is the one fit of everything gives."""
    rng = np.random.default_rng(0)
    ys = ["a", "b", "a", "b"]
    dirs = [(1, 1), (1, -1), (1, 1), (1, -1)]
    short = [_line(d, 60 + k, rng) for k, d in enumerate(dirs)]
    long = [_line(d, 60 + k, rng, rest=90 - 10 * k) for k, d in enumerate(dirs)]
    kw = dict(alpha=1.0, noise=0.3, segment_frames=40)
    one = pm.PrimitiveLearner(**kw).fit(short + long, ys + ys)
    chunked = pm.PrimitiveLearner(**kw)
    chunked.partial_fit(short, ys)
    chunked.partial_fit(long, ys)
    assert one.fit_state_.max_frames == chunked.fit_state_.max_frames == 80
    assert model_arrays(one) == model_arrays(chunked)
    assert list(one.predict(short + long)) == list(chunked.predict(short + long))


@pytest.mark.parametrize("covering", ["arclength", "equal"])
@pytest.mark.parametrize("labelled", [True, False])
def test_partial_fit_with_a_given_covering_is_fit(covering, labelled):
    X, y = pm.datasets.two_curves(n_per_curve=6, random_state=1)
    kw = dict(alpha=20.0, noise=3.0, segment_frames=10, covering=covering)
    one = pm.PrimitiveLearner(**kw).fit(X, y if labelled else None)
    chunked = pm.PrimitiveLearner(**kw)
    for a, b in [(0, 3), (3, 7), (7, 12)]:
        chunked.partial_fit(X[a:b], y[a:b] if labelled else None)
    assert model_arrays(one) == model_arrays(chunked)
    assert list(one.predict(X)) == list(chunked.predict(X))
    assert one.primitives_ == chunked.primitives_


def test_greedy_incremental_learns_without_labels(two_curves):
    """Unlabelled pooled models find their types with the thesis's model of all the data,
    whatever ``incremental`` says for the thesis's own (pooling="none") models."""
    X, _ = two_curves
    m = pm.PrimitiveLearner(incremental="greedy").fit(X)
    assert len(set(m.predict(X))) == 2
    m.partial_fit(X[:2])
    assert len(m.paths_) == len(X) + 2


def test_a_path_of_two_labels_goes_to_the_label_with_more_demonstrations():
    rng = np.random.default_rng(0)
    X, y = [], []
    for i in range(6):
        X.append(_line((1, 0), 80 + i, rng))
        y.append("a" if i < 4 else "b")  # the same motion under two labels, 4 to 2
        X.append(_line((0, 1), 80 + i, rng))
        y.append("c")
    with pytest.warns(UserWarning, match="'b' share every path") as record:
        m = pm.PrimitiveLearner().fit(X, y)
    assert len(record) == 1, "warned once, not once per trial fit of the granularity folds"
    assert [c.label for c in m.action_classes_] == ["a", "b", "c"]
    assert list(m.predict(X)) == ["c" if t == "c" else "a" for t in y]
    # the rule is one of the data, not of its order
    order = np.random.default_rng(1).permutation(len(X))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        shuffled = pm.PrimitiveLearner().fit([X[i] for i in order], [y[i] for i in order])
    assert list(shuffled.predict(X)) == list(m.predict(X))


def test_without_labels_a_type_found_twice_is_one_type():
    # found by hypothesis: the thesis model sees a sequence and its reverse as two classes,
    # the pooled profiles of both are one state; without labels that is one type, and
    # nothing is reported lost (the types are ours, not the user's)
    x = np.asarray([1.0, 168.0, 0.0, -67.0, 0.0]).reshape(5, 1)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        m = pm.PrimitiveLearner().fit([x, x[::-1]])
    assert [c.label for c in m.action_classes_] == list(m.classes_) == ["c1"]
    assert list(m.predict([x, x[::-1]])) == ["c1", "c1"]
    assert m.fit_state_.types == [0, 0]
    again = persistence.from_bytes(persistence.to_bytes(m))
    assert list(again.predict([x, x[::-1]])) == ["c1", "c1"]


def test_separable_labels_do_not_warn(two_curves):
    X, y = two_curves
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        pm.PrimitiveLearner().fit(X, y)


def test_a_given_theta_is_reported_as_given(two_curves):
    X, y = two_curves
    assert pm.PrimitiveLearner(theta=2.0).fit(X, y).theta_ == 2.0
    # derived per pair of states: no single value to report
    assert np.isnan(pm.PrimitiveLearner().fit(X, y).theta_)


@pytest.mark.parametrize("rest", [-1.0, 0.0, float("nan"), float("inf"), "x"])
def test_the_rest_speed_is_validated(rest):
    d = pm.datasets.tabletop(n_subjects=1, random_state=0)
    with pytest.raises(pm.InvalidInputError, match="rest"):
        pm.ObjectContextLearner(rest=rest).fit(list(d.X), list(d.y))


def test_approximate_recognition_agrees_with_exact_on_training_data(two_curves):
    X, y = two_curves
    m = pm.PrimitiveLearner().fit(X, y)
    assert list(m.predict(X, method="approximate")) == list(y)
    # and it survives a save and load
    back = persistence.from_bytes(persistence.to_bytes(m))
    assert list(back.predict(X, method="approximate")) == list(y)


@pytest.mark.parametrize("pooling", ["type", "none"])
def test_types_give_each_training_sequence_its_class(two_curves, pooling):
    X, y = two_curves
    m = pm.PrimitiveLearner(pooling=pooling).fit(X, y)
    assert m.types_.shape == (len(X),) and m.types_.dtype == np.int64
    labels = [m.action_classes_[t].label if t >= 0 else "unknown" for t in m.types_]
    assert labels == list(y)
    again = persistence.from_bytes(persistence.to_bytes(m))
    np.testing.assert_array_equal(again.types_, m.types_)


def test_the_granularity_test_is_mcnemars_exact_test():
    from primitives.learner import _can_win, _significant
    from scipy.stats import binomtest

    for n in range(1, 41):
        for wins in range(n + 1):
            p = binomtest(wins, n, 0.5, alternative="greater").pvalue
            assert _significant(2 * wins - n, n) == (wins > n - wins and p < 0.05), (wins, n, p)
    # all of four discordant sequences won has probability 1/16: no trial fit can win then
    assert not _can_win(4) and _can_win(5)


def test_the_granularity_sample_is_canonical_and_capped():
    from primitives import _pooled

    rng = np.random.default_rng(1)
    seqs = [rng.normal(size=(20, 2)) for _ in range(30)]
    labels = ["a"] * 18 + ["b"] * 12
    folds = _pooled.canonical_folds(seqs, labels, 5, cap=10)
    lab = np.asarray(labels)
    assert ((folds >= 0) & (lab == "a")).sum() == 10 and ((folds >= 0) & (lab == "b")).sum() == 10
    assert set(folds[folds >= 0].tolist()) == set(range(5)) and set(folds[folds < 0].tolist()) == {-2}
    order = rng.permutation(30)
    again = _pooled.canonical_folds([seqs[i] for i in order], [labels[i] for i in order], 5, cap=10)
    assert (again == folds[order]).all(), "the sample depends on the data, not on its order"
