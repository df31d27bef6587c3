"""Behaviour models: long recordings in which behaviours follow and repeat.

The thesis's model is made for recordings of one action each: every recording is a left-right
chain, and its primitives are the parts its path shares with others. A long recording of an
exercise routine (walk, stand, walk, run, ...) is not one action: a behaviour repeated inside
it must return to the same states (a loop), and two recordings share behaviours in any order.
Without labels, ``fit`` measures which kind of data it has and, for recordings of recurring
behaviours, builds this model instead (``PrimitiveLearner(structure=...)``):

* every covering segment of every recording is grouped with the segments its frames look
  like, wherever they occur (BIC clustering with the frames' effective sample size,
  :mod:`primcore::behaviours`), and the groups are merged on, in the BIC's order, down to
  the number that explains held-out recordings best (two halves of the recordings, each
  scored under the other's groups): with many frames the BIC keeps apart what only one
  session shows (a posture, a sensor offset), the other recordings do not bear it out; a
  group is one state and one primitive (a behaviour);
* transitions and starts are counted along the recordings, so the model loops;
* ``segment``, ``transform``, ``decode`` and ``predict`` decode without path constraints
  (every path of the model is valid) and cut the path into behaviour runs.

The criterion (``structure="auto"``, the default), on groups of a sample of the recordings:
either the share of a recording's frames that return to a group it showed earlier (a run of
segments of one group that is not that group's first run in the recording) or its disorder
(over the groups it shares with the recording most like it, in the order each shows them
first, 1 - LCS / common: routines show the same behaviours in other orders), its median
over the recordings at least ``REVISIT_SHARE`` or ``DISORDER``; and two behaviours or more
in the model (one would leave nothing to segment). Measured with the defaults: recordings of
single actions return little and keep one order (revisit share at most 0.15, median
disorder 0 on chess, two curves, junction paths, LASA, the clean and realistic tabletop
hand and object tracks, and the train and test splits of GunPoint, PickupGestureWiimoteZ,
JapaneseVowels, ArrowHead and ItalyPowerDemand); routines made of BasicMotions recordings
give 0.33-0.41 and 0.25-0.45 (activities repeating), 0.06 and 0.45 (six routines of each
activity once, in random orders), BasicMotions' own recordings 0.68 and 0.25-0.33 (cyclic
motions), the OSULeaf outlines 0.27 and 0.29-0.33. The groups come from a canonical sample of the recordings (at most ``GROUP_SEGMENTS``
segments, fewer in high dimension, since grouping costs O(S^2 d^3); the other recordings'
segments join the group that explains them best), for the decision on a covering finer than
the model's (:func:`gate_covering`).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from . import _extraction, _primcore
from ._pooled import segment_args
from ._reading import Reading, grouped_reading
from .errors import InvalidInputError, ModelFormatError
from .fit_state import permute_entries, permute_rows
from .record import TrainingRecord

if TYPE_CHECKING:
    pass

# the median share of frames returning to a behaviour seen earlier in the same recording
# from which recordings are modelled as recurring behaviours (module doc)
REVISIT_SHARE = 0.25
# the median disorder (primcore::behaviours::disorders) from which recordings are modelled as
# behaviours that follow in varying orders
DISORDER = 0.25
# the most segments grouped exactly (the decision's and the model's; the other recordings'
# segments join the groups found), and the budget of S^2 d^3 that bounds them in high
# dimension
GROUP_SEGMENTS = 1000
GROUP_BUDGET = 5e8
STRUCTURES = ("auto", "actions", "behaviours")
# the number of behaviours of the model by held-out likelihood across recordings
# (primcore::behaviours::group); the decision uses the BIC groups as they are
HELD_OUT = True


def lag_sums(seqs: list[np.ndarray], segments: dict[str, Any]) -> list[list[float]]:
    """Per sequence the lag-1 sums about its segment means (primcore::behaviours::lag_one)."""
    n = np.asarray(segments["n"], dtype=float)
    offs = np.r_[0, np.cumsum(segments["lens"])]
    counts = [[int(v) for v in n[offs[i] : offs[i + 1]]] for i in range(len(seqs))]
    return [[float(a), float(b)] for a, b in _primcore.lag_one_sums(seqs, counts)]


def effective_fraction(sums: list[list[float]]) -> float:
    """The share of independent frames, ``(1 - rho) / (1 + rho)`` with ``rho`` the pooled
    lag-1 autocorrelation clipped to [0, 0.999]; exactly rounded sums, so the same in any
    order of the sequences."""
    num = math.fsum(s[0] for s in sums)
    den = math.fsum(s[1] for s in sums)
    if not (den > 0 and math.isfinite(num)):
        return 1.0
    rho = min(max(num / den, 0.0), 0.999)
    return (1.0 - rho) / (1.0 + rho)


def _canonical_order(segments: dict[str, Any]) -> list[int]:
    """The sequences ordered by their statistics (a function of the data, not of its order)."""
    d = int(segments["d"])
    offs = np.r_[0, np.cumsum(segments["lens"])]
    means = np.asarray(segments["means"], dtype=float).reshape(-1, d)
    n = np.asarray(segments["n"], dtype=float)
    keys = [
        (
            int(offs[i + 1] - offs[i]),
            n[offs[i] : offs[i + 1]].tobytes(),
            means[offs[i] : offs[i + 1]].tobytes(),
        )
        for i in range(len(offs) - 1)
    ]
    return sorted(range(len(keys)), key=lambda i: keys[i])


# keys of a behaviour state with one entry per training sequence, in training order
_PER_SEQUENCE = (
    "lag_sums",
    "behaviour_labels",
    "train_state_paths",
    "train_scores",
    "train_starts",
    "train_floors",
    "new_type",
    "train_labels",
)


def canonical(state: dict[str, Any]) -> dict[str, Any]:
    """A behaviour state with its training sequences in canonical order (by their segment
    statistics): what a model file stores, so that the file is the same bytes whatever the
    order of the training data (the groups are numbered by their means, so they do not
    move)."""
    order = _canonical_order(state["segments"])
    if order == list(range(len(order))):
        return state
    out = permute_entries(state, _PER_SEQUENCE, order)
    lens = [int(v) for v in state["segments"]["lens"]]
    out["segments"] = permute_rows(state["segments"], lens, ("n", "means", "scatter"), order)
    return out


def segment_cap(d: int) -> int:
    """The most segments grouped exactly (primcore::behaviours::group samples recordings up
    to it and lets the others join the groups found): ``GROUP_SEGMENTS``, fewer in high
    dimension (the grouping costs O(S^2 d^3))."""
    return max(20, min(GROUP_SEGMENTS, int(math.sqrt(GROUP_BUDGET / d**3))))


def gate_covering(state: dict[str, Any]) -> dict[str, Any]:
    """The covering of the decision: segments of at most half the typical frames per alpha
    (the model's own are up to twice that), so that a return to a behaviour is seen even
    when its runs are a few of the model's segments long."""
    out = dict(state)
    if "max_frames" in state:
        out["max_frames"] = max(3, int(state["segment_frames"]) // 2)
    else:
        out["segment_frames"] = max(2, int(state["segment_frames"]) // 4)
    return out


def recurring(segments: dict[str, Any], sums: list[list[float]], floor: float) -> tuple[bool, float, float]:
    """Whether covered sequences are recordings of recurring behaviours (the module doc's
    criterion), and the median revisit share and disorder it was decided by."""
    eff = effective_fraction(sums)
    cap = segment_cap(int(segments["d"]))
    _, _, revisits, disorders = _primcore.group_behaviours(segment_args(segments), eff, floor, cap, False)
    share = float(np.median(revisits)) if revisits else 0.0
    disorder = float(np.median(disorders)) if disorders else 0.0
    return share >= REVISIT_SHARE or disorder >= DISORDER, share, disorder


def fit(state: dict[str, Any], segments: dict[str, Any], sums: list[list[float]]) -> Any:
    """Groups all stored segments into behaviours and builds their model; the state keeps
    what rebuilds it (the segment statistics, the lag sums and the groups)."""
    eff = effective_fraction(sums)
    cap = segment_cap(int(segments["d"]))
    labels, k, _, _ = _primcore.group_behaviours(
        segment_args(segments), eff, float(state["min_covar_abs"]), cap, HELD_OUT
    )
    state.update(
        structure="behaviours",
        segments=dict(segments),
        lag_sums=[list(s) for s in sums],
        behaviour_labels=[[int(v) for v in lab] for lab in labels],
        behaviour_count=int(k),
        theta=math.nan,  # no KL merge threshold: the groups come from the BIC
    )
    return build(state)


def build(state: dict[str, Any]) -> Any:
    """The Rust model of a behaviour state; sets the training paths and scores it implies."""
    labels = [[int(v) for v in lab] for lab in state["behaviour_labels"]]
    # the maximum-likelihood Gaussian of every group, floored: a group pools the frames of
    # many segments, so its covariance is well determined, and the widening by marker noise
    # that a short segment's state gets (sigma_l) would blur behaviours that differ in spread
    model, scores = _primcore.behaviour_model(
        segment_args(state["segments"]),
        labels,
        int(state["behaviour_count"]),
        prior=[0.0] * int(state["n_features"]),
        shrink=0.0,
        min_covar=float(state["min_covar_abs"]),
    )
    state["train_state_paths"] = [_runs(lab) for lab in labels]
    state["train_scores"] = [float(v) for v in scores]
    state["new_type"] = [True] * len(labels)
    return model


def _runs(labels: list[int]) -> list[int]:
    return [v for i, v in enumerate(labels) if i == 0 or labels[i - 1] != v]


def reading(state: TrainingRecord, grouping: str, probabilities: str) -> Reading:
    """Primitives (one per behaviour), classes, paths and grammar of a behaviour state
    (what differs from the action models, see primitives._reading)."""
    k = int(state.behaviour_count or 0)
    names = [f"p{i + 1}" for i in range(k)]
    # one state per primitive: the partition's reading (every state its own primitive)
    ext = _extraction.extract([(i,) for i in range(k)], list(range(k)), "partition")
    train = [tuple(int(s) for s in p) for p in state.train_state_paths]
    paths = [tuple(names[s] for s in p) for p in train]
    # shared: behaviours seen in two or more distinct recordings' paths
    seen: dict[str, set[tuple[str, ...]]] = {}
    for p in paths:
        for n in p:
            seen.setdefault(n, set()).add(p)
    shared = {n for n, ps in seen.items() if len(ps) > 1}
    primitives: dict[str, tuple[int, ...]] = {n: (i,) for i, n in enumerate(names)}
    state_prim = {i: (i, 0) for i in range(k)}
    return grouped_reading(
        ext, names, state_prim, primitives, shared, train, paths, None, grouping, probabilities
    )


def load(state: dict[str, Any], parts: dict[str, Any]) -> Any:
    """The model of a behaviour state read from a model file: rebuilt from the stored
    statistics and groups (the core checks them) and required to have the stored model's
    states and transitions. Damaged contents raise ModelFormatError."""

    labels = state.get("behaviour_labels")
    k = state.get("behaviour_count")
    if not (
        isinstance(k, int)
        and isinstance(labels, list)
        and all(isinstance(lab, list) and all(isinstance(v, int) and v >= 0 for v in lab) for lab in labels)
        and isinstance(state.get("lag_sums"), list)
        and len(state["lag_sums"]) == len(labels)
        and all(
            isinstance(v, list)
            and len(v) == 2
            and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v)
            for v in state["lag_sums"]
        )
    ):
        raise ModelFormatError("the behaviour groups of the fit state are damaged")
    try:
        model = build(state)
    except (InvalidInputError, TypeError, KeyError) as exc:
        raise ModelFormatError(f"the behaviour model cannot be rebuilt: {exc}") from None
    stored = sorted((int(i), int(j)) for i, j, _ in parts.get("trans", []))
    rows, cols, _ = model.transitions()
    if model.n_states != len(parts.get("state_labels", [])) or stored != sorted(
        zip(rows.tolist(), cols.tolist())
    ):
        raise ModelFormatError("the stored behaviour model does not match its groups")
    return model
