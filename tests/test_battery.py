"""The reliability battery: bad input, damaged files and persistence faults, each case in its own
Python process. A case passes when the process exits normally (no crash, abort, panic or
hang) and the outcome is the expected one: the named exception class with a message, or a
finite result. Model files must never run code: the pickle case checks that its payload
did not execute."""

import os
import subprocess
import sys
import textwrap

import pytest

PRELUDE = """
import json, hashlib, os, pickle, struct, sys, tempfile
import numpy as np
import primitives as pm
from primitives import persistence
rng = np.random.default_rng(0)
t = np.linspace(0, 1, 60)
X = [np.c_[10 * t, t + 0.01 * rng.normal(size=60)], np.c_[10 * t, -t + 0.01 * rng.normal(size=60)]]
y = ["up", "down"]
def fitted():
    return pm.PrimitiveLearner().fit(X, y)
def finite(v):
    a = np.asarray(v, dtype=float)
    assert np.isfinite(a).all(), v
def blob(doc, version=3):
    payload = json.dumps(doc).encode()
    return struct.pack("<8sIQ32s", persistence.MAGIC, version, len(payload), hashlib.sha256(payload).digest()) + payload
def doc(**params):
    return json.loads(persistence.to_bytes(pm.PrimitiveLearner(**params).fit(X, y))[52:])
tmp = tempfile.mkdtemp()
"""

