"""Behaviour models (structure="behaviours"): long recordings in which behaviours repeat."""

from __future__ import annotations

import pickle

import numpy as np
import primitives as pm
import pytest
from primitives import persistence
from scipy.optimize import linear_sum_assignment


def routines(n=4, per=6, seed=0):
    """Exercise routines from real recordings: BasicMotions test recordings (walking,
    running, badminton, standing; 6-D accelerometer and gyroscope) put one after another."""
    te = pm.datasets.archive("BasicMotions", "test")
    rng = np.random.default_rng(seed)
    xs, truths = [], []
    for _ in range(n):
        idx = rng.choice(len(te.X), size=per, replace=False)
        xs.append(np.concatenate([te.X[i] for i in idx]))
        truths.append(np.concatenate([[te.y[i]] * len(te.X[i]) for i in idx]))
    return xs, truths


def hamming(truth, pred):
    """Per-frame error after the best one-to-one matching of predicted to true labels."""
    t = {v: i for i, v in enumerate(sorted(set(truth)))}
    p = {v: i for i, v in enumerate(sorted(set(pred)))}
    c = np.zeros((len(p), len(t)))
    for a, b in zip(pred, truth):
        c[p[a], t[b]] += 1
    r, k = linear_sum_assignment(-c)
    return 1.0 - c[r, k].sum() / len(truth)


def frame_names(segments, n):
    out = np.full(n, "?", dtype=object)
    for s in segments:
        out[s.start : s.stop] = s.name
    return out


@pytest.fixture(scope="module")
def fitted():
    xs, truths = routines()
    return pm.PrimitiveLearner().fit(xs), xs, truths


def test_routines_of_real_recordings_are_segmented_into_their_behaviours(fitted):
    model, xs, truths = fitted
    assert model.structure_ == "behaviours"
    errors = [hamming(t, frame_names(model.segment(x), len(x))) for x, t in zip(xs, truths)]
    constant = [hamming(t, np.zeros(len(t))) for t in truths]
    # measured 0.094 (hmmlearn's EM given the true number of behaviours: 0.256;
    # benches/real_data.py); one label for every frame scores 0.583
    assert np.mean(errors) < 0.20
    assert np.mean(errors) < np.mean(constant) - 0.25
    # a behaviour is one primitive wherever it occurs: few names, and a repeated one
    assert model.n_states_ <= 2 * len(set(np.concatenate(truths)))
    assert any(len(set(p)) < len(p) for p in model.paths_)


def test_behaviours_in_other_orders_are_found_without_repeats():
    # every routine shows each of the four activities once, in its own order: nothing
    # returns within a recording, but the recordings disagree on the order
    te = pm.datasets.archive("BasicMotions", "test")
    rng = np.random.default_rng(0)
    classes = sorted(set(te.y))
    xs, truths = [], []
    for _ in range(6):
        order = rng.permutation(classes)
        idx = [int(rng.choice(np.flatnonzero(te.y == c))) for c in order]
        xs.append(np.concatenate([te.X[i] for i in idx]))
        truths.append(np.concatenate([[te.y[i]] * len(te.X[i]) for i in idx]))
    model = pm.PrimitiveLearner().fit(xs)
    assert model.structure_ == "behaviours"
    errors = [hamming(t, frame_names(model.segment(x), len(x))) for x, t in zip(xs, truths)]
    # measured 0.270; hmmlearn's EM given K = 4: 0.330; one label for every frame: 0.750
    assert np.mean(errors) < 0.32


