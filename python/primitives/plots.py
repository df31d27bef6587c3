"""Figures of the thesis's kind, drawn with matplotlib (a dependency of the package).

Every figure function writes a PNG to ``path`` and returns ``path``; without a working
matplotlib each raises :class:`PlottingUnavailable` (an ``ImportError``) with a one-line
reason. A primitive has one colour in every figure of one model (:func:`primitive_colours`).

* :func:`trajectories_figure` -- recordings drawn in 2-D or 3-D, each frame coloured by the
  primitive it was decoded to (thesis Fig. 5.12, top).
* :func:`states_figure` -- the model's states as 2-sigma covariance ellipses projected on two
  dimensions, coloured by primitive (Fig. 5.9/5.10).
* :func:`segmentation_figure` -- one recording's primitives (and actions, and the ground
  truth) over time (Fig. 5.12).
* :func:`graph_figure` -- the primitive graph (Sec. 4.2.5, Fig. 4.4) in layers, laid out by
  :func:`graph_layout` so that it stays legible and within ``max_pixels`` at any size.
* :func:`confusion_figure` -- a confusion matrix (Tables 5.2-5.7) as an image.

Units: data coordinates are drawn as given (the tabletop data are in mm); frames are sample
indices; figure sizes are pixels (``dpi`` dots per inch).
"""

from __future__ import annotations

import colorsys
import math
import os
import textwrap
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Optional

import numpy as np

from ._types import Segment

#: colours of the object-context learner's hand segments outside the object's motion
CONTEXT_COLOURS = {"approach": (0.62, 0.62, 0.62, 1.0), "retrieve": (0.35, 0.35, 0.35, 1.0)}


class PlottingUnavailable(ImportError):
    """matplotlib cannot be imported (it is a dependency; a broken or trimmed environment)."""


def pyplot() -> Any:
    """``matplotlib.pyplot`` on the file-only Agg backend; :class:`PlottingUnavailable`
    (with the install command) where matplotlib cannot be imported."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as e:  # a trimmed environment: say so in one line
        raise PlottingUnavailable(
            f"figures need matplotlib, which could not be imported ({e}); "
            "install it with `pip install matplotlib`"
        ) from e
    return plt


def _natural(name: str) -> tuple:
    digits = "".join(ch for ch in name if ch.isdigit())
    return (name.rstrip("0123456789"), int(digits) if digits else -1, name)


def _palette(n: int) -> list[tuple[float, float, float, float]]:
    """``n`` distinct colours: matplotlib's tab10 / tab20 without their greys (grey is the
    hand's approach and retrieve) where they suffice, else hues spaced by the golden angle
    at three lightness levels."""
    plt = pyplot()
    if n <= 18:
        name, greys = ("tab10", {7}) if n <= 9 else ("tab20", {14, 15})
        cmap = plt.get_cmap(name)
        cols = [tuple(float(c) for c in cmap(i)) for i in range(cmap.N) if i not in greys]
        return cols[:n]  # type: ignore[return-value]
    out = []
    for i in range(n):
        h = (i * 0.618033988749895) % 1.0
        lum = (0.42, 0.55, 0.33)[i % 3]
        r, g, b = colorsys.hls_to_rgb(h, lum, 0.75)
        out.append((r, g, b, 1.0))
    return out


def _inner(model: Any) -> Any:
    """The object-space learner of an object-context learner, else the model itself."""
    return getattr(model, "object_learner_", model)


def primitive_colours(model: Any) -> dict[str, tuple[float, float, float, float]]:
    """The colour (RGBA, 0-1) of every primitive of a fitted ``PrimitiveLearner`` or
    ``ObjectContextLearner`` (names in natural order: p1, p2, ..., p10), plus grey for the
    hand's ``approach`` and ``retrieve`` segments. Every figure of one model uses these."""
    names = sorted(_inner(model).primitives_, key=_natural)
    out = dict(zip(names, _palette(len(names))))
    out.update(CONTEXT_COLOURS)
    return out


def _colours_for(names: Sequence[str]) -> dict[str, Any]:
    ordered = sorted(set(names) - set(CONTEXT_COLOURS), key=_natural)
    out: dict[str, Any] = dict(zip(ordered, _palette(len(ordered))))
    out.update(CONTEXT_COLOURS)
    return out


def _tint(c: Sequence[float], amount: float = 0.55) -> tuple[float, float, float]:
    """The colour mixed with white (``amount`` of white), for fills under black text."""
    return tuple(float(v + (1.0 - v) * amount) for v in c[:3])  # type: ignore[return-value]


