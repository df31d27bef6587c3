"""What a fit keeps of its data, as a value that merges: learning as map (cover each
sequence) and reduce (merge the states), for any engine that runs such jobs.

A :class:`FitState` holds, per training sequence, the statistics the pooled model is built
from (frame count, mean and scatter of every covering segment, its shape statistics and arc
lengths, its first frame, its label, and without labels the covering chain the thesis's
type discovery uses), never its frames; plus the estimator's parameters and the covering it
was fitted with. ``FitState.merge(a, b)`` (also ``a + b`` and ``sum(states)``) keeps the
sequences of both in a canonical order (sorted by a digest of their statistics), so it is
associative and commutative; ``PrimitiveLearner.from_state(s)`` builds the model from all of
them, which is the model one ``fit`` of all the data gives, bit for bit, *when that fit
covers the data the same way*: states merge only when their coverings are equal (the same
data scale, ``alpha``, ``noise``, ``segment_frames``, smoothing window, arc step, dwelling
cap and granularity), which holds when the parts are fitted with those given (see
:meth:`FitState.covering`) and their data share the smoothing window and the arc step
(derived from the median sequence length and the marker jitter: parts of one data set do,
parts of only short or only still recordings may not, and then they do not merge). Parts of
different data scales (a power of two) merge exactly, except where the covariance floor
``min_covar`` (relative to the scaled data) binds and with ``n_augment > 0`` (the sampled
noise is seeded by the scaled data).

Size: per sequence ``(2 d^2 + 2 d + 3) x 8`` bytes per covering segment (two sets of
statistics and the arc length) and ``16 d`` for its start and its noise floor, plus ``(d^2 + d + 2) x 8`` per
chain state without labels; nothing grows with the frames.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field
from typing import Any, Optional

import numpy as np
from sklearn.base import BaseEstimator

from .errors import InvalidInputError
from .record import TrainingRecord

# keys of a pooled fit state that describe the covering (equal in states that merge); the
# lengths among them are kept in the data's units, so that parts whose data scale (a power
# of two) differs still merge: scaling by a power of two is exact
COVERING_KEYS = (
    "n_features",
    "alpha",
    "noise",
    "segment_frames",
    "smooth_window",
    "arc_step",
    "min_covar_abs",
    "max_frames",
    "granularity",
    "input_features",
    "velocity",
)
_LENGTHS = ("alpha", "noise", "arc_step")


@dataclass(frozen=True)
class SequenceStats:
    """One training sequence's statistics (see the module doc). Arrays are read-only."""

    n: np.ndarray  # (k,) frames per covering segment
    means: np.ndarray  # (k, d)
    scatter: np.ndarray  # (k, d * d)
    shape_n: np.ndarray
    shape_means: np.ndarray
    shape_scatter: np.ndarray
    arcs: np.ndarray  # (k,)
    start: np.ndarray  # (d,) the mean of its first frames (data units)
    label: Optional[str]
    chain: Optional[dict[str, np.ndarray]] = None  # frames, starts, means, covs
    # (d,) its own robust white-noise level (data units): what the median noise floor of a
    # merged state is taken from; None in states of files written before it was kept
    floor: Optional[np.ndarray] = None

    def digest(self) -> str:
        """SHA-256 of the statistics and the label (the canonical order's key; computed once)."""
        cached = self.__dict__.get("_digest")
        if cached is not None:
            return cached
        h = hashlib.sha256()
        for a in (self.n, self.means, self.scatter, self.shape_means, self.arcs, self.start):
            h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
        if self.floor is not None:
            h.update(np.ascontiguousarray(self.floor, dtype=np.float64).tobytes())
        h.update(repr(self.label).encode())
        out = h.hexdigest()
        object.__setattr__(self, "_digest", out)  # a cache, not a field: equality ignores it
        return out

    @property
    def frames(self) -> int:
        return int(round(float(np.sum(self.n))))

    @property
    def nbytes(self) -> int:
        arrays = [
            self.n,
            self.means,
            self.scatter,
            self.shape_n,
            self.shape_means,
            self.shape_scatter,
            self.arcs,
            self.start,
        ]
        arrays += [] if self.floor is None else [self.floor]
        arrays += list((self.chain or {}).values())
        return int(sum(np.asarray(a).nbytes for a in arrays))


