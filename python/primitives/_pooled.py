"""Learning with type profiles (``pooling="type"``, the default): the Python half.

Each type's demonstrations are pooled into one chain of states trained on all of them
(``primcore::profile``), the chains are merged into one HMM where types share states
(``primcore::pool``), and the model is read back into the estimator: primitives from the
types' paths, one action class per type, the valid paths of the decoder (every prefix at
which a training demonstration ended), and the "unknown" thresholds from leave-one-out
scores.

Types (thesis Sec. 4.2.2: the kinds of sequence the model explains as one) are the labels
when labels are given; without labels they are the action classes the thesis's own
procedure finds (every demonstration merged on its own, primitive paths grouped by
Alg. 5.4.1).
"""

from __future__ import annotations

import logging
import math
import warnings
from typing import TYPE_CHECKING, Any, Optional

import numpy as np

from . import _extraction, _primcore
from ._reading import Reading, grammar_of
from .classes import ActionClass
from .graph import PrimitiveGraph
from .record import TrainingRecord

logger = logging.getLogger("primitives")

if TYPE_CHECKING:  # pragma: no cover
    from .learner import PrimitiveLearner

# "unknown" thresholds sit UNKNOWN_Z robust standard deviations of the held-out scores
# below their class's median. Four, not the 2.3 of a nominal 1 % (normal) level: held-out
# training scores spread less than new recordings of other sessions do (measured with
# benches/unknown.py: 0-2 % of known test recordings called unknown at 4, up to 4 % at 2.3)
UNKNOWN_Z = 4.0
# merge the profiles where types share states
SHARE = True


def segment_scale(segments: dict[str, Any]) -> list[float]:
    """Per-dimension spread of the segment means: the units of the profile's DTW distance."""
    d = int(segments["d"])
    # sorted per dimension, so that the sums (and the last bits) do not depend on the order
    # of the sequences
    means = np.sort(np.asarray(segments["means"], dtype=float).reshape(-1, d), axis=0)
    sd = means.std(axis=0)
    sd[~(sd > 0)] = 1.0
    return [float(v) for v in sd]


def run(
    learner: PrimitiveLearner,
    segments: dict[str, Any],
    shapes: dict[str, Any],
    arcs: list[float],
    types: list[int],
    state: dict[str, Any],
) -> Any:
    """The core pooled fit of stored segments and types under the learner's parameters."""
    noise = np.asarray(state["noise"], dtype=float)
    return _primcore.fit_pooled(
        segment_args(segments),
        segment_args(shapes),
        [float(v) for v in arcs],
        types,
        prior=[float(v) for v in noise**2],
        shrink=float(state["segment_frames"]),
        min_covar=float(state["min_covar_abs"]),
        scale=segment_scale(segments),
        theta=None if learner.theta is None else float(learner.theta),
        merge=learner.merge,
        share=SHARE,
        split=True,
    )


def concat_segments(a: dict[str, Any], b: dict[str, Any]) -> dict[str, Any]:
    """The segments of ``a`` then those of ``b``."""
    return {
        "d": int(a["d"]),
        "lens": [int(v) for v in a["lens"]] + [int(v) for v in b["lens"]],
        "n": np.concatenate([np.asarray(a["n"], dtype=float), np.asarray(b["n"], dtype=float)]),
        "means": np.concatenate([np.asarray(a["means"], dtype=float), np.asarray(b["means"], dtype=float)]),
        "scatter": np.concatenate(
            [np.asarray(a["scatter"], dtype=float), np.asarray(b["scatter"], dtype=float)]
        ),
    }


def take_segments(segments: dict[str, Any], idx: list[int]) -> dict[str, Any]:
    """The segments of the sequences ``idx`` (in that order)."""
    d = int(segments["d"])
    lens = [int(v) for v in segments["lens"]]
    offs = np.concatenate([[0], np.cumsum(lens)]).astype(int)
    n = np.asarray(segments["n"], dtype=float)
    means = np.asarray(segments["means"], dtype=float).reshape(-1, d)
    scatter = np.asarray(segments["scatter"], dtype=float).reshape(-1, d * d)
    rows = np.concatenate([np.arange(offs[i], offs[i + 1]) for i in idx]) if idx else np.zeros(0, int)
    return {
        "d": d,
        "lens": [lens[i] for i in idx],
        "n": n[rows],
        "means": means[rows].ravel(),
        "scatter": scatter[rows].ravel(),
    }


