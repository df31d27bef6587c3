"""Pooled models generalise instead of memorising: the model's size follows the actions, not
the number of demonstrations; chunked learning with default parameters groups the
demonstrations as one fit does; "unknown" is calibrated on held-out evidence; a label that
holds two motions becomes two types."""

import numpy as np
import primitives as pm
import pytest
from primitives.experiments.thesis import make_split
from sklearn.metrics import adjusted_rand_score

COUNTS = {"pr": 8, "pl": 8, "mf": 8, "md": 8}


def _realistic(mult, random_state=0):
    return make_split(
        random_state,
        variant="realistic",
        rate=120.0,
        simple={k: v * mult for k, v in COUNTS.items()},
        complex={},
    )


def test_four_times_the_demonstrations_give_about_the_same_model():
    sizes = {}
    for mult in (1, 4):
        sp = _realistic(mult)
        demos, y = sp.take(sp.train)
        m = pm.ObjectContextLearner(rate=120.0).fit(demos, y)
        ol = m.object_learner_
        assert len(ol.action_classes_) == len(COUNTS), "one class per action"
        sizes[mult] = ol.n_states_
        td, ty = sp.take(sp.test)
        assert m.score(td, ty) >= 0.9
    assert sizes[4] <= 1.3 * sizes[1], sizes
    # the thesis's per-demonstration merging grows with the data
    sp = _realistic(4)
    demos, y = sp.take(sp.train)
    thesis = pm.ObjectContextLearner(rate=120.0, pooling="none").fit(demos, y).object_learner_
    assert thesis.n_states_ > 2 * sizes[4]


def test_default_partial_fit_groups_the_demonstrations_as_one_fit():
    sp = _realistic(2, random_state=1)
    demos, y = sp.take(sp.train)
    one = pm.ObjectContextLearner(rate=120.0).fit(demos, y).object_learner_
    rng = np.random.default_rng(3)
    perm = rng.permutation(len(demos))
    m = pm.ObjectContextLearner(rate=120.0)
    for part in np.array_split(perm, 4):
        m.partial_fit([demos[i] for i in part], y[part])
    back = np.argsort(perm)
    chunked = [m.object_learner_.paths_[back[k]] for k in range(len(demos))]
    ari = adjusted_rand_score([str(p) for p in one.paths_], [str(p) for p in chunked])
    assert ari >= 0.95, ari


def test_unknown_is_calibrated_and_a_left_out_action_is_unknown():
    sp = make_split(0, simple={k: 3 * v for k, v in COUNTS.items()}, complex={})
    demos, y = sp.take(sp.train)
    td, ty = sp.take(sp.test)
    m = pm.ObjectContextLearner(rate=100.0).fit(demos, y)
    assert np.mean(m.predict(td) == "unknown") <= 0.05
    keep = y != "pr"
    m = pm.ObjectContextLearner(rate=100.0).fit([d for d, k in zip(demos, keep) if k], y[keep])
    pred = m.predict([d for d, t in zip(td, ty) if t == "pr"])
    assert np.mean(pred == "unknown") >= 0.8, pred


def _line(direction, n, rng, length=10.0):
    t = np.linspace(0, 1, n)[:, None]
    return t * length * np.asarray(direction) + 0.05 * rng.normal(size=(n, 2))


def test_a_label_of_two_motions_becomes_two_types():
    rng = np.random.default_rng(0)
    X, y = [], []
    for i in range(8):
        X.append(_line((1.0, 0.0) if i % 2 == 0 else (0.0, 1.0), 80 + i, rng))
        y.append("either")
        X.append(_line((-1.0, 0.0), 80 + i, rng))
        y.append("left")
    m = pm.PrimitiveLearner().fit(X, y)
    assert len(m.action_classes_) == 3
    assert sorted(c.label for c in m.action_classes_) == ["either", "either", "left"]
    types = m.fit_state_.types
    assert len({types[k] for k in range(0, 16, 4)}) == 1 and types[0] != types[2]
    assert list(m.predict(X)) == y


def test_a_given_scale_is_used_as_given():
    X, y = pm.datasets.chess_moves()
    auto = pm.PrimitiveLearner().fit(X, y)
    assert auto.fit_state_.granularity in (1.0, 0.5, 0.25)
    fixed = pm.PrimitiveLearner(alpha=auto.alpha_).fit(X, y)
    assert fixed.fit_state_.granularity == 1.0
    assert fixed.alpha_ == pytest.approx(auto.alpha_)
    derived = pm.PrimitiveLearner(granularity="derived").fit(X, y)
    assert derived.fit_state_.granularity == 1.0
