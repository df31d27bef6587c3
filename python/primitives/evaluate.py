"""Evaluation helpers: confusion matrices in the thesis's layout, accuracy, and the error of
segment boundaries against ground truth."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Optional

import numpy as np

from ._types import Segment
from .errors import InvalidInputError

UNKNOWN = "unknown"


@dataclass
class ConfusionMatrix:
    """Counts with true labels in rows and predicted labels in columns, the last column
    ``"unknown"`` (Tables 5.2–5.7)."""

    matrix: np.ndarray
    labels: list[str]

    @property
    def columns(self) -> list[str]:
        return self.labels + [UNKNOWN]

    def accuracy(self) -> float:
        total = self.matrix.sum()
        return float(np.trace(self.matrix[:, : len(self.labels)]) / total) if total else 0.0

    def to_markdown(self) -> str:
        head = "| true \\ predicted | " + " | ".join(self.columns) + " |"
        sep = "|" + "---|" * (len(self.columns) + 1)
        rows = [
            f"| {lab} | " + " | ".join(str(int(v)) for v in self.matrix[i]) + " |"
            for i, lab in enumerate(self.labels)
        ]
        return "\n".join([head, sep, *rows])

    def __str__(self) -> str:
        w = max(7, *(len(c) for c in self.columns))
        lines = [" " * w + " " + " ".join(c.rjust(w) for c in self.columns)]
        for i, lab in enumerate(self.labels):
            lines.append(lab.rjust(w) + " " + " ".join(str(int(v)).rjust(w) for v in self.matrix[i]))
        return "\n".join(lines)


def _labels(v: Any, name: str) -> list[str]:
    arr = np.asarray(v, dtype=object)
    if arr.ndim != 1:
        raise InvalidInputError(f"{name} must be 1-D")
    return [str(x) for x in arr]


def confusion_matrix(y_true: Any, y_pred: Any, labels: Optional[Sequence[str]] = None) -> ConfusionMatrix:
    """Confusion matrix; a prediction outside ``labels`` (and ``"unknown"``) counts as unknown."""
    t, p = _labels(y_true, "y_true"), _labels(y_pred, "y_pred")
    if len(t) != len(p):
        raise InvalidInputError(f"y_true has {len(t)} labels but y_pred has {len(p)}")
    labs = list(labels) if labels is not None else sorted(set(t) - {UNKNOWN})
    index = {lab: i for i, lab in enumerate(labs)}
    m = np.zeros((len(labs), len(labs) + 1), dtype=int)
    for a, b in zip(t, p):
        if a not in index:
            continue
        m[index[a], index.get(b, len(labs))] += 1
    return ConfusionMatrix(m, labs)


def accuracy(y_true: Any, y_pred: Any) -> float:
    t, p = _labels(y_true, "y_true"), _labels(y_pred, "y_pred")
    if len(t) != len(p) or not t:
        raise InvalidInputError("y_true and y_pred must be non-empty and of equal length")
    return float(np.mean([a == b for a, b in zip(t, p)]))


def boundary_error(segments: Sequence[Segment], truth: Sequence[Segment]) -> float:
    """Mean distance in frames from every internal ground-truth boundary to the nearest
    predicted boundary (0 when the truth has no internal boundary)."""
    pred = sorted({s.start for s in segments[1:]} | {s.stop for s in segments[:-1]})
    true = sorted({s.start for s in truth[1:]})
    if not true:
        return 0.0
    if not pred:
        first, last = truth[0].start, truth[-1].stop
        pred = [first, last]
    return float(np.mean([min(abs(b - q) for q in pred) for b in true]))