def take_arcs(segments: dict[str, Any], arcs: list[float], idx: list[int]) -> list[float]:
    lens = [int(v) for v in segments["lens"]]
    offs = np.concatenate([[0], np.cumsum(lens)]).astype(int)
    a = np.asarray(arcs, dtype=float)
    return [float(v) for i in idx for v in a[offs[i] : offs[i + 1]]]


def canonical_folds(
    seqs: list[np.ndarray], labels: list[str], k: int, cap: Optional[int] = None
) -> np.ndarray:
    """Stratified fold of every sequence, a function of the data alone (not of its order):
    within each label, sequences sorted by a digest of their contents, dealt round-robin.
    With ``cap``, only the first ``cap`` sequences of each label in that order get a fold;
    the others get -2 (left out)."""
    import hashlib

    digest = [hashlib.sha256(np.ascontiguousarray(x).tobytes()).hexdigest() for x in seqs]
    folds = np.zeros(len(seqs), dtype=int)
    for lab in sorted(set(labels)):
        idx = sorted((i for i, v in enumerate(labels) if v == lab), key=lambda i: digest[i])
        for r, i in enumerate(idx):
            folds[i] = r % k if cap is None or r < cap else -2
    return folds


def segment_args(segments: dict[str, Any]) -> dict[str, Any]:
    """Stored segments (possibly read back from JSON) as primcore takes them."""
    return {
        "d": int(segments["d"]),
        "lens": [int(v) for v in segments["lens"]],
        "n": np.ascontiguousarray(segments["n"], dtype=np.float64).ravel(),
        "means": np.ascontiguousarray(segments["means"], dtype=np.float64).ravel(),
        "scatter": np.ascontiguousarray(segments["scatter"], dtype=np.float64).ravel(),
    }


# the fit-state keys of a pooled fit that a per-demonstration (thesis) fit state lacks
POOLED_KEYS = (
    "segments",
    "shapes",
    "arcs",
    "types",
    "type_names",
    "type_paths",
    "loo_scores",
    "pooled_scores",
    "state_floors",
    "still_states",
    "thesis_chains",
    "trans_scores",
    "granularity",
    "max_frames",
    "recognition_of",
    "recognition_paths",
)


def class_types(reading: Reading) -> tuple[list[int], list[str]]:
    """The action class of every training sequence of a thesis model's reading as a type, in
    class order, named c1, c2, ..."""
    of = [reading.path_class.get(p, -1) for p in reading.paths]
    used = sorted(set(of))
    index = {c: i for i, c in enumerate(used)}
    return [index[c] for c in of], [f"c{i + 1}" for i in range(len(used))]


def label_types(labels: list[str]) -> tuple[list[int], list[str]]:
    """One type per distinct label, in sorted order."""
    names = sorted(set(labels))
    index = {n: i for i, n in enumerate(names)}
    return [index[v] for v in labels], names


def store(
    state: dict[str, Any],
    res: Any,
    segments: dict[str, Any],
    shapes: dict[str, Any],
    arcs: list[float],
    types: list[int],
    names: list[str],
) -> None:
    """Records what the pooled fit learned in the fit state."""
    state["segments"] = dict(segments)
    state["shapes"] = dict(shapes)
    state["arcs"] = [float(v) for v in arcs]
    state["still_states"] = [bool(v) for v in res.still]
    # the types after splitting labels that hold separate motions; each keeps its label
    state["types"] = [int(t) for t in res.types]
    state["type_names"] = [names[int(p)] for p in res.parents]
    state["type_paths"] = [list(p) for p in res.type_paths]
    state["train_state_paths"] = [list(p) for p in res.paths]
    state["loo_scores"] = [float(v) for v in res.loo]
    state["pooled_scores"] = [float(v) for v in res.train]
    state["trans_scores"] = [float(v) for v in res.trans]
    # the joint per-frame score of each training alignment (what the decoder reports)
    state["train_scores"] = [float(a + b) for a, b in zip(res.train, res.trans)]
    state["state_floors"] = [float(v) for v in res.floors]
    state["theta"] = float(res.theta)
    # where the model shares states between types, recognition decodes with every type's own
    # states (primcore::pool::Recognition): the shared state of each, and the paths under them
    if res.recognition is None:
        state.pop("recognition_of", None)
        state.pop("recognition_paths", None)
    else:
        state["recognition_of"] = [int(v) for v in res.recognition_of]
        state["recognition_paths"] = [list(p) for p in res.recognition_paths]
    if state.get("train_labels") is None:
        absorb_lost_types(state)