def test_a_repeated_behaviour_is_a_loop_in_the_model():
    rng = np.random.default_rng(4)

    def rec(order):
        means = {"a": [0.0, 0.0], "b": [8.0, 3.0], "c": [-6.0, 5.0]}
        return np.concatenate([rng.normal(means[k], 1.0, size=(200, 2)) for k in order])

    xs = [rec("abab"), rec("bcb"), rec("acab"), rec("cbca")]
    model = pm.PrimitiveLearner().fit(xs)
    assert model.structure_ == "behaviours"
    names = [s.name for s in model.segment(xs[0])]
    assert len(names) == 4 and names[0] == names[2] and names[1] == names[3] and names[0] != names[1]
    t = model.transmat_.toarray()
    assert np.allclose(t.sum(axis=1), 1.0, atol=0, rtol=1e-15)
    i, j = model.primitives_[names[0]][0], model.primitives_[names[1]][0]
    assert t[i, j] > 0 and t[j, i] > 0  # there and back again
    assert set(model.paths_[0]) == set(names)
    # the same groups in any order of the recordings, and the same model file bytes
    other = pm.PrimitiveLearner().fit(xs[::-1])
    assert other.paths_ == model.paths_[::-1]
    np.testing.assert_array_equal(other.means_, model.means_)
    assert persistence.to_bytes(other) == persistence.to_bytes(model)
    loaded = persistence.from_bytes(persistence.to_bytes(other))
    assert loaded.segment(xs[2]) == model.segment(xs[2])


@pytest.mark.parametrize(
    "data",
    [
        lambda: list(pm.datasets.chess_moves().X),
        lambda: list(pm.datasets.two_curves().X),
        lambda: list(pm.datasets.archive("GunPoint", "train").X),
    ],
    ids=["chess", "two_curves", "GunPoint"],
)
def test_recordings_of_single_actions_keep_the_action_model(data):
    model = pm.PrimitiveLearner().fit(data())
    assert model.fit_state_.structure != "behaviours"


def test_structure_given_wins():
    xs, _ = routines(n=2)
    assert pm.PrimitiveLearner(structure="actions").fit(xs).fit_state_.structure != "behaviours"
    chess = list(pm.datasets.chess_moves().X)[:12]
    forced = pm.PrimitiveLearner(structure="behaviours").fit(chess)
    assert forced.fit_state_.structure == "behaviours"
    assert len(forced.segment(chess[0])) >= 1


def test_persistence_and_pickling_keep_the_segmentation(fitted, tmp_path):
    model, xs, _ = fitted
    path = tmp_path / "behaviours.prim"
    model.save(path)
    for other in (pm.load(path), pickle.loads(pickle.dumps(model))):
        assert other.segment(xs[1]) == model.segment(xs[1])
        assert sorted(other.paths_) == sorted(model.paths_)
    # a pickle keeps the training order; a file the canonical one (as pooled models do)
    assert pickle.loads(pickle.dumps(model)).paths_ == model.paths_
    doc = persistence._doc(model)
    doc["fit_state"]["behaviour_labels"][0][0] = 10**6
    with pytest.raises(pm.ModelFormatError):
        persistence._from_doc(doc)
    doc = persistence._doc(model)
    doc["fit_state"]["behaviour_labels"] = "damaged"
    with pytest.raises(pm.ModelFormatError):
        persistence._from_doc(doc)
    doc = persistence._doc(model)
    doc["fit_state"]["lag_sums"][0] = ["x", 1.0]
    with pytest.raises(pm.ModelFormatError):
        persistence._from_doc(doc)


def test_partial_fit_does_not_depend_on_the_order_of_later_chunks():
    xs, _ = routines(n=5, seed=1)
    a = pm.PrimitiveLearner(structure="behaviours").partial_fit(xs[:2])
    b = pickle.loads(pickle.dumps(a))
    a.partial_fit(xs[2:4]).partial_fit(xs[4:])
    b.partial_fit(xs[4:]).partial_fit(xs[2:4])
    np.testing.assert_array_equal(a.means_, b.means_)
    np.testing.assert_array_equal(a.transmat_.toarray(), b.transmat_.toarray())
    assert a.segment(xs[0]) == b.segment(xs[0])
    assert len(a.paths_) == 5


