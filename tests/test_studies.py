"""End-to-end results on the simulators and on the real LASA recordings."""

from collections import Counter

import numpy as np
import primitives as pm
import pytest
from scipy.stats import multivariate_normal


def test_two_curves_give_three_primitives_with_a_shared_head(curves_model):
    m = curves_model
    assert len(m.primitives_) == 3
    (a0, a1), (b0, b1) = m.paths_
    assert a0 == b0, "shared head"
    assert a1 != b1
    assert m.shared_primitives_ == {a0}


def _paths(model, y):
    return {
        lab: Counter(p for p, v in zip(model.paths_, y) if v == lab).most_common(1)[0][0] for lab in set(y)
    }


_DIRS = {"right": (1, 0), "left": (-1, 0), "up": (0, 1), "down": (0, -1)}


def _primitive_at(model, x, point):
    """The primitive covering the frame of ``x`` nearest to ``point`` (mm)."""
    f = int(np.argmin(np.linalg.norm(x - np.asarray(point), axis=1)))
    return next(s.name for s in model.segment(x) if s.start <= f < s.stop)


def _common_primitive_at(model, X, y, label, point):
    names = [_primitive_at(model, x, point) for x, v in zip(X, y) if v == label]
    return Counter(names).most_common(1)[0][0]


def test_chess_moves_share_the_squares_they_pass(chess_model, chess):
    """Fig. 4.12: pushing one, two and three squares nest. The primitive that covers the
    first square of a one-square push covers the first square of the longer pushes too, and
    the one of the second square of a two-square push the second square of a three-square
    push; the paths nest accordingly."""
    X, y = chess
    sq = 50.0
    for d, (dx, dy) in _DIRS.items():
        first = [
            _common_primitive_at(chess_model, X, y, f"{d}-{n}", (0.5 * sq * dx, 0.5 * sq * dy))
            for n in (1, 2, 3)
        ]
        assert len(set(first)) == 1, (d, first)
        second = [
            _common_primitive_at(chess_model, X, y, f"{d}-{n}", (1.5 * sq * dx, 1.5 * sq * dy))
            for n in (2, 3)
        ]
        assert len(set(second)) == 1, (d, second)
        assert first[0] != second[0]
        paths = _paths(chess_model, y)
        one, two, three = paths[f"{d}-1"], paths[f"{d}-2"], paths[f"{d}-3"]
        assert first[0] in one and first[0] in two and first[0] in three
        assert second[0] in two and second[0] in three and second[0] not in one
        # from the first square on, the two-square path is the start of the three-square one
        a, b = two.index(first[0]), two.index(second[0])
        c = three.index(first[0])
        assert three[c : c + b - a + 1] == two[a : b + 1]


def test_knight_moves_start_with_the_one_square_primitive(chess_model, chess):
    X, y = chess
    sq = 50.0
    for first, (dx, dy) in _DIRS.items():
        one = _common_primitive_at(chess_model, X, y, f"{first}-1", (0.5 * sq * dx, 0.5 * sq * dy))
        for lab in sorted({v for v in y if v.startswith(f"knight-{first}-")}):
            assert _common_primitive_at(chess_model, X, y, lab, (0.5 * sq * dx, 0.5 * sq * dy)) == one, lab
            assert len(_paths(chess_model, y)[lab]) > len(_paths(chess_model, y)[f"{first}-1"]) - 1


def test_chess_held_out_repetition(chess):
    X, y = chess
    rep = np.array([i["repetition"] for i in chess.info])
    train = rep < 2
    m = pm.PrimitiveLearner(grouping="equal").fit([x for x, t in zip(X, train) if t], y[train])
    Xte = [x for x, t in zip(X, ~train) if t]
    acc = m.score(Xte, y[~train])
    strict = m.score(Xte, y[~train], strict=True)
    print(f"chess held-out accuracy {acc:.3f} (strict {strict:.3f})")
    assert acc >= 0.9
    assert acc >= strict


