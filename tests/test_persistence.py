"""save / load: versioned, checksummed, atomic, never unpickles."""

import os

import numpy as np
import primitives as pm
import pytest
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
    assert back.paths_ == chess_model.paths_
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
    import hashlib
    import json
    import struct

    data = persistence.to_bytes(curves_model)
    doc = json.loads(data[52:])
    doc["model"]["comp_cov"][0] = -5.0  # not positive definite
    payload = json.dumps(doc).encode()
    blob = (
        struct.pack("<8sIQ32s", persistence.MAGIC, 1, len(payload), hashlib.sha256(payload).digest())
        + payload
    )
    with pytest.raises(pm.ModelFormatError, match="positive definite"):
        persistence.from_bytes(blob)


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
    import hashlib
    import json
    import struct

    payload = json.dumps(doc).encode()
    return (
        struct.pack("<8sIQ32s", persistence.MAGIC, 1, len(payload), hashlib.sha256(payload).digest())
        + payload
    )


def _doc(model):
    import json

    return json.loads(persistence.to_bytes(model)[52:])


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
    doc = _doc(curves_model)
    damage(doc)
    with pytest.raises(pm.ModelFormatError):
        persistence.from_bytes(_reblob(doc))


def test_deeply_nested_payload(curves_model):
    import hashlib
    import json
    import struct

    doc = _doc(curves_model)
    doc["params"]["noise"] = "NEST"
    payload = json.dumps(doc).replace('"NEST"', "[" * 100_000 + "]" * 100_000).encode()
    blob = (
        struct.pack("<8sIQ32s", persistence.MAGIC, 1, len(payload), hashlib.sha256(payload).digest())
        + payload
    )
    with pytest.raises(pm.ModelFormatError):
        persistence.from_bytes(blob)
