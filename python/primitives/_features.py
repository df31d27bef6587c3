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

CHOICES = ("auto", "positions", "velocity")


def wanted(features: str, d: int) -> bool:
    """Whether ``features`` adds velocity to ``d``-dimensional input ("auto": for scalar
    signals only)."""
    return features == "velocity" or (features == "auto" and d == 1)


def window_of(lengths: Sequence[int]) -> int:
    """The covering's smoothing window rule (``primcore::defaults::smooth_window``)."""
    t_med = sorted(int(v) for v in lengths)[len(lengths) // 2]
    return 5 if t_med >= 50 else 3 if t_med >= 20 else 1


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
    sx, sv = x.std(axis=0), v.std(axis=0)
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
        out = np.empty((len(frames), 2 * frames.shape[1]))
        for t, f in enumerate(frames):
            if not np.isfinite(f).all():
                out[t] = np.nan
                continue
            if self._buf is None:
                self._buf = np.repeat(f[None, :], self.window, axis=0)
            else:
                self._buf = np.vstack([self._buf[1:], f[None, :]])
            acc = self._buf[0].copy()
            for j in range(1, self.window):
                acc += self._buf[j]
            s = acc / self.window
            v = np.zeros_like(s) if self._last is None else s - self._last
            self._last = s
            out[t, : len(f)] = f
            out[t, len(f) :] = v * self.scale
        return out
