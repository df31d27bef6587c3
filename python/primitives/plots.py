"""Figures of the thesis's kind, drawn with matplotlib (a dependency of the package). Every
function writes a PNG and returns its path; without a working matplotlib each raises
:class:`PlottingUnavailable` (an ``ImportError``) with a one-line reason."""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any, Optional

import numpy as np

from ._types import Segment


class PlottingUnavailable(ImportError):
    """matplotlib cannot be imported (it is a dependency; a broken or trimmed environment)."""


def _plt() -> Any:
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


def _colours(names: Sequence[str]) -> dict[str, Any]:
    plt = _plt()
    cmap = plt.get_cmap("tab20")
    return {n: cmap(i % 20) for i, n in enumerate(names)}


def states_figure(
    learner: Any,
    path: str,
    dims: tuple[int, int] = (0, 1),
    max_primitives: Optional[int] = None,
    title: str = "States and primitives in the object space",
) -> str:
    """Covariance ellipses (2 sigma) of the model states in two dimensions, coloured by
    primitive (Fig. 5.9/5.10)."""
    plt = _plt()
    from matplotlib.patches import Ellipse

    fig, ax = plt.subplots(figsize=(7, 6))
    names = list(learner.primitives_)[:max_primitives]  # all by default
    col = _colours(names)
    a, b = dims
    for n in names:
        for s in learner.primitives_[n]:
            mu = learner.means_[s][[a, b]]
            cov = learner.covars_[s][np.ix_([a, b], [a, b])]
            vals, vecs = np.linalg.eigh(cov)
            ang = np.degrees(np.arctan2(vecs[1, -1], vecs[0, -1]))
            w, h = 4 * np.sqrt(np.maximum(vals[::-1], 1e-12))
            ax.add_patch(Ellipse(mu, w, h, angle=ang, fill=False, color=col[n], lw=1))
            ax.plot(*mu, ".", color=col[n], ms=2)
    ax.autoscale_view()
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel(f"dimension {a}")
    ax.set_ylabel(f"dimension {b}")
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def segmentation_figure(
    hand: np.ndarray,
    ours: Sequence[Segment],
    truth: Sequence[Segment],
    path: str,
    title: str = "Segmentation of the hand trajectory",
    actions: Optional[Sequence[Segment]] = None,
) -> str:
    """Hand trajectory coloured by segment, and the segments over time (primitives, and the
    recognised actions when given) against the ground truth (Fig. 5.12)."""
    plt = _plt()
    names = sorted({s.name for s in ours} | {s.name for s in truth} | {s.name for s in actions or ()})
    col = _colours(names)
    fig = plt.figure(figsize=(9, 6))
    ax = fig.add_subplot(2, 1, 1)
    for s in ours:
        seg = hand[s.start : s.stop]
        ax.plot(seg[:, 0], seg[:, 1], color=col[s.name], lw=2)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_title(title)
    bars = fig.add_subplot(2, 1, 2)
    rows = [(2, ours), (1, actions), (0, truth)] if actions is not None else [(1, ours), (0, truth)]
    for row, segs in rows:
        for s in segs:
            bars.barh(row, s.stop - s.start, left=s.start, color=col[s.name], edgecolor="k", height=0.6)
            if s.stop - s.start > 0.04 * len(hand):
                bars.text((s.start + s.stop) / 2, row, s.name, ha="center", va="center", fontsize=7)
    ticks = (
        ["ground truth", "actions", "primitives"] if actions is not None else ["ground truth", "primitives"]
    )
    bars.set_yticks(list(range(len(ticks))))
    bars.set_yticklabels(ticks)
    bars.set_xlabel("frame")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def graph_figure(graph: Any, path: str, title: str = "Primitive graph") -> str:
    """The primitive graph drawn in layers (depth from the start primitives)."""
    plt = _plt()
    depth: dict[str, int] = {n: 0 for n in graph.starts}
    frontier = list(graph.starts)
    while frontier:
        nxt = []
        for n in frontier:
            for m in graph.successors(n):
                if m not in depth:
                    depth[m] = depth[n] + 1
                    nxt.append(m)
        frontier = nxt
    for n in graph.nodes:
        depth.setdefault(n, 0)
    layers: dict[int, list[str]] = {}
    for n, d in sorted(depth.items(), key=lambda kv: (kv[1], kv[0])):
        layers.setdefault(d, []).append(n)
    pos = {n: (d, i - (len(ns) - 1) / 2) for d, ns in layers.items() for i, n in enumerate(ns)}
    fig, ax = plt.subplots(
        figsize=(max(6, 1.2 * len(layers)), max(4, 0.35 * max(len(v) for v in layers.values())))
    )
    for a, b in graph.edges:
        (x0, y0), (x1, y1) = pos[a], pos[b]
        ax.annotate(
            "", xy=(x1, y1), xytext=(x0, y0), arrowprops={"arrowstyle": "->", "lw": 0.6, "color": "0.4"}
        )
    for n, (x, y) in pos.items():
        ax.text(
            x,
            y,
            n,
            ha="center",
            va="center",
            fontsize=7,
            bbox={"boxstyle": "round", "fc": "lightsteelblue" if n in graph.shared else "white", "lw": 0.5},
        )
    ax.set_xlim(-0.5, len(layers) - 0.5)
    ax.axis("off")
    ax.set_title(title + " (shared primitives shaded)")
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def ensure_dir(path: Optional[str]) -> str:
    out = path or "."
    os.makedirs(out, exist_ok=True)
    return out
