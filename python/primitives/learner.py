"""``PrimitiveLearner``: the Chapter 4 pipeline behind a scikit-learn style estimator.

fit: derive unset parameters from the data (``primcore::defaults``), cover every sequence
with Gaussians, merge the per-sequence chains into one HMM, decode every training sequence,
extract the primitives (shared and unique), group the primitive paths into action classes
(Alg. 5.4.1/5.4.2), and build the primitive graph and the grammar.

predict (``method="exact"``): with ``strict=True`` the thesis's literal rule (Viterbi, the
primitive path, then a known path or ``"unknown"``); by default the most probable *valid*
path (Viterbi over the product of the HMM and the grammar's paths, thesis Sec. 5.5) with
``"unknown"`` decided by likelihood: a sequence is unknown when its best valid path scores,
per frame, below ``min(training scores of that class) - max(3 s, 2 d)`` nats, ``s`` the
pooled within-class standard deviation of the training per-frame scores and ``d`` the
dimension. ``2 d`` nats per frame is what a sequence loses when it lies, on average, two
standard deviations further from its states in every dimension than the worst training
sequence of its class; a motion that leaves its class's path loses far more.
"""

from __future__ import annotations

import logging
import math
from typing import Any, Optional

import numpy as np
import scipy.sparse
from sklearn.base import BaseEstimator, ClassifierMixin, clone

from . import _behaviours, _deferred, _extraction, _features, _parallel, _pooled, _primcore, persistence
from ._reading import Reading, thesis_reading
from ._sklearn_tags import SequenceInputTags
from ._snapshot import Snapshotted, learns, reads, view
from ._types import Segment
from ._validation import as_labels, as_sequences, check_choice, check_positive, check_seed
from .classes import match_path
from .errors import InvalidInputError, ModelFormatError, NotFittedError
from .fit_state import (
    FitState,
    ModelParts,
    chain_args,
    join_state,
    median_floor,
    plain_params,
    scale_of_segments,
    split_state,
)
from .grammar import Grammar
from .record import TrainingRecord
from .stream import StreamModel, StreamRecognizer

logger = logging.getLogger("primitives")

UNKNOWN = "unknown"
_METHODS = ("exact", "approximate")
# granularity="auto": the covering scales tried (times the derived one) and the folds
GRANULARITY_FACTORS = (1.0, 0.5, 0.25)
GRANULARITY_FOLDS = 5
# the cross-validation of the granularity runs on at most this many sequences of each label
# (a canonical sample), so that its cost stops growing once a label has that many: the fit
# cost is then linear in the data (the final fit), whatever the search tries
GRANULARITY_SAMPLE = 60


# frames averaged for where a sequence starts (as the approximate method measures it in
# primcore::recognise): one frame would carry its marker noise into every shifted frame
START_FRAMES = 5


# the core's primitive id of a state outside every primitive (primcore::tokens::NO_PRIMITIVE)
_NO_PRIMITIVE = 2**32 - 1


def _add_floors(state: dict[str, Any], seqs: list[np.ndarray]) -> None:
    """Appends the noise floors of new (scaled) sequences to a fit state's and takes the
    noise floor of all of them, as one fit of all the data does (a diagnostic once the
    covering is fixed). States of older files keep no per-sequence floors: left alone."""

    if "train_floors" not in state:
        return
    new = _primcore.derive_defaults(seqs)["sequence_floors"]
    state["train_floors"] = list(state["train_floors"]) + [[float(v) for v in f] for f in new]
    state["noise_floor"] = median_floor(state["train_floors"])


def _start_of(x: np.ndarray) -> list[float]:
    """Where a sequence starts: the mean of its first START_FRAMES frames."""
    return [float(v) for v in np.mean(x[:START_FRAMES], axis=0)]


def _significant(gain: int, discordant: int) -> bool:
    """McNemar's exact one-sided 5 % test: does recognising ``gain`` more sequences, out of
    ``discordant`` recognised by only one of two models, show the second is better? Under
    the null each discordant sequence goes either way with probability 1/2, so the second
    model's wins are binomial (the normal approximation is far too eager at the few
    discordant sequences a fit meets: it passes 3 of 3, whose probability is 1/8)."""
    if gain < 1 or discordant < 1:
        return False
    wins = (gain + discordant) // 2
    tail = sum(math.comb(discordant, k) for k in range(wins, discordant + 1))
    return tail < 0.05 * 2**discordant


def _can_win(errors: int) -> bool:
    """Whether a model can pass :func:`_significant` against one that fails ``errors``
    held-out sequences: at best it recognises all of them and loses none (gain = discordant
    = errors), so fewer than 5 errors can never be beaten (1/2^4 > 5 %) and the trial fits
    are skipped."""
    return _significant(errors, errors)


def _max_frames(state: dict[str, Any]) -> int:
    """The dwelling cap of arc-length covering: twice the frames per alpha (at most 2^40
    frames, more than any sequence, so that it fits the core's integer)."""
    return int(min(2 * int(state["segment_frames"]), 2**40))


def _data_scale(seqs: list[np.ndarray]) -> float:
    """Mean per-dimension standard deviation of all frames rounded to a power of two (1 for
    constant data), computed without overflow for values up to the float64 limit. A power of
    two makes the scaling exact, so chunks of one data set share the scale bit for bit."""
    allx = np.concatenate(seqs)
    peak = float(np.max(np.abs(allx)))
    if peak == 0.0:
        return 1.0
    sd = float(np.mean(np.std(allx / peak, axis=0))) * peak
    if not (sd > 0 and np.isfinite(sd)):
        sd = peak
    return math.ldexp(1.0, int(np.clip(round(math.log2(sd)), -1000, 1000)))


def _check_representable(model: Any, scale: float) -> None:
    """Refuses a model whose covariances overflow float64 in the data's units (values near
    1e154 and beyond), before any fitted attribute changes."""
    with np.errstate(over="ignore", invalid="ignore"):
        s = np.float64(scale)
        ok = np.isfinite(model.covars() * s * s).all() and np.isfinite(model.means() * s).all()
    if not ok:
        raise InvalidInputError(
            "the data's variances exceed the float64 range in its own units; "
            "divide the data by a constant (e.g. 1e100) before fitting"
        )


def _thesis_cover(covering: str, st: dict[str, Any]) -> dict[str, Any]:
    """The covering of the thesis's procedure (no dwelling cap), for finding types."""
    return dict(_covering_args(covering, st), max_frames=0)


def _covering_args(covering: str, st: dict[str, Any]) -> dict[str, Any]:
    """The covering parameters of a fit state (scaled units), as primcore takes them."""
    return {
        "covering": covering,
        "alpha": st["alpha"],
        "segment_frames": st["segment_frames"],
        "noise": st["noise"],
        "min_covar": st["min_covar_abs"],
        "smooth_window": st["smooth_window"],
        "arc_step": st["arc_step"],
        "max_frames": int(st.get("max_frames", 0)),
    }


def _predict_part(
    seqs: list[np.ndarray], offset: int, model: PrimitiveLearner, method: str, strict: bool
) -> np.ndarray:
    """A worker's part of ``predict(n_jobs=...)``: sequences already in the model's units."""
    return model._predict_scaled(seqs, method, strict)


def _paths_part(
    seqs: list[np.ndarray], offset: int, model: PrimitiveLearner, strict: bool
) -> list[tuple[str, ...]]:
    """A worker's part of ``transform(n_jobs=...)``."""
    return model._paths(seqs, strict)