def _save(fig: Any, path: str, dpi: float) -> str:
    plt = pyplot()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def points_of(x: Any) -> np.ndarray:
    """The frames a recording is drawn by: the hand of a demonstration, else the array."""
    return np.asarray(x.hand if hasattr(x, "hand") else x, dtype=float)


def trajectories_figure(
    model: Any,
    X: Sequence[Any],
    path: str,
    dims: Optional[Sequence[int]] = None,
    *,
    method: str = "exact",
    max_sequences: int = 12,
    title: str = "Recordings coloured by primitive",
    axis_labels: Optional[Sequence[str]] = None,
    dpi: float = 110,
) -> str:
    """The recordings ``X`` drawn as curves, each frame coloured by the primitive
    ``model.segment`` decodes it to.

    model : a fitted ``PrimitiveLearner`` (``X`` a list of ``(T_i, d)`` arrays, drawn
        themselves) or ``ObjectContextLearner`` (``X`` a list of ``pm.Demonstration``; the hand
        ``(T_i, 3)`` is drawn, its approach and retrieve in grey).
    dims : two indices for a 2-D figure, three for a 3-D one; default the first three
        dimensions when there are three or more, else the first two.
    method : passed to ``model.segment`` ("exact" or "approximate").
    max_sequences : at most this many recordings are drawn (the first ones).
    axis_labels : the axis titles, default ``dimension i`` (units are those of the data).
    Returns ``path``; the figure is 880 x 660 pixels at the default ``dpi``.
    """
    plt = pyplot()
    seqs = list(X)[:max_sequences]
    if not seqs:
        raise ValueError("trajectories_figure needs at least one recording")
    d = points_of(seqs[0]).shape[1]
    dims = tuple(dims) if dims is not None else ((0, 1, 2) if d >= 3 else (0, 1))
    if len(dims) not in (2, 3) or max(dims) >= d:
        raise ValueError(f"dims must be 2 or 3 indices below {d}, got {dims}")
    col = primitive_colours(model)
    fig = plt.figure(figsize=(8, 6))
    ax = fig.add_subplot(1, 1, 1, projection="3d" if len(dims) == 3 else None)
    seen: dict[str, Any] = {}
    for x in seqs:
        pts = points_of(x)[:, list(dims)]
        segs = model.segment(x, method=method)
        for s in segs:
            a, b = s.start, min(s.stop + 1, len(pts))  # joined to the next segment's first frame
            c = col.get(s.name, (0, 0, 0, 1))
            lw = 1.2 if s.name in CONTEXT_COLOURS else 2.4
            (line,) = ax.plot(*pts[a:b].T, color=c, lw=lw, solid_capstyle="round")
            seen.setdefault(s.name, line)
        ax.plot(*pts[:1].T, "o", color="k", ms=3)
    names = sorted(seen, key=lambda n: (n not in CONTEXT_COLOURS, _natural(n)))
    if len(names) <= 24:
        fig.legend(
            [seen[n] for n in names],
            names,
            fontsize=8,
            loc="upper right",
            bbox_to_anchor=(0.99, 0.92),
            frameon=False,
            title="primitive",
            title_fontsize=8,
        )
    labels = list(axis_labels) if axis_labels is not None else [f"dimension {i}" for i in dims]
    ax.set_xlabel(labels[0])
    ax.set_ylabel(labels[1])
    if len(dims) == 3:
        ax.set_zlabel(labels[2])
        span = np.ptp(np.vstack([points_of(x)[:, list(dims)] for x in seqs]), axis=0)
        ax.set_box_aspect(tuple(float(v) for v in np.maximum(span, span.max() * 0.2)), zoom=1.0)
        ax.view_init(elev=30, azim=-60)
    else:
        ax.set_aspect("equal", adjustable="datalim")
    if len(dims) == 3:
        fig.suptitle(f"{title} (dots: first frames)", fontsize=11, y=0.96)
        fig.subplots_adjust(left=0.0, right=0.77, bottom=-0.02, top=1.04)
    else:
        ax.set_title(f"{title} (dots: first frames)", fontsize=11)
        fig.subplots_adjust(left=0.1, right=0.84, bottom=0.1, top=0.92)
    return _save(fig, path, dpi)