# name -> (expected outcome: an exception class name or "ok", code)
CASES = {
    "empty input": ("InvalidInputError", "pm.PrimitiveLearner().fit([])"),
    "a string": ("InvalidInputError", "pm.PrimitiveLearner().fit('abc')"),
    "1-D sequence": ("InvalidInputError", "pm.PrimitiveLearner().fit([np.arange(10.0)])"),
    "one frame": ("InvalidInputError", "pm.PrimitiveLearner().fit([np.zeros((1, 2)), X[0]])"),
    "NaN frame": (
        "InvalidInputError",
        "Z = [x.copy() for x in X]; Z[1][7, 1] = np.nan; pm.PrimitiveLearner().fit(Z)",
    ),
    "inf frame": (
        "InvalidInputError",
        "Z = [x.copy() for x in X]; Z[0][3, 0] = np.inf; pm.PrimitiveLearner().fit(Z)",
    ),
    "mixed dimensions": ("InvalidInputError", "pm.PrimitiveLearner().fit([X[0], np.zeros((20, 3))])"),
    "zero columns": ("InvalidInputError", "pm.PrimitiveLearner().fit([np.zeros((20, 0))])"),
    "string array": ("InvalidInputError", "pm.PrimitiveLearner().fit([np.array([['a', 'b']] * 5)])"),
    "object array": ("InvalidInputError", "pm.PrimitiveLearner().fit([np.array([[object(), 1]] * 5)])"),
    "lengths do not add up": (
        "InvalidInputError",
        "pm.PrimitiveLearner().fit(np.concatenate(X), lengths=[60, 50])",
    ),
    "labels of another length": ("InvalidInputError", "pm.PrimitiveLearner().fit(X, ['a'])"),
    "negative alpha": ("InvalidInputError", "pm.PrimitiveLearner(alpha=-1.0).fit(X)"),
    "NaN theta": ("InvalidInputError", "pm.PrimitiveLearner(theta=float('nan')).fit(X)"),
    "unknown merge rule": ("InvalidInputError", "pm.PrimitiveLearner(merge='average').fit(X)"),
    "bad nan_policy": ("InvalidInputError", "pm.PrimitiveLearner(nan_policy='drop').fit(X)"),
    "constant sequences": (
        "InvalidInputError",
        "pm.PrimitiveLearner().fit([np.ones((30, 2)), np.ones((30, 2))])",
    ),
    "constant sequences with alpha given": (
        "ok",
        "m = pm.PrimitiveLearner(alpha=1.0).fit([np.ones((30, 2)), np.ones((30, 2))]); finite(m.means_)",
    ),
    "tiny values 1e-150": (
        "ok",
        "m = pm.PrimitiveLearner().fit([x * 1e-150 for x in X], y); finite(m.means_); assert list(m.predict([x * 1e-150 for x in X])) == y",
    ),
    "huge values 1e150": (
        "ok",
        "m = pm.PrimitiveLearner().fit([x * 1e150 for x in X], y); finite(m.means_ / 1e150)",
    ),
    "collinear 3-D data": (
        "ok",
        "m = pm.PrimitiveLearner().fit([np.c_[x[:, 0], x[:, 0], x[:, 0]] for x in X]); finite(m.covars_)",
    ),
    "a single state per sequence": (
        "ok",
        "m = pm.PrimitiveLearner(alpha=1e6).fit(X, y); assert m.n_states_ >= 1; finite(m.decode(X[0])[0]); assert len(m.predict(X)) == 2",
    ),
    "a single sequence": ("ok", "m = pm.PrimitiveLearner().fit([X[0]]); finite(m.decode(X[0])[0])"),
    "float32 and int input": (
        "ok",
        "m = pm.PrimitiveLearner().fit([X[0].astype(np.float32), (X[1] * 100).astype(int)]); finite(m.means_)",
    ),
    "nested lists": ("ok", "m = pm.PrimitiveLearner().fit([x.tolist() for x in X]); finite(m.means_)"),
    "predict before fit": ("NotFittedError", "pm.PrimitiveLearner().predict(X)"),
    "predict wrong dimension": ("InvalidInputError", "fitted().predict([np.zeros((10, 3))])"),
    "decode a NaN frame": ("InvalidInputError", "Z = X[0].copy(); Z[2, 0] = np.nan; fitted().decode(Z)"),
    "stream wrong dimension": ("InvalidInputError", "fitted().stream().push(np.zeros((4, 5)))"),
    "stream push after close": (
        "InvalidInputError",
        "r = fitted().stream(); r.push(X[0]); r.close(); r.push(X[0])",
    ),
    "stream NaN frames": (
        "ok",
        "r = fitted().stream(); Z = X[0].copy(); Z[5:9] = np.nan; ev = r.push(Z) + r.close(); finite([e.logprob for e in ev])",
    ),
    "partial_fit of another dimension": (
        "InvalidInputError",
        "m = fitted(); m.partial_fit([np.zeros((20, 3))], ['x'])",
    ),
    "load a missing file": ("FileNotFoundError", "pm.load(os.path.join(tmp, 'nope.prim'))"),
    "load a directory": ("ModelFormatError", "pm.load(tmp)"),
    "load an empty file": (
        "ModelFormatError",
        "p = os.path.join(tmp, 'e.prim'); open(p, 'wb').close(); pm.load(p)",
    ),
    "load a truncated file": (
        "ModelFormatError",
        "b = persistence.to_bytes(fitted()); persistence.from_bytes(b[: len(b) // 2])",
    ),
    "load a flipped bit": (
        "ModelFormatError",
        "b = bytearray(persistence.to_bytes(fitted())); b[200] ^= 4; persistence.from_bytes(bytes(b))",
    ),
    "load a zip file": ("ModelFormatError", "persistence.from_bytes(b'PK\\x03\\x04' + bytes(100))"),
    "load a future version": (
        "ModelFormatError",
        "b = persistence.to_bytes(fitted()); persistence.from_bytes(b[:8] + (99).to_bytes(4, 'little') + b[12:])",
    ),
    "load a pickle never runs it": (
        "ModelFormatError",
        "marker = os.path.join(tmp, 'ran')\n"
        "class Evil:\n    def __reduce__(self):\n        return (open, (marker, 'w'))\n"
        "p = os.path.join(tmp, 'evil.prim'); open(p, 'wb').write(pickle.dumps(Evil()))\n"
        "try:\n    pm.load(p)\nfinally:\n    assert not os.path.exists(marker), 'the file ran code'",
    ),
    "negative covariance": (
        "ModelFormatError",
        "d = doc(); d['model']['comp_cov'][0] = -5.0; persistence.from_bytes(blob(d))",
    ),
    "NaN transition count": (
        "ModelFormatError",
        "d = doc(); d['model']['trans'][0][2] = float('nan'); persistence.from_bytes(blob(d))",
    ),
    "state index out of range": (
        "ModelFormatError",
        "d = doc(); d['model']['comp_state'][0] = 10**6; persistence.from_bytes(blob(d))",
    ),
    "paths naming missing states": (
        "ModelFormatError",
        "d = doc(); d['fit_state']['train_state_paths'][0][0] = 999; persistence.from_bytes(blob(d))",
    ),
    "unknown parameter": (
        "ModelFormatError",
        "d = doc(); d['params']['evil'] = 1; persistence.from_bytes(blob(d))",
    ),
    "deeply nested JSON": (
        "ModelFormatError",
        "payload = b'[' * 100000 + b']' * 100000; persistence.from_bytes(struct.pack('<8sIQ32s', persistence.MAGIC, 2, len(payload), hashlib.sha256(payload).digest()) + payload)",
    ),
    "damaged chains": (
        "ModelFormatError",
        "d = doc(pooling='none'); d['fit_state']['chains']['lens'][0] += 3; persistence.from_bytes(blob(d, 2))",
    ),
    "damaged segments": (
        "ModelFormatError",
        "d = doc(); d['fit_state']['segments']['lens'][0] += 3; persistence.from_bytes(blob(d))",
    ),
    "negative segment scatter": (
        "ModelFormatError",
        "d = doc(); d['fit_state']['shapes']['scatter'][0] = -1.0; persistence.from_bytes(blob(d))",
    ),
    "type paths naming missing states": (
        "ModelFormatError",
        "d = doc(); d['fit_state']['type_paths'][0][-1] = 999; persistence.from_bytes(blob(d))",
    ),
    "types out of range": (
        "ModelFormatError",
        "d = doc(); d['fit_state']['types'][0] = 7; persistence.from_bytes(blob(d))",
    ),
    "a training path off its type": (
        "ModelFormatError",
        "d = doc(); fs = d['fit_state']; fs['train_state_paths'][0] = fs['type_paths'][1 - fs['types'][0]]; persistence.from_bytes(blob(d))",
    ),
    "pooled model without its types": (
        "ModelFormatError",
        "d = doc(); del d['fit_state']['type_paths']; d['params']['pooling'] = 'type'; persistence.from_bytes(blob(d))",
    ),
    "failed save keeps the old file": (
        "ok",
        "m = fitted(); p = os.path.join(tmp, 'm.prim'); m.save(p); before = open(p, 'rb').read()\n"
        "orig = os.replace\n"
        "def boom(*a, **k):\n    raise OSError('disk full')\n"
        "os.replace = boom\n"
        "try:\n    m.save(p)\nexcept OSError:\n    pass\n"
        "os.replace = orig\n"
        "assert open(p, 'rb').read() == before and pm.load(p).n_states_ == m.n_states_\n"
        "assert not [f for f in os.listdir(tmp) if f.endswith('.tmp')]",
    ),
    "save an unfitted model": ("NotFittedError", "pm.PrimitiveLearner().save(os.path.join(tmp, 'u.prim'))"),
    "grammar garbage": ("InvalidInputError", "pm.Grammar.from_string('S => a ]]] [[[')"),
    "grammar sums": ("InvalidInputError", "pm.Grammar.from_string(\"S -> 'a' [0.3] | 'b' [0.3]\\n\")"),
    "grammar unknown tokens": (
        "ok",
        "g = pm.Grammar.from_string(\"S -> 'a' S [0.5] | 'a' [0.5]\\n\"); assert g.parse(['zzz']) is None and g.logprob(['zzz']) == -np.inf",
    ),
    "general grammar, hostile length": (
        "ResourceLimitError",  # an InvalidInputError too
        "g = pm.Grammar.from_string(\"S -> S S [0.5] | 'a' [0.5]\\n\"); g.parse(['a'] * 50000)",
    ),
    "object and hand of different lengths": (
        "InvalidInputError",
        "d = pm.datasets.tabletop(simple={'pr': 2}, complex={}); pm.ObjectContextLearner().fit([(d.X[0].hand[:-3], d.X[0].obj)])",
    ),
    "an object that never moves": (
        "InvalidInputError",
        "h = np.cumsum(np.ones((50, 3)), axis=0); pm.ObjectContextLearner(velocity_threshold=1.0).fit([(h, np.zeros((50, 3)))])",
    ),
}

RUNNER = (
    PRELUDE
    + """
case = sys.stdin.read()
try:
    exec(case)
except BaseException as exc:
    print("EXC", type(exc).__name__, str(exc).replace("\\n", " ")[:300])
else:
    print("OK")
"""
)


@pytest.mark.parametrize("name", sorted(CASES))
def test_case_in_its_own_process(name):
    expected, code = CASES[name]
    proc = subprocess.run(
        [sys.executable, "-c", RUNNER],
        input=textwrap.dedent(code),
        capture_output=True,
        text=True,
        timeout=120,
        env=dict(os.environ, RUST_BACKTRACE="0"),
    )
    assert proc.returncode == 0, f"process died ({proc.returncode}): {proc.stderr[-2000:]}"
    assert "panicked" not in proc.stderr, proc.stderr
    out = proc.stdout.strip().splitlines()[-1]
    allowed = expected.split("|")
    if out == "OK":
        assert "ok" in allowed, f"{name}: expected {expected}, got a result"
    else:
        _, cls, *msg = out.split(" ", 2)
        assert cls in allowed, f"{name}: expected {expected}, got {out}"
        assert msg and msg[0].strip(), f"{name}: {cls} without a message"
