"""What a fitted :class:`~primitives.PrimitiveLearner` keeps of its training: a typed, frozen
:class:`TrainingRecord` (the learner's ``fit_state_``).

It holds the covering the model was fitted with (in the core's units: the data divided by
``scale``), what the model learned per training sequence (its state path, its score, its first
frames, its label) and what rebuilds the model without the frames: the covering chains of a
``pooling="none"`` model, the segment statistics, types and paths of a pooled one, the groups
of a behaviour model. Model files store it as their ``fit_state`` (:meth:`TrainingRecord.to_dict`
and :meth:`TrainingRecord.from_dict`, whose keys are the field names), pickles and
``to_parts()`` carry it as it is.

Fields a kind of model does not have are None: :attr:`TrainingRecord.is_pooled` and
:attr:`TrainingRecord.is_behaviours` tell the kinds apart. The record is frozen; its values
are plain Python values (lists, dicts of lists or arrays) shared with the model that was
built from them: treat them as read-only and make a changed record with
:meth:`TrainingRecord.replace`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Optional

import numpy as np

from .errors import ModelFormatError

# fields written to a model file even when None (their absence would say something else:
# no labels is a fact of the fit, not a missing field)
_WRITTEN_WHEN_NONE = ("train_labels", "velocity")


@dataclass(frozen=True, eq=False)
class TrainingRecord:
    """A fitted model's record of its training (module doc). Lengths are in the core's units
    (the data's divided by ``scale``) unless a field says otherwise; ``d`` is ``n_features``,
    the model's dimension (the input's with velocity features added)."""

    # --- the covering, every model
    n_features: int  # d
    alpha: float  # arc length per covering segment
    noise: list[float]  # (d,) the marker noise sigma_l added to short segments
    noise_floor: list[float]  # (d,) the data's robust white-noise level
    segment_frames: int  # frames per segment of equal covering; the shrink weight
    smooth_window: int  # frames of the smoothing before the arc length is measured
    arc_step: float  # the arc-length step of the covering's resampling
    min_covar_abs: float  # the covariance floor
    scale: float  # the data scale (a power of two): data units per core unit
    theta: float  # the KL merge threshold (NaN: none, as in behaviour models)
    # --- per training sequence, every model (n sequences)
    train_state_paths: list[list[int]]  # the states each sequence visits, runs collapsed
    new_type: list[bool]  # whether each sequence started a path of its own
    train_labels: Optional[list[str]]  # its label; None: fitted without labels
    train_scores: Optional[list[float]] = None  # ln P per frame (the "unknown" thresholds)
    train_starts: Optional[list[list[float]]] = None  # (n, d) the mean of its first frames
    start_mean: Optional[list[float]] = None  # (d,) their mean, files of the first format only
    train_floors: Optional[list[list[float]]] = None  # (n, d) its noise floor, data units
    max_train_frames: Optional[int] = None  # the longest training sequence, frames
    # --- how the input became the model's features
    input_features: Optional[int] = None  # the input's dimension (None: d)
    velocity: Optional[dict[str, Any]] = None  # {"window", "scale"} of added velocities
    # --- the pooled covering (pooling="type")
    max_frames: Optional[int] = None  # the dwelling cap of arc-length segments (0: none)
    granularity: Optional[float] = None  # the covering scale chosen (1, 0.5 or 0.25)
    # --- pooling="none" with incremental="exact": every sequence's covering chain
    chains: Optional[dict[str, Any]] = None
    # --- pooled models: the segment statistics and what the pooled fit found
    segments: Optional[dict[str, Any]] = None  # per covering segment: n, means, scatter
    shapes: Optional[dict[str, Any]] = None  # the same of the shape features
    arcs: Optional[list[float]] = None  # per covering segment: its arc length
    types: Optional[list[int]] = None  # per sequence: its type
    type_names: Optional[list[str]] = None  # per type: its name (a label or c1, c2, ...)
    type_paths: Optional[list[list[int]]] = None  # per type: its states in order
    loo_scores: Optional[list[float]] = None  # per sequence: held-out score per frame
    pooled_scores: Optional[list[float]] = None  # per sequence: training score per frame
    trans_scores: Optional[list[float]] = None  # per sequence: its transition terms per frame
    state_floors: Optional[list[float]] = None  # per state: its matching floor (approximate method)
    still_states: Optional[list[bool]] = None  # per state: whether it is a rest
    thesis_chains: Optional[dict[str, Any]] = None  # without labels: the thesis model's chains
    recognition_of: Optional[list[int]] = None  # per recognition state: its shared state
    recognition_paths: Optional[list[list[int]]] = None  # per sequence: its recognition path
    # --- behaviour models (structure="behaviours")
    structure: Optional[str] = None  # "behaviours"; None: an action model
    lag_sums: Optional[list[list[float]]] = None  # per sequence: its two lag sums
    behaviour_labels: Optional[list[list[int]]] = None  # per sequence: each segment's group
    behaviour_count: Optional[int] = None  # the number of behaviours

    def __eq__(self, other: object) -> bool:
        """Equal fields: arrays and lists of numbers compare by value (a record read back
        from a model file holds lists where the fitted one holds arrays), NaN equals NaN."""
        if not isinstance(other, TrainingRecord):
            return NotImplemented
        return all(_same(getattr(self, f), getattr(other, f)) for f in _FIELDS)

    @property
    def is_pooled(self) -> bool:
        """Whether this is the record of a pooled action model (``pooling="type"``)."""
        return self.type_paths is not None

    @property
    def is_behaviours(self) -> bool:
        """Whether this is the record of a behaviour model."""
        return self.structure == "behaviours"

    @property
    def n_sequences(self) -> int:
        """The number of training sequences."""
        return len(self.train_state_paths)

    def replace(self, **changes: Any) -> TrainingRecord:
        """A copy with ``changes`` (field names) applied; this record is not changed."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """The record as a dict of its fields (the ``fit_state`` of a model file): fields
        that are None are left out, except the labels and the velocity features."""
        out: dict[str, Any] = {}
        for f in _FIELDS:
            v = getattr(self, f)
            if v is not None or f in _WRITTEN_WHEN_NONE:
                out[f] = v
        return out

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TrainingRecord:
        """The record of a fit-state dict (:meth:`to_dict`, or a model file's). Unknown or
        missing fields raise :class:`~primitives.ModelFormatError`; the values are taken as
        they are (a model file's are checked by :mod:`primitives.persistence`)."""
        if not isinstance(d, dict):
            raise ModelFormatError(f"the fit state must be a mapping, got {type(d).__name__}")
        unknown = sorted(set(d) - _FIELD_SET)
        if unknown:
            raise ModelFormatError(f"unknown fields in the fit state: {unknown}")
        missing = [f for f in _REQUIRED if f not in d]
        if missing:
            raise ModelFormatError(f"the fit state lacks {missing}")
        return cls(**d)


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        try:
            return bool(
                np.array_equal(np.asarray(a, dtype=float), np.asarray(b, dtype=float), equal_nan=True)
            )
        except (TypeError, ValueError):
            return False
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return bool(a == b)


_FIELDS = tuple(f.name for f in dataclasses.fields(TrainingRecord))
_FIELD_SET = frozenset(_FIELDS)
_REQUIRED = tuple(f.name for f in dataclasses.fields(TrainingRecord) if f.default is dataclasses.MISSING)