@dataclass(frozen=True)
class FitState:
    """A mergeable fit state (module doc). Get one with ``learner.fit_state()``; build a
    learner with ``PrimitiveLearner.from_state(s)`` / ``ObjectContextLearner.from_state(s)``."""

    estimator: str
    params: dict[str, Any]
    covering_state: dict[str, Any]
    sequences: tuple[SequenceStats, ...]
    outer: dict[str, Any] = field(default_factory=dict)  # ObjectContextLearner: its own fitted values

    @property
    def n_sequences(self) -> int:
        return len(self.sequences)

    @property
    def nbytes(self) -> int:
        """Bytes of the per-sequence statistics."""
        return sum(s.nbytes for s in self.sequences)

    def covering(self) -> dict[str, Any]:
        """The parameters (in the data's units) that make every part cover its data as this
        state did: pass them to the learners of the other parts (``learner.set_params(**s.covering())``
        or ``learner__...`` for an ObjectContextLearner), so that their states merge."""
        st = self.covering_state
        out = {
            "alpha": float(st["alpha"]),
            "noise": [float(v) for v in st["noise"]],
            "segment_frames": int(st["segment_frames"]),
            "granularity": "derived",
        }
        if st.get("velocity") is not None:
            out["velocity_scale"] = [float(v) for v in st["velocity"]["scale"]]
        if self.estimator == "ObjectContextLearner":
            out["velocity_threshold"] = float(self.outer["velocity_threshold"])
        return out

    def __repr__(self) -> str:
        return f"FitState({self.estimator}, {self.n_sequences} sequences, {self.nbytes} bytes)"

    def __reduce__(self) -> tuple[Any, tuple[Any, ...]]:
        # pickled column-wise: a few long arrays instead of eight small ones per sequence,
        # which is what makes shipping the states of 10^5 sequences between workers cheap
        return (
            _unpickle,
            (self.estimator, self.params, self.covering_state, _pack(self.sequences), self.outer),
        )

    # ------------------------------------------------------------------ merging
    @staticmethod
    def merge(a: FitState, b: FitState) -> FitState:
        """The state of the sequences of both, in canonical order (associative and
        commutative). Raises InvalidInputError naming what differs when the two were fitted
        by different estimators, parameters or coverings."""
        if not isinstance(a, FitState) or not isinstance(b, FitState):
            raise InvalidInputError(
                f"FitState.merge: expected two FitStates, got {type(a).__name__} and {type(b).__name__}"
            )
        if a.estimator != b.estimator:
            raise InvalidInputError(f"FitState.merge: states of a {a.estimator} and of a {b.estimator}")
        pa, pb = _fit_params(a.params), _fit_params(b.params)
        differ = sorted(k for k in set(pa) | set(pb) if _key(pa.get(k)) != _key(pb.get(k)))
        if differ:
            raise InvalidInputError(f"FitState.merge: the estimators' parameters differ: {', '.join(differ)}")
        differ = sorted(
            k
            for k in set(a.covering_state) | set(b.covering_state)
            if k != "noise_floor" and _key(a.covering_state.get(k)) != _key(b.covering_state.get(k))
        )
        oa, ob = _fit_params(a.outer), _fit_params(b.outer)
        differ += sorted(k for k in set(oa) | set(ob) if _key(oa.get(k)) != _key(ob.get(k)))
        if differ:
            # what a learner's parameters set, against what only the data's lengths and
            # jitter decide (the smoothing window; the arc step once alpha is shared)
            settable = {"alpha", "noise", "segment_frames", "max_frames", "granularity", "velocity"}
            derived = not (set(differ) & settable)
            raise InvalidInputError(
                "FitState.merge: the parts were covered differently ("
                + ", ".join(differ)
                + " differ): "
                + (
                    "the smoothing window and arc step follow the parts' median sequence length "
                    "and marker jitter, so parts this different cannot merge; split the data so "
                    "that every part holds recordings of every kind"
                    if derived
                    else "fit every part with the covering of one of them, "
                    "learner.set_params(**state.covering()), so that their states merge"
                )
            )
        if (a.sequences and b.sequences) and (
            (a.sequences[0].label is None) != (b.sequences[0].label is None)
        ):
            raise InvalidInputError("FitState.merge: one state has labels and the other not")
        covering = dict(a.covering_state)
        seqs = _canonical(a.sequences + b.sequences)
        floors = _median_floor(seqs)
        # the noise floor only informs the derivation of what was given: the median of all
        # sequences' floors, as one fit takes it, or (states from older files, which keep
        # no per-sequence floors) the lower of both
        covering["noise_floor"] = (
            floors
            if floors is not None
            else [
                float(min(u, v))
                for u, v in zip(a.covering_state["noise_floor"], b.covering_state["noise_floor"])
            ]
        )
        return FitState(a.estimator, dict(a.params), covering, seqs, dict(a.outer))

    def __add__(self, other: FitState) -> FitState:
        return FitState.merge(self, other)

    def __radd__(self, other: Any) -> FitState:
        if isinstance(other, int) and other == 0:  # sum(states) starts at 0
            return self
        return NotImplemented


