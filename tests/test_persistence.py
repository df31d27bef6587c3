"""save / load: versioned, checksummed, atomic, never unpickles."""

import os

import numpy as np
import primitives as pm
import pytest
from _helpers import model_doc, model_file
from primitives import persistence


def test_round_trip(tmp_path, chess_model, chess):
    X, y = chess
    path = tmp_path / "model.prim"
    chess_model.save(path)
    back = pm.load(path)
    assert back.get_params() == chess_model.get_params()
    np.testing.assert_array_equal(back.means_, chess_model.means_)
    np.testing.assert_array_equal(back.covars_, chess_model.covars_)
    assert (back.transmat_ != chess_model.transmat_).nnz == 0
    # the file keeps the training sequences in canonical order (the same bytes for the same
    # data in any order): each sequence's path and type move together
    assert sorted(zip(back.paths_, back.types_.tolist())) == sorted(
        zip(chess_model.paths_, chess_model.types_.tolist())
    )
    assert back.grammar_ == chess_model.grammar_
    assert list(back.predict(X[:20])) == list(chess_model.predict(X[:20]))
    assert persistence.to_bytes(back) == persistence.to_bytes(chess_model), "bit-identical"


def test_damaged_truncated_foreign_future(tmp_path, curves_model):
    data = persistence.to_bytes(curves_model)
    cases = {
        "truncated": data[:-10],
        "flipped": data[:100] + bytes([data[100] ^ 1]) + data[101:],
        "foreign": b"PK\x03\x04" + data[4:],
        "empty": b"",
        "future": data[:8] + (99).to_bytes(4, "little") + data[12:],
    }
    for name, blob in cases.items():
        p = tmp_path / name
        p.write_bytes(blob)
        with pytest.raises(pm.ModelFormatError):
            pm.load(p)
    with pytest.raises(pm.ModelFormatError, match="newer"):
        persistence.from_bytes(cases["future"])


def test_valid_checksum_but_invalid_contents(curves_model):
    doc = model_doc(curves_model)
    doc["model"]["comp_cov"][0] = -5.0  # not positive definite
    with pytest.raises(pm.ModelFormatError, match="positive definite"):
        persistence.from_bytes(model_file(doc, version=1))


def test_failed_save_keeps_the_old_file(tmp_path, curves_model, monkeypatch):
    path = tmp_path / "m.prim"
    curves_model.save(path)
    before = path.read_bytes()

    def boom(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OSError):
        curves_model.save(path)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["m.prim"], "no temporary file left"


def test_unfitted_cannot_be_saved(tmp_path):
    with pytest.raises(pm.NotFittedError):
        pm.PrimitiveLearner().save(tmp_path / "x")


def _reblob(doc):
    return model_file(doc, version=1)


@pytest.mark.parametrize(
    "damage",
    [
        lambda d: d["model"].__setitem__("d", -3),
        lambda d: d["model"]["rank"].__setitem__(0, 2**70),
        lambda d: d["model"]["trans"].__setitem__(0, [0, -1, 1.0]),
        lambda d: d["fit_state"].pop("train_scores"),
        lambda d: d["params"].__setitem__("grouping", "bogus"),
        lambda d: d["params"].__setitem__("alpha", -1.0),
        lambda d: d["fit_state"]["train_state_paths"].__setitem__(0, [10**6]),
        lambda d: d.__setitem__("class", "Pickle"),
        lambda d: d["model"].__setitem__("comp_mean", "x"),
    ],
)
def test_documents_with_valid_checksums_but_bad_contents(curves_model, damage):
    doc = model_doc(curves_model)
    damage(doc)
    with pytest.raises(pm.ModelFormatError):
        persistence.from_bytes(_reblob(doc))


def test_deeply_nested_payload(curves_model):
    import json

    doc = model_doc(curves_model)
    doc["params"]["noise"] = "NEST"
    payload = json.dumps(doc).replace('"NEST"', "[" * 100_000 + "]" * 100_000).encode()
    with pytest.raises(pm.ModelFormatError):
        persistence.from_bytes(model_file(payload, version=1))