def absorb_lost_types(state: dict[str, Any]) -> None:
    """Without labels the types are the model's own discovery, so a type whose every path
    another type claims (their profiles merged completely: the same motion found twice) is
    no type at all: its sequences join the type that claims their path, the types are
    numbered again in order, and nothing is reported lost."""
    train = [tuple(int(s) for s in p) for p in state["train_state_paths"]]
    types = [int(t) for t in state["types"]]
    claimed = _majority(zip(train, types))
    keep = sorted(set(claimed.values()))
    if len(keep) == len(set(types)):
        return
    index = {t: i for i, t in enumerate(keep)}
    state["types"] = [index[t if t in index else claimed[p]] for p, t in zip(train, types)]
    state["type_paths"] = [list(state["type_paths"][t]) for t in keep]
    state["type_names"] = [f"c{i + 1}" for i in range(len(keep))]


def reading(state: TrainingRecord, primitives: str, probabilities: str) -> Reading:
    """Primitives, classes, valid paths and grammar of a pooled fit state (what differs from
    the thesis's per-demonstration model, see primitives._reading)."""

    type_paths = [tuple(int(s) for s in p) for p in state.type_paths or []]
    train = [tuple(int(s) for s in p) for p in state.train_state_paths]
    types = [int(t) for t in state.types or []]
    names_of_types = list(state.type_names or [])
    still = [bool(v) for v in state.still_states or []]

    def motion(p: tuple[int, ...]) -> tuple[int, ...]:
        # the rest after a motion ends is part of the model, not of the motion's primitives:
        # a push that stops after one square is then the first square of a push over two
        k = len(p)
        while k > 1 and p[k - 1] < len(still) and still[p[k - 1]]:
            k -= 1
        return p[:k]

    # primitives from the types' whole paths: one path per type, so no primitive is cut
    # where some demonstration happened to stop; "shared" across the types' labels
    label_index = {v: i for i, v in enumerate(sorted(set(names_of_types)))}
    owner: dict[tuple[int, ...], int] = {}
    for t, tp in enumerate(type_paths):
        m = motion(tp)
        owner[m] = min(owner.get(m, len(label_index)), label_index[names_of_types[t]])
    distinct = sorted(owner)
    ext = _extraction.extract(distinct, [owner[p] for p in distinct], primitives)
    names = ext.names
    state_prim = dict(ext.state_prim)
    # a trailing rest state belongs to the last primitive of its type's motion
    for tp in type_paths:
        m = motion(tp)
        k, off = state_prim[m[-1]]
        if ext.method == "lcs":  # the motion's own last primitive
            k = names.index(ext.paths[distinct.index(m)][-1])
            off = len(ext.states[k]) - 1
        for j, s in enumerate(tp[len(m) :]):
            state_prim.setdefault(s, (k, off + 1 + j))
            ext.tails.setdefault(k, set()).add(s)

    def prim_path(states: tuple[int, ...]) -> tuple[str, ...]:
        if ext.method == "lcs":
            m = motion(states)
            if m in owner:  # a whole motion (and its rest): its own decomposition
                return ext.paths[distinct.index(m)]
            toks, i = [], 0
            for k, n in ext.read(list(states)):
                toks.append(names[k] if k >= 0 else f"s{states[i]}")
                i += n
            return tuple(toks)
        out: list[str] = []
        prev: Optional[tuple[int, int]] = None
        for s in states:
            k, off = state_prim.get(s, (-1, 0))
            if not (prev is not None and k == prev[0] and off == prev[1] + 1) or k < 0:
                out.append(names[k] if k >= 0 else f"s{s}")
            prev = (k, off)
        return tuple(out)

    # many demonstrations take the same state path: each distinct one is read once
    read: dict[tuple[int, ...], tuple[str, ...]] = {}
    paths = [read[p] if p in read else read.setdefault(p, prim_path(p)) for p in train]
    labelled = state.train_labels is not None
    of_type: dict[int, set[tuple[str, ...]]] = {}
    n_of_type: dict[int, int] = {}
    for p, t in zip(paths, types):
        of_type.setdefault(t, set()).add(p)
    for t in types:
        n_of_type[t] = n_of_type.get(t, 0) + 1
    classes = []
    for t, tp in enumerate(type_paths):
        member_paths = sorted(of_type.get(t, set()), key=lambda p: (-len(p), p))
        full = prim_path(tp)
        class_paths = [full] + [p for p in member_paths if p != full]
        c = ActionClass(index=t, paths=class_paths, n_train=n_of_type.get(t, 0))
        c.label = names_of_types[t] if labelled else f"c{t + 1}"
        c.label_counts = {c.label: c.n_train} if labelled else {}
        classes.append(c)
    # a path several types share (their profiles merged completely) belongs to the type with
    # the most demonstrations on it, ties to the first type: a rule of the data, not of its
    # order
    path_class = _majority(zip(paths, types))
    # the decoder's valid state paths: every distinct prefix a training demonstration took
    valid = _majority(zip(train, types))
    # types whose every path another type claims: fit warns about them once (warn_lost)
    lost = [names_of_types[t] for t in sorted(set(types) - set(valid.values()))]
    valid_states = [list(p) for p in sorted(valid)]
    # the same paths in the states recognition decodes with: each valid path as the
    # demonstration of its type that took it went (the smallest such path: a rule of the data)
    # (without a recognition model, the valid paths are decoded as they are)
    decoder_paths = None
    own_paths = state.recognition_paths
    if own_paths is not None:
        own: dict[tuple[int, ...], tuple[int, ...]] = {}
        for sp, t, op in zip(train, types, own_paths):
            o = tuple(int(s) for s in op)
            if valid[sp] == t and (sp not in own or o < own[sp]):
                own[sp] = o
        decoder_paths = [list(own[sp]) for sp in sorted(valid)]
    shared = set(ext.shared)
    return Reading(
        extraction=ext,
        names=names,
        state_prim=state_prim,
        primitives=dict(zip(names, ext.states)),
        shared=shared,
        paths=paths,
        classes=classes,
        path_class=path_class,
        valid_states=valid_states,
        valid_class=[valid[p] for p in sorted(valid)],
        valid_prims=[prim_path(tuple(p)) for p in valid_states],
        graph=PrimitiveGraph(((c.label, p) for c in classes for p in c.paths), shared),
        grammar=grammar_of(classes, paths, names, probabilities),
        decoder_paths=decoder_paths,
        lost_types=lost,
    )