# parameters that change only how a fitted model predicts, not what it learns
_PREDICTION_ONLY = {"verbose", "beam", "path_prior", "n_jobs", "shift_columns"}
# where parameters of a nested learner sit: an ObjectContextLearner's template ``learner``
# (in params) and its object-space learner's parameters (in outer)
_NESTED = ("learner", "inner_params")


@dataclass(frozen=True)
class ModelParts:
    """A fitted ``PrimitiveLearner`` as parts (``learner.to_parts()``, rebuilt by
    ``PrimitiveLearner.from_parts``): what a model file stores, and all a fitted model is
    built from. Unlike a :class:`FitState`, it holds the fitted core models, so nothing is
    fitted again. Its values are the model's own, not copies (a fit state can be hundreds of
    megabytes): treat them as read-only."""

    params: dict[str, Any]  # get_params(deep=False)
    fit_state: TrainingRecord  # the learner's fit_state_ (a dict of its fields is taken too)
    model: Any  # the merged HMM (primcore HmmModel)
    # the model recognition decodes with where ``model`` shares states between types (every
    # type's own states, primcore::pool::Recognition); None: ``model`` itself
    recognition: Any = None


def plain_params(learner: Any) -> dict[str, Any]:
    """get_params(deep=False) as plain values: arrays as lists, and a template estimator
    (ObjectContextLearner's ``learner``) as its own plain parameters, so that fit states,
    model files and tasks compare, store and ship parameters, never objects. The inverse is
    ``ObjectContextLearner.from_plain_params``."""
    out: dict[str, Any] = {}
    for k, v in learner.get_params(deep=False).items():
        if isinstance(v, np.ndarray):
            v = v.tolist()
        elif isinstance(v, BaseEstimator):
            v = plain_params(v)
        out[k] = v
    return out


def chain_args(chains: dict[str, Any]) -> dict[str, Any]:
    """Stored covering chains (fit state, possibly read back from JSON) as primcore takes them."""
    return {
        "d": int(chains["d"]),
        "lens": [int(v) for v in chains["lens"]],
        "frames": [int(v) for v in chains["frames"]],
        "starts": [int(v) for v in chains["starts"]],
        "means": np.ascontiguousarray(chains["means"], dtype=np.float64).ravel(),
        "covs": np.ascontiguousarray(chains["covs"], dtype=np.float64).ravel(),
    }