def test_what_a_behaviour_model_refuses(fitted):
    model, xs, _ = fitted
    with pytest.raises(pm.InvalidInputError, match="approximate"):
        model.predict(xs[:1], method="approximate")
    with pytest.raises(pm.InvalidInputError, match="segment"):
        model.stream()
    with pytest.raises(pm.InvalidInputError, match="partial_fit"):
        model.fit_state()
    with pytest.raises(pm.InvalidInputError, match="without labels"):
        pm.PrimitiveLearner(structure="behaviours").fit(xs, ["a"] * len(xs))
    with pytest.raises(pm.InvalidInputError, match="pooling"):
        pm.PrimitiveLearner(structure="behaviours", pooling="none").fit(xs)
    with pytest.raises(pm.InvalidInputError, match="structure"):
        pm.PrimitiveLearner(structure="loops").fit(xs)
    # every recording still gets a path and a label (a known path's class, else unknown)
    assert len(model.transform(xs)) == len(xs)
    assert all(isinstance(v, str) for v in model.predict(xs))


def test_partial_fit_gives_the_fit_of_all_data_under_the_same_covering():
    xs, _ = routines(n=4, seed=2)
    first = pm.PrimitiveLearner(structure="behaviours").fit(xs[:2])
    given = {"alpha": float(first.alpha_), "segment_frames": int(first.fit_state_.segment_frames)}
    chunks = pm.PrimitiveLearner(structure="behaviours", **given).partial_fit(xs[:2]).partial_fit(xs[2:])
    one = pm.PrimitiveLearner(structure="behaviours", **given).fit(xs)
    assert chunks.scale_ == one.scale_
    np.testing.assert_array_equal(chunks.means_, one.means_)
    np.testing.assert_array_equal(chunks.covars_, one.covars_)
    assert chunks.paths_ == one.paths_


def test_the_command_line_segments_routines(tmp_path):
    import subprocess
    import sys

    xs, _ = routines()
    files = []
    for i, x in enumerate(xs):
        files.append(str(tmp_path / f"routine_{i}.npy"))
        np.save(files[-1], x)

    def cli(*args):
        code = "import sys\nfrom primitives.cli import main\nsys.exit(main(sys.argv[1:]))\n"
        return subprocess.run(
            [sys.executable, "-c", code, *args], cwd=tmp_path, capture_output=True, text=True, timeout=600
        )

    out = str(tmp_path / "m.prim")
    assert cli("fit", *files, "-o", out).returncode == 0
    r = cli("inspect", out)
    assert r.returncode == 0 and "behaviour model" in r.stdout
    r = cli("segment", out, files[0])
    assert r.returncode == 0
    assert pm.load(out).segment(xs[0]) == pm.PrimitiveLearner().fit(xs).segment(xs[0])
    r = cli("stream", out, files[0])
    assert r.returncode != 0 and "segment" in r.stderr and "Traceback" not in r.stderr


def test_many_recordings_are_grouped_on_a_sample_and_the_rest_joins():
    from primitives import _behaviours

    xs, _ = routines(n=170, seed=3)
    model = pm.PrimitiveLearner(structure="behaviours").fit(xs)
    st = model.fit_state_
    segments = int(np.sum(st.segments["lens"]))
    assert segments > _behaviours.segment_cap(int(st.n_features))
    # every recording's segments have groups, and every group is used
    labels = st.behaviour_labels
    assert [len(v) for v in labels] == [int(v) for v in st.segments["lens"]]
    assert sorted({v for lab in labels for v in lab}) == list(range(model.n_states_))
    assert model.segment(xs[-1])


def test_the_effective_fraction_of_independent_frames():
    from primitives import _behaviours

    white = np.random.default_rng(1).normal(size=(4000, 1))
    ramp = np.arange(400, dtype=float)[:, None]
    one_segment = {"n": [2000, 2000], "lens": [2]}
    assert _behaviours.effective_fraction(_behaviours.lag_sums([white], one_segment)) > 0.9
    smooth = _behaviours.lag_sums([ramp], {"n": [400], "lens": [1]})
    assert _behaviours.effective_fraction(smooth) < 0.01
    # no variation at all: every frame counts
    assert _behaviours.effective_fraction([[0.0, 0.0]]) == 1.0
    # the same in any order of the sequences
    sums = [[0.3, 1.0], [1e-17, 2.0], [0.1, 0.5]]
    assert _behaviours.effective_fraction(sums) == _behaviours.effective_fraction(sums[::-1])