def _robust_sd(v: np.ndarray) -> float:
    """1.4826 times the median absolute deviation: the standard deviation of a normal
    sample, unmoved by the few demonstrations that fit badly."""
    return float(1.4826 * np.median(np.abs(v - np.median(v)))) if v.size > 1 else float("nan")


def _majority(pairs: Any) -> dict[Any, int]:
    """For each key, the value it comes with most often (ties: the smallest value)."""
    from collections import Counter

    counts: dict[Any, Counter] = {}
    for k, v in pairs:
        counts.setdefault(k, Counter())[v] += 1
    return {k: min(c.items(), key=lambda kv: (-kv[1], kv[0]))[0] for k, c in counts.items()}


def thresholds(learner: PrimitiveLearner) -> dict[int, float]:
    """Per-class "unknown" thresholds on the per-frame emission log-likelihood, calibrated on
    held-out evidence: every training demonstration is scored leave-one-out (under its type's
    states re-estimated without it); a class's threshold is its median held-out score less
    UNKNOWN_Z robust standard deviations (the median absolute deviation of the held-out
    scores, pooled over the classes by its median). Robust statistics, because a few training
    demonstrations score far below the rest when they are held out (the only ones to visit a
    stretch of their type's path) without new demonstrations doing so. A class whose
    demonstrations cannot be held out (a type of one) starts from its training median less the
    median optimism (training minus held-out score) of the others; with no held-out evidence
    at all, its lowest training score less 2 d nats."""
    st = learner.fit_state_
    types = np.asarray(st.types, dtype=int)
    loo = np.asarray(st.loo_scores, dtype=float)
    train = np.asarray(st.pooled_scores, dtype=float)
    d = int(st.n_features)
    ok = np.isfinite(loo)
    sds = [_robust_sd(loo[ok & (types == t)]) for t in sorted(set(types[ok].tolist()))]
    sds = [v for v in sds if np.isfinite(v) and v > 0]
    spread = float(np.median(sds)) if sds else float("nan")
    optimism = float(np.median((train - loo)[ok])) if ok.any() else float("nan")
    thr: dict[int, float] = {}
    for c in learner.action_classes_:
        sel = types == c.index
        v = loo[sel & ok]
        if v.size and math.isfinite(spread):
            thr[c.index] = float(np.median(v) - UNKNOWN_Z * spread)
        elif sel.any() and math.isfinite(optimism) and math.isfinite(spread):
            thr[c.index] = float(np.median(train[sel]) - optimism - UNKNOWN_Z * spread)
        elif sel.any():
            thr[c.index] = float(train[sel].min() - 2.0 * d)
        else:
            thr[c.index] = -math.inf
    return thr