def _fit_params(params: dict[str, Any]) -> dict[str, Any]:
    """``params`` without the prediction-only settings, nested learners' included: what two
    states that merge must agree on."""
    return {
        k: (_fit_params(v) if k in _NESTED and isinstance(v, dict) else v)
        for k, v in params.items()
        if k not in _PREDICTION_ONLY
    }


def _key(v: Any) -> Any:
    """A comparable form of a parameter or covering value (numbers by their bits as floats,
    so 2 and 2.0 are one value)."""
    if isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_)):
        v = float(v)
    if isinstance(v, float):
        return ("f", float(v).hex()) if not math.isnan(v) else ("nan",)
    if isinstance(v, (list, tuple, np.ndarray)):
        return tuple(_key(x) for x in np.asarray(v, dtype=object).ravel().tolist())
    if isinstance(v, dict):
        return tuple(sorted((k, _key(x)) for k, x in v.items()))
    if isinstance(v, (np.floating,)):
        return _key(float(v))
    if isinstance(v, (np.integer,)):
        return int(v)
    return v


# the per-segment fields of SequenceStats (one row per covering segment), and a chain's
_ROWS = ("n", "means", "scatter", "shape_n", "shape_means", "shape_scatter", "arcs")
_CHAIN = ("frames", "starts", "means", "covs")


def _pack(seqs: tuple[SequenceStats, ...]) -> dict[str, Any]:
    """The sequences' statistics as concatenated columns (see ``FitState.__reduce__``)."""
    out: dict[str, Any] = {
        "lens": np.array([len(s.n) for s in seqs], dtype=np.int64),
        "labels": [s.label for s in seqs],
        "digests": [s.__dict__.get("_digest") for s in seqs],
        "starts": [s.start for s in seqs],
    }
    floors = [s.floor for s in seqs if s.floor is not None]
    if seqs and len(floors) == len(seqs):
        out["floors"] = np.stack(floors)
    for f in _ROWS:
        out[f] = [getattr(s, f) for s in seqs]
    if seqs:
        out["starts"] = np.stack(out["starts"])
        for f in _ROWS:
            out[f] = np.concatenate(out[f])
    chains = [s.chain for s in seqs]
    if any(c is not None for c in chains):
        out["chain_lens"] = np.array([-1 if c is None else len(c["frames"]) for c in chains], dtype=np.int64)
        for f in _CHAIN:
            parts = [c[f] for c in chains if c is not None]
            out["chain_" + f] = np.concatenate(parts)
    return out


def _unpack(p: dict[str, Any]) -> tuple[SequenceStats, ...]:
    lens = p["lens"]
    if len(lens) == 0:
        return ()
    offs = np.concatenate([[0], np.cumsum(lens)])
    clens = p.get("chain_lens")
    coffs = None if clens is None else np.concatenate([[0], np.cumsum(np.maximum(clens, 0))])
    out = []
    for i in range(len(lens)):
        a, b = offs[i], offs[i + 1]
        chain = None
        if clens is not None and coffs is not None and clens[i] >= 0:
            ca, cb = coffs[i], coffs[i + 1]
            chain = {f: p["chain_" + f][ca:cb] for f in _CHAIN}
        floors = p.get("floors")
        s = SequenceStats(
            **{f: p[f][a:b] for f in _ROWS},
            start=p["starts"][i],
            label=p["labels"][i],
            chain=chain,
            floor=None if floors is None else floors[i],
        )
        if p["digests"][i] is not None:
            object.__setattr__(s, "_digest", p["digests"][i])
        out.append(s)
    return tuple(out)


def _unpickle(
    estimator: str,
    params: dict[str, Any],
    covering_state: dict[str, Any],
    packed: dict[str, Any],
    outer: dict[str, Any],
) -> FitState:
    return FitState(estimator, params, covering_state, _unpack(packed), outer)


