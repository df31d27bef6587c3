"""Velocity as a feature (``features=``): the thesis's states are Gaussians over positions,
which is all a trajectory in space needs, but a scalar signal (one accelerometer axis, one
coordinate of a gesture) passes through the same values on its way up and on its way down,
and states over values alone cannot tell the two apart. Appending the signal's velocity
turns it into a path in phase space, where they differ.

The velocity is causal, so that a stream computes it frame by frame exactly as a recording
is computed whole: the mean of the last ``window`` frames (the first frame repeated before
the start), differenced, times a scale that gives it the spread of the signal (per
dimension, from the training frames, fixed by the first fit). ``window`` is the covering's
smoothing window of the training data (5 frames for a median length of 50 or more, 3 from
20, else 1).
"""

from __future__ import annotations

from typing import Optional, Sequence

import numpy as np

from . import _primcore

CHOICES = ("auto", "positions", "velocity")


def wanted(features: str, d: int) -> bool:
    """Whether ``features`` adds velocity to ``d``-dimensional input ("auto": for scalar
    signals only)."""
    return features == "velocity" or (features == "auto" and d == 1)


def window_of(lengths: Sequence[int]) -> int:
    """The covering's smoothing window of sequences of these lengths
    (``primcore::defaults::smooth_window`` of the median length)."""
    return int(_primcore.smooth_window(sorted(int(v) for v in lengths)[len(lengths) // 2]))


def _smoothed(x: np.ndarray, window: int) -> np.ndarray:
    pad = np.vstack([np.repeat(x[:1], window - 1, axis=0), x])
    acc = pad[: len(x)].copy()
    for j in range(1, window):  # the same additions, in the same order, as Online.push
        acc += pad[j : j + len(x)]
    return acc / window


def raw_velocity(x: np.ndarray, window: int) -> np.ndarray:
    s = _smoothed(x, window)
    return np.vstack([np.zeros((1, x.shape[1])), s[1:] - s[:-1]])


def derive_scale(seqs: Sequence[np.ndarray], window: int) -> list[float]:
    """Per dimension, the standard deviation of the signal over that of its velocity (1
    where either is zero)."""
    x = np.concatenate(seqs)
    v = np.concatenate([raw_velocity(s, window) for s in seqs])
    # both divided by the dimension's largest value first (the ratio does not change), so
    # values near the float64 limit do not overflow the variance
    peak = np.max(np.abs(x), axis=0)
    peak[~(peak > 0) | ~np.isfinite(peak)] = 1.0
    sx, sv = (x / peak).std(axis=0), (v / peak).std(axis=0)
    ok = (sx > 0) & (sv > 0) & np.isfinite(sx) & np.isfinite(sv)
    return [float(a / b) if good else 1.0 for a, b, good in zip(sx, sv, ok)]


def with_velocity(x: np.ndarray, window: int, scale: Sequence[float]) -> np.ndarray:
    """``(T, 2 d)``: the frames, then their scaled causal velocity."""
    return np.ascontiguousarray(np.c_[x, raw_velocity(x, window) * np.asarray(scale)])


class Online:
    """:func:`with_velocity` frame by frame (equal to it on the frames pushed so far). A
    frame with a missing value passes as missing in every column and leaves the filter as
    it was."""

    def __init__(self, window: int, scale: Sequence[float]):
        self.window = int(window)
        self.scale = np.asarray(scale, dtype=float)
        self._buf: Optional[np.ndarray] = None
        self._last: Optional[np.ndarray] = None

    def push(self, frames: np.ndarray) -> np.ndarray:
        out = np.full((len(frames), 2 * frames.shape[1]), np.nan)
        ok = np.isfinite(frames).all(axis=1)
        x = frames[ok]
        if len(x) == 0:
            return out
        if self._buf is None:  # the first frame repeated before the start, as in the batch
            self._buf = np.repeat(x[:1], self.window - 1, axis=0)
        ext = np.vstack([self._buf, x])
        acc = ext[: len(x)].copy()
        for j in range(1, self.window):  # the additions of _smoothed, in its order
            acc += ext[j : j + len(x)]
        s = acc / self.window
        prev = s[:1] if self._last is None else self._last[None, :]
        v = np.diff(np.vstack([prev, s]), axis=0)
        self._buf = ext[len(ext) - (self.window - 1) :]
        self._last = s[-1]
        out[ok, : x.shape[1]] = x
        out[ok, x.shape[1] :] = v * self.scale
        return out


def speed_window(rate: Optional[float]) -> int:
    """Frames (odd) the object's speed is smoothed over: 0.1 s at ``rate`` Hz, 9 without."""
    w = 9 if rate is None else max(3, int(round(0.1 * rate)))
    return w + 1 - w % 2


def _edge_padded(a: np.ndarray, k: int) -> np.ndarray:
    """``a`` (rows) with its first and last row repeated ``k`` times: ``np.pad(mode="edge")``
    along the rows, the same values at a fraction of its cost (a live stream calls this on
    every push of a few frames)."""
    idx = np.arange(-k, len(a) + k)
    if k:
        idx[:k] = 0
        idx[-k:] = len(a) - 1
    return a[idx]


def object_speed(pos: np.ndarray, rate: Optional[float]) -> np.ndarray:
    """Object speed per frame (units/s with ``rate`` in Hz, else units/frame), smoothed over
    0.1 s (9 frames without a rate), central differences."""
    w = speed_window(rate)
    k = np.ones(w) / w
    pad = _edge_padded(pos, w // 2)
    sm = np.stack([np.convolve(pad[:, j], k, mode="valid") for j in range(pos.shape[1])], axis=1)
    h = max(1, w // 2)
    padded = _edge_padded(sm, h)
    v = (padded[2 * h :] - padded[: -2 * h]) / (2 * h)
    return np.linalg.norm(v, axis=1) * (rate if rate else 1.0)