FIXTURES = os.path.join(os.path.dirname(__file__), "fixtures")


@pytest.mark.parametrize("version", [1, 2, 3])
def test_files_of_every_format_version_still_load_and_predict(version):
    """Checked-in files written by each format release (1: before the covering chains were
    stored; 3: pooled models), made by ``tests/fixtures/make_fixtures.py``; their
    predictions are recorded beside them."""
    import json

    with open(os.path.join(FIXTURES, f"expected_v{version}.json")) as f:
        expected = json.load(f)
    curves = pm.load(os.path.join(FIXTURES, f"two_curves_v{version}.prim"))
    ds = pm.datasets.two_curves(n_per_curve=3, random_state=0)
    assert list(curves.predict(ds.X)) == expected["two_curves"]["predict"]
    assert [list(p) for p in curves.transform(ds.X)] == expected["two_curves"]["transform"]
    assert {k: list(v) for k, v in curves.primitives_.items()} == expected["two_curves"]["primitives"]
    tab = pm.load(os.path.join(FIXTURES, f"tabletop_ocl_v{version}.prim"))
    tb = pm.datasets.tabletop(
        simple={"pr": 3, "pl": 3, "mf": 3, "md": 3}, complex={}, n_subjects=3, random_state=0
    )
    assert list(tab.predict(tb.X)) == expected["tabletop"]["predict"]
    assert tab.object_learner_.n_states_ == expected["tabletop"]["n_states"]
    # models of the first two formats are the thesis's per-demonstration models
    assert curves.pooling == ("type" if version >= 3 else "none")
    # a version 1 model has no chains: partial_fit still works, merging greedily
    more = pm.datasets.two_curves(n_per_curve=1, random_state=4)
    curves.partial_fit(more.X, more.y)
    assert len(curves.paths_) == 8
    assert (curves.fit_state_.chains is not None) == (version == 2)
    assert (curves.fit_state_.segments is not None) == (version >= 3)


@pytest.mark.parametrize("pooling", ["type", "none"])
def test_saved_statistics_continue_exact_partial_fit(tmp_path, pooling):
    """A saved model goes on learning as the one in memory: the stored segment statistics
    (pooled models) or covering chains (the thesis's per-demonstration models)."""
    X, y = pm.datasets.two_curves(n_per_curve=3, random_state=2)
    a = pm.PrimitiveLearner(detection="online", pooling=pooling).fit(X[:3], y[:3])
    a.save(tmp_path / "m.prim")
    b = pm.load(tmp_path / "m.prim")
    a.partial_fit(X[3:], y[3:])
    b.partial_fit(X[3:], y[3:])
    np.testing.assert_array_equal(a.means_, b.means_)
    assert a.primitives_ == b.primitives_
    assert persistence.to_bytes(a) == persistence.to_bytes(b)
    # and pickling keeps them too
    import pickle

    c = pickle.loads(pickle.dumps(pm.load(tmp_path / "m.prim")))
    c.partial_fit(X[3:], y[3:])
    assert persistence.to_bytes(c) == persistence.to_bytes(a)


@pytest.mark.parametrize(
    "pooling, key, field, match",
    [
        ("none", "chains", "covs", "chain"),
        ("none", "chains", "lens", "chain"),
        ("type", "segments", "scatter", "segment"),
        ("type", "segments", "lens", "segment"),
        ("type", "shapes", "means", "segment"),
    ],
)
def test_damaged_statistics_are_refused(two_curves, pooling, key, field, match):
    X, y = two_curves
    model = pm.PrimitiveLearner(pooling=pooling).fit(X, y)
    d = model_doc(model)
    if field == "lens":
        d["fit_state"][key]["lens"][0] += 1
    elif field == "means":
        d["fit_state"][key]["means"][0] = float("nan")
    else:
        d["fit_state"][key][field][0] = -1.0
    with pytest.raises(pm.ModelFormatError, match=match):
        persistence.from_bytes(model_file(d))


def _set(key, value):
    return lambda fs: fs.__setitem__(key, value)