class TransitionLogs:
    """The log self-loop probability of every state of a model, the log probability of every
    other transition and of every start: what :func:`emission_score` takes off a decoder's
    joint score."""

    def __init__(self, model: Any) -> None:
        rows, cols, probs = model.transitions()
        diag = np.full(model.n_states, -np.inf)
        moves: dict[tuple[int, int], float] = {}
        with np.errstate(divide="ignore"):
            logs = np.log(np.asarray(probs, dtype=float)).tolist()
            for i, j, p in zip(np.asarray(rows).tolist(), np.asarray(cols).tolist(), logs):
                if i == j:
                    diag[i] = p
                else:
                    moves[(i, j)] = p
            self.start = np.log(np.asarray(model.startprob(), dtype=float))
        self.stay = diag
        self.move = moves


def emission_score(logs: TransitionLogs, lp: float, states: np.ndarray) -> float:
    """Per-frame emission log-likelihood of a decoded sequence (``states`` of the model
    ``logs`` come from): its joint ln P(x, path) without the start and transition terms (the
    scale of the leave-one-out scores). O(runs) after the run-length encoding of the path."""
    n = len(states)
    if n == 0 or not math.isfinite(lp):
        return -math.inf
    s = np.asarray(states, dtype=np.int64)
    change = np.flatnonzero(s[1:] != s[:-1])
    trans = float(logs.start[s[0]])
    # frames that stay: every frame after the first of its run
    stays = np.bincount(s[1:][s[1:] == s[:-1]], minlength=len(logs.stay))
    trans += float(np.dot(stays[stays > 0], logs.stay[stays > 0]))
    for k in change.tolist():
        trans += logs.move.get((int(s[k]), int(s[k + 1])), -math.inf)
    return (lp - trans) / n


def warn_lost(lost: list[str]) -> None:
    """Warns (once per fit or partial_fit, not per trial fit of the granularity folds) about
    ``lost``, the types that cannot be recognised because other types claim all their paths."""
    if lost:
        warnings.warn(
            f"types {', '.join(repr(t) for t in lost)} share every path with other types (the "
            "same motion under other labels) and cannot be recognised apart from them; their "
            "sequences are predicted as the type with the most demonstrations on the path",
            UserWarning,
            stacklevel=4,
        )
