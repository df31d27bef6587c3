"""Conversion and validation of user input at the Python boundary.

Everything that reaches the Rust core is a list of C-contiguous float64 ``(T_i, d)``
arrays. Errors are :class:`InvalidInputError` with a message that names the sequence and
the problem.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Optional

import numpy as np

from .errors import InvalidInputError


def c_float64(x: Any) -> np.ndarray:
    """``x`` as a C-contiguous, aligned float64 array (a copy only when needed). Aligned too:
    arrays read back from pickles or buffers (Dask, Ray, memory maps) may start at any
    byte, and the core reads whole doubles."""
    return np.require(x, dtype=np.float64, requirements=["C", "A"])


def _as_float_array(x: Any, where: str) -> np.ndarray:
    if isinstance(x, (str, bytes)):
        raise InvalidInputError(f"{where}: got a string; pass a numeric (T, d) array")
    try:
        arr = np.asarray(x)
    except (ValueError, TypeError) as exc:  # ragged nested lists
        raise InvalidInputError(f"{where}: cannot be read as a numeric array ({exc})") from None
    if arr.dtype.kind not in "fiub":
        raise InvalidInputError(
            f"{where}: has dtype {arr.dtype}; pass numbers (float or int), not {arr.dtype.kind!r}"
        )
    return c_float64(arr)


NAN_POLICIES = ("raise", "interpolate")


def interpolate_nan(s: np.ndarray, where: str) -> np.ndarray:
    """Fills the NaN values of a sequence by linear interpolation over time, per column
    (before the first and after the last valid frame: that frame's value). A column with no
    valid value at all cannot be filled."""
    bad = np.isnan(s)
    if not bad.any():
        return s
    out = s.copy()
    t = np.arange(len(s))
    for c in np.flatnonzero(bad.any(axis=0)):
        ok = ~bad[:, c]
        if not ok.any():
            raise InvalidInputError(
                f"{where}: dimension {c} is NaN in every frame; nothing to interpolate from"
            )
        out[~ok, c] = np.interp(t[~ok], t[ok], s[ok, c])
    return out


def as_sequences(
    X: Any, lengths: Optional[Sequence[int]] = None, *, min_frames: int = 2, nan_policy: str = "raise"
) -> list[np.ndarray]:
    """Returns the sequences of ``X`` as a list of float64 C-contiguous ``(T_i, d)`` arrays.

    ``X`` is a sequence of ``(T_i, d)`` arrays, or one ``(sum T_i, d)`` array with
    ``lengths`` as in hmmlearn. A single 2-D array without ``lengths`` is one sequence.
    ``nan_policy="interpolate"`` fills NaN frames (occluded markers) by linear interpolation
    over time; ``"raise"`` refuses them. Infinite values are always refused.
    """
    check_choice("nan_policy", nan_policy, NAN_POLICIES)
    if lengths is not None:
        arr = _as_float_array(X, "X")
        if arr.ndim != 2:
            raise InvalidInputError(f"X: with lengths= X must be one (sum T, d) array, got shape {arr.shape}")
        lens = np.asarray(lengths)
        if lens.ndim != 1 or lens.size == 0 or lens.dtype.kind not in "iu":
            raise InvalidInputError("lengths: must be a non-empty 1-D sequence of integers")
        if (lens <= 0).any():
            raise InvalidInputError(f"lengths: every length must be positive, got {lens.tolist()}")
        if int(lens.sum()) != arr.shape[0]:
            raise InvalidInputError(f"lengths: sum to {int(lens.sum())} but X has {arr.shape[0]} frames")
        bounds = np.concatenate([[0], np.cumsum(lens)])
        seqs = [c_float64(arr[a:b]) for a, b in zip(bounds[:-1], bounds[1:])]
    elif isinstance(X, np.ndarray) and X.ndim == 2 and X.dtype.kind in "fiub":
        seqs = [_as_float_array(X, "sequence 0")]
    else:
        if isinstance(X, (str, bytes)):
            raise InvalidInputError("X: got a string; pass a list of numeric (T_i, d) arrays")
        if not isinstance(X, (Sequence, np.ndarray)):
            raise InvalidInputError(
                "X: pass a list of (T_i, d) arrays, or one (sum T, d) array with lengths="
            )
        if len(X) == 0:
            raise InvalidInputError("X: is empty; pass at least one (T, d) sequence")
        seqs = [_as_float_array(x, f"sequence {i}") for i, x in enumerate(X)]
    d = None
    for i, s in enumerate(seqs):
        if s.ndim == 1:
            raise InvalidInputError(
                f"sequence {i}: is 1-D with shape {s.shape}; pass (T, d) (reshape(-1, 1) for d = 1)"
            )
        if s.ndim != 2:
            raise InvalidInputError(f"sequence {i}: must be a (T, d) array, got shape {s.shape}")
        if s.shape[1] == 0:
            raise InvalidInputError(f"sequence {i}: has zero dimensions")
        if s.shape[0] < min_frames:
            raise InvalidInputError(
                f"sequence {i}: has {s.shape[0]} frame(s); at least {min_frames} are needed"
            )
        if d is None:
            d = s.shape[1]
        elif s.shape[1] != d:
            raise InvalidInputError(
                f"sequence {i}: has dimension {s.shape[1]} but sequence 0 has {d}; "
                "all sequences must share one dimension"
            )
        if nan_policy == "interpolate" and not np.isinf(s).any():
            s = seqs[i] = interpolate_nan(s, f"sequence {i}")
        if not np.isfinite(s).all():
            bad = np.argwhere(~np.isfinite(s))[0]
            raise InvalidInputError(
                f"sequence {i}: frame {bad[0]} dimension {bad[1]} is {s[bad[0], bad[1]]}; "
                'remove or interpolate non-finite values (nan_policy="interpolate" fills NaN frames)'
            )
    return seqs


def as_labels(y: Any, n: int) -> Optional[np.ndarray]:
    """Labels as a 1-D array of str, one per sequence (None stays None)."""
    if y is None:
        return None
    if isinstance(y, (str, bytes)):
        raise InvalidInputError("y: pass one label per sequence, not a single string")
    arr = np.asarray(y)
    if arr.ndim != 1:
        raise InvalidInputError(f"y: must be 1-D, got shape {arr.shape}")
    if arr.shape[0] != n:
        raise InvalidInputError(f"y: has {arr.shape[0]} labels for {n} sequences")
    return np.asarray([str(v) for v in arr], dtype=object)


def check_choice(name: str, value: Any, choices: Sequence[str]) -> str:
    if value not in choices:
        raise InvalidInputError(f"invalid parameter `{name}`: {value!r}; use one of {list(choices)}")
    return value


def check_positive(name: str, value: Any, *, allow_none: bool = True, integer: bool = False) -> Any:
    if value is None and allow_none:
        return None
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
    if ok:
        try:
            v = float(value)
        except OverflowError:
            ok = False
        else:
            ok = bool(np.isfinite(v) and v > 0 and (not integer or (v.is_integer() and v < 2**63)))
    if not ok:
        kind = "a positive integer" if integer else "a positive finite number"
        raise InvalidInputError(f"invalid parameter `{name}`: must be {kind} or None, got {value!r}")
    return value


def check_seed(value: Any) -> int:
    """A ``random_state``: None or an integer in [0, 2**64)."""
    if value is None:
        return 0
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not (0 <= int(value) < 2**64):
        raise InvalidInputError(
            f"invalid parameter `random_state`: must be None or an integer in [0, 2**64), got {value!r}"
        )
    return int(value)
