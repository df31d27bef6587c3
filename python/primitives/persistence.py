"""Model files: a versioned, checksummed, code-free format, written atomically.

Layout (format version 2; version 1 differs only in the fit state, see FORMAT_VERSION)::

    8 bytes   magic  b"\\x89PRIM\\r\\n\\x1a"   (detects text-mode transfers and foreign files)
    4 bytes   format version, little-endian uint32
    8 bytes   payload length, little-endian uint64
    32 bytes  SHA-256 of the payload
    payload   UTF-8 JSON: {"format", "version", "class", "params", "fit_state", "model"}

JSON floats are written with ``repr`` and read back bit-identically; keys are sorted, and a
pooled model's training sequences are stored in canonical order (sorted by the digest of
their statistics, :func:`primitives.fit_state.canonical_state`), so the file is the same
bytes for the same data in any order and for a model built from merged fit states (a
loaded model's per-sequence attributes, ``paths_`` and ``types_``, follow that order). Loading checks the
magic, the version, the length, the checksum, then every array and probability (the Rust
side rebuilds the model and rejects non-positive-definite covariances and invalid
transitions). Nothing is ever unpickled.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import struct
import tempfile
from typing import Any

import numpy as np

from . import _behaviours, _primcore
from ._pooled import segment_args
from ._validation import check_positive
from .errors import InvalidInputError, ModelFormatError, NotFittedError
from .fit_state import ModelParts, canonical_state, chain_args, plain_params
from .record import TrainingRecord

MAGIC = b"\x89PRIM\r\n\x1a"
# 2: the fit state keeps the covering chains (exact partial_fit) and the first frames of the
#    training sequences instead of their mean. Version 1 files still load.
# 3: pooled models (pooling="type"): the fit state keeps the segment statistics, the types
#    and their paths, the held-out scores and the state floors. Versions 1 and 2 (the
#    thesis's per-demonstration models) still load, as pooling="none" models.
FORMAT_VERSION = 3
_HEADER = struct.Struct("<8sIQ32s")

# the estimator classes a model file can hold, by name: each registers itself where it is
# defined (learner.py, object_context.py), so that this module depends on neither
_CLASSES: dict[str, Any] = {}


def register(cls: Any) -> Any:
    """Class decorator: ``cls`` can be saved and loaded (by its name)."""
    _CLASSES[cls.__name__] = cls
    return cls


def _estimator_class(name: str) -> Any:
    cls = _CLASSES.get(name)
    if cls is None:
        raise ModelFormatError(f"unknown model class {name!r}")
    return cls


def _jsonable(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (np.floating,)):
        return float(v)
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    return v


def _doc(learner: Any) -> dict:
    """The JSON document of a fitted PrimitiveLearner or ObjectContextLearner."""
    if isinstance(learner, _estimator_class("ObjectContextLearner")):
        if not hasattr(learner, "object_learner_"):
            raise NotFittedError("only a fitted model can be saved; call fit(demos) first")
        return {
            "format": "primitives.model",
            "version": FORMAT_VERSION,
            "class": "ObjectContextLearner",
            # plain values only: the composed form's template learner by its parameters
            "params": _jsonable(plain_params(learner)),
            "fitted": {
                "velocity_threshold": float(learner.velocity_threshold_),
                "n_features": int(learner.n_features_in_),
            },
            "object_learner": _doc(learner.object_learner_),
        }
    if not hasattr(learner, "model_"):
        raise NotFittedError("only a fitted model can be saved; call fit(X) first")
    parts = learner.to_parts()
    return {
        "format": "primitives.model",
        "version": FORMAT_VERSION,
        "class": type(learner).__name__,
        "params": _jsonable(parts.params),
        # the training sequences in canonical order: the same bytes for the same data in
        # any order, and for a model built from merged fit states
        "fit_state": _jsonable(_canonical(parts.fit_state.to_dict())),
        "model": _jsonable(parts.model.to_parts()),
        **({} if parts.recognition is None else {"recognition": _jsonable(parts.recognition.to_parts())}),
    }


def to_bytes(learner: Any) -> bytes:
    """The file contents of a fitted learner."""
    doc = _doc(learner)
    # keys sorted: the bytes follow the contents, not the order in which a model was built
    payload = json.dumps(doc, separators=(",", ":"), allow_nan=True, sort_keys=True).encode("utf-8")
    header = _HEADER.pack(MAGIC, FORMAT_VERSION, len(payload), hashlib.sha256(payload).digest())
    return header + payload


def save(learner: Any, path: str | os.PathLike[str]) -> None:
    """Writes the model to ``path`` atomically: a temporary file in the same folder, fsync,
    then rename, so a failed save never damages an existing file."""
    data = to_bytes(learner)
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=".primitives-", suffix=".tmp", dir=folder)
    try:
        # the permissions a plain open() would give (mkstemp makes the file private)
        umask = os.umask(0)
        os.umask(umask)
        os.fchmod(fd, 0o666 & ~umask)
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    try:  # make the rename durable
        dfd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)
    except OSError:
        pass


def from_bytes(data: bytes) -> Any:
    """Rebuilds a learner from file contents; damaged, truncated, foreign or future files
    raise :class:`ModelFormatError`."""
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise ModelFormatError("model data must be bytes")
    data = bytes(data)
    if len(data) < _HEADER.size:
        raise ModelFormatError("not a primitives model file (too short)")
    magic, version, length, digest = _HEADER.unpack_from(data)
    if magic != MAGIC:
        raise ModelFormatError("not a primitives model file (bad magic bytes)")
    if version > FORMAT_VERSION:
        raise ModelFormatError(
            f"model format version {version} is newer than this library reads ({FORMAT_VERSION}); "
            "upgrade primitives"
        )
    if version < 1:
        raise ModelFormatError(f"unknown model format version {version}")
    payload = data[_HEADER.size :]
    if len(payload) != length:
        raise ModelFormatError(f"model file is truncated or padded: {len(payload)} of {length} payload bytes")
    if hashlib.sha256(payload).digest() != digest:
        raise ModelFormatError("model file is damaged (checksum mismatch)")
    try:
        doc = json.loads(payload.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise ModelFormatError(f"model payload is not valid JSON: {exc}") from None
    try:
        return _from_doc(doc)
    except ModelFormatError:
        raise
    except (
        KeyError,
        TypeError,
        ValueError,
        IndexError,
        OverflowError,
        RecursionError,
        AttributeError,
    ) as exc:
        # anything a damaged document can provoke while being rebuilt
        raise ModelFormatError(f"model file has invalid contents: {type(exc).__name__}: {exc}") from None


def _from_doc(doc: Any, inner: bool = False) -> Any:
    if not isinstance(doc, dict) or doc.get("format") != "primitives.model":
        raise ModelFormatError("model payload is not a primitives model")
    if doc.get("class") == "ObjectContextLearner":
        if inner:
            raise ModelFormatError("an ObjectContextLearner cannot contain another one")
        ObjectContextLearner = _estimator_class("ObjectContextLearner")
        PrimitiveLearner = _estimator_class("PrimitiveLearner")
        try:
            params = dict(doc["params"])
            unknown = set(params) - set(ObjectContextLearner().get_params(deep=False))
            if unknown:
                raise ModelFormatError(f"unknown parameters in model file: {sorted(unknown)}")
            template = params.get("learner")
            if template is not None and (
                not isinstance(template, dict) or set(template) - set(PrimitiveLearner().get_params())
            ):
                raise ModelFormatError("the template learner's parameters are damaged")
            ocl = ObjectContextLearner.from_plain_params(params)
            check_positive("velocity_threshold", ocl.velocity_threshold)
            check_positive("rate", ocl.rate)
            object_learner = _from_doc(doc["object_learner"], inner=True)
            fitted = dict(doc["fitted"])
            thr = float(fitted["velocity_threshold"])
            if not (np.isfinite(thr) and thr > 0):
                raise ModelFormatError("velocity threshold must be positive")
            ocl.velocity_threshold_ = thr
            ocl.n_features_in_ = int(fitted["n_features"])
            if ocl.n_features_in_ != object_learner.n_features_in_:
                raise ModelFormatError("object feature count does not match the object-space model")
        except ModelFormatError:
            raise
        except InvalidInputError as exc:
            raise ModelFormatError(f"model file has invalid parameters: {exc}") from None
        ocl.object_learner_ = object_learner
        ocl.gates_ = []
        return ocl
    if doc.get("class") != "PrimitiveLearner":
        raise ModelFormatError(f"unknown model class {doc.get('class')!r}")
    cls = _estimator_class("PrimitiveLearner")
    try:
        params = dict(doc["params"])
        state = dict(doc["fit_state"])
        parts = dict(doc["model"])
        unknown = set(params) - set(cls().get_params(deep=False))
        if unknown:
            raise ModelFormatError(f"unknown parameters in model file: {sorted(unknown)}")
        if "type_paths" not in state and state.get("structure") != "behaviours":
            # files of versions 1 and 2 (and pooling="none" models) are per-demonstration models
            params.setdefault("pooling", "none")
        if doc.get("shift_cols") is not None:  # files written before it was a parameter
            params.setdefault("shift_columns", doc["shift_cols"])
        parts = _model_parts(parts)
        if state.get("structure") == "behaviours":
            # a looping model (primitives._behaviours): built again from its stored groups,
            # which the core checks, and compared with the stored one
            model = _behaviours.load(state, parts)
        else:
            model = _primcore.HmmModel.from_parts(**parts)
        n = model.n_states
        paths = state["train_state_paths"]
        if not all(isinstance(p, list) and all(isinstance(s, int) and 0 <= s < n for s in p) for p in paths):
            raise ModelFormatError("training state paths refer to states that do not exist")
        if state.get("n_features") != model.dim:
            raise ModelFormatError("the recorded dimension does not match the model")
        _check_derived(state, model.dim)
        scores = state["train_scores"]
        if not (isinstance(scores, list) and len(scores) == len(paths)):
            raise ModelFormatError("training scores are missing or do not match the training paths")
        labels = state["train_labels"]
        if labels is not None and not (isinstance(labels, list) and len(labels) == len(paths)):
            raise ModelFormatError("training labels do not match the training paths")
        if "type_paths" in state:
            _check_pooled(state, model, len(paths))
        elif params.get("pooling", "type") == "type" and state.get("structure") != "behaviours":
            raise ModelFormatError("a pooled model file without its types")
        chains = state.get("chains")
        if chains is not None:
            if _primcore.check_chains(chain_args(chains)) != len(paths):
                raise ModelFormatError("stored covering chains do not match the training paths")
            if int(chains["d"]) != model.dim:
                raise ModelFormatError("stored covering chains have another dimension than the model")
        mtf = state.get("max_train_frames", 1)
        if not (isinstance(mtf, int) and not isinstance(mtf, bool) and mtf >= 1):
            raise ModelFormatError(
                "the longest training sequence (max_train_frames) must be a positive integer"
            )
        if "train_starts" in state:
            starts = np.asarray(state["train_starts"], dtype=np.float64)
            if starts.shape != (len(paths), model.dim) or not np.isfinite(starts).all():
                raise ModelFormatError("stored first frames do not match the training paths")
        elif "start_mean" not in state:
            raise ModelFormatError("the fit state has neither first frames nor their mean")
        recognition = _recognition(doc, state, model, len(paths))
        # the parameters are checked against the model's dimension there
        learner = cls.from_parts(ModelParts(params, TrainingRecord.from_dict(state), model, recognition))
    except ModelFormatError:
        raise
    except InvalidInputError as exc:
        raise ModelFormatError(f"model file has invalid contents: {exc}") from None
    return learner


def _canonical(state: dict[str, Any]) -> dict[str, Any]:
    """The fit state with its training sequences in canonical order (module doc)."""
    if state.get("structure") == "behaviours":
        return _behaviours.canonical(state)
    return canonical_state(state)


def _model_parts(parts: dict) -> dict:
    """Stored model parts (read back from JSON) as ``HmmModel.from_parts`` takes them."""
    parts = dict(parts)
    for key in ("comp_weight", "comp_mean", "comp_cov"):
        parts[key] = np.asarray(parts[key], dtype=np.float64).ravel()
    parts["trans"] = [(int(i), int(j), float(c)) for i, j, c in parts["trans"]]
    parts["start"] = [(int(i), float(c)) for i, c in parts["start"]]
    return parts


def _recognition(doc: dict, state: dict, model: Any, n_seqs: int) -> Any:
    """The stored recognition model of a pooled model that shares states (every type's own
    states, see ``primcore::pool::Recognition``), checked against the fit state; None when
    the file has none (the model itself recognises)."""

    has_parts, has_map = "recognition" in doc, "recognition_of" in state
    if has_parts != has_map:
        raise ModelFormatError("the recognition model and its map to the model's states do not go together")
    if not has_parts:
        return None
    own = _primcore.HmmModel.from_parts(**_model_parts(dict(doc["recognition"])))
    of, paths = state["recognition_of"], state.get("recognition_paths")
    n = model.n_states
    if own.dim != model.dim or not (
        isinstance(of, list)
        and len(of) == own.n_states
        and all(isinstance(s, int) and not isinstance(s, bool) and 0 <= s < n for s in of)
    ):
        raise ModelFormatError("the recognition model's states do not map onto the model's")
    if not (
        isinstance(paths, list)
        and len(paths) == n_seqs
        and all(
            isinstance(p, list) and all(isinstance(s, int) and 0 <= s < own.n_states for s in p)
            for p in paths
        )
    ):
        raise ModelFormatError("the training paths of the recognition model are damaged")
    for own_path, shared in zip(paths, state["train_state_paths"]):
        mapped = [of[s] for s in own_path]
        if [s for k, s in enumerate(mapped) if k == 0 or s != mapped[k - 1]] != list(shared):
            raise ModelFormatError("the recognition model's training paths do not follow the model's")
    return own


def _positive_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool) and v >= 1


def _positive_float(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0


def _check_derived(state: dict, dim: int) -> None:
    """Validates the quantities derived from the data at fit time (every format)."""
    for key in ("segment_frames", "smooth_window"):
        if not _positive_int(state[key]):
            raise ModelFormatError(f"the fitted {key} must be a positive integer")
    for key in ("alpha", "arc_step", "scale"):
        if not _positive_float(state[key]):
            raise ModelFormatError(f"the fitted {key} must be a positive finite number")
    for key in ("noise", "noise_floor"):
        v = state[key]
        if not (isinstance(v, list) and len(v) == dim and all(_positive_float(x) for x in v)):
            raise ModelFormatError(
                f"the fitted {key.replace('_', ' ')} must hold {dim} positive finite numbers"
            )
    d_in = state.get("input_features", dim)
    vel = state.get("velocity")
    if not _positive_int(d_in) or (vel is None and d_in != dim):
        raise ModelFormatError("the input dimension does not match the model's")
    if vel is not None:
        if not (
            isinstance(vel, dict)
            and _positive_int(vel.get("window"))
            and isinstance(vel.get("scale"), list)
            and len(vel["scale"]) == d_in
            and all(_positive_float(x) for x in vel["scale"])
            and dim == 2 * d_in
        ):
            raise ModelFormatError("the velocity features' window and scale are damaged")
    theta = state.get("theta")
    if theta is not None and not (
        isinstance(theta, (int, float)) and not isinstance(theta, bool) and (math.isnan(theta) or theta > 0)
    ):
        raise ModelFormatError("the fitted theta must be positive (or NaN when derived per pair)")


def _check_pooled(state: dict, model: Any, n_seq: int) -> None:
    """Validates the pooled part of a fit state (format 3) against the model."""

    n = model.n_states
    mf = state.get("max_frames", 0)
    if not (isinstance(mf, int) and not isinstance(mf, bool) and 0 <= mf <= 2**40):
        raise ModelFormatError("the dwelling cap (max_frames) must be a non-negative integer")
    g = state.get("granularity", 1.0)
    if g not in (1.0, 0.5, 0.25):
        raise ModelFormatError("the granularity must be 1, 0.5 or 0.25")
    if state["train_labels"] is None and "thesis_chains" not in state:
        raise ModelFormatError("a pooled model fitted without labels needs its thesis chains")
    for key in ("segments", "shapes"):
        if _primcore.check_segments(segment_args(state[key])) != n_seq:
            raise ModelFormatError(f"stored {key} do not match the training sequences")
        if int(state[key]["d"]) != model.dim:
            raise ModelFormatError(f"stored {key} have another dimension than the model")
    if list(state["segments"]["lens"]) != list(state["shapes"]["lens"]):
        raise ModelFormatError("stored shapes do not match the stored segments")
    arcs = np.asarray(state["arcs"], dtype=np.float64)
    if arcs.shape != (int(sum(state["segments"]["lens"])),) or not (
        np.isfinite(arcs).all() and (arcs >= 0).all()
    ):
        raise ModelFormatError("stored arc lengths do not match the stored segments")
    type_paths = state["type_paths"]
    if not all(
        isinstance(p, list) and p and all(isinstance(s, int) and 0 <= s < n for s in p) for p in type_paths
    ):
        raise ModelFormatError("type paths refer to states that do not exist")
    types = state["types"]
    if not (
        isinstance(types, list)
        and len(types) == n_seq
        and all(isinstance(t, int) and not isinstance(t, bool) and 0 <= t < len(type_paths) for t in types)
        and set(types) == set(range(len(type_paths)))
    ):
        raise ModelFormatError("sequence types do not match the type paths")
    names = state["type_names"]
    if not (
        isinstance(names, list) and len(names) == len(type_paths) and all(isinstance(v, str) for v in names)
    ):
        raise ModelFormatError("type names do not match the type paths")
    for key in ("loo_scores", "pooled_scores", "trans_scores"):
        v = state[key]
        if not (isinstance(v, list) and len(v) == n_seq and all(isinstance(x, (int, float)) for x in v)):
            raise ModelFormatError(f"stored {key.replace('_', ' ')} do not match the training sequences")
    floors = np.asarray(state["state_floors"], dtype=np.float64)
    if floors.shape != (n,) or not np.isfinite(floors).all():
        raise ModelFormatError("state floors do not match the model's states")
    if "train_floors" in state:  # files written before they were kept have none
        try:
            seq_floors = np.asarray(state["train_floors"], dtype=np.float64)
        except (TypeError, ValueError):
            seq_floors = np.empty(0)
        if seq_floors.shape != (n_seq, model.dim) or not (
            np.isfinite(seq_floors).all() and (seq_floors >= 0).all()
        ):
            raise ModelFormatError("stored noise floors do not match the training sequences")
    still = state["still_states"]
    if not (isinstance(still, list) and len(still) == n and all(isinstance(v, bool) for v in still)):
        raise ModelFormatError("rest flags do not match the model's states")
    for path, t in zip(state["train_state_paths"], types):
        tp = type_paths[t]
        if not path or path != tp[: len(path)]:
            raise ModelFormatError("a training path is not a prefix of its type's path")
    chains = state.get("thesis_chains")
    if chains is not None:
        if _primcore.check_chains(chain_args(chains)) != n_seq:
            raise ModelFormatError("stored thesis chains do not match the training sequences")


def load(path: str | os.PathLike[str]) -> Any:
    """Reads a model written by ``save``."""
    try:
        with open(os.fspath(path), "rb") as f:
            data = f.read()
    except IsADirectoryError:
        raise ModelFormatError(f"{path} is a directory, not a model file") from None
    return from_bytes(data)
