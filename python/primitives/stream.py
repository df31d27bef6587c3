"""Recognition of long and live streams (``learner.stream(**options)``).

A :class:`StreamRecognizer` decodes a stream of several actions in a row with the
grammar-constrained decoder of the fitted learner, looped (the stream grammar ``S -> ACTION S
| ACTION``): ``push(frames)`` returns the :class:`pm.Event` objects decided so far,
``close()`` the rest. Frames are decided by path coalescence (primcore::stream): as soon as
every surviving hypothesis agrees on them, so the events are exactly those of decoding the
whole stream at once. Latency and memory are bounded by ``max_lag`` frames: when the
hypotheses have not agreed for that long, the recogniser decides along the best one.

Events: ``"primitive"`` for every decided run of a primitive, ``"action"`` for every decided
action, named by its class (``"unknown"`` by the same likelihood rule as ``predict``). Frame
ranges are in stream coordinates (stop exclusive); ``logprob`` is ln P(frames, states) of
the event in the data's units (natural log).

Missing frames: a frame with a NaN (an occluded marker) is a missing observation; the path
moves on by the transition model alone. Infinite values are an error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Optional

import numpy as np

from . import _features
from ._features import object_speed, speed_window
from ._types import Event
from .errors import InvalidInputError


@dataclass(frozen=True)
class StreamModel:
    """What a :class:`StreamRecognizer` decodes with: one fitted model of a learner, taken at
    one moment (``learner.stream_model()``). A learner that learns on meanwhile installs a new
    model; the stream keeps deciding with this one. The values are the model's own, not
    copies: treat them as read-only."""

    decoder: Any  # the HmmModel the grammar-constrained decoder runs on (primcore)
    paths: list[list[int]]  # the decoder's valid state paths
    prior: Optional[list[float]]  # ln P of each valid path (None: no prior)
    places: list[tuple[int, int]]  # each decoder state's (primitive, offset); -1: none
    primitive_names: list[str]
    n_features: int  # the input's columns
    model_dim: int  # the modelled columns (twice the input's with velocity features)
    velocity: Optional[dict[str, Any]]  # {"window", "scale"} of the velocity features, or None
    scale: float  # the data scale: frames are divided by it before decoding
    max_train_frames: int  # the longest training sequence (the default max_lag is 4 times it)
    beam: Optional[float]  # the learner's beam (nats), the stream's default
    # the action label of a decoded valid path: (path index, ln P, observed frames) -> label,
    # "unknown" by the learner's likelihood rule
    label: Callable[[int, float, int], str]


class StreamRecognizer:
    """Online recogniser of a fitted :class:`PrimitiveLearner` (see the module doc).

    Parameters
    ----------
    learner : PrimitiveLearner
        A fitted learner; the stream decodes with the model it has now
        (:meth:`PrimitiveLearner.stream_model`).
    p_continue : float
        Probability that another action follows an action that ended, in (0, 1).
    beam : float or None
        Decoding states more than ``beam`` nats below the frame's best are dropped before
        their density is evaluated (None: the learner's ``beam``, exact if that is None
        too). Faster only where it prunes most of the model: on the chess stream of
        BENCHMARKS.md the exact step is 2-3x faster than beams of 200-500 nats.
    max_lag : int or None
        Most frames an event may wait for its decision (the bound on latency and memory).
        None: 4 times the longest training sequence.
    """

    def __init__(
        self,
        learner: Any,
        *,
        p_continue: float = 0.5,
        beam: Optional[float] = None,
        max_lag: Optional[int] = None,
    ):
        if not (isinstance(p_continue, (int, float)) and 0.0 < float(p_continue) < 1.0):
            raise InvalidInputError(f"p_continue must lie in (0, 1), got {p_continue!r}")
        model: StreamModel = learner.stream_model()
        if beam is None:
            beam = model.beam
        if beam is not None and not (isinstance(beam, (int, float)) and beam > 0):
            raise InvalidInputError(f"beam must be a positive number of nats or None, got {beam!r}")
        if max_lag is None:
            max_lag = 4 * model.max_train_frames
        if isinstance(max_lag, bool) or not isinstance(max_lag, (int, np.integer)) or max_lag < 1:
            raise InvalidInputError(f"max_lag must be a positive number of frames, got {max_lag!r}")
        self.learner = learner
        self.model = model
        self.p_continue = float(p_continue)
        self.beam = beam
        self.max_lag = int(max_lag)
        self._spec = model.decoder.stream_spec(
            model.paths,
            model.prior,
            model.places,
            p_continue=self.p_continue,
            beam=math.inf if beam is None else float(beam),
            max_lag=self.max_lag,
        )
        self._stream = self._spec.open()
        vel = model.velocity
        self._velocity = None if vel is None else _features.Online(int(vel["window"]), vel["scale"])
        # the units correction of a density counts every modelled column
        self._log_scale = math.log(model.scale)
        self.closed = False

    @property
    def frames(self) -> int:
        """Frames pushed so far."""
        return int(self._stream.frames)

    @property
    def decided(self) -> int:
        """Frames decided so far (``frames - decided`` is the current latency)."""
        return int(self._stream.decided)

    def _prepare(self, frames: Any) -> np.ndarray:
        if isinstance(frames, (str, bytes)):
            raise InvalidInputError("frames: pass a numeric (T, d) array")
        try:
            x = np.asarray(frames, dtype=np.float64)
        except (TypeError, ValueError):
            raise InvalidInputError("frames: pass a numeric (T, d) array") from None
        d = self.model.n_features
        if x.ndim == 1 and x.size == d:
            x = x[None, :]
        if x.ndim != 2 or x.shape[1] != d:
            raise InvalidInputError(f"frames must be (T, {d}) (the model's dimension), got shape {x.shape}")
        if self._velocity is not None:
            x = self._velocity.push(x)
        return np.ascontiguousarray(x / self.model.scale)

    def _events(self, raw: list[tuple[str, int, int, int, float, int]]) -> list[Event]:
        names = self.model.primitive_names
        d = self.model.model_dim
        out = []
        for kind, ident, start, stop, lp, observed in raw:
            # missing frames have no density: neither the units correction nor the
            # per-frame score of the "unknown" rule counts them
            if kind == "primitive":
                name = names[ident] if 0 <= ident < len(names) else "unknown"
            else:
                name = self.model.label(ident, lp, max(int(observed), 1))
            out.append(Event(kind, name, int(start), int(stop), float(lp) - observed * d * self._log_scale))
        return out

    def push(self, frames: Any) -> list[Event]:
        """Feeds ``(T, d)`` frames (one ``(d,)`` frame is accepted too); returns the events
        decided meanwhile, in order."""
        if self.closed:
            raise InvalidInputError(
                "push() after close(): this stream has ended; call learner.stream() for a new one"
            )
        return self._events(self._stream.push(self._prepare(frames)))

    def close(self) -> list[Event]:
        """Decides the remaining frames (the best complete decoding) and ends the stream."""
        if self.closed:
            raise InvalidInputError("close() was already called on this stream")
        self.closed = True
        return self._events(self._stream.close())

    def decode_offline(self, x: Any) -> list[Event]:
        """The events of decoding the whole recording ``x`` at once (the reference the online
        events equal when no decision is forced)."""
        return self._events(self._spec.decode_offline(self._prepare(x)))


def manipulations(
    moving: np.ndarray, first: int, run: Optional[int], last: int, gap: int, most: int
) -> tuple[list[tuple[int, int]], Optional[int], int]:
    """The manipulations that end among frames ``first, first + 1, ...`` whose moving flags
    are ``moving``, as (first frame, last moving frame) pairs, and the open one's first and
    last moving frame after them (``run`` None: none open). Frame by frame the rule is: a
    moving frame starts a manipulation or extends it; a manipulation ends at the first frame
    ``gap`` frames after its last moving one, or at its ``most``-th frame. Evaluated here per
    run of moving frames, not per frame (a live stream calls this on every push)."""
    idx = np.flatnonzero(moving)
    if idx.size == 0:  # the object rests (most pushes): no block to walk
        starts: list[int] = []
        stops: list[int] = []
    else:
        cut = np.flatnonzero(idx[1:] - idx[:-1] > 1)
        starts = (idx[np.concatenate(([0], cut + 1))] + first).tolist()
        stops = (idx[np.concatenate((cut, [idx.size - 1]))] + first).tolist()  # inclusive
    ended: list[tuple[int, int]] = []
    for b0, b1 in zip(starts, stops):
        # the still frames before this block: the open manipulation may end there
        if run is not None and min(last + gap, run + most - 1) < b0:
            ended.append((run, last))
            run = None
        if run is None:
            run = b0
        # the block's moving frames: a manipulation of ``most`` frames ends on one of them
        while run is not None and run + most - 1 <= b1:
            end = run + most - 1
            ended.append((run, end))
            run = end + 1 if end < b1 else None
        last = b1
    end_of_frames = first + len(moving)
    if run is not None and min(last + gap, run + most - 1) < end_of_frames:
        ended.append((run, last))
        run = None
    return ended, run, last


class ObjectStreamRecognizer:
    """Online recogniser of a fitted :class:`ObjectContextLearner`: ``push(hand, obj)``.

    The object's speed is computed as in training (rate-aware smoothing, central differences)
    as frames arrive; a manipulation is a run of frames faster than the learned velocity
    threshold, and it ends when the object has been still for ``gap`` seconds (``gap`` frames
    x 100 without a ``rate``). Each manipulation is then recognised by the object-space model
    by the object-space model's stream decoder (:class:`StreamRecognizer`, offline over the
    manipulation): ``"action"`` events over its moving frames (several when a complex
    manipulation never lets the object rest) and a ``"primitive"`` event per object-space
    primitive, in stream coordinates.
    Latency: ``gap`` plus the smoothing half-window after the object stops. Memory: the
    frames of the current manipulation; one that goes on for more than ``max_frames`` frames
    is recognised at that point. NaN frames (occluded markers) are carried over from the last
    valid frame for the speed, and as missing observations for the model. Unlike ``fit`` and
    ``predict``, the stream does not repair ghost-marker spikes (``outliers="repair"`` needs
    the frames after a spike): a spike while the object rests can show as a short extra
    manipulation; mark such frames NaN upstream if the tracker reports them.
    """

    def __init__(
        self,
        learner: Any,
        *,
        gap: float = 0.5,
        max_frames: int = 100_000,
        p_continue: float = 0.5,
        beam: Optional[float] = None,
    ):
        if not (isinstance(gap, (int, float)) and gap > 0):
            raise InvalidInputError(f"gap must be a positive number of seconds, got {gap!r}")
        if isinstance(max_frames, bool) or not isinstance(max_frames, (int, np.integer)) or max_frames < 10:
            raise InvalidInputError(f"max_frames must be an integer >= 10, got {max_frames!r}")
        self.learner = learner
        self.gap = float(gap)
        self.max_frames = int(max_frames)
        # each manipulation is decoded like a stream of actions (so a complex one that never
        # stops the object splits into its actions)
        self._inner = StreamRecognizer(learner.object_learner_, p_continue=p_continue, beam=beam)
        rate = learner.rate
        self._gap_frames = max(1, int(round(self.gap * (rate if rate else 100.0))))
        w = speed_window(rate)
        self._context = w // 2 + max(1, w // 2)  # frames of look-ahead the speed needs
        self._k = learner.n_features_in_
        self._obj = np.empty((0, self._k))
        self._base = 0  # stream index of self._obj[0]
        self._run: Optional[int] = None  # buffer index where the current manipulation began
        self._last_moving = -1
        self._scanned = 0  # buffer frames classified as moving or still (never again)
        self._frames = 0
        self.closed = False

    @property
    def frames(self) -> int:
        return self._frames

    @staticmethod
    def _filled(obj: np.ndarray) -> np.ndarray:
        """NaN frames carried over from the last valid one, and leading ones back from the
        first valid one (for the speed only); all NaN stays NaN."""
        bad = ~np.isfinite(obj).all(axis=1)
        if not bad.any() or bad.all():
            return obj
        idx = np.where(~bad, np.arange(len(obj)), 0)
        np.maximum.accumulate(idx, out=idx)
        idx[: int(np.argmax(~bad))] = int(np.argmax(~bad))
        return obj[idx]

    def push(self, hand: Any, obj: Any) -> list[Event]:
        """Feeds hand ``(T, 3)`` and object ``(T, k)`` frames; returns the events decided."""
        if self.closed:
            raise InvalidInputError(
                "push() after close(): this stream has ended; call learner.stream() for a new one"
            )
        h = np.asarray(hand, dtype=np.float64)
        o = np.asarray(obj, dtype=np.float64)
        if h.ndim != 2 or h.shape[1] != 3:
            raise InvalidInputError(f"hand must be (T, 3), got shape {h.shape}")
        if o.ndim != 2 or o.shape[1] != self._k:
            raise InvalidInputError(f"obj must be (T, {self._k}) (the model's columns), got shape {o.shape}")
        if len(h) != len(o):
            raise InvalidInputError(f"hand has {len(h)} frames but obj has {len(o)}")
        if np.isinf(o).any():
            raise InvalidInputError("obj contains an infinite value (NaN marks a missing frame)")
        self._obj = np.concatenate([self._obj, o])
        self._frames += len(o)
        return self._scan(final=False)

    def close(self) -> list[Event]:
        """Recognises a manipulation still in progress and ends the stream."""
        if self.closed:
            raise InvalidInputError("close() was already called on this stream")
        self.closed = True
        return self._scan(final=True)

    def _scan(self, final: bool) -> list[Event]:
        """Classifies the frames whose speed is final (once each: ``_scanned`` only moves
        forward) and recognises the manipulations that have ended. The speed is computed
        over the new frames plus ``_context`` frames of left context, so it equals the speed
        of the whole stream and a push costs O(its frames)."""
        lr = self.learner
        out: list[Event] = []
        n = len(self._obj)
        ready = n if final else n - self._context
        if ready > self._scanned and n >= 3:
            lo = max(0, self._scanned - self._context)
            filled = self._filled(self._obj[lo:])
            if np.isfinite(filled).all():
                speed = object_speed(filled[:, :3], lr.rate)
                moving = speed[self._scanned - lo : ready - lo] > lr.velocity_threshold_
                ended, self._run, self._last_moving = manipulations(
                    moving, self._scanned, self._run, self._last_moving, self._gap_frames, self.max_frames
                )
                for t1, t2 in ended:
                    out.extend(self._recognise(t1, t2))
            self._scanned = max(self._scanned, ready)
        if final and self._run is not None:
            out.extend(self._recognise(self._run, self._last_moving))
            self._run = None
        # keep the open manipulation and the left context of the next speeds, nothing else
        keep_from = self._scanned - self._context - 1
        if self._run is not None:
            keep_from = min(keep_from, self._run)
        if keep_from > 0:
            self._obj = self._obj[keep_from:]
            self._base += keep_from
            self._scanned -= keep_from
            if self._run is not None:
                self._run -= keep_from
                self._last_moving -= keep_from
        return out

    def _recognise(self, t1: int, t2: int) -> list[Event]:
        if t2 - t1 < 1:
            t2 = min(t1 + 1, len(self._obj) - 1)
        part = self._obj[t1 : t2 + 1].copy()
        first = part[np.isfinite(part).all(axis=1)]
        if len(first) == 0:
            return []
        part[:, :3] -= first[0, :3]
        a = self._base + t1
        events = [
            Event(e.kind, e.name, a + e.start, a + e.stop, e.logprob)
            for e in self._inner.decode_offline(part)
        ]
        return events
