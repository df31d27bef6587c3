"""``ObjectContextLearner``: primitives learned in the space of the manipulated object
(thesis Ch. 5), inducing the segmentation of the hand movement.

For each demonstration the object speed is estimated from its positions (smoothed over
0.1 s, or 9 frames when ``rate`` is unknown, then a central difference), and the act part is
``[t1, t2]``: the first and last frames whose speed exceeds ``velocity_threshold``
(Sec. 5.1, Fig. 5.3). ``velocity_threshold=None`` derives it from the data: eight standard
deviations of the speed that pure marker noise produces after this smoothing (the noise
floor of the object positions, from their second differences), and at least 5 % of the
median peak speed of the demonstrations, so a slow drift or a marker slip does not open the
act early. The object positions of the act part are translated to start at the origin (only
the three position columns; orientation columns stay as they are) and learned by a
:class:`PrimitiveLearner` (arc-length covering and fusion merging by default). Frames
before ``t1`` are the ``approach``, frames after ``t2`` the ``retrieve``; the object-space
primitive boundaries in between segment the hand trajectory.
"""

from __future__ import annotations

import inspect
from collections.abc import Sequence
from typing import Any, Optional

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin

from . import _parallel, _primcore, persistence
from ._features import object_speed, speed_window
from ._sklearn_tags import SequenceInputTags
from ._snapshot import Snapshotted, learns, reads, view
from ._types import Demonstration, Segment
from ._validation import as_labels, c_float64, check_choice, check_positive, interpolate_nan
from .errors import InvalidInputError, NotFittedError
from .fit_state import FitState, plain_params
from .learner import UNKNOWN, PrimitiveLearner
from .stream import ObjectStreamRecognizer

# the PrimitiveLearner parameters the keyword form passes on to the object-space learner, in
# its order, and their defaults: read from its signature, so that a new one cannot be
# forgotten here (n_jobs belongs to this estimator's own prediction, see __init__, and the
# object-space learner's shift_columns are the object's position, _OBJECT_POSITION)
_LEARNER_SIGNATURE = [
    p
    for p in inspect.signature(PrimitiveLearner.__init__).parameters.values()
    if p.name not in ("self", "n_jobs", "shift_columns")
]
# the object-space columns the approximate method translates at a new action
_OBJECT_POSITION = [0, 1, 2]
_LEARNER_PARAMS = tuple(p.name for p in _LEARNER_SIGNATURE)
_LEARNER_DEFAULTS = {p.name: p.default for p in _LEARNER_SIGNATURE}


def _with_learner_parameters(init: Any) -> Any:
    """Gives ``init``, whose ``**learner_params`` take PrimitiveLearner's options, the
    signature of its own parameters followed by those options, so that scikit-learn's
    ``get_params``, ``clone`` and ``repr`` (and ``help``) see every option by name."""
    own = [p for p in inspect.signature(init).parameters.values() if p.kind != p.VAR_KEYWORD]
    init.__signature__ = inspect.Signature(own + _LEARNER_SIGNATURE)
    return init