@pytest.mark.parametrize(
    "damage, match",
    [
        (_set("max_frames", -1), "dwelling cap"),
        (_set("segment_frames", 0), "segment_frames"),
        (_set("segment_frames", -3), "segment_frames"),
        (_set("smooth_window", 0), "smooth_window"),
        (_set("alpha", -1.0), "alpha"),
        (_set("noise", [0.1]), "noise"),
        (_set("noise", [0.1, float("nan")]), "noise"),
        (_set("granularity", "x"), "granularity"),
        (_set("train_labels", ["curve1"]), "training labels"),
        (_set("type_names", [1, 2]), "type names"),
        (lambda fs: fs.__setitem__("types", [True] * len(fs["types"])), "sequence types"),
        (lambda fs: fs.__setitem__("train_state_paths", [[]] * len(fs["types"])), "prefix"),
        (lambda fs: fs.__setitem__("type_paths", [p[::-1] for p in fs["type_paths"]]), "prefix"),
        (lambda fs: fs.__setitem__("state_floors", [float("inf")] * len(fs["state_floors"])), "floors"),
        (lambda fs: fs.pop("still_states"), "still_states"),
        (_set("max_train_frames", "a"), "max_train_frames"),
        (lambda fs: fs.__setitem__("train_floors", fs["train_floors"][1:]), "noise floors"),
        (lambda fs: fs.__setitem__("train_floors", [[-1.0, 0.0]] * len(fs["types"])), "noise floors"),
        (_set("train_floors", "x"), "noise floors"),
    ],
)
def test_damaged_pooled_fit_state_is_refused(curves_model, damage, match):
    """Every quantity a pooled model reads back is checked, so a file edited by hand (with
    its checksum recomputed) fails on loading with a message, not later in predict."""
    doc = model_doc(curves_model)
    assert curves_model.pooling == "type"
    damage(doc["fit_state"])
    with pytest.raises(pm.ModelFormatError, match=match):
        persistence.from_bytes(_reblob(doc))


def test_files_without_per_sequence_noise_floors_still_load_and_merge(curves_model, two_curves):
    """Files written before the fit state kept each sequence's noise floor: they load, and
    their state merges with the lower of the parts' floors as before."""
    X, y = two_curves
    doc = model_doc(curves_model)
    doc["fit_state"].pop("train_floors")
    old = persistence.from_bytes(_reblob(doc))
    assert list(old.predict(X)) == list(curves_model.predict(X))
    state = old.fit_state()
    assert all(s.floor is None for s in state.sequences)
    merged = state + curves_model.fit_state()
    assert merged.covering_state["noise_floor"] == list(
        np.minimum(
            state.covering_state["noise_floor"], curves_model.fit_state().covering_state["noise_floor"]
        )
    )


def test_unlabelled_pooled_file_needs_its_thesis_chains(two_curves):
    X, _ = two_curves
    doc = model_doc(pm.PrimitiveLearner().fit(X))
    doc["fit_state"].pop("thesis_chains")
    with pytest.raises(pm.ModelFormatError, match="thesis chains"):
        persistence.from_bytes(_reblob(doc))


_DETERMINISM = r"""
import hashlib, sys
import numpy as np, primitives as pm
from primitives import persistence
X, y = pm.datasets.chess_moves()
m = pm.PrimitiveLearner(random_state=3, n_augment=2).fit(X, y)
lp, states = m.decode(np.concatenate(X[:20]), lengths=[len(x) for x in X[:20]])
h = hashlib.sha256(persistence.to_bytes(m))
h.update(np.ascontiguousarray(states).tobytes())
h.update(np.float64(lp).tobytes())
h.update("|".join(m.predict(X)).encode())
print(h.hexdigest())
"""


def test_bit_identical_models_on_every_run_and_thread_count():
    import subprocess
    import sys

    digests = set()
    for threads in ("1", "2", "2"):
        env = dict(os.environ, RAYON_NUM_THREADS=threads)
        out = subprocess.run(
            [sys.executable, "-c", _DETERMINISM], env=env, capture_output=True, text=True, check=True
        )
        digests.add(out.stdout.strip())
    assert len(digests) == 1, digests
