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