def _as_demo(d: Any, i: int, nan_policy: str = "raise") -> tuple[np.ndarray, np.ndarray]:
    if isinstance(d, Demonstration):
        hand, obj = d.hand, d.obj
    else:
        try:
            hand, obj = d
        except (TypeError, ValueError):
            raise InvalidInputError(
                f"demonstration {i}: pass a (hand (T, 3), obj (T, k)) pair or a pm.Demonstration"
            ) from None
    out = []
    for name, a in (("hand", hand), ("obj", obj)):
        if isinstance(a, (str, bytes)):
            raise InvalidInputError(f"demonstration {i}: {name} is a string; pass a numeric array")
        try:
            arr = np.asarray(a)
        except (ValueError, TypeError):
            raise InvalidInputError(f"demonstration {i}: {name} is not a numeric array") from None
        if arr.dtype.kind not in "fiub":
            raise InvalidInputError(f"demonstration {i}: {name} has dtype {arr.dtype}; pass numbers")
        arr = c_float64(arr)
        if arr.ndim != 2:
            raise InvalidInputError(
                f"demonstration {i}: {name} must be 2-D (T, columns), got shape {arr.shape}"
            )
        if nan_policy == "interpolate" and not np.isinf(arr).any():
            arr = interpolate_nan(arr, f"demonstration {i}: {name}")
        if not np.isfinite(arr).all():
            f, c = np.argwhere(~np.isfinite(arr))[0]
            raise InvalidInputError(
                f"demonstration {i}: {name} frame {f} column {c} is {arr[f, c]}; remove or interpolate it"
            )
        out.append(arr)
    hand, obj = out
    if hand.shape[1] != 3:
        raise InvalidInputError(f"demonstration {i}: hand must have 3 columns (x, y, z), got {hand.shape[1]}")
    if obj.shape[1] < 3:
        raise InvalidInputError(
            f"demonstration {i}: obj needs at least the 3 position columns, got {obj.shape[1]}"
        )
    if hand.shape[0] != obj.shape[0]:
        raise InvalidInputError(
            f"demonstration {i}: hand has {hand.shape[0]} frames but obj has {obj.shape[0]}"
        )
    if hand.shape[0] < 3:
        raise InvalidInputError(f"demonstration {i}: has {hand.shape[0]} frames; at least 3 are needed")
    return hand, obj


def repair_spikes(x: np.ndarray, window: int = 3) -> tuple[np.ndarray, int]:
    """Ghost-marker spikes (a marker that jumps away for up to ``window`` frames and back)
    replaced by linear interpolation: a frame is a spike when it lies further from the
    componentwise median of the ``2 window + 1`` frames around it than ten times the marker
    noise floor and five times the upper quartile of such residuals in the sequence
    (``primcore::despike``). Smooth motion, even fast, stays next to its running median, so
    it is never touched. Returns the repaired copy and the number of frames replaced."""
    out, n = _primcore.repair_spikes(c_float64(x), window)
    return out, int(n)


def _noise_floor(pos: np.ndarray) -> float:
    dd = pos[2:] - 2 * pos[1:-1] + pos[:-2]
    mad = np.median(np.abs(dd - np.median(dd, axis=0)), axis=0)
    return float(np.linalg.norm(1.4826 * mad / np.sqrt(6)))


def _differs(a: Any, b: Any) -> bool:
    if a is None or b is None:
        return a is not b
    return not np.array_equal(np.asarray(a, dtype=object), np.asarray(b, dtype=object))


def _predict_part(
    demos: list[Any], offset: int, model: ObjectContextLearner, method: str, strict: bool
) -> np.ndarray:
    """A worker's part of ``predict(n_jobs=...)``: demonstrations ``offset..``."""
    return model._predict(demos, method, strict, offset)


def _transform_part(
    demos: list[Any], offset: int, model: ObjectContextLearner, strict: bool
) -> list[tuple[str, ...]]:
    """A worker's part of ``transform(n_jobs=...)``."""
    return model._transform(demos, strict, offset)