def test_subset_grouping_joins_distances(chess):
    X, y = chess
    m = pm.PrimitiveLearner(grouping="subset").fit(X, y)
    pred = m.predict([x for x, v in zip(X, y) if v == "up-1"])
    # a one-square move is a prefix of the longer moves and of the knight moves
    assert len(set(pred)) == 1


def test_junction_paths_share_primitives_where_they_meet(junction):
    X, y = junction
    m = pm.PrimitiveLearner().fit(X, y)
    paths = _paths(m, y)
    shares = lambda a, b: bool(set(paths[a]) & set(paths[b]))  # noqa: E731
    assert shares("west-east", "west-north")  # the west leg
    assert shares("south-east", "south-north")  # the south leg
    assert shares("west-east", "south-east")  # the east leg
    assert shares("west-north", "south-north")  # the north leg
    assert len(set(paths.values())) == 4
    assert m.score(X, y) == 1.0


def test_decode_matches_the_exported_parameters(curves_model, two_curves):
    """ln P(x, path) recomputed from means_, covars_, transmat_, startprob_."""
    m = curves_model
    x = two_curves.X[1]
    lp, states = m.decode(x)
    T = m.transmat_.toarray()
    ref = np.log(m.startprob_[states[0]])
    ref += sum(np.log(T[a, b]) for a, b in zip(states[:-1], states[1:]))
    ref += sum(multivariate_normal(m.means_[s], m.covars_[s]).logpdf(f) for s, f in zip(states, x))
    assert lp == pytest.approx(ref, rel=1e-9)


def test_grammar_accepts_training_paths_and_rejects_unseen(chess_model):
    g = chess_model.grammar_
    for p in set(chess_model.paths_):
        assert g.accepts(p), p
    # unseen combinations: the start of one move followed by the end of another
    seen = set(chess_model.paths_)
    bad = {a[:i] + b[j:] for a in seen for b in seen for i in range(1, len(a)) for j in range(1, len(b))}
    bad = sorted(p for p in bad if p not in seen)
    assert bad and not any(g.accepts(p) for p in bad[:200])


def test_lasa_five_demonstrations_per_shape():
    ds = pm.datasets.lasa()
    X, y = ds
    demo = np.array([i["demo"] for i in ds.info])
    assert len(set(y)) == 30 and len(X) == 210 and X[0].shape == (1000, 2)
    tr = demo < 5
    m = pm.PrimitiveLearner().fit([x for x, t in zip(X, tr) if t], y[tr])
    Xte = [x for x, t in zip(X, ~tr) if t]
    acc = m.score(Xte, y[~tr])
    strict = m.score(Xte, y[~tr], strict=True)
    print(
        f"LASA: 30 shapes, 5 demonstrations each for training, 2 held out: accuracy {acc:.3f} "
        f"(thesis's literal path matching: {strict:.3f})"
    )
    assert acc >= 0.85


def test_unseen_actions_are_unknown(chess):
    X, y = chess
    known = np.array([not v.startswith("knight") for v in y])
    m = pm.PrimitiveLearner(grouping="equal").fit([x for x, k in zip(X, known) if k], y[known])
    knights = [x for x, k in zip(X, known) if not k]
    assert set(m.predict(knights)) == {"unknown"}
    # while the known moves are still recognised
    assert m.score([x for x, k in zip(X, known) if k], y[known]) == 1.0


def test_approximate_method_without_object_context(chess_model, chess):
    X, y = chess
    pred = chess_model.predict(X, method="approximate")
    assert np.mean(pred == y) >= 0.95
    # the approximate method is translation invariant (each action is shifted to the start)
    moved = [x + 500.0 for x in X[:3]]
    assert list(chess_model.predict(moved, method="approximate")) == list(y[:3])
    # and a motion the model has never seen (a circle) is unknown
    t = np.linspace(0, 2 * np.pi, 300)[:, None]
    circle = 100.0 * np.c_[np.cos(t) - 1, np.sin(t)]
    label = chess_model.predict([circle], method="approximate")[0]
    assert "unknown" in label.split("-") and label not in set(y)
    assert "unknown-unknown" not in label