@persistence.register
class PrimitiveLearner(Snapshotted, SequenceInputTags, ClassifierMixin, BaseEstimator):
    """Learns action primitives from unlabelled trajectories (thesis Ch. 4).

    Parameters
    ----------
    covering : {"arclength", "equal"}
        Split sequences into segments of arc length ``alpha`` (Ch. 5) or of
        ``segment_frames`` frames (Ch. 4).
    alpha : float or None
        Arc length per Gaussian, in data units. None: a tenth-percentile sequence arc
        length / 8 (see ``primcore::defaults``).
    segment_frames : int or None
        Frames per Gaussian for ``covering="equal"``. None: frames per ``alpha`` of arc.
    noise : float, sequence of float, or None
        Expected per-dimension noise std sigma_l (data units) that widens every state.
        None: ``sqrt(noise_floor^2 + (alpha / 4)^2)``.
    n_augment : int
        Sampled noisy copies per sequence (0: the deterministic closed form, preferred).
    min_covar : float
        Floor added to every covariance diagonal, relative to the data: the floor is
        ``min_covar`` times the square of the data scale (the mean per-dimension standard
        deviation of the training frames, rounded to a power of two), so it means the same
        in millimetres and in metres.
    theta : float or None
        Merge threshold on the symmetric KL (nats). None: half the mean KL of adjacent
        states (Sec. 5.6.5).
    merge : {"fusion", "mixture", "moment"}
        How merged states combine (Eq. 5.3/5.4, Ch. 4 mixture, moment matching).
    grouping : {"subset", "equal"}
        Action classes by prefix (Alg. 5.4.1) or by equality (Alg. 5.4.2) of paths.
    probabilities : {"uniform", "counts"}
        Grammar rule probabilities (Eq. 4.6/4.7, or training counts).
    detection : {"batch", "online"}
        Primitives from the Viterbi paths of the training sequences on the final model
        (Sec. 4.2.4) or from the state paths assigned while the model was built (the online
        detection of Sec. 5.2, Fig. 5.7). :meth:`partial_fit` always adds assigned paths.
    beam : float or None
        Beam (nats) of the decoders (the grammar-constrained one of predict, transform and
        segment, the unconstrained one of decode, the stream recogniser): decoding states
        further below the best are pruned and emissions are only evaluated for the states
        kept. None: exact. What it saves depends on the model: 30-100 nats decode the 6-D
        model of the hmmlearn comparison 1.6-2.3x faster with the exact paths, while on the
        tabletop study (beam 200 or 500: the exact labels) it saves little or nothing and
        on the chess stream the exact step is faster (see BENCHMARKS.md).
    incremental : {"exact", "greedy"}
        How :meth:`partial_fit` adds sequences to a ``pooling="none"`` model (pooled models
        always keep every sequence's segment statistics and rebuild exactly). "exact" keeps
        the covering chain of every
        training sequence (the Gaussians, ``d + d^2 + 2`` numbers per state, never the frames)
        and merges all chains again in the canonical order, so the model equals one fit of
        all the data with ``detection="online"``, whatever the order and chunking; it costs
        one merge of all chains per call. "greedy" merges only the new chains into the
        current model (the thesis's Sec. 5.6.3), so which sequence came first can decide
        some merges. It keeps no chains, but every training sequence's state path, label,
        start and score (for primitives, classes and the "unknown" thresholds): about 90
        bytes per chess move pickled, so memory grows with the sequences seen.
    path_prior : {"grammar", "none"}
        How the grammar-constrained decoder chooses among valid primitive paths: by
        ln P(x | path) + ln P(path) with P(path) from ``grammar_`` (maximum a posteriori, so the
        grammar's probabilities decide where the primitive detection is uncertain, Sec. 5.6.4;
        set ``probabilities="counts"`` for training frequencies), or by the likelihood alone.
        Reported log-probabilities are ln P(x, path) either way.
    structure : {"auto", "actions", "behaviours"}
        What a training sequence is (see :mod:`primitives._behaviours`). "actions": one
        action each, the thesis's left-right model. "behaviours": a long recording in which
        behaviours follow and repeat; every behaviour is one state and one primitive wherever
        it occurs, the model loops, and ``segment`` cuts a recording into behaviour runs.
        "auto" (default): with labels "actions"; without labels "behaviours" when the
        typical recording returns to a behaviour it showed earlier for at least a quarter
        of its frames, or shows the behaviours it shares with the recording most like it
        in another order (a disorder of at least a quarter), and the recordings hold two
        behaviours or more; else "actions".
        ``pooling="type"`` only.
    granularity : {"auto", "derived"}
        The covering scale (``alpha``, or ``segment_frames`` for equal covering) when it is
        left at None. "auto" (default, with labels and ``pooling="type"``): the derived
        scale, half or a quarter of it, whichever recognises held-out training sequences
        best in a stratified cross-validation (ties: the coarser); "derived": the derived
        scale as it is. A scale the user passes is always used as given.
    pooling : {"type", "none"}
        How demonstrations share states. "type" (default): the demonstrations of each type
        (each label; without labels, each action class the thesis's procedure finds) are
        pooled into one chain of states trained on all of them, whose covariances hold the
        spread between demonstrations, and the chains are merged where types share states;
        the model's size follows the number of types, not of demonstrations, and recognition
        generalises between demonstrations. "none": the thesis's procedure (Sec. 4.2.3), every
        demonstration's chain merged into the model on its own; the model grows with the data.
    features : {"auto", "positions", "velocity"}
        What the states are Gaussians over (see :mod:`primitives._features`). "auto"
        (default): the input as given, and for a scalar signal (``d == 1``) its causal
        velocity too, scaled to the signal's spread, since a signal's values alone cannot
        tell its rising from its falling parts (GunPoint: 0.74 -> 0.95 held-out accuracy;
        ``benches/real_data.py``). "positions": the input as given; "velocity": velocity
        added for any ``d``. The fitted ``means_`` and ``covars_`` then have ``2 d``
        columns; every method still takes the ``d``-column input.
    velocity_scale : float, list of floats or None
        The factor of the velocity features (per input dimension). None: the training
        signal's standard deviation over that of its velocity, fixed by the first fit.
    shift_columns : list of int or None
        The modelled columns that are positions: where ``method="approximate"`` starts a new
        action, it translates them so that the action starts at the training sequences'
        mean start (Sec. 5.5.1). None: every column. Columns that are not positions
        (orientations, forces, an object's size) should be left out.
        :class:`ObjectContextLearner` gives its object-space learner ``[0, 1, 2]``, the
        object's position.
    primitives : {"partition", "lcs"}
        How primitives are cut from the paths (see :mod:`primitives._extraction`).
        "partition" (default): every state in exactly one primitive, the paths cut at every
        branch, so that every decoded state reads as one primitive (what streams need).
        "lcs": the thesis's Alg. 4.2.1 as written, the longest substrings common to two or
        more action types (labels, or the types found) shared and the rest unique; a state
        may lie in several primitives. On the built-in studies (two curves, chess, the clean
        and realistic tabletop, LASA) both give the same recognition and, for the pooled
        type paths, the same primitives; "lcs" calls fewer of them shared (chess: 18 of 44
        against 23, shared across labels rather than across paths). The partition is the
        default because every decoded state then reads as one primitive, which streams
        need (an "lcs" model refuses ``stream()``).
    nan_policy : {"raise", "interpolate"}
        What NaN values (occluded markers) in the input do: raise :class:`InvalidInputError`
        naming the sequence, frame and dimension, or be filled by linear interpolation over
        time per dimension (edges: the nearest valid frame). Infinite values always raise.
        Stream recognisers treat NaN frames as missing observations instead.
    random_state : int or None
        Seed of the sampled augmentation; results are deterministic for a given value.
    verbose : bool
        Progress bars (tqdm) on prediction over many sequences.
    n_jobs : int or None
        Worker processes (joblib) for :meth:`predict`, :meth:`transform` and :meth:`score`
        over many sequences: the sequences are split into one contiguous chunk per worker,
        each worker's native threads capped at its share of the cores, and the results are
        those of one process, in input order. None (default): one process, whose native
        threads already decode the sequences of a call in parallel (usually as fast: see
        BENCHMARKS.md, "Scale"); -1: one worker per core (joblib's meaning, and the backend
        of an enclosing ``joblib.parallel_config``). A prediction-only setting: it changes
        neither the model nor the fit state (states of learners that differ only in it
        merge).

    Fitted attributes (besides those of the contract: ``n_states_``, ``means_``, ...):
    ``types_`` is the type (thesis Sec. 4.2.2: the kind of sequence the model explains as
    one) of every training sequence in training order, an index into ``action_classes_``
    (-1 for a sequence no class holds). Pooled models: its label's type, or, where a label
    holds clearly separate motions, the part it falls in; without labels, the action class
    the thesis's procedure finds. ``pooling="none"``: the class of its primitive path.
    ``structure_`` is what the model is: ``"actions"`` (every sequence one action) or
    ``"behaviours"`` (every sequence a run of recurring behaviours, see ``structure``).
    ``fit_state_`` is the :class:`~primitives.TrainingRecord` of the fit: the covering, the
    training sequences' paths and scores, and what rebuilds the model without the frames.
    """

    fit_state_: TrainingRecord

    def __init__(
        self,
        *,
        covering: str = "arclength",
        alpha: Optional[float] = None,
        segment_frames: Optional[int] = None,
        noise: Any = None,
        n_augment: int = 0,
        min_covar: float = 1e-6,
        theta: Optional[float] = None,
        merge: str = "fusion",
        grouping: str = "subset",
        probabilities: str = "uniform",
        detection: str = "batch",
        beam: Optional[float] = None,
        incremental: str = "exact",
        path_prior: str = "grammar",
        pooling: str = "type",
        granularity: str = "auto",
        structure: str = "auto",
        primitives: str = "partition",
        features: str = "auto",
        velocity_scale: Any = None,
        shift_columns: Optional[list[int]] = None,
        nan_policy: str = "raise",
        random_state: Optional[int] = None,
        verbose: bool = False,
        n_jobs: Optional[int] = None,
    ):
        self.covering = covering
        self.alpha = alpha
        self.segment_frames = segment_frames
        self.noise = noise
        self.n_augment = n_augment
        self.min_covar = min_covar
        self.theta = theta
        self.merge = merge
        self.grouping = grouping
        self.probabilities = probabilities
        self.detection = detection
        self.beam = beam
        self.incremental = incremental
        self.path_prior = path_prior
        self.pooling = pooling
        self.granularity = granularity
        self.structure = structure
        self.primitives = primitives
        self.features = features
        self.velocity_scale = velocity_scale
        self.shift_columns = shift_columns
        self.nan_policy = nan_policy
        self.random_state = random_state
        self.verbose = verbose
        self.n_jobs = n_jobs

    # ------------------------------------------------------------------ fitting
    def _check_params(self, d: int) -> Optional[list[float]]:
        check_choice("covering", self.covering, ("arclength", "equal"))
        check_choice("merge", self.merge, ("fusion", "mixture", "moment"))
        check_choice("grouping", self.grouping, ("subset", "equal"))
        check_choice("probabilities", self.probabilities, ("uniform", "counts"))
        check_choice("detection", self.detection, ("batch", "online"))
        check_choice("incremental", self.incremental, ("exact", "greedy"))
        check_choice("path_prior", self.path_prior, ("grammar", "none"))
        check_choice("pooling", self.pooling, ("type", "none"))
        check_choice("granularity", self.granularity, ("auto", "derived"))
        check_choice("structure", self.structure, _behaviours.STRUCTURES)
        if self.structure == "behaviours" and self.pooling != "type":
            raise InvalidInputError('structure="behaviours" needs pooling="type" (the default)')
        check_choice("nan_policy", self.nan_policy, ("raise", "interpolate"))
        check_choice("primitives", self.primitives, _extraction.METHODS)
        check_choice("features", self.features, _features.CHOICES)
        check_positive("alpha", self.alpha)
        check_positive("theta", self.theta)
        check_positive("segment_frames", self.segment_frames, integer=True)
        check_positive("beam", self.beam)
        _parallel.check_n_jobs(self.n_jobs)
        if not (
            isinstance(self.n_augment, (int, np.integer))
            and not isinstance(self.n_augment, bool)
            and 0 <= self.n_augment <= 10_000
        ):
            raise InvalidInputError(
                f"invalid parameter `n_augment`: must be an integer in [0, 10000], got {self.n_augment!r}"
            )
        if not (
            isinstance(self.min_covar, (int, float, np.floating))
            and np.isfinite(self.min_covar)
            and self.min_covar >= 0
        ):
            raise InvalidInputError(
                f"invalid parameter `min_covar`: must be finite and >= 0, got {self.min_covar!r}"
            )
        check_seed(self.random_state)
        self._shift_columns(d)
        if self.noise is None:
            return None
        arr = np.atleast_1d(np.asarray(self.noise, dtype=float))
        if arr.ndim != 1 or arr.size not in (1, d) or not np.isfinite(arr).all() or (arr < 0).any():
            raise InvalidInputError(
                f"invalid parameter `noise`: a non-negative number or {d} of them (one per dimension), got {self.noise!r}"
            )
        return [float(v) for v in np.broadcast_to(arr, (d,))]

    def _shift_columns(self, d: int) -> list[int]:
        """The columns the approximate method translates (``shift_columns``; None: all ``d``)."""
        cols = self.shift_columns
        if cols is None:
            return list(range(d))
        ok = isinstance(cols, (list, tuple)) and len(cols) > 0
        ok = ok and all(
            isinstance(c, (int, np.integer)) and not isinstance(c, bool) and 0 <= c < d for c in cols
        )
        if not ok or len(set(cols)) != len(cols):
            raise InvalidInputError(
                f"invalid parameter `shift_columns`: distinct column indices in [0, {d}) or None, got {cols!r}"
            )
        return [int(c) for c in cols]

    def _velocity_scale(self, d: int) -> Optional[list[float]]:
        """The given velocity_scale, one per input dimension (None: derive it)."""
        if self.velocity_scale is None:
            return None
        arr = np.atleast_1d(np.asarray(self.velocity_scale, dtype=float))
        if arr.ndim != 1 or arr.size not in (1, d) or not np.isfinite(arr).all() or (arr <= 0).any():
            raise InvalidInputError(
                f"invalid parameter `velocity_scale`: a positive number or {d} of them, got {self.velocity_scale!r}"
            )
        return [float(v) for v in np.broadcast_to(arr, (d,))]

    @learns
    def fit(self, X: Any, y: Any = None, lengths: Any = None) -> PrimitiveLearner:
        """Learns the model, the primitives, the classes and the grammar.

        X : list of ``(T_i, d)`` arrays, or one ``(sum T_i, d)`` array with ``lengths``.
        y : optional labels, one per sequence; each class then predicts its majority label.
        """
        return self._fit(X, y, lengths, online=self.detection == "online")

    def _fit(self, X: Any, y: Any, lengths: Any, *, online: bool) -> PrimitiveLearner:
        """:meth:`fit` with the thesis's detection given (``partial_fit`` starts online)."""
        self.__dict__.pop(_deferred.KEY, None)  # a model partial_fit left unbuilt is replaced
        seqs, labels, state = self._covering_state(X, y, lengths)
        if self.pooling == "type":
            self._fit_pooled(seqs, labels, state)
        else:
            self._fit_thesis(seqs, state, online)
        logger.info(
            "fitted %d sequences: %d states, %d primitives (%d shared), %d classes, theta=%.4g, alpha=%.4g",
            len(seqs),
            self.n_states_,
            len(self.primitives_),
            len(self.shared_primitives_),
            len(self.action_classes_),
            self.theta_,
            self.alpha_,
        )
        return self

    def _covering_state(
        self, X: Any, y: Any, lengths: Any
    ) -> tuple[list[np.ndarray], Optional[np.ndarray], dict[str, Any]]:
        """What fit derives before it learns: the sequences in the core's units (features
        added, divided by the data scale), the labels, and the fit state's covering part."""
        check_choice("nan_policy", self.nan_policy, ("raise", "interpolate"))
        raw = as_sequences(X, lengths, nan_policy=self.nan_policy)
        labels = as_labels(y, len(raw))
        d_in = raw[0].shape[1]
        velocity = None
        if _features.wanted(self.features, d_in):
            window = _features.window_of([len(x) for x in raw])
            vscale = self._velocity_scale(d_in) or _features.derive_scale(raw, window)
            raw = [_features.with_velocity(x, window, vscale) for x in raw]
            velocity = {"window": window, "scale": vscale}
        d = raw[0].shape[1]
        noise = self._check_params(d)
        # The core works on data divided by one global scale (the mean per-dimension std, a power of two, of
        # all frames), so that values of 1e-150 or 1e150 neither underflow nor overflow;
        # fitted attributes are reported in the data's own units.
        scale = _data_scale(raw)
        seqs = [x / scale for x in raw]
        dfl = _primcore.derive_defaults(
            seqs,
            alpha=None if self.alpha is None else float(self.alpha) / scale,
            noise=None if noise is None else [v / scale for v in noise],
        )
        seg_frames = int(self.segment_frames or dfl["segment_frames"])
        floor = float(self.min_covar)  # relative: the scaled data has unit variance
        state: dict[str, Any] = {
            "n_features": d,
            "alpha": float(dfl["alpha"]),
            "noise": [float(v) for v in dfl["noise"]],
            "noise_floor": [float(v) for v in dfl["noise_floor"]],
            "segment_frames": seg_frames,
            "smooth_window": int(dfl["smooth_window"]),
            "arc_step": float(dfl["arc_step"]),
            "min_covar_abs": floor,
            "scale": scale,
            "input_features": d_in,
            "velocity": velocity,
        }
        state.update(
            {
                "train_starts": [_start_of(x) for x in seqs],
                "train_floors": [[float(v) for v in f] for f in dfl["sequence_floors"]],
                "max_train_frames": max(len(x) for x in seqs),
                "train_labels": None if labels is None else [str(v) for v in labels],
            }
        )
        return seqs, labels, state

    def _merging(self) -> dict[str, Any]:
        """The settings of the thesis's merge (fit_model, refit_model) as primcore takes them."""
        return {
            "n_augment": int(self.n_augment),
            "seed": check_seed(self.random_state),
            "theta": None if self.theta is None else float(self.theta),
            "merge": self.merge,
        }

    def _fit_thesis(self, seqs: list[np.ndarray], state: dict[str, Any], online: bool) -> None:
        """The thesis's procedure (``pooling="none"``): every chain merged on its own."""
        res = _primcore.fit_model(
            seqs,
            _covering_args(self.covering, state),
            **self._merging(),
            online=online,
        )
        if self.incremental == "exact":
            state["chains"] = dict(res.chains)
        state.update(
            {
                "theta": float(res.theta),
                "train_state_paths": [list(p) for p in res.paths],
                "new_type": list(res.new_type),
            }
        )
        _check_representable(res.model, state["scale"])
        self._restore(TrainingRecord.from_dict(state), res.model)
        self._score_training(seqs)

    def _fit_pooled(
        self, seqs: list[np.ndarray], labels: Optional[np.ndarray], state: dict[str, Any]
    ) -> None:
        """Type profiles (``pooling="type"``, see :mod:`primitives._pooled`)."""
        state = self._pooled_covering(seqs, labels, state)
        if labels is not None and self.structure == "behaviours":
            raise InvalidInputError(
                'structure="behaviours" learns without labels: a label names a whole sequence, '
                "a behaviour model finds the behaviours inside the sequences; fit(X) without y"
            )
        if labels is None and self._fit_behaviours(seqs, state):
            return
        if labels is not None:
            types, names = _pooled.label_types([str(v) for v in labels])
        else:
            types, names = self._discovered_types(seqs, state)
        segments, shapes, arcs = _primcore.cover_segments(seqs, _covering_args(self.covering, state))
        self._fit_segments(types, names, state, segments, shapes, arcs)
        _pooled.warn_lost(self._lost_types)

    def _fit_behaviours(self, seqs: list[np.ndarray], state: dict[str, Any]) -> bool:
        """Fits a behaviour model (:mod:`primitives._behaviours`) when ``structure`` asks
        for one or, under "auto", when the unlabelled sequences are recordings of recurring
        behaviours; False (nothing fitted) otherwise."""
        if self.structure == "actions":
            return False
        if self.structure == "auto":
            fine = _behaviours.gate_covering(state)
            segments, _, _ = _primcore.cover_segments(seqs, _covering_args(self.covering, fine))
            chosen, share, disorder = _behaviours.recurring(
                segments, _behaviours.lag_sums(seqs, segments), float(state["min_covar_abs"])
            )
            logger.info("behaviours: median revisit share %.3f, median disorder %.3f", share, disorder)
            if not chosen:
                return False
        segments, _, _ = _primcore.cover_segments(seqs, _covering_args(self.covering, state))
        trial = dict(state)
        model = _behaviours.fit(trial, segments, _behaviours.lag_sums(seqs, segments))
        if self.structure == "auto" and int(trial["behaviour_count"]) < 2:
            logger.info("one behaviour in all the recordings: nothing to segment, actions instead")
            return False
        _check_representable(model, trial["scale"])
        self._restore(TrainingRecord.from_dict(trial), model)
        return True

    def _pooled_covering(
        self, seqs: list[np.ndarray], labels: Optional[np.ndarray], state: dict[str, Any]
    ) -> dict[str, Any]:
        """The covering state of a pooled fit: the segment cap and the granularity."""
        if self.covering == "arclength":
            # a segment ends after alpha of arc length or twice the typical frames per
            # alpha, whichever comes first: dwelling and slow stretches get states too
            state["max_frames"] = _max_frames(state)
        state["granularity"] = 1.0
        if labels is not None and self._selects_granularity():
            state = self._select_granularity(seqs, [str(v) for v in labels], state)
        return state

    def fit_state_of(self, X: Any, y: Any = None, lengths: Any = None) -> FitState:
        """The :class:`~primitives.FitState` of sequences ``X`` (labels ``y``): what
        ``fit(X, y).fit_state()`` of a fresh learner of these parameters gives, without
        building the model where it need not be built (labelled sequences,
        ``pooling="type"``: the covering and segment statistics only). The map step of a
        scale-out job (:mod:`primitives.distributed`); this learner is not changed."""
        if y is None or self.pooling != "type":  # the types come from the model itself
            return type(self)(**self.get_params(deep=False)).fit(X, y, lengths).fit_state()
        work = view(self, dict(self.__dict__))
        seqs, labels, state = work._covering_state(X, y, lengths)
        state = work._pooled_covering(seqs, labels, state)
        segments, shapes, arcs = _primcore.cover_segments(seqs, _covering_args(self.covering, state))
        state.update({"segments": dict(segments), "shapes": dict(shapes), "arcs": [float(v) for v in arcs]})
        covering, stats = split_state(state)
        return FitState("PrimitiveLearner", plain_params(self), covering, stats)

    def _selects_granularity(self) -> bool:
        """Whether fit chooses the covering scale: ``granularity="auto"`` and the scale left
        to the data (alpha for arc-length covering, segment_frames for equal covering)."""
        given = self.alpha if self.covering == "arclength" else self.segment_frames
        return self.granularity == "auto" and given is None

    def _candidate_state(
        self, seqs: list[np.ndarray], state: dict[str, Any], factor: float
    ) -> dict[str, Any]:
        """The fit state with the covering scale (alpha, or segment_frames) times ``factor``
        and every parameter derived from it derived again."""
        st = dict(state)
        noise = self._check_params(state["n_features"])
        scale = state["scale"]
        if self.covering == "arclength":
            dfl = _primcore.derive_defaults(
                seqs,
                alpha=float(state["alpha"]) * factor,
                noise=None if noise is None else [v / scale for v in noise],
            )
            st.update(
                alpha=float(dfl["alpha"]),
                noise=[float(v) for v in dfl["noise"]],
                # a segment_frames the user passes stays (the cap and the shrink weight)
                segment_frames=int(self.segment_frames or dfl["segment_frames"]),
                arc_step=float(dfl["arc_step"]),
            )
            st["max_frames"] = _max_frames(st)
        else:
            st["segment_frames"] = max(2, int(round(int(state["segment_frames"]) * factor)))
        st["granularity"] = float(factor)
        return st

    def _select_granularity(
        self, seqs: list[np.ndarray], labels: list[str], state: dict[str, Any]
    ) -> dict[str, Any]:
        """Chooses the covering scale (the derived one, half or a quarter of it) by the
        recognition of held-out training sequences: stratified folds (at most
        GRANULARITY_FOLDS) of a canonical sample of at most GRANULARITY_SAMPLE sequences per
        label, each fold recognised by the model fitted on the others; labels with one
        sequence stay in training in every fold. A finer scale replaces a coarser
        one only when it recognises significantly more sequences (McNemar's exact test on the
        sequences the two recognise differently, one-sided 5 %), so that more data does not
        buy more states unless recognition needs them."""
        counts = {v: labels.count(v) for v in set(labels)}
        k = min(GRANULARITY_FOLDS, max(counts.values()))
        if len(counts) < 2 or k < 2:
            return state
        folds = _pooled.canonical_folds(seqs, labels, k, cap=GRANULARITY_SAMPLE)
        for lab, c in counts.items():
            if c < 2:  # never held out
                folds[[i for i, v in enumerate(labels) if v == lab]] = -1
        best: Optional[tuple[np.ndarray, float, dict[str, Any]]] = None
        held_out = folds >= 0
        for factor in GRANULARITY_FACTORS:
            if best is not None and not _can_win(int((held_out & ~best[0]).sum())):
                break  # too few held-out errors left for a finer scale to pass the test
            st = self._candidate_state(seqs, state, factor)
            segments, shapes, arcs = _primcore.cover_segments(seqs, _covering_args(self.covering, st))
            correct = np.zeros(len(seqs), dtype=bool)
            seen = np.zeros(len(seqs), dtype=bool)
            hopeless = False
            for f in range(k):
                tr = [i for i in range(len(seqs)) if folds[i] != f and folds[i] != -2]
                te = [i for i in range(len(seqs)) if folds[i] == f]
                if not te:
                    continue
                if best is not None:
                    # the best this scale can still do: every remaining error of the best one
                    # recognised, nothing more lost (the test's statistic grows with that)
                    left = int((held_out & ~seen & ~best[0]).sum())
                    wins = int((seen & correct & ~best[0]).sum())
                    losses = int((seen & ~correct & best[0]).sum())
                    if not _significant(wins + left - losses, wins + left + losses):
                        hopeless = True
                        break
                seen[te] = True
                trial = clone(self)
                trial.granularity = "derived"
                lab_tr = [labels[i] for i in tr]
                types, names = _pooled.label_types(lab_tr)
                trial._fit_segments(
                    types,
                    names,
                    dict(st, train_labels=lab_tr, train_starts=[_start_of(seqs[i]) for i in tr]),
                    _pooled.take_segments(segments, tr),
                    _pooled.take_segments(shapes, tr),
                    _pooled.take_arcs(segments, arcs, tr),
                )
                pred = trial._predict_scaled([seqs[i] for i in te])
                for p_, i in zip(pred, te):
                    correct[i] = p_ == labels[i]
            if hopeless:
                logger.info("granularity %g: cannot recognise significantly more; stopped", factor)
                continue
            logger.info("granularity %g: %d held-out sequences recognised", factor, int(correct.sum()))
            if best is None:
                best = (correct, factor, st)
                continue
            gain = int(correct.sum()) - int(best[0].sum())
            discordant = int((correct != best[0]).sum())
            if _significant(gain, discordant):
                best = (correct, factor, st)
        assert best is not None
        return best[2]

    def _fit_segments(
        self,
        types: list[int],
        names: list[str],
        state: dict[str, Any],
        segments: dict[str, Any],
        shapes: dict[str, Any],
        arcs: list[float],
    ) -> None:
        """The pooled fit of covered sequences of given types. Everything it keeps, the
        training scores of the "unknown" thresholds included, comes from the segment
        statistics, so partial_fit (without the frames) gives what fit gives."""
        res = _pooled.run(self, segments, shapes, arcs, types, state)
        _check_representable(res.model, state["scale"])
        _pooled.store(state, res, segments, shapes, arcs, types, names)
        state["new_type"] = [True] * len(types)
        self._restore(TrainingRecord.from_dict(state), res.model, res.recognition)

    def _discovered_types(self, seqs: list[np.ndarray], state: dict[str, Any]) -> tuple[list[int], list[str]]:
        """Types without labels: the action classes of the thesis's procedure (every
        demonstration merged on its own with its covering, online paths, grouped by
        Alg. 5.4.1), in class order. Its chains are kept, so that partial_fit finds the same
        types for all the data as fit would (the exact refit of primcore::fit::refit_with)."""
        res = _primcore.fit_model(
            seqs,
            _thesis_cover(self.covering, state),
            **self._merging(),
            online=True,
        )
        return self._thesis_classes(state, res)

    def _thesis_classes(self, state: dict[str, Any], res: Any) -> tuple[list[int], list[str]]:
        """The classes of a thesis fit result as types, on a scratch estimator (this one is
        left as it is); its chains are kept in ``state``."""
        state["thesis_chains"] = dict(res.chains)
        thesis = {k: v for k, v in state.items() if k not in _pooled.POOLED_KEYS}
        thesis.update(
            chains=dict(res.chains),
            theta=float(res.theta),
            train_state_paths=[list(p) for p in res.paths],
            new_type=list(res.new_type),
        )
        reading = thesis_reading(
            TrainingRecord.from_dict(thesis), self.primitives, self.grouping, self.probabilities
        )
        return _pooled.class_types(reading)

    def _score_training(self, seqs: list[np.ndarray]) -> None:
        """Per-frame scores of the training sequences under the grammar-constrained decoder
        (for the likelihood thresholds of the "unknown" decision)."""
        scores = self._decode_valid(seqs)
        per_frame = [lp / len(s) for (_, lp, _), s in zip(scores, seqs)]
        self.fit_state_ = self.fit_state_.replace(train_scores=per_frame)
        self._set_thresholds()

    @learns
    def partial_fit(self, X: Any, y: Any = None, lengths: Any = None) -> PrimitiveLearner:
        """Adds sequences to the model without the earlier data (Sec. 5.6.3), then derives
        primitives, classes and grammar again. The first call on an unfitted estimator fits.

        Pooled models (``pooling="type"``, default) keep every training sequence's segment
        statistics (frame count, mean and scatter of each covering segment, never the frames)
        and rebuild the model from all of them, so the result is the model ``fit`` gives on
        all the data so far, in any order and chunking, with the covering of the first call:
        everything the covering derives from the data is fixed by the first call's data and
        then kept (``alpha``, ``noise`` and ``segment_frames`` left at None, the granularity
        chosen by ``granularity="auto"``, the smoothing window and the arc step); the data
        scale is that of all the sequences so far, as in one fit (the statistics move to a
        new scale exactly: it is a power of two). Pass ``alpha``, ``noise`` and
        ``segment_frames`` for a model that is bit for bit the one fit of all the data gives
        whatever came first, provided the first call's data gives the smoothing window (5
        frames for a median length of 50 or more, fewer for shorter sequences) of all the
        data. Without labels the types come
        from the thesis's model of all the data, rebuilt exactly from its stored chains.

        With labels a call only adds the statistics: the model is built at its first use
        after the call (any fitted attribute, ``predict``, a stream, ``save``, pickling), once,
        whoever asks (:mod:`primitives._deferred`). Consecutive calls therefore cost their
        coverings and one build; a use after every call pays a build of all the data each
        time. Until then only ``n_features_in_`` and ``scale_`` are stored; a build the data
        make impossible raises at that use and puts back the model before those calls.

        ``pooling="none"`` models: with ``incremental="exact"`` (default) the model is exactly
        the one ``fit`` with ``detection="online"`` gives on all the data so far, in any order
        and chunking (each sequence's covering chain is kept); with ``"greedy"`` the new chains
        are merged into the current model. The same first-call rules apply (``theta=None`` is
        derived again from all chains in exact mode); exact whenever ``alpha / 2`` exceeds the
        marker jitter and the first chunk's median sequence length gives the same smoothing
        window."""
        if not self._has_model():
            return self._fit(X, y, lengths, online=True)
        self._check_params(self._model_dim)
        seqs = self._inputs(X, lengths)
        labels = as_labels(y, len(seqs))
        deferred = _deferred.pending(self)  # only labelled pooled models defer their build
        labelled = deferred is not None or self.fit_state_.train_labels is not None
        if (labels is None) == labelled:
            raise InvalidInputError(
                "y: give labels to every partial_fit call or to none (the model was fitted "
                + ("with" if labelled else "without")
                + " labels)"
            )
        for i, s in enumerate(seqs):
            if len(s) < 2:
                raise InvalidInputError(f"sequence {i}: has {len(s)} frame(s); at least 2 are needed")
        if deferred is not None:  # the statistics of the calls since the last build
            self._partial_fit_pooled(seqs, labels, dict(deferred.state))
            return self
        st = self.fit_state_
        state = st.to_dict()
        if st.is_behaviours:
            self._partial_fit_behaviours(seqs, state)
            return self
        if st.is_pooled:
            self._partial_fit_pooled(seqs, labels, state)
            return self
        cover = _covering_args(self.covering, state)
        seed = check_seed(self.random_state)
        if self.incremental == "exact" and st.chains is not None:
            res = _primcore.refit_model(
                chain_args(st.chains),
                seqs,
                cover,
                **self._merging(),
            )
            model = res.model
            state["chains"] = dict(res.chains)
            state["theta"] = float(res.theta)
            state["train_state_paths"] = [list(p) for p in res.paths]
            state["new_type"] = list(res.new_type)
        else:
            if self.incremental == "exact":
                logger.warning(
                    "partial_fit: this model keeps no covering chains (fitted with "
                    'incremental="greedy" or loaded from an older file); merging greedily'
                )
            state.pop("chains", None)
            model, renumber, paths, new_type, _ = self.model_.partial_fit(
                seqs, cover, n_augment=int(self.n_augment), seed=seed, theta=self.theta_
            )
            state["train_state_paths"] = [[renumber[s] for s in p] for p in st.train_state_paths] + [
                list(p) for p in paths
            ]
            state["new_type"] = list(st.new_type) + list(new_type)
        if labels is not None and st.train_labels is not None:
            state["train_labels"] = list(st.train_labels) + [str(v) for v in labels]
        if st.train_starts is not None:
            state["train_starts"] = list(st.train_starts) + [_start_of(x) for x in seqs]
        _add_floors(state, seqs)
        state["max_train_frames"] = max([int(st.max_train_frames or 0)] + [len(x) for x in seqs])
        # The per-frame scores of earlier sequences were taken on the model of their time
        # (their frames are gone); they only set the "unknown" likelihood thresholds.
        old_scores = list(state.pop("train_scores", []))
        _check_representable(model, self.scale_)
        self._restore(TrainingRecord.from_dict(state), model)
        new = self._decode_valid(seqs)
        scores = old_scores + [lp / len(s) for (_, lp, _), s in zip(new, seqs)]
        self.fit_state_ = self.fit_state_.replace(train_scores=scores)
        self._set_thresholds()
        return self

    def _partial_fit_behaviours(self, seqs: list[np.ndarray], state: dict[str, Any]) -> None:
        """Behaviour models: the new sequences covered as the first ones were, their segment
        statistics and lag sums added to the stored ones, and the behaviours grouped again
        from all of them: the model one fit of all the data gives with the covering and the
        data scale of the first call (whatever the order and chunking of the later ones)."""
        segments, _, _ = _primcore.cover_segments(seqs, _covering_args(self.covering, state))
        sums = _behaviours.lag_sums(seqs, segments)
        state["train_starts"] = list(state["train_starts"]) + [_start_of(x) for x in seqs]
        _add_floors(state, seqs)
        state["max_train_frames"] = max([int(state["max_train_frames"])] + [len(x) for x in seqs])
        model = _behaviours.fit(
            state, _pooled.concat_segments(state["segments"], segments), list(state["lag_sums"]) + sums
        )
        _check_representable(model, state["scale"])
        self._restore(TrainingRecord.from_dict(state), model)

    def _partial_fit_pooled(
        self, seqs: list[np.ndarray], labels: Optional[np.ndarray], state: dict[str, Any]
    ) -> None:
        """Pooled models: the new sequences covered as the first ones were, their segment
        statistics added to the stored ones, and the model built again from all of them (the
        same call ``fit`` makes, so the result is the model one fit of all the data gives with
        the covering scale of the first call). Types: the labels; without labels, the classes
        of the thesis's model of all the data, refitted exactly from its stored chains."""
        segments, shapes, arcs = _primcore.cover_segments(seqs, _covering_args(self.covering, state))
        state["segments"] = _pooled.concat_segments(state["segments"], segments)
        state["shapes"] = _pooled.concat_segments(state["shapes"], shapes)
        state["arcs"] = list(state["arcs"]) + list(arcs)
        state["train_starts"] = list(state["train_starts"]) + [_start_of(x) for x in seqs]
        _add_floors(state, seqs)
        state["max_train_frames"] = max([int(state["max_train_frames"])] + [len(x) for x in seqs])
        if labels is not None:
            state["train_labels"] = list(state["train_labels"]) + [str(v) for v in labels]

        # the data scale of all sequences so far, as one fit derives it: when the new ones
        # change it, the statistics move to it (a power of two: exactly)
        c = float(state["scale"])
        seg = state["segments"]
        total = int(np.sum(seg["lens"]))
        scale = scale_of_segments(
            np.asarray(seg["n"], dtype=np.float64),
            np.asarray(seg["means"], dtype=np.float64).reshape(total, -1) * c,
            np.asarray(seg["scatter"], dtype=np.float64).reshape(total, -1) * (c * c),
        )
        if scale != c:
            covering, stats = split_state(state, canonical=False)
            state = join_state(covering, stats)
            seqs = [x * (c / scale) for x in seqs]
        if labels is not None:
            # built at the model's first use: consecutive calls then cost their coverings
            # and one build (primitives._deferred)
            _deferred.defer(self, state)
        else:  # the types need the new sequences' thesis chains, of their frames
            self._build(state, seqs)

    def _discovered_types_incremental(
        self, seqs: list[np.ndarray], state: dict[str, Any]
    ) -> tuple[list[int], list[str]]:
        """The types of all sequences so far without labels: the thesis's model refitted
        exactly from its stored chains and the new sequences (none when merging fit
        states), and its classes."""
        if "thesis_chains" not in state:
            raise InvalidInputError(
                "partial_fit without labels needs the thesis chains this model file lacks; fit again"
            )
        res = _primcore.refit_model(
            chain_args(state["thesis_chains"]),
            seqs,
            _thesis_cover(self.covering, state),
            **self._merging(),
        )
        return self._thesis_classes(state, res)

    def _set_thresholds(self) -> None:
        st = self.fit_state_
        if st.is_pooled:
            self.score_threshold_ = _pooled.thresholds(self)
            # per-frame start and transition log-probability of each class's training
            # demonstrations: what separates a stream event's joint score from its emissions
            types = np.asarray(st.types, dtype=int)
            trans = np.asarray(st.trans_scores, dtype=float)
            self._trans_per_frame = {
                c.index: float(np.mean(trans[types == c.index])) if (types == c.index).any() else 0.0
                for c in self.action_classes_
            }
            return
        per_frame = np.asarray(st.train_scores, dtype=float)
        cls = np.asarray([self._path_class.get(p, -1) for p in self.paths_], dtype=int)
        ok = np.isfinite(per_frame) & (cls >= 0)
        resid = []
        for c in set(cls[ok].tolist()):
            v = per_frame[ok & (cls == c)]
            resid.extend((v - v.mean()).tolist())
        spread = float(np.std(resid)) if resid else 0.0
        margin = max(3.0 * spread, 2.0 * st.n_features)
        thr = {}
        for c in range(len(self.action_classes_)):
            v = per_frame[ok & (cls == c)]
            thr[c] = float(v.min() - margin) if v.size else -math.inf
        self.score_threshold_ = thr

    def _restore(self, state: TrainingRecord, model: Any, recognition: Any = None) -> None:
        """Sets every fitted attribute from the training record and the Rust model (and the
        model recognition decodes with, where ``model`` shares states between types: see
        ``primcore::pool::Recognition``)."""
        if (recognition is None) != (state.recognition_of is None):
            # only a damaged file or pickle gets here: fit itself always brings both or neither
            raise ModelFormatError("the fit state and the models disagree on a recognition model")
        self.fit_state_ = state
        self.model_ = model
        self._recognition = recognition
        self._shared_of = None if recognition is None else np.asarray(state.recognition_of, dtype=np.int64)
        self._model_dim = int(state.n_features)
        self.n_features_in_ = int(state.n_features if state.input_features is None else state.input_features)
        self._velocity = state.velocity
        scale = float(state.scale)
        self.scale_ = scale
        self.alpha_ = state.alpha * scale
        self.noise_ = np.asarray(state.noise) * scale
        self.theta_ = state.theta
        self.n_states_ = model.n_states
        self.means_ = model.means() * scale
        # two factors: scale**2 alone overflows a Python float from 2**512 on, where the
        # covariances times the scale twice still fit (_check_representable)
        self.covars_ = model.covars() * scale * scale
        rows, cols, probs = model.transitions()
        self.transmat_ = scipy.sparse.csr_matrix(
            (probs, (rows, cols)), shape=(self.n_states_, self.n_states_)
        )
        self.startprob_ = model.startprob()
        self.state_labels_ = [tuple(v) for v in model.labels()]
        if state.train_starts is not None:  # exactly rounded, so the same in any order
            starts = np.asarray(state.train_starts, dtype=float).reshape(-1, self._model_dim)
            self._start_mean = np.array([math.fsum(c) / len(c) for c in starts.T])
        else:  # files of the first format release
            self._start_mean = np.asarray(state.start_mean, dtype=float)
        self.structure_ = "behaviours" if state.is_behaviours else "actions"
        if self.structure_ == "behaviours":
            reading = _behaviours.reading(state, self.grouping, self.probabilities)
        elif state.is_pooled:
            reading = _pooled.reading(state, self.primitives, self.probabilities)
        else:
            reading = thesis_reading(state, self.primitives, self.grouping, self.probabilities)
        self._install(reading)
        if state.is_pooled:
            self._decoder_logs = _pooled.TransitionLogs(self._decoder_model)
            self.types_ = np.asarray(state.types, dtype=np.int64)
        else:
            self.types_ = np.asarray([self._path_class.get(p, -1) for p in self.paths_], dtype=np.int64)
        if recognition is None:
            self._decoder_paths = self._valid_states
        elif reading.decoder_paths is None:
            raise ModelFormatError("a recognition model without its training paths")
        else:
            self._decoder_paths = reading.decoder_paths
        # each state's place in the primitives, for the core's tokeniser (primcore::tokens)
        self._places = [self._state_prim.get(s, (_NO_PRIMITIVE, 0)) for s in range(self.n_states_)]
        self._decoder_places = (
            self._places if self._shared_of is None else [self._places[s] for s in self._shared_of.tolist()]
        )
        # compiled once: decoding then has no per-call setup
        prior = None
        if self.path_prior == "grammar":
            prior = [self.grammar_.logprob(p) for p in self._valid_prims]
        self._prior = prior
        self._decoder = self._decoder_model.path_decoder(self._decoder_paths, prior)
        # the approximate method's decoder (see _shared_decoding); compiled here, not on first
        # use, so that readers never write to the installed model (primitives._snapshot)
        self._shared: Optional[tuple[Any, Any]] = None
        if recognition is not None:
            self._shared = (model.path_decoder(self._valid_states, prior), _pooled.TransitionLogs(model))
        if state.train_scores is not None and not state.is_behaviours:
            self._set_thresholds()

    @property
    def _decoder_model(self) -> Any:
        """The model the grammar-constrained decoder and the stream decode with: the types'
        own states where ``model_`` shares them, else ``model_``."""
        return self.model_ if self._recognition is None else self._recognition

    def _shared_decoding(self) -> tuple[Any, Any]:
        """The grammar-constrained decoder over the states of ``model_`` itself, and its
        transition logs: what the approximate method labels its pieces with. Its pieces are
        parts of actions (the first squares of a longer push), which the shared states
        generalise over (Fig. 4.12) and a type's own states, estimated on whole actions, do
        not. The same as the exact decoder where nothing is shared."""
        if self._shared is None:
            return self._decoder, getattr(self, "_decoder_logs", None)
        return self._shared

    def _model_states(self, states: np.ndarray) -> np.ndarray:
        """A state path of the decoder as states of ``model_``."""
        if self._shared_of is None or len(states) == 0:
            return states
        return self._shared_of[np.asarray(states, dtype=np.int64)]

    def _is_behaviours(self) -> bool:
        """Whether this fitted model is a behaviour model (:mod:`primitives._behaviours`):
        every path of it is valid, so it decodes without path constraints."""
        record = getattr(self, "fit_state_", None)
        return record is not None and record.is_behaviours

    def _install(self, reading: Reading) -> None:
        """Sets the attributes of how this model reads paths (primitives._reading)."""
        self._extraction = reading.extraction
        self._names = reading.names
        self._state_prim = reading.state_prim
        self.primitives_ = reading.primitives
        self.shared_primitives_ = reading.shared
        self.paths_ = reading.paths
        self.action_classes_ = reading.classes
        self._path_class = reading.path_class
        self._valid_states = reading.valid_states
        self._valid_class = reading.valid_class
        self._valid_prims = reading.valid_prims
        self._lost_types = reading.lost_types
        self.classes_ = reading.labels
        self.graph_ = reading.graph
        self.grammar_: Grammar = reading.grammar

    # ------------------------------------------------------------------ helpers
    def _has_model(self) -> bool:
        """Whether this learner holds a model, built or deferred (without building it)."""
        return "model_" in self.__dict__ or _deferred.pending(self) is not None

    def __getattr__(self, name: str) -> Any:
        # reached only for attributes the dictionary lacks: those of a model whose build
        # partial_fit deferred are built here, at their first use (primitives._deferred)
        if not name.startswith("__") and _deferred.complete(self) and name in self.__dict__:
            return self.__dict__[name]
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def _check_fitted(self) -> None:
        if not self._has_model():
            raise NotFittedError(f"this {type(self).__name__} is not fitted yet; call fit(X) first")

    def _inputs(self, X: Any, lengths: Any = None) -> list[np.ndarray]:
        self._check_fitted()
        seqs = as_sequences(X, lengths, min_frames=1, nan_policy=self.nan_policy)
        for i, s in enumerate(seqs):
            if s.shape[1] != self.n_features_in_:
                raise InvalidInputError(
                    f"sequence {i}: has dimension {s.shape[1]} but the model was fitted on {self.n_features_in_}"
                )
        if self._velocity is not None:
            v = self._velocity
            seqs = [_features.with_velocity(x, int(v["window"]), v["scale"]) for x in seqs]
        return [x / self.scale_ for x in seqs]

    def _batches(self, seqs: list[np.ndarray], size: int = 256) -> Any:
        chunks = [seqs[i : i + size] for i in range(0, len(seqs), size)]
        if self.verbose and len(chunks) > 1:
            from tqdm.auto import tqdm

            return tqdm(chunks, desc="decoding", unit="batch")
        return chunks

    def _beam(self) -> float:
        return float("inf") if self.beam is None else float(self.beam)

    def _workers(self, n: int) -> int:
        """Worker processes for a call on ``n`` sequences (1: this process, as with the
        default ``n_jobs=None``)."""
        return 1 if self.n_jobs is None else min(_parallel.workers(self.n_jobs), n)

    def single_process(self) -> PrimitiveLearner:
        """This fitted model as it is shipped to a worker process (of ``n_jobs``, of
        :mod:`primitives.distributed`, or of a job scheduler of your own): it recognises in
        the process it runs in (``n_jobs=None``) and draws no progress bars. It shares this
        model's fitted state (nothing is copied); this learner is unchanged."""
        self._check_fitted()
        return view(self, dict(self.__dict__, n_jobs=None, verbose=False))

    def _decode_valid(self, seqs: list[np.ndarray]) -> list[tuple[int, float, np.ndarray]]:
        out: list[tuple[int, float, np.ndarray]] = []
        for chunk in self._batches(seqs):
            out.extend(self._decoder.decode(chunk, self._beam()))
        return out

    def _decode_free(self, seqs: list[np.ndarray]) -> list[tuple[float, np.ndarray]]:
        out: list[tuple[float, np.ndarray]] = []
        for chunk in self._batches(seqs):
            out.extend(self.model_.decode(chunk))
        return out

    def _tokens(self, states: np.ndarray) -> list[tuple[str, int, int]]:
        """Primitive tokens with frame ranges of a per-frame state path. A new token starts
        when the primitive changes or the path re-enters a primitive other than at its next
        state."""
        if self._extraction.method == "lcs":
            return self._tokens_lcs(states)
        return [
            (self._names[k] if k >= 0 else f"s{first}", a, b)
            for k, a, b, first in _primcore.tokenise(
                np.ascontiguousarray(states, dtype=np.int64), self._places
            )
        ]

    def _tokens_lcs(self, states: np.ndarray) -> list[tuple[str, int, int]]:
        """:meth:`_tokens` for overlapping primitives: the runs of the path read by the
        longest primitive that matches (``_extraction.Extraction.read``)."""
        seq = states.tolist()
        runs: list[int] = []
        starts: list[int] = []
        for f, s in enumerate(seq):
            if not runs or runs[-1] != s:
                runs.append(int(s))
                starts.append(f)
        starts.append(len(seq))
        toks: list[tuple[str, int, int]] = []
        i = 0
        for k, n in self._extraction.read(runs):
            name = self._names[k] if k >= 0 else f"s{runs[i]}"
            toks.append((name, starts[i], starts[i + n]))
            i += n
        return toks

    def _check_method(self, method: str) -> None:
        if method == "approximate" and self._is_behaviours():
            raise InvalidInputError(
                'method="approximate" splits a sequence into single actions; a behaviour model '
                '(structure="behaviours") already decodes every sequence into behaviour runs: '
                'use method="exact"'
            )
        check_choice("method", method, _METHODS)

    def _class_label(self, c: Optional[int]) -> str:
        return UNKNOWN if c is None else self.action_classes_[c].label

    # ------------------------------------------------------------------ public API
    @reads
    def decode(self, x: Any, lengths: Any = None) -> tuple[float, np.ndarray]:
        """Unconstrained Viterbi on the merged HMM: ``(ln P(x, path), state id per frame)``.

        With ``lengths`` (as in hmmlearn), ``x`` is ``(sum T_i, d)`` holding several
        sequences: they are decoded in parallel (the GIL released) and the result is the sum
        of their log-probabilities and their concatenated state paths. Any length works: long
        sequences are decoded in checkpointed segments, never with T x N tables. The ``beam``
        parameter prunes this decoder too (only the states within ``beam`` nats of the best
        are kept, and only their successors' densities evaluated)."""
        seqs = self._inputs([x]) if lengths is None else self._inputs(x, lengths)
        out = self.model_.decode(seqs, self._beam())
        # densities of the scaled data -> densities in the data's units
        lp = sum(float(v) for v, _ in out) - sum(s.size for s in seqs) * np.log(self.scale_)
        states = out[0][1] if len(out) == 1 else np.concatenate([p for _, p in out])
        return lp, states

    @reads
    def transform(self, X: Any, lengths: Any = None, *, strict: bool = False) -> list[tuple[str, ...]]:
        """The primitive path of every sequence: the most probable valid path (default) or,
        with ``strict=True``, the primitives of the unconstrained Viterbi path."""
        seqs = self._inputs(X, lengths)
        k = self._workers(len(seqs))
        if k > 1:
            parts = _parallel.run(_paths_part, seqs, k, self.single_process(), strict, verbose=self.verbose)
            return [p for part in parts for p in part]
        return self._paths(seqs, strict)

    def _paths(self, seqs: list[np.ndarray], strict: bool) -> list[tuple[str, ...]]:
        """Primitive paths of sequences already in the model's (scaled) units."""
        if strict or self._is_behaviours():
            return [tuple(t[0] for t in self._tokens(st)) for _, st in self._decode_free(seqs)]
        return [self._valid_prims[w] if w >= 0 else () for w, _, _ in self._decode_valid(seqs)]

    @reads
    def predict(
        self, X: Any, lengths: Any = None, *, method: str = "exact", strict: bool = False
    ) -> np.ndarray:
        """Action label of every sequence (majority training label, or ``c1, c2, ...``
        without labels), ``"unknown"`` when it matches no class (see the module doc).

        ``method="approximate"`` (Sec. 5.5.1) splits a sequence into actions where its
        Gaussians stop matching the model and joins their labels: ``"pr-pd"``. A Gaussian
        matches a state when their symmetric KL is below twice the mean KL of adjacent
        training states (4 ``theta_``); each piece is then labelled by the grammar-constrained
        decoder, and pieces that one action explains about as well are joined (see
        ``_join_pieces``)."""
        self._check_method(method)
        seqs = self._inputs(X, lengths)
        k = self._workers(len(seqs))
        if k > 1:
            parts = _parallel.run(
                _predict_part, seqs, k, self.single_process(), method, strict, verbose=self.verbose
            )
            return np.concatenate(parts)
        return self._predict_scaled(seqs, method, strict)

    def _predict_scaled(
        self, seqs: list[np.ndarray], method: str = "exact", strict: bool = False
    ) -> np.ndarray:
        """:meth:`predict` of sequences already in the model's (scaled) units."""
        if method == "approximate":
            return np.asarray(
                ["-".join(p.name for p in pieces) or UNKNOWN for pieces in self._approximate(seqs, strict)],
                dtype=object,
            )
        out = []
        if strict or self._is_behaviours():
            for path in self._paths(seqs, strict=True):
                # a sentence of the grammar is a known path; otherwise the literal rules
                if path and self.grammar_.accepts(path) and path in self._path_class:
                    c: Optional[int] = self._path_class[path]
                else:
                    c = match_path(path, self.action_classes_, self._path_class, self.grouping)
                out.append(self._class_label(c))
            return np.asarray(out, dtype=object)
        for (w, lp, states), s in zip(self._decode_valid(seqs), seqs):
            out.append(self._valid_label(w, lp, len(s), states))
        return np.asarray(out, dtype=object)

    def _valid_label(
        self, w: int, lp: float, n_frames: int, states: Optional[np.ndarray] = None, logs: Any = None
    ) -> str:
        """Label of a grammar-constrained decoding result (path index, ln P, frames, and the
        decoder's state per frame when known, with the transition logs of the decoder's model
        when it is not the exact decoder), with the likelihood rule for ``"unknown"``."""
        if w < 0:
            return UNKNOWN
        c = self._valid_class[w]
        if self.fit_state_.is_pooled:
            if states is not None and len(states) == n_frames:
                score = _pooled.emission_score(logs or self._decoder_logs, lp, states)
            else:  # a stream event: its joint score less the class's typical transition terms
                score = lp / n_frames - self._trans_per_frame.get(c, 0.0)
        else:
            score = lp / n_frames
        return UNKNOWN if score < self.score_threshold_[c] else self.action_classes_[c].label

    # A Gaussian belongs to the current action while it is closer (symmetric KL) to a known
    # state than two adjacent states of one training sequence are, on average, to each
    # other: twice the mean adjacent KL, i.e. 4 theta under the rule of Sec. 5.6.5. (theta,
    # the merge criterion, is half the adjacent KL.)
    _approx_factor = 4.0

    def _shift_setup(self) -> tuple[list[int], np.ndarray]:
        cols = self._shift_columns(self._model_dim)
        return cols, self._start_mean[cols]

    def _approximate(self, seqs: list[np.ndarray], strict: bool) -> list[list[Segment]]:
        """Approximate recognition: the recognised actions of every sequence as segments
        named by their labels (``"unknown"`` for a piece that matches no class). Pieces that
        match no model state and span less than two ``alpha`` of arc length (rests, the
        jitter at the end) are dropped."""
        st = self.fit_state_
        cover_args = _covering_args(self.covering, st.to_dict())
        cols, origin = self._shift_setup()
        if st.is_pooled:
            # pooled states already hold the spread: the test sequence's Gaussians are not
            # widened, and a Gaussian matches a state at the level its training segments reach
            cover = dict(cover_args, noise=[0.0] * self._model_dim)
            pieces = self.model_.approximate(
                seqs, cover, theta=1.0, shift_cols=cols, origin=origin.tolist(), floors=st.state_floors
            )
        else:
            pieces = self.model_.approximate(
                seqs,
                cover_args,
                theta=self.theta_ * self._approx_factor,
                shift_cols=cols,
                origin=origin.tolist(),
            )
        out: list[list[Segment]] = []
        for x, ps in zip(seqs, pieces):
            segs: list[Segment] = []
            for a, b, states in ps:
                part = self._shifted(x, a, b, cols, origin)
                if not states:
                    length = (
                        np.linalg.norm(np.diff(part[:, cols], axis=0), axis=1).sum() if b - a > 1 else 0.0
                    )
                    if length >= 2 * st.alpha:
                        segs.append(Segment(UNKNOWN, a, b))
                    continue
                if strict:
                    tokens = [t[0] for t in self._tokens(np.asarray(states, dtype=np.int64))]
                    c = match_path(tuple(tokens), self.action_classes_, self._path_class, self.grouping)
                    segs.append(Segment(self._class_label(c), a, b))
                else:
                    segs.append(Segment(self._label_part(part), a, b))
            out.append(segs if strict else self._join_pieces(x, segs, cols, origin))
        return out

    @staticmethod
    def _shifted(x: np.ndarray, a: int, b: int, cols: list[int], origin: np.ndarray) -> np.ndarray:
        part = x[a:b].copy()
        part[:, cols] += origin - np.mean(part[:START_FRAMES, cols], axis=0)
        return part

    def _decode_part(self, part: np.ndarray) -> tuple[str, float]:
        """(label, ln P) of one piece under the grammar-constrained decoder."""
        decoder, logs = self._shared_decoding()
        w, lp, states = decoder.decode([part], self._beam())[0]
        return self._valid_label(w, lp, len(part), states, logs), lp

    def _label_part(self, part: np.ndarray) -> str:
        return self._decode_part(part)[0]

    def _join_pieces(
        self, x: np.ndarray, segs: list[Segment], cols: list[int], origin: np.ndarray
    ) -> list[Segment]:
        """Joins pieces where the KL walk split one action in two (a Gaussian of a variant
        the model has not seen, such as a placement at a new distance). Adjacent pieces are
        joined when the joined frames are recognised as an action and explain the data about
        as well as the two pieces apart: ln P(joined) >= ln P(first) + ln P(second) - c, where
        c = 2 ln(frames of the second piece) is a BIC-style price of the extra action (a new
        origin and a new class, four free parameters)."""
        out: list[tuple[Segment, float]] = []
        for seg in segs:
            label, lp = self._decode_part(self._shifted(x, seg.start, seg.stop, cols, origin))
            seg = Segment(label, seg.start, seg.stop)
            if out and label == UNKNOWN and out[-1][0].name == UNKNOWN:
                # consecutive unknown pieces are one unknown stretch
                out[-1] = (Segment(UNKNOWN, out[-1][0].start, seg.stop), out[-1][1] + lp)
                continue
            if out:
                prev, prev_lp = out[-1]
                joined, jlp = self._decode_part(self._shifted(x, prev.start, seg.stop, cols, origin))
                price = 2.0 * np.log(max(seg.stop - seg.start, 2))
                if joined != UNKNOWN and jlp >= prev_lp + lp - price:
                    out[-1] = (Segment(joined, prev.start, seg.stop), jlp)
                    continue
            out.append((seg, lp))
        return [s for s, _ in out]

    @reads
    def recognise(self, x: Any, *, strict: bool = False) -> list[Segment]:
        """The actions of one long sequence by the approximate method: segments named by
        their labels over frames ``start..stop``."""
        return self._approximate(self._inputs([x]), strict)[0]

    @reads
    def score(
        self, X: Any, y: Any, lengths: Any = None, *, method: str = "exact", strict: bool = False
    ) -> float:
        """Accuracy of :meth:`predict` against ``y``."""
        pred = self.predict(X, lengths, method=method, strict=strict)
        truth = as_labels(y, len(pred))
        return float(np.mean(pred == truth))

    @reads
    def segment(self, x: Any, method: str = "exact", *, strict: bool = False) -> list[Segment]:
        """Primitive segments (``Segment(name, start, stop)``, stop exclusive) of one sequence."""
        self._check_method(method)
        seqs = self._inputs([x])
        if method == "approximate":
            return self._segment_approximate(seqs[0], strict)
        if strict or self._is_behaviours():
            states = self._decode_free(seqs)[0][1]
        else:
            w, _, states = self._decode_valid(seqs)[0]
            if w < 0:
                return []
            states = self._model_states(states)
        return [Segment(n, a, b) for n, a, b in self._tokens(states)]

    def _segment_approximate(self, x: np.ndarray, strict: bool) -> list[Segment]:
        cols, origin = self._shift_setup()
        out: list[Segment] = []
        for action in self._approximate([x], strict)[0]:
            if action.name == UNKNOWN:
                out.append(action)
                continue
            part = x[action.start : action.stop].copy()
            part[:, cols] += origin - np.mean(part[:START_FRAMES, cols], axis=0)
            if strict:
                states = self.model_.decode([part])[0][1]
            else:
                w, _, states = self._shared_decoding()[0].decode([part], self._beam())[0]
                if w < 0:
                    out.append(Segment(UNKNOWN, action.start, action.stop))
                    continue
            out.extend(Segment(n, action.start + a, action.start + b) for n, a, b in self._tokens(states))
        return out

    @reads
    def stream(self, **options: Any) -> StreamRecognizer:
        """A :class:`pm.StreamRecognizer` for long or live recordings of several actions in a
        row (options: ``p_continue``, ``beam``, ``max_lag``; see its documentation)."""
        return StreamRecognizer(self, **options)

    @reads
    def stream_model(self) -> StreamModel:
        """The fitted model a stream decodes with, as it is now (:class:`StreamModel`): what
        :class:`StreamRecognizer` builds its decoder from. Streams keep it while this learner
        goes on learning."""
        self._check_fitted()
        if self._is_behaviours():
            raise InvalidInputError(
                "streams recognise actions one after another; a behaviour model "
                '(structure="behaviours") has no actions to recognise: cut a recording into its '
                "behaviour runs with segment(x)"
            )
        if self._extraction.method == "lcs":
            raise InvalidInputError(
                'streams name primitives state by state, which needs primitives="partition" '
                '(the default); this model was fitted with primitives="lcs"'
            )
        return StreamModel(
            decoder=self._decoder_model,
            paths=self._decoder_paths,
            prior=self._prior,
            places=self._decoder_places,
            primitive_names=list(self._names),
            n_features=int(self.n_features_in_),
            model_dim=int(self._model_dim),
            velocity=self._velocity,
            scale=float(self.scale_),
            max_train_frames=int(self.fit_state_.max_train_frames or 2500),
            beam=self.beam,
            # bound to the model installed now (self is a view of it: primitives._snapshot)
            label=self._valid_label,
        )

    # ------------------------------------------------------------------ fit states
    @reads
    def fit_state(self) -> Any:
        """This model's :class:`~primitives.FitState`: every training sequence's statistics
        (never its frames), the parameters and the covering; merge states of parts with
        ``FitState.merge`` / ``sum(states)`` and build the model of all of them with
        :meth:`from_state`. Pooled models (``pooling="type"``, the default) only."""

        self._check_fitted()
        if self._is_behaviours():
            raise InvalidInputError(
                "fit states are kept by the pooled action models; a behaviour model "
                '(structure="behaviours") grows with partial_fit instead'
            )
        if not self.fit_state_.is_pooled:
            raise InvalidInputError(
                'fit states are kept by pooled models (pooling="type", the default); a '
                'pooling="none" model merges its chains with partial_fit instead'
            )
        covering, seqs = split_state(self.fit_state_.to_dict())
        return FitState("PrimitiveLearner", plain_params(self), covering, seqs)

    @classmethod
    def from_state(cls, state: Any) -> PrimitiveLearner:
        """The fitted learner of a :class:`~primitives.FitState`: the model one ``fit`` of
        all its sequences gives when that fit covers them the same way (see the FitState
        docs); the training sequences in the state's canonical order."""

        if not isinstance(state, FitState) or state.estimator != "PrimitiveLearner":
            raise InvalidInputError(f"from_state: expected the FitState of a PrimitiveLearner, got {state!r}")
        learner = cls(**state.params)
        learner._build(join_state(state.covering_state, state.sequences))
        return learner

    def _build(self, state: dict[str, Any], new_seqs: Optional[list[np.ndarray]] = None) -> None:
        """The pooled model of the stored statistics in ``state`` (what partial_fit and
        from_state end with). Types: the labels; without labels, the classes of the thesis's
        model refitted from the stored chains and ``new_seqs`` (the sequences whose
        statistics were just added, whose chains are not stored yet)."""
        if state["train_labels"] is not None:
            types, names = _pooled.label_types(list(state["train_labels"]))
        else:
            types, names = self._discovered_types_incremental(list(new_seqs or []), state)
        self._fit_segments(types, names, state, state["segments"], state["shapes"], state["arcs"])
        _pooled.warn_lost(self._lost_types)

    # ------------------------------------------------------------------ persistence
    @reads
    def to_parts(self) -> ModelParts:
        """This fitted model as plain parts (:class:`~primitives.fit_state.ModelParts`): its
        parameters, its fit state and its core models, what model files store;
        :meth:`from_parts` rebuilds it."""
        self._check_fitted()
        return ModelParts(
            params=self.get_params(deep=False),
            fit_state=self.fit_state_,
            model=self.model_,
            recognition=self._recognition,
        )

    @classmethod
    def from_parts(cls, parts: ModelParts) -> PrimitiveLearner:
        """The fitted learner of ``parts`` (:meth:`to_parts`). The parameters are checked
        against the model's dimension; the fit state is trusted (a model file's is
        validated by :mod:`primitives.persistence` first)."""
        record = parts.fit_state
        if not isinstance(record, TrainingRecord):  # a fit-state dict (TrainingRecord.to_dict)
            record = TrainingRecord.from_dict(dict(record))
        learner = cls(**parts.params)
        learner._check_params(parts.model.dim)
        learner._restore(record, parts.model, parts.recognition)
        return learner

    @reads
    def save(self, path: Any) -> None:
        """Writes the fitted model to ``path`` (atomic; see :mod:`primitives.persistence`)."""
        persistence.save(self, path)

    # ------------------------------------------------------------------ pickling
    def __getstate__(self) -> dict:
        # the parameters (every plain attribute), and a fitted model as its parts
        # (to_parts): what from_parts rebuilds every fitted and derived attribute from
        state = {k: v for k, v in self.__dict__.items() if not k.startswith("_") and not k.endswith("_")}
        if hasattr(self, "model_"):
            parts = self.to_parts()
            state["__parts__"] = {
                "fit_state": parts.fit_state,
                "model": parts.model.to_parts(),
                "recognition": None if parts.recognition is None else parts.recognition.to_parts(),
            }
        return state

    def __setstate__(self, state: dict) -> None:
        state = dict(state)
        stored = state.pop("__parts__", None)
        if stored is None:  # pickles of earlier releases: the fit state and the models apart
            record = state.pop("fit_state_", None)
            if isinstance(record, dict):
                record = TrainingRecord.from_dict(record)
            parts, own = state.pop("__model_parts__", None), state.pop("__recognition_parts__", None)
        else:
            record, parts, own = stored["fit_state"], stored["model"], stored["recognition"]
        if "_shift_cols" in state:  # pickles of releases before shift_columns was a parameter
            state.setdefault("shift_columns", state.pop("_shift_cols"))
        self.__dict__.update(state)
        if parts is None or record is None:
            return
        if record.is_behaviours:  # a looping model: built again from its groups
            model = _behaviours.build(record.to_dict())
        else:
            model = _primcore.HmmModel.from_parts(**parts)
        recognition = None if own is None else _primcore.HmmModel.from_parts(**own)
        fitted = type(self).from_parts(ModelParts(self.get_params(deep=False), record, model, recognition))
        self.__dict__.update(fitted.__dict__)