@persistence.register
class ObjectContextLearner(Snapshotted, SequenceInputTags, ClassifierMixin, BaseEstimator):
    """Primitives in the object space, inducing the hand segmentation (thesis Ch. 5).

    Parameters
    ----------
    velocity_threshold : float or None
        Object speed above which the object is moving (units/s with ``rate``, else units
        per frame). None: derived from the marker noise (see the module doc).
    rate : float or None
        Sampling rate in Hz, used for the speed and its smoothing window.
    outliers : {"repair", "keep"}
        Ghost-marker spikes (a marker that jumps away for up to three frames and back, as
        optical motion capture produces when a reflection is taken for the marker) in the hand
        and object positions: "repair" replaces them by interpolation before anything else
        (see :func:`repair_spikes`; smooth motion is never touched), "keep" leaves the data
        as given.
    rest : float
        Seconds (frames without ``rate``: ``rest * 100``) the object must stay below the
        velocity threshold inside a demonstration for ``method="approximate"`` to treat the
        manipulations before and after as separate actions (the approximate method then still
        splits back-to-back actions without a rest, Sec. 5.5.1).
    learner : PrimitiveLearner or None
        The learner of the object space, as a template (it is cloned, never fitted itself):
        ``ObjectContextLearner(learner=PrimitiveLearner(alpha=20.0), rate=120.0)``. Its
        parameters are then reached as ``learner__alpha`` (``get_params(deep=True)``,
        ``set_params``, grid searches). None (default): the keyword form, a PrimitiveLearner
        of the other parameters below; give the options one way or the other, not both.
    n_jobs : int or None
        Worker processes (joblib) for :meth:`predict`, :meth:`transform` and :meth:`score`
        over many demonstrations: each worker gates, repairs and recognises a contiguous
        chunk of them, its native threads capped at its share of the cores; the results
        (and errors, which name the demonstration's position in the whole input) are those
        of one process. None (default): one process. The spike repair and gating run in
        Python one demonstration at a time, so workers can pay more here than for a
        :class:`PrimitiveLearner`, whose core already decodes on every core (on 2 cores
        neither gains much: BENCHMARKS.md, "Scale"). A prediction-only setting:
        it changes neither the model nor the fit state. A template ``learner``'s own
        ``n_jobs`` applies to the object-space learner only (its act parts, after the
        gating in this process).
    The other parameters are those of :class:`PrimitiveLearner`, applied in the object space.
    """

    @_with_learner_parameters
    def __init__(
        self,
        *,
        learner: Optional[PrimitiveLearner] = None,
        velocity_threshold: Optional[float] = None,
        rate: Optional[float] = None,
        outliers: str = "repair",
        rest: float = 0.5,
        n_jobs: Optional[int] = None,
        **learner_params: Any,
    ):
        unknown = sorted(set(learner_params) - set(_LEARNER_PARAMS))
        if unknown:
            raise TypeError(f"ObjectContextLearner() got unexpected keyword arguments: {', '.join(unknown)}")
        self.learner = learner
        self.velocity_threshold = velocity_threshold
        self.rate = rate
        self.outliers = outliers
        self.rest = rest
        self.n_jobs = n_jobs
        for name in _LEARNER_PARAMS:
            setattr(self, name, learner_params.get(name, _LEARNER_DEFAULTS[name]))

    # ------------------------------------------------------------------ gating
    @staticmethod
    def _check_container(demos: Any) -> None:
        if isinstance(demos, (Demonstration, str, bytes)) or not isinstance(demos, (Sequence, np.ndarray)):
            raise InvalidInputError("demos: pass a list of (hand, obj) pairs or pm.Demonstration objects")
        if len(demos) == 0:
            raise InvalidInputError("demos: is empty")

    def _demos(self, demos: Any, offset: int = 0) -> list[tuple[np.ndarray, np.ndarray]]:
        """The demonstrations validated (errors name demonstration ``offset + i``) and,
        with ``outliers="repair"``, their spikes repaired."""
        self._check_container(demos)
        nan_policy = self._option("nan_policy")
        check_choice("nan_policy", nan_policy, ("raise", "interpolate"))
        check_choice("outliers", self.outliers, ("repair", "keep"))
        out = [_as_demo(d, offset + i, nan_policy) for i, d in enumerate(demos)]
        if self.outliers == "repair":
            fixed = []
            for hand, obj in out:
                hand = repair_spikes(hand)[0]
                pos = repair_spikes(obj[:, :3])[0]
                obj = np.ascontiguousarray(np.c_[pos, obj[:, 3:]]) if obj.shape[1] > 3 else pos
                fixed.append((hand, obj))
            out = fixed
        k = out[0][1].shape[1]
        for i, (_, obj) in enumerate(out):
            if obj.shape[1] != k:
                raise InvalidInputError(
                    f"demonstration {offset + i}: obj has {obj.shape[1]} columns but demonstration "
                    f"{offset} has {k}"
                )
        return out

    def _derive_threshold(self, demos: list[tuple[np.ndarray, np.ndarray]]) -> float:
        w = speed_window(self.rate)
        h = max(1, w // 2)
        scale = self.rate if self.rate else 1.0
        sigma = float(np.median([_noise_floor(o[:, :3]) for _, o in demos]))
        # per-dimension speed std after a w-frame mean and a 2h-frame difference
        speed_noise = sigma / np.sqrt(3) / np.sqrt(w) * np.sqrt(2) / (2 * h) * scale
        peaks = [object_speed(o[:, :3], self.rate).max() for _, o in demos]
        return float(max(8.0 * speed_noise * np.sqrt(3), 0.05 * np.median(peaks)))

    def _gate(
        self, demos: list[tuple[np.ndarray, np.ndarray]], threshold: float, offset: int = 0
    ) -> list[tuple[int, int]]:
        gates = []
        for i, (_, obj) in enumerate(demos):
            speed = object_speed(obj[:, :3], self.rate)
            moving = np.flatnonzero(speed > threshold)
            if moving.size == 0:
                raise InvalidInputError(
                    f"demonstration {offset + i}: the object never moves (peak speed {speed.max():.4g} "
                    f"<= velocity_threshold {threshold:.4g})"
                )
            t1, t2 = int(moving[0]), int(moving[-1])
            if t2 - t1 < 1:
                t2 = min(t1 + 1, len(obj) - 1)
                t1 = t2 - 1
            gates.append((t1, t2))
        return gates

    @staticmethod
    def _act_parts(
        demos: list[tuple[np.ndarray, np.ndarray]], gates: list[tuple[int, int]]
    ) -> list[np.ndarray]:
        parts = []
        for (_, obj), (t1, t2) in zip(demos, gates):
            part = obj[t1 : t2 + 1].copy()
            part[:, :3] -= part[0, :3]
            parts.append(part)
        return parts

    def _keyword_options(self) -> dict[str, Any]:
        """The PrimitiveLearner options given as keywords (those that differ from the
        defaults)."""
        defaults = PrimitiveLearner().get_params(deep=False)
        return {k: getattr(self, k) for k in _LEARNER_PARAMS if _differs(getattr(self, k), defaults[k])}

    def _option(self, name: str) -> Any:
        """A PrimitiveLearner option as it applies: from ``learner`` when given."""
        return getattr(self.learner, name) if self.learner is not None else getattr(self, name)

    def _learner(self) -> PrimitiveLearner:
        if self.learner is None:
            params: dict[str, Any] = {k: getattr(self, k) for k in _LEARNER_PARAMS}
        else:
            if not isinstance(self.learner, PrimitiveLearner):
                raise InvalidInputError(
                    f"learner: expected a PrimitiveLearner, got {type(self.learner).__name__}"
                )
            given = self._keyword_options()
            if given:
                raise InvalidInputError(
                    "give the PrimitiveLearner options in learner= or as keywords, not both: "
                    + ", ".join(sorted(given))
                )
            params = self.learner.get_params(deep=False)
        params = dict(params, shift_columns=_OBJECT_POSITION)
        return PrimitiveLearner(**params)

    # ------------------------------------------------------------------ API
    @learns
    def fit(self, demos: Any, y: Any = None) -> ObjectContextLearner:
        """Learns the object-space primitives from demonstrations (hand, obj)."""
        return self._fit(demos, y)

    def _gated(
        self, demos: Any, y: Any
    ) -> tuple[list[tuple[np.ndarray, np.ndarray]], Optional[np.ndarray], float, list[tuple[int, int]]]:
        """What fit derives before the object-space learner learns: the demonstrations, the
        labels, the velocity threshold and the gates."""
        check_positive("velocity_threshold", self.velocity_threshold)
        check_positive("rate", self.rate)
        check_positive("rest", self.rest, allow_none=False)
        _parallel.check_n_jobs(self.n_jobs)
        ds = self._demos(demos)
        labels = as_labels(y, len(ds))
        thr = self.velocity_threshold if self.velocity_threshold is not None else self._derive_threshold(ds)
        return ds, labels, thr, self._gate(ds, thr)

    def fit_state_of(self, demos: Any, y: Any = None) -> FitState:
        """The :class:`~primitives.FitState` of demonstrations ``demos`` (labels ``y``): what
        ``fit(demos, y).fit_state()`` of a fresh learner of these parameters gives, the
        object-space model built only when it must be (see
        :meth:`PrimitiveLearner.fit_state_of`). This learner is not changed."""
        ds, labels, thr, gates = self._gated(demos, y)
        inner = self._learner().fit_state_of(self._act_parts(ds, gates), labels)
        outer = {
            "velocity_threshold": float(thr),
            "n_features": int(ds[0][1].shape[1]),
            "inner_params": inner.params,
        }
        return FitState(
            "ObjectContextLearner", plain_params(self), inner.covering_state, inner.sequences, outer
        )

    def _fit(self, demos: Any, y: Any, incremental: bool = False) -> ObjectContextLearner:
        """``fit``, or the first ``partial_fit`` (the inner learner's own first call, which
        starts the thesis's online detection without changing its parameters)."""
        ds, labels, thr, gates = self._gated(demos, y)
        learner = self._learner()
        (learner.partial_fit if incremental else learner.fit)(self._act_parts(ds, gates), labels)
        self.velocity_threshold_ = float(thr)
        self.object_learner_ = learner
        self.n_features_in_ = ds[0][1].shape[1]
        self.gates_ = gates
        self.__dict__.pop("classes_", None)  # the object-space learner's (__getattr__)
        return self

    @learns
    def partial_fit(self, demos: Any, y: Any = None) -> ObjectContextLearner:
        """Adds demonstrations without the earlier ones (Sec. 5.6.3). The velocity threshold
        is derived on the first call (unless given) and then kept."""
        if not hasattr(self, "object_learner_"):
            return self._fit(demos, y, incremental=True)
        ds, gates, parts = self._prepare(demos)
        self.object_learner_.partial_fit(parts, as_labels(y, len(ds)))
        self.gates_ = list(self.gates_) + gates
        # classes_ is the object-space learner's (__getattr__), whose model this call may
        # leave to be built at its first use (primitives._deferred); a stored one is dropped
        self.__dict__.pop("classes_", None)
        return self

    def __getattr__(self, name: str) -> Any:
        # the class labels are the object-space learner's, read when asked for: its model
        # may be built only at its first use (primitives._deferred)
        if name == "classes_" and "object_learner_" in self.__dict__:
            return self.__dict__["object_learner_"].classes_
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def _check_fitted(self) -> None:
        if not hasattr(self, "object_learner_"):
            raise NotFittedError(f"this {type(self).__name__} is not fitted yet; call fit(demos) first")

    def _prepare(
        self, demos: Any, offset: int = 0
    ) -> tuple[list[tuple[np.ndarray, np.ndarray]], list[tuple[int, int]], list[np.ndarray]]:
        """Validated demonstrations, their gates and their act parts (errors name
        demonstration ``offset + i``: a worker's chunk starts at ``offset``)."""
        self._check_fitted()
        ds = self._demos(demos, offset)
        for i, (_, obj) in enumerate(ds):
            if obj.shape[1] != self.n_features_in_:
                raise InvalidInputError(
                    f"demonstration {offset + i}: obj has {obj.shape[1]} columns but the model was fitted on "
                    f"{self.n_features_in_}"
                )
        gates = self._gate(ds, self.velocity_threshold_, offset)
        return ds, gates, self._act_parts(ds, gates)

    def _workers(self, demos: Any) -> int:
        """Worker processes for a call on ``demos`` (1: this process, as with the default
        ``n_jobs=None``)."""
        if self.n_jobs is None:
            return 1
        self._check_fitted()
        self._check_container(demos)
        return min(_parallel.workers(self.n_jobs), len(demos))

    def single_process(self) -> ObjectContextLearner:
        """This fitted model as it is shipped to a worker process: it recognises in the
        process it runs in (``n_jobs=None``, its object-space learner too) and draws no
        progress bars (see :meth:`PrimitiveLearner.single_process`)."""
        self._check_fitted()
        attrs: dict[str, Any] = dict(self.__dict__, n_jobs=None, verbose=False)
        if "object_learner_" in attrs:
            attrs["object_learner_"] = attrs["object_learner_"].single_process()
        return view(self, attrs)

    @reads
    def transform(self, demos: Any, *, strict: bool = False) -> list[tuple[str, ...]]:
        """Object-space primitive path of every demonstration."""
        k = self._workers(demos)
        if k > 1:
            parts = _parallel.run(
                _transform_part, demos, k, self.single_process(), strict, verbose=self.verbose
            )
            return [p for part in parts for p in part]
        return self._transform(demos, strict)

    def _transform(self, demos: Any, strict: bool, offset: int = 0) -> list[tuple[str, ...]]:
        return self.object_learner_.transform(self._prepare(demos, offset)[2], strict=strict)

    def _moving_pieces(self, obj: np.ndarray, gate: tuple[int, int]) -> list[tuple[int, int]]:
        """The stretches of the gate ``(t1, t2)`` where the object moves, split where it rests
        (speed below the threshold) for at least ``rest`` seconds: ``(first, last)`` frames."""
        t1, t2 = gate
        speed = object_speed(obj[:, :3], self.rate)[t1 : t2 + 1]
        still = speed <= self.velocity_threshold_
        need = max(1, int(round(float(self.rest) * (self.rate if self.rate else 100.0))))
        pieces: list[tuple[int, int]] = []
        start, i, n = 0, 0, len(still)
        while i < n:
            if still[i]:
                j = i
                while j < n and still[j]:
                    j += 1
                if j - i >= need and i > start and j < n:
                    pieces.append((t1 + start, t1 + i - 1))
                    start = j
                i = j
            else:
                i += 1
        pieces.append((t1 + start, t2))
        return pieces

    def _shifted(self, obj: np.ndarray, a: int, b: int) -> np.ndarray:
        part = obj[a : b + 1].copy()
        part[:, :3] -= part[0, :3]
        return part

    def _recognise(self, obj: np.ndarray, gate: tuple[int, int], strict: bool) -> list[Segment]:
        out: list[Segment] = []
        for a, b in self._moving_pieces(obj, gate):
            if b - a < 1:
                continue
            for s in self.object_learner_.recognise(self._shifted(obj, a, b), strict=strict):
                out.append(Segment(s.name, a + s.start, a + s.stop))
        return out

    @reads
    def predict(self, demos: Any, method: str = "exact", *, strict: bool = False) -> np.ndarray:
        """Action label of every demonstration; ``method="approximate"`` splits a sequence of
        several manipulations into actions (``"pr-pd"``): first where the object rests for
        ``rest`` seconds, then, inside each stretch of motion, by the approximate method."""
        k = self._workers(demos)
        if k > 1:
            check_choice("method", method, ("exact", "approximate"))
            parts = _parallel.run(
                _predict_part, demos, k, self.single_process(), method, strict, verbose=self.verbose
            )
            return np.concatenate(parts)
        return self._predict(demos, method, strict)

    def _predict(self, demos: Any, method: str, strict: bool, offset: int = 0) -> np.ndarray:
        ds, gates, parts = self._prepare(demos, offset)
        if method != "approximate":
            return self.object_learner_.predict(parts, method=method, strict=strict)
        labels = []
        for (_, obj), gate in zip(ds, gates):
            names = [s.name for s in self._recognise(obj, gate, strict)]
            labels.append("-".join(names) or UNKNOWN)
        return np.asarray(labels, dtype=object)

    @reads
    def score(self, demos: Any, y: Any, method: str = "exact", *, strict: bool = False) -> float:
        pred = self.predict(demos, method, strict=strict)
        return float(np.mean(pred == as_labels(y, len(pred))))

    @reads
    def segment(self, demo: Any, method: str = "exact", *, strict: bool = False) -> list[Segment]:
        """Segments over the hand frames: ``approach``, the object-space primitives (or, with
        ``method="approximate"``, the primitives of each recognised action), ``retrieve``."""
        ds, gates, parts = self._prepare([demo])
        (t1, t2), part, T = gates[0], parts[0], len(ds[0][0])
        if method == "approximate":
            obj = ds[0][1]
            inner = []
            for a, b in self._moving_pieces(obj, (t1, t2)):
                if b - a < 1:
                    continue
                for s in self.object_learner_.segment(self._shifted(obj, a, b), method, strict=strict):
                    inner.append(Segment(s.name, a - t1 + s.start, a - t1 + s.stop))
        else:
            inner = self.object_learner_.segment(part, method, strict=strict)
        out = [Segment("approach", 0, t1)] if t1 > 0 else []
        out += [Segment(s.name, t1 + s.start, t1 + s.stop) for s in inner]
        if t2 + 1 < T:
            out.append(Segment("retrieve", t2 + 1, T))
        return out

    @reads
    def recognise(self, demo: Any, *, strict: bool = False) -> list[Segment]:
        """The actions of one demonstration by the approximate method, over hand frames."""
        ds, gates, _ = self._prepare([demo])
        return self._recognise(ds[0][1], gates[0], strict)

    @reads
    def stream(self, **options: Any) -> Any:
        """A :class:`pm.ObjectStreamRecognizer` for live recordings: ``push(hand, obj)``
        (options: ``gap``, ``max_frames``)."""
        self._check_fitted()
        return ObjectStreamRecognizer(self, **options)

    @property
    def grammar_(self) -> Any:
        """The action grammar over the object-space primitives (``object_learner_.grammar_``)."""
        self._check_fitted()
        return self.object_learner_.grammar_

    @reads
    def stream_grammar(self, p_continue: float = 0.5) -> Any:
        """The grammar of recordings with several manipulations, over the tokens
        :meth:`segment` produces: ``approach``, an action's primitives, ``retrieve``, and
        again (see :meth:`pm.Grammar.stream`)."""
        return self.grammar_.stream(p_continue, before="approach", after="retrieve")

    @reads
    def fit_state(self) -> Any:
        """This model's :class:`~primitives.FitState` (that of its object-space learner, with
        the velocity threshold, which states that merge share)."""

        if not hasattr(self, "object_learner_"):
            raise NotFittedError("call fit(demos) first")
        inner = self.object_learner_.fit_state()
        params = plain_params(self)
        outer = {
            "velocity_threshold": float(self.velocity_threshold_),
            "n_features": int(self.n_features_in_),
            "inner_params": inner.params,
        }
        return FitState("ObjectContextLearner", params, inner.covering_state, inner.sequences, outer)

    @classmethod
    def from_plain_params(cls, params: dict[str, Any]) -> ObjectContextLearner:
        """An unfitted learner of plain parameters (``learner`` as a parameter dict), the
        inverse of ``learner.plain_params``."""
        p = dict(params)
        if isinstance(p.get("learner"), dict):
            p["learner"] = PrimitiveLearner(**p["learner"])
        return cls(**p)

    @classmethod
    def from_state(cls, state: Any) -> ObjectContextLearner:
        """The fitted learner of an ObjectContextLearner's :class:`~primitives.FitState`."""

        if not isinstance(state, FitState) or state.estimator != "ObjectContextLearner":
            raise InvalidInputError(
                f"from_state: expected the FitState of an ObjectContextLearner, got {state!r}"
            )
        ocl = cls.from_plain_params(state.params)
        params = dict(state.outer["inner_params"], shift_columns=_OBJECT_POSITION)
        inner = PrimitiveLearner.from_state(
            FitState("PrimitiveLearner", params, state.covering_state, state.sequences)
        )
        ocl.object_learner_ = inner
        ocl.velocity_threshold_ = float(state.outer["velocity_threshold"])
        ocl.n_features_in_ = int(state.outer["n_features"])
        ocl.gates_ = []  # the gates of the demonstrations are not kept
        return ocl

    @reads
    def save(self, path: Any) -> None:
        persistence.save(self, path)