def states_figure(
    learner: Any,
    path: str,
    dims: tuple[int, int] = (0, 1),
    max_primitives: Optional[int] = None,
    title: str = "States and primitives in the object space",
    *,
    axis_labels: Optional[Sequence[str]] = None,
    names: Optional[bool] = None,
    dpi: float = 110,
) -> str:
    """Covariance ellipses (2 sigma) of the model states projected on the two dimensions
    ``dims``, coloured by primitive (Fig. 5.9/5.10).

    learner : a fitted ``PrimitiveLearner`` (or ``ObjectContextLearner``: its object-space
        states); ``means_`` ``(n_states, d)`` and ``covars_`` ``(n_states, d, d)`` are drawn in
        the units of the data.
    max_primitives : draw only the first this many primitives (default all).
    names : write each primitive's name beside its middle state; default when the model has
        at most 40 primitives.
    Returns ``path`` (770 x 660 pixels at the default ``dpi``).
    """
    plt = pyplot()
    from matplotlib.patches import Ellipse

    learner = _inner(learner)
    fig, ax = plt.subplots(figsize=(7, 6))
    prims = sorted(learner.primitives_, key=_natural)[:max_primitives]
    col = primitive_colours(learner)
    a, b = dims
    show_names = len(prims) <= 40 if names is None else names
    centres: dict[str, np.ndarray] = {}
    for n in prims:
        states = learner.primitives_[n]
        for s in states:
            mu = learner.means_[s][[a, b]]
            cov = learner.covars_[s][np.ix_([a, b], [a, b])]
            vals, vecs = np.linalg.eigh(cov)
            ang = np.degrees(np.arctan2(vecs[1, -1], vecs[0, -1]))
            w, h = 4 * np.sqrt(np.maximum(vals[::-1], 1e-12))
            ax.add_patch(Ellipse(mu, w, h, angle=ang, fc=(*col[n][:3], 0.12), ec=col[n], lw=0.8))
        path_xy = learner.means_[list(states)][:, [a, b]]
        ax.plot(*path_xy.T, "-", color=col[n], lw=1.2)
        centres[n] = path_xy
    ax.autoscale_view()
    ax.set_aspect("equal", adjustable="datalim")
    labels = list(axis_labels) if axis_labels is not None else [f"dimension {a}", f"dimension {b}"]
    ax.set_xlabel(labels[0])
    ax.set_ylabel(labels[1])
    ax.set_title(f"{title}\n{len(learner.means_)} states (2-sigma ellipses), {len(prims)} primitives")
    fig.tight_layout()
    if show_names:
        _place_names(fig, ax, centres, col)
    return _save(fig, path, dpi)