def _canonical(seqs: tuple[SequenceStats, ...] | list[SequenceStats]) -> tuple[SequenceStats, ...]:
    return tuple(sorted(seqs, key=lambda s: s.digest()))


def median_floor(floors: Any) -> list[float]:
    """The per-dimension median of per-sequence noise floors ``(n, d)``: the rule of
    ``primcore::defaults::derive`` (the middle value, or the mean of the two middle ones),
    so a merged state's noise floor is the one fit's, bit for bit."""
    return [float(v) for v in np.median(np.asarray(floors, dtype=np.float64), axis=0)]


def _median_floor(seqs: tuple[SequenceStats, ...]) -> Optional[list[float]]:
    if not seqs or any(s.floor is None for s in seqs):
        return None
    return median_floor([s.floor for s in seqs])


def _rows(flat: Any, k: int) -> np.ndarray:
    a = np.asarray(flat, dtype=np.float64)
    return a.reshape(k, -1) if k else a.reshape(0, 0)


def split_state(
    state: dict[str, Any], canonical: bool = True
) -> tuple[dict[str, Any], tuple[SequenceStats, ...]]:
    """A pooled learner's fit state as (covering, per-sequence statistics), both in the
    data's units; the sequences in canonical order, or in training order."""
    c = float(state["scale"])
    seg, shp = state["segments"], state["shapes"]
    lens = [int(v) for v in seg["lens"]]
    offs = np.concatenate([[0], np.cumsum(lens)]).astype(int)
    total = int(offs[-1])
    n, means, scatter = (
        np.asarray(seg["n"], dtype=np.float64),
        _rows(seg["means"], total) * c,
        _rows(seg["scatter"], total) * (c * c),
    )
    sn, smeans, sscatter = (
        np.asarray(shp["n"], dtype=np.float64),
        _rows(shp["means"], total) * c,
        _rows(shp["scatter"], total) * (c * c),
    )
    arcs = np.asarray(state["arcs"], dtype=np.float64) * c
    labels = state["train_labels"]
    chains = state.get("thesis_chains")
    if state.get("train_labels") is None and chains is None:
        raise InvalidInputError(
            "this model keeps no thesis chains (an older file): fit again to get its fit state"
        )
    chain_parts: list[Optional[dict[str, np.ndarray]]] = [None] * len(lens)
    if chains is not None and labels is None:
        d = int(chains["d"])
        clens = [int(v) for v in chains["lens"]]
        coffs = np.concatenate([[0], np.cumsum(clens)]).astype(int)
        cmeans = np.asarray(chains["means"], dtype=np.float64).reshape(-1, d) * c
        ccovs = np.asarray(chains["covs"], dtype=np.float64).reshape(-1, d * d) * (c * c)
        frames = np.asarray(chains["frames"], dtype=np.int64)
        starts = np.asarray(chains["starts"], dtype=np.int64)
        chain_parts = [
            {
                "frames": frames[coffs[i] : coffs[i + 1]].copy(),
                "starts": starts[coffs[i] : coffs[i + 1]].copy(),
                "means": cmeans[coffs[i] : coffs[i + 1]].copy(),
                "covs": ccovs[coffs[i] : coffs[i + 1]].copy(),
            }
            for i in range(len(clens))
        ]
    floors = state.get("train_floors")
    floor_rows = None if floors is None else np.asarray(floors, dtype=np.float64).reshape(len(lens), -1) * c
    out = []
    for i in range(len(lens)):
        a, b = offs[i], offs[i + 1]
        out.append(
            SequenceStats(
                n=n[a:b].copy(),
                means=means[a:b].copy(),
                scatter=scatter[a:b].copy(),
                shape_n=sn[a:b].copy(),
                shape_means=smeans[a:b].copy(),
                shape_scatter=sscatter[a:b].copy(),
                arcs=arcs[a:b].copy(),
                start=np.asarray(state["train_starts"][i], dtype=np.float64) * c,
                label=None if labels is None else str(labels[i]),
                chain=chain_parts[i],
                floor=None if floor_rows is None else floor_rows[i].copy(),
            )
        )
    covering = {k: state[k] for k in COVERING_KEYS if k in state}
    for k in _LENGTHS:
        covering[k] = (
            [float(v) * c for v in covering[k]] if isinstance(covering[k], list) else float(covering[k]) * c
        )
    covering["noise_floor"] = [float(v) * c for v in state["noise_floor"]]
    return covering, (_canonical(out) if canonical else tuple(out))