def _place_names(fig: Any, ax: Any, centres: dict[str, np.ndarray], col: dict[str, Any]) -> None:
    """Each primitive's name beside one of its states, the first of a few candidate places
    (its middle state, then states further along, above or below) where the name does not
    cover a name already written."""
    ax.apply_aspect()
    fig.canvas.draw()
    placed: list[Any] = []
    for n, xy in centres.items():
        if not len(xy):
            continue
        label = None
        for frac in (0.5, 0.3, 0.7, 0.15, 0.85, 0.05, 0.95):
            for off in ((4, 4), (4, -14), (-24, 4), (-24, -14)):
                cand = ax.annotate(
                    n,
                    xy[int(frac * (len(xy) - 1))],
                    xytext=off,
                    textcoords="offset points",
                    fontsize=8,
                    bbox={"boxstyle": "round,pad=0.15", "fc": _tint(col[n]), "ec": col[n], "lw": 0.6},
                )
                box = cand.get_window_extent(fig.canvas.get_renderer())
                if not any(box.overlaps(p) for p in placed):
                    label = (cand, box)
                    break
                cand.remove()
            if label:
                break
        if label is None:  # every place is taken: the middle state, overlapping
            cand = ax.annotate(
                n,
                xy[len(xy) // 2],
                xytext=(4, 4),
                textcoords="offset points",
                fontsize=8,
                bbox={"boxstyle": "round,pad=0.15", "fc": _tint(col[n]), "ec": col[n], "lw": 0.6},
            )
            label = (cand, cand.get_window_extent(fig.canvas.get_renderer()))
        placed.append(label[1])


def segmentation_figure(
    hand: np.ndarray,
    ours: Sequence[Segment],
    truth: Sequence[Segment],
    path: str,
    title: str = "Segmentation of the hand trajectory",
    actions: Optional[Sequence[Segment]] = None,
    *,
    colours: Optional[dict[str, Any]] = None,
    axis_labels: Sequence[str] = ("x (mm)", "y (mm)"),
    dpi: float = 110,
) -> str:
    """One recording's segmentation (Fig. 5.12): on top the trajectory ``hand`` ``(T, >=2)``
    (its first two columns) coloured by the segments ``ours``; below, the segments over
    time in frames, one row each for ``ours``, the recognised ``actions`` (when given) and
    the ground truth ``truth`` (when not empty). ``colours`` maps segment names to colours
    (default: :func:`primitive_colours`-style colours of the names drawn). Returns ``path``
    (990 x 660 pixels at the default ``dpi``)."""
    plt = pyplot()
    drawn = [s.name for s in ours] + [s.name for s in truth] + [s.name for s in actions or ()]
    col = dict(_colours_for(drawn))
    if colours:
        col.update(colours)
    hand = np.asarray(hand, dtype=float)
    fig = plt.figure(figsize=(9, 6))
    ax = fig.add_subplot(2, 1, 1)
    for s in ours:
        seg = hand[s.start : min(s.stop + 1, len(hand))]
        ax.plot(seg[:, 0], seg[:, 1], color=col[s.name], lw=2)
    ax.plot(hand[:1, 0], hand[:1, 1], "o", color="k", ms=3)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel(axis_labels[0])
    ax.set_ylabel(axis_labels[1])
    ax.set_title(title)
    bars = fig.add_subplot(2, 1, 2)
    rows = [("primitives", ours)]
    if actions is not None:
        rows.append(("actions", actions))
    if truth:
        rows.append(("ground truth", truth))
    rows = rows[::-1]  # the first row on top
    for row, (_, segs) in enumerate(rows):
        for s in segs:
            bars.barh(row, s.stop - s.start, left=s.start, color=col[s.name], edgecolor="k", height=0.6)
            if s.stop - s.start > 0.04 * len(hand):
                bars.text((s.start + s.stop) / 2, row, s.name, ha="center", va="center", fontsize=7)
    bars.set_yticks(list(range(len(rows))))
    bars.set_yticklabels([name for name, _ in rows])
    bars.set_xlim(0, len(hand))
    bars.set_xlabel("frame")
    fig.tight_layout()
    return _save(fig, path, dpi)


# ---------------------------------------------------------------------------------------
# the primitive graph


@dataclass
class GraphLayout:
    """Where :func:`graph_figure` draws each primitive, in inches from the lower left corner
    of a ``width`` x ``height`` inch figure (``pixels`` at ``dpi``). ``layer`` is the column
    of each primitive (the longest path to it from a primitive with no predecessor, cycles
    broken at their back edges); ``fontsize`` is in points; ``labels`` says whether names are
    written (False only when even the smallest legible font does not fit the size cap);
    ``two_line`` whether the label sets are written under the names; ``box`` the width and
    height of one node box in inches."""

    pos: dict[str, tuple[float, float]]
    layer: dict[str, int]
    width: float
    height: float
    dpi: float
    fontsize: float
    labels: bool
    two_line: bool
    box: tuple[float, float]
    back_edges: list[tuple[str, str]] = field(default_factory=list)

    @property
    def pixels(self) -> tuple[int, int]:
        return (int(self.width * self.dpi), int(self.height * self.dpi))


def _label_set(labels: set[str], limit: int = 22) -> str:
    text = " ".join(sorted(labels, key=_natural))
    if len(text) <= limit:
        return text
    return f"{len(labels)} classes"


def _text_width_em(texts: Sequence[str], weight: str = "bold") -> float:
    """The width of the widest of ``texts`` (in bold by default), in units of the font size."""
    from matplotlib.font_manager import FontProperties
    from matplotlib.textpath import TextPath

    prop = FontProperties(weight=weight)
    widest = 1.0
    for t in sorted(set(texts), key=len, reverse=True)[:40]:  # the longest strings suffice
        widest = max(widest, TextPath((0, 0), t, size=1.0, prop=prop).get_extents().width)
    return float(widest)


def _layers(graph: Any) -> tuple[dict[str, int], list[tuple[str, str]], list[str]]:
    """Longest-path layering after a depth-first search (from the start primitives, in
    natural order) has set aside the edges that close cycles. Returns the layers, the back
    edges and the discovery order (which keeps each connected part together)."""
    nodes = sorted(graph.nodes, key=_natural)
    succ: dict[str, list[str]] = {n: [] for n in nodes}
    for a, b in graph.edges:
        succ[a].append(b)
    for n in succ:
        succ[n].sort(key=_natural)
    pred_count: dict[str, int] = {n: 0 for n in nodes}
    for _, b in graph.edges:
        pred_count[b] += 1
    roots = [n for n in nodes if n in graph.starts] + [n for n in nodes if n not in graph.starts]
    state: dict[str, int] = {}  # 1 on the stack, 2 done
    order: list[str] = []
    back: list[tuple[str, str]] = []
    post: list[str] = []
    for r in roots:
        if r in state:
            continue
        stack = [(r, iter(succ[r]))]
        state[r] = 1
        order.append(r)
        while stack:
            n, it = stack[-1]
            nxt = next(it, None)
            if nxt is None:
                state[n] = 2
                post.append(n)
                stack.pop()
            elif nxt not in state:
                state[nxt] = 1
                order.append(nxt)
                stack.append((nxt, iter(succ[nxt])))
            elif state[nxt] == 1:
                back.append((n, nxt))
    backset = set(back)
    layer = {n: 0 for n in nodes}
    for n in reversed(post):  # a topological order of the edges that remain
        for m in succ[n]:
            if (n, m) not in backset:
                layer[m] = max(layer[m], layer[n] + 1)
    return layer, back, order


HEADER = 0.7  # inches above the graph for the title and the key


def _pav(desired: np.ndarray, gap: float) -> np.ndarray:
    """Positions closest (least squares) to ``desired`` that keep their order with at least
    ``gap`` between neighbours (pool-adjacent-violators on desired - i * gap)."""
    z = desired - gap * np.arange(len(desired))
    blocks: list[list[float]] = []  # [mean, count]
    for v in z:
        blocks.append([float(v), 1.0])
        while len(blocks) > 1 and blocks[-2][0] > blocks[-1][0]:
            m2, c2 = blocks.pop()
            m1, c1 = blocks.pop()
            blocks.append([(m1 * c1 + m2 * c2) / (c1 + c2), c1 + c2])
    fitted = np.concatenate([np.full(int(c), m) for m, c in blocks]) if blocks else z
    return fitted + gap * np.arange(len(desired))


def graph_layout(
    graph: Any,
    *,
    max_pixels: int = 4000,
    dpi: float = 100,
    fontsize: Optional[float] = None,
    min_fontsize: float = 6.0,
    two_line: Optional[bool] = None,
) -> GraphLayout:
    """A layered layout of a :class:`~primitives.PrimitiveGraph` whose figure is at most
    ``max_pixels`` on its longer side at ``dpi``.

    Primitives are placed in columns by :func:`_layers` (edges run left to right; edges that
    close a cycle are listed in ``back_edges``), ordered within a column by the mean position
    of their neighbours (a few sweeps each way, which removes most crossings) and moved as
    close to their predecessors as the spacing allows. A column taller than the figure is
    folded into staggered sub-columns, so no two labels overlap. The font starts at
    ``fontsize`` points (default 11 up to 30 primitives, else 9) and shrinks towards ``min_fontsize`` only when the graph does not fit
    otherwise; the number of rows per column is chosen to make the longer side as short as
    possible. ``two_line`` (default: at most 60 primitives) writes each primitive's action
    classes under its name.
    """
    nodes = sorted(graph.nodes, key=_natural)
    if two_line is None:
        two_line = len(nodes) <= 60
    layer, back, order = _layers(graph)
    n_layers = max(layer.values(), default=0) + 1
    members: list[list[str]] = [[] for _ in range(n_layers)]
    rank = {n: i for i, n in enumerate(order)}
    for n in sorted(nodes, key=lambda n: rank[n]):
        members[layer[n]].append(n)
    backset = set(back)
    fwd = [(a, b) for (a, b) in graph.edges if (a, b) not in backset and a != b]
    preds: dict[str, list[str]] = {n: [] for n in nodes}
    succs: dict[str, list[str]] = {n: [] for n in nodes}
    for a, b in fwd:
        preds[b].append(a)
        succs[a].append(b)

    # connected parts in discovery order, each kept together in every column
    part: dict[str, int] = {}
    for n in order:
        if n in part:
            continue
        part[n] = len(set(part.values()))
        todo = [n]
        while todo:
            v = todo.pop()
            for w in preds[v] + succs[v]:
                if w not in part:
                    part[w] = part[n]
                    todo.append(w)
    # order within columns: barycentre sweeps
    idx = {n: float(i) for col in members for i, n in enumerate(col)}

    def sweep(cols: range, nb: dict[str, list[str]]) -> None:
        for li in cols:
            col = members[li]
            key = {}
            for i, n in enumerate(col):
                ys = [idx[m] for m in nb[n]]
                key[n] = (part[n], float(np.mean(ys)) if ys else idx[n], i)
            col.sort(key=lambda n: key[n])
            for i, n in enumerate(col):
                idx[n] = float(i)

    for _ in range(4):
        sweep(range(1, n_layers), preds)
        sweep(range(n_layers - 2, -1, -1), succs)

    texts = [n for n in nodes] + ([_label_set(graph.nodes[n]) for n in nodes] if two_line else [])
    ems = _text_width_em(texts)  # the widest label, in units of the font size
    biggest = max((len(c) for c in members), default=1)

    def geometry(fs: float, rows: int) -> tuple[float, float, float, float, list[int]]:
        em = fs / 72.0
        box_w = ems * em + 0.9 * em
        box_h = (2.7 if two_line else 1.6) * em
        pitch_y = box_h + 0.55 * em
        sub = [max(1, math.ceil(len(c) / rows)) for c in members]
        col_gap = max(1.2 * em * 4, 0.35)  # room for the edges between columns
        width = max(5.0, sum(sub) * (box_w + 0.25 * em) + (n_layers - 1) * col_gap + 0.6)
        height = min(rows, biggest) * pitch_y + HEADER + 0.25
        return width, height, box_w, box_h, sub

    cap = max_pixels / dpi
    chosen = None
    fs = fontsize if fontsize is not None else (11.0 if len(nodes) <= 30 else 9.0)
    while chosen is None and fs >= min_fontsize - 1e-9:
        best = None
        for rows in range(biggest, 0, -1):
            fig_w, fig_h, *_ = geometry(fs, rows)
            if fig_w <= cap and fig_h <= cap and (best is None or max(fig_w, fig_h) < best[0] - 1e-9):
                best = (max(fig_w, fig_h), rows)
        if best is not None:
            chosen = (fs, best[1], True)
        else:
            fs -= 0.5
    if chosen is None:  # even the smallest font does not fit: dots without names
        fs = min_fontsize
        rows = biggest
        while rows > 1 and geometry(fs, rows)[1] > cap:
            rows -= 1
        chosen = (fs, rows, False)
    fs, rows, labels = chosen
    width, height, box_w, box_h, sub = geometry(fs, rows)

    def place(aligned: bool) -> dict[str, float]:
        """Vertical positions in rows from the top. Aligned: each primitive as close to the
        mean of its predecessors as the spacing allows; else by rank, columns centred."""
        ys: dict[str, float] = {}
        for li, col in enumerate(members):
            gap = 1.0 / sub[li]  # rows between neighbours (staggered over the sub-columns)
            start = np.arange(len(col)) * gap
            desired = np.array(
                [float(np.mean([ys[m] for m in preds[n]])) if preds[n] else np.nan for n in col]
            )
            if not aligned or np.isnan(desired).all():
                offset = (min(rows, biggest) - 1 - (start[-1] if len(col) else 0.0)) / 2
                y = start + offset
            else:  # primitives without a placed predecessor keep their order next to the others
                for i in range(len(col)):
                    if np.isnan(desired[i]):
                        desired[i] = desired[i - 1] + gap if i else float(np.nanmin(desired)) - gap
                y = _pav(desired, gap)
            ys.update(zip(col, (float(v) for v in y)))
        lo = min(ys.values(), default=0.0)
        return {n: v - lo for n, v in ys.items()}

    em = fs / 72.0
    pitch_y = box_h + 0.55 * em
    ys = place(aligned=True)
    height = (max(ys.values(), default=0.0) + 1) * pitch_y + HEADER + 0.25
    if height > cap or not labels:
        ys = place(aligned=False)
        height = (max(ys.values(), default=0.0) + 1) * pitch_y + HEADER + 0.25
    if back or any(a == b for a, b in graph.edges):
        # cycle-closing edges loop below the boxes (graph_figure: a dip of 1.5 boxes plus a
        # tenth of the distance, of which a Bezier curve reaches three quarters)
        height = min(cap, height + 0.75 * (1.5 * box_h + 0.1 * width))
    scale = 1.0
    if not labels:  # squeeze the drawing into the cap
        scale = min(1.0, cap / width, cap / height)
        width, height = min(width, cap), min(height, cap)
    pitch_y *= scale
    col_gap = max(1.2 * em * 4, 0.35) * scale
    step_x = (box_w + 0.25 * em) * scale
    top = height - HEADER
    pos: dict[str, tuple[float, float]] = {}
    x0 = 0.3 * scale + box_w * scale / 2
    for li, col in enumerate(members):
        for i, n in enumerate(col):
            pos[n] = (x0 + (i % sub[li]) * step_x, top - pitch_y / 2 - ys[n] * pitch_y)
        x0 += sub[li] * step_x + col_gap
    # whole pixels (matplotlib truncates the figure size in pixels), within the cap
    width = (min(round(width * dpi), max_pixels) + 1e-6) / dpi
    height = (min(round(height * dpi), max_pixels) + 1e-6) / dpi
    return GraphLayout(
        pos=pos,
        layer=layer,
        width=float(width),
        height=float(height),
        dpi=float(dpi),
        fontsize=float(fs),
        labels=labels,
        two_line=bool(two_line),
        box=(box_w * scale, box_h * scale),
        back_edges=back,
    )


def graph_figure(
    graph: Any,
    path: str,
    title: str = "Primitive graph",
    *,
    colours: Optional[dict[str, Any]] = None,
    max_pixels: int = 4000,
    dpi: float = 100,
    two_line: Optional[bool] = None,
    layout: Optional[GraphLayout] = None,
) -> str:
    """The primitive graph (Sec. 4.2.5) drawn in layers, left to right.

    graph : a :class:`~primitives.PrimitiveGraph` (``learner.graph_``).
    colours : primitive name -> colour (default: one per primitive, as
        :func:`primitive_colours` gives for the model); boxes are filled with a light tint.
    max_pixels : the longer side of the PNG is at most this many pixels (at ``dpi``);
        :func:`graph_layout` keeps names at a legible font size and folds tall columns.
    two_line : write each primitive's action classes under its name (default: at most 60
        primitives); shared primitives (``graph.shared``) have bold names and a thick border.
    layout : a :class:`GraphLayout` computed beforehand (default ``graph_layout(graph, ...)``).
    Edges are curves from the right side of a box to the left side of the next; with many
    edges they are drawn thin and translucent, and cycle-closing edges are dashed.
    Returns ``path``; the PNG is ``layout.pixels`` in size.
    """
    plt = pyplot()
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import FancyArrowPatch, FancyBboxPatch, PathPatch
    from matplotlib.path import Path

    lay = layout or graph_layout(graph, max_pixels=max_pixels, dpi=dpi, two_line=two_line)
    col = colours or _colours_for(list(graph.nodes))
    fig = plt.figure(figsize=(lay.width, lay.height))
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_xlim(0, lay.width)
    ax.set_ylim(0, lay.height)
    ax.axis("off")
    bw, bh = lay.box
    many = len(graph.edges) > 150
    back = set(lay.back_edges)
    curves = []
    for (a, b), _labels in sorted(graph.edges.items()):
        (xa, ya), (xb, yb) = lay.pos[a], lay.pos[b]
        if (a, b) in back or a == b or xb <= xa:  # a cycle: loop round below the boxes
            p0, p3 = (xa, ya - bh / 2), (xb, yb - bh / 2)
            dip = bh * 1.5 + 0.1 * abs(xa - xb)
            verts = [p0, (p0[0], p0[1] - dip), (p3[0], p3[1] - dip), p3]
            style = "--"
        else:
            p0, p3 = (xa + bw / 2, ya), (xb - bw / 2, yb)
            mid = (p0[0] + p3[0]) / 2
            verts = [p0, (mid, p0[1]), (mid, p3[1]), p3]
            style = "-"
        bez = Path(verts, [Path.MOVETO, Path.CURVE4, Path.CURVE4, Path.CURVE4])
        if many:
            curves.append(PathPatch(bez, fill=False, ls=style))
        else:
            ax.add_patch(
                FancyArrowPatch(
                    path=bez,
                    arrowstyle="-|>",
                    mutation_scale=9,
                    lw=0.9,
                    ls=style,
                    color="0.45",
                    shrinkA=0,
                    shrinkB=0,
                    zorder=1,
                )
            )
    if curves:
        ax.add_collection(
            PatchCollection(
                curves,
                match_original=False,
                facecolor="none",
                edgecolor=(0.3, 0.3, 0.3, 0.25),
                lw=0.5,
                zorder=1,
            )
        )
    em = lay.fontsize / 72.0
    for n, (x, y) in lay.pos.items():
        c = col.get(n, (0.6, 0.6, 0.6, 1.0))
        shared = n in graph.shared
        if lay.labels:
            ax.add_patch(
                FancyBboxPatch(
                    (x - bw / 2 + 0.15 * em, y - bh / 2 + 0.15 * em),
                    bw - 0.3 * em,
                    bh - 0.3 * em,
                    boxstyle=f"round,pad={0.15 * em}",
                    fc=_tint(c),
                    ec="0.1" if shared else c,
                    lw=1.8 if shared else 0.8,
                    zorder=2,
                )
            )
            text = n + (f"\n{_label_set(graph.nodes[n])}" if lay.two_line else "")
            ax.text(
                x,
                y,
                text,
                ha="center",
                va="center",
                fontsize=lay.fontsize,
                fontweight="bold" if shared else "normal",
                linespacing=1.15,
                zorder=3,
            )
        else:
            ax.plot(x, y, "o", ms=3, color=c, mec="0.1" if shared else c, zorder=2)
    note = "bold: shared primitives" if graph.shared else "no shared primitives"
    if lay.two_line:
        note += "; below each name: its action classes"
    if not lay.labels:
        note += f"; too many to name at {lay.pixels[0]} x {lay.pixels[1]} pixels"
    head = max(lay.fontsize, 10.0)
    ax.text(
        0.3,
        lay.height - 0.25,
        f"{title}: {len(graph.nodes)} primitives, {len(graph.edges)} edges",
        ha="left",
        va="center",
        fontsize=head,
        fontweight="bold",
    )
    room = (lay.width - 0.6) * 72 / (head - 1)  # in units of the note's font size
    wide = _text_width_em([note], "normal")
    if wide > room:
        note = textwrap.shorten(note, max(20, int(len(note) * room / wide)), placeholder=" ...")
    ax.text(0.3, lay.height - 0.5, note, ha="left", va="center", fontsize=head - 1, color="0.3")
    return _save(fig, path, lay.dpi)


def confusion_figure(
    cm: Any,
    path: str,
    title: str = "Confusion matrix",
    *,
    max_pixels: int = 4000,
    dpi: float = 110,
) -> str:
    """A confusion matrix as an image: true labels in rows, predicted labels in columns,
    the last column ``unknown`` (the thesis's Tables 5.2-5.7).

    cm : a :class:`primitives.evaluate.ConfusionMatrix` (``pm.evaluate.confusion_matrix(y_true,
        y_pred)``): ``matrix`` ``(n, n + 1)`` counts and ``labels`` (n names).
    Cells are shaded by the fraction of their row (blue on the diagonal, red elsewhere) and
    show their counts while the cells are large enough for text (up to 40 labels). The
    figure grows with the number of labels and its longer side stays within
    ``max_pixels`` at ``dpi``. Returns ``path``.
    """
    plt = pyplot()
    m = np.asarray(cm.matrix, dtype=float)
    n = len(cm.labels)
    cols = list(cm.columns)
    cell = 0.42 if n <= 40 else max(0.06, 9.0 / n)
    cap = max_pixels / dpi
    size = min(cap, max(4.0, cell * (n + 1) + 2.2))
    fig, ax = plt.subplots(figsize=(size + 0.8, size))
    rows = m.sum(axis=1, keepdims=True)
    frac = np.divide(m, rows, out=np.zeros_like(m), where=rows > 0)
    rgb = np.ones((*m.shape, 3))
    blue, red = np.array([0.12, 0.35, 0.7]), np.array([0.8, 0.2, 0.15])
    for i in range(n):
        for j in range(len(cols)):
            tone = blue if j == i else red
            rgb[i, j] = 1 - frac[i, j] * (1 - tone)
    ax.imshow(rgb, aspect="equal", interpolation="nearest")
    fs = 9 if n <= 12 else 7 if n <= 40 else max(3, 280 / n)
    if n <= 40:
        for i in range(n):
            for j in range(len(cols)):
                if m[i, j]:
                    ax.text(
                        j,
                        i,
                        str(int(m[i, j])),
                        ha="center",
                        va="center",
                        fontsize=fs,
                        color="white" if frac[i, j] > 0.6 else "black",
                    )
    ax.set_xticks(range(len(cols)))
    ax.set_xticklabels(cols, rotation=60 if max(map(len, cols)) > 3 else 0, ha="right", fontsize=fs)
    ax.set_yticks(range(n))
    ax.set_yticklabels(cm.labels, fontsize=fs)
    ax.set_xlabel("predicted")
    ax.set_ylabel("true")
    total = m.sum()
    acc = float(np.trace(m[:, :n]) / total) if total else 0.0
    ax.set_title(f"{title}\naccuracy {acc:.3f} over {int(total)} recordings", fontsize=10)
    fig.tight_layout()
    return _save(fig, path, dpi)


def ensure_dir(path: Optional[str]) -> str:
    out = path or "."
    os.makedirs(out, exist_ok=True)
    return out