def data_scale(seqs: tuple[SequenceStats, ...]) -> float:
    """The data scale one fit of all these sequences derives (the mean per-dimension
    standard deviation of all frames rounded to a power of two), from their segment
    statistics. Equal to the scale from the frames unless that standard deviation lies
    within rounding error of a power of two times sqrt(2)."""
    return scale_of_segments(
        np.concatenate([s.n for s in seqs]),
        np.concatenate([s.means for s in seqs]),
        np.concatenate([s.scatter for s in seqs]),
    )


def scale_of_segments(n: np.ndarray, means: np.ndarray, scatter: np.ndarray) -> float:
    """:func:`data_scale` from segment statistics in the data's units: frame counts ``(S,)``,
    means ``(S, d)`` and scatter matrices ``(S, d * d)``."""
    d = means.shape[1]
    var_within = scatter.reshape(-1, d, d)[:, np.arange(d), np.arange(d)].sum(0)
    peak = float(np.max(np.abs(means))) or 1.0
    mu = (n[:, None] * (means / peak)).sum(0) / n.sum()
    var = (var_within / peak**2 + (n[:, None] * (means / peak - mu) ** 2).sum(0)) / n.sum()
    sd = float(np.mean(np.sqrt(np.maximum(var, 0.0)))) * peak
    if not (sd > 0 and np.isfinite(sd)):
        return 1.0 if peak == 0 else math.ldexp(1.0, int(np.clip(round(math.log2(peak)), -1000, 1000)))
    return math.ldexp(1.0, int(np.clip(round(math.log2(sd)), -1000, 1000)))


def join_state(covering: dict[str, Any], seqs: tuple[SequenceStats, ...]) -> dict[str, Any]:
    """The inverse of :func:`split_state`: the stored part of a pooled fit state."""
    if not seqs:
        raise InvalidInputError("FitState: holds no sequences")
    d = int(covering["n_features"])
    c = data_scale(seqs)

    def seg(n: list[np.ndarray], m: list[np.ndarray], s: list[np.ndarray]) -> dict[str, Any]:
        return {
            "d": d,
            "lens": [len(v) for v in n],
            "n": np.concatenate(n),
            "means": np.concatenate([v.ravel() for v in m]) / c,
            "scatter": np.concatenate([v.ravel() for v in s]) / (c * c),
        }

    state = dict(covering)
    state["scale"] = c
    for k in (*_LENGTHS, "noise_floor"):
        state[k] = [float(v) / c for v in state[k]] if isinstance(state[k], list) else float(state[k]) / c
    state["segments"] = seg([s.n for s in seqs], [s.means for s in seqs], [s.scatter for s in seqs])
    state["shapes"] = seg(
        [s.shape_n for s in seqs], [s.shape_means for s in seqs], [s.shape_scatter for s in seqs]
    )
    state["arcs"] = [float(v) / c for s in seqs for v in s.arcs]
    state["train_starts"] = [[float(v) / c for v in s.start] for s in seqs]
    floors = [s.floor for s in seqs if s.floor is not None]
    if len(floors) == len(seqs):
        state["train_floors"] = [[float(v) / c for v in f] for f in floors]
        state["noise_floor"] = median_floor(state["train_floors"])
    state["max_train_frames"] = max(s.frames for s in seqs)
    labelled = seqs[0].label is not None
    state["train_labels"] = [str(s.label) for s in seqs] if labelled else None
    if not labelled:
        chains = [s.chain for s in seqs]
        if any(c is None for c in chains):
            raise InvalidInputError("FitState: an unlabelled sequence without its covering chain")
        state["thesis_chains"] = {
            "d": d,
            "lens": [len(ch["frames"]) for ch in chains if ch is not None],
            "frames": [int(v) for ch in chains if ch is not None for v in ch["frames"]],
            "starts": [int(v) for ch in chains if ch is not None for v in ch["starts"]],
            "means": np.concatenate([ch["means"].ravel() for ch in chains if ch is not None]) / c,
            "covs": np.concatenate([ch["covs"].ravel() for ch in chains if ch is not None]) / (c * c),
        }
    return state


# keys of a pooled fit state that hold one entry per training sequence, in training order
_PER_SEQUENCE = (
    "train_starts",
    "train_labels",
    "train_floors",
    "types",
    "train_state_paths",
    "recognition_paths",
    "loo_scores",
    "pooled_scores",
    "trans_scores",
    "train_scores",
    "new_type",
)


def permute_entries(state: dict[str, Any], keys: tuple[str, ...], order: list[int]) -> dict[str, Any]:
    """A copy of ``state`` whose per-sequence lists ``keys`` (those present) follow ``order``."""
    out = dict(state)
    for k in keys:
        if out.get(k) is not None:
            v = list(out[k])
            out[k] = [v[i] for i in order]
    return out


def permute_rows(
    part: dict[str, Any], lens: list[int], fields: tuple[str, ...], order: list[int]
) -> dict[str, Any]:
    """Stored per-segment arrays (``fields`` of ``part``, ``lens[i]`` rows for sequence i)
    with the sequences in ``order``."""
    offs = np.concatenate([[0], np.cumsum(lens)]).astype(int)
    new = dict(part)
    new["lens"] = [lens[i] for i in order]
    for f in fields:
        flat = np.asarray(part[f])
        width = flat.size // max(int(offs[-1]), 1)
        flat = flat.reshape(int(offs[-1]), width) if offs[-1] else flat
        new[f] = np.concatenate([flat[offs[i] : offs[i + 1]] for i in order]).ravel()
    return new


def canonical_state(state: dict[str, Any]) -> dict[str, Any]:
    """A pooled fit state with its training sequences in canonical order (sorted by the
    digest of their statistics, as merged states keep them): what a model file stores, so
    that the file is the same bytes whatever the order of the training data or the
    reduction that built it. Every per-sequence entry moves with its sequence; states of
    other kinds are returned as they are (behaviour models order theirs as
    :func:`primitives._behaviours.canonical` says)."""
    if "segments" not in state or "type_paths" not in state:
        return state
    _, seqs = split_state(state, canonical=False)
    order = sorted(range(len(seqs)), key=lambda i: seqs[i].digest())
    if order == list(range(len(seqs))):
        return state
    out = permute_entries(state, _PER_SEQUENCE, order)

    def rows(part: dict[str, Any], lens: list[int], fields: tuple[str, ...]) -> dict[str, Any]:
        return permute_rows(part, lens, fields, order)

    lens = [int(v) for v in state["segments"]["lens"]]
    out["segments"] = rows(state["segments"], lens, ("n", "means", "scatter"))
    out["shapes"] = rows(state["shapes"], lens, ("n", "means", "scatter"))
    arcs = np.asarray(state["arcs"], dtype=np.float64)
    offs = np.concatenate([[0], np.cumsum(lens)]).astype(int)
    out["arcs"] = [float(v) for i in order for v in arcs[offs[i] : offs[i + 1]]]
    chains = state.get("thesis_chains")
    if chains is not None:
        out["thesis_chains"] = rows(
            chains, [int(v) for v in chains["lens"]], ("frames", "starts", "means", "covs")
        )
        for f in ("frames", "starts"):
            out["thesis_chains"][f] = [int(v) for v in out["thesis_chains"][f]]
    return out
