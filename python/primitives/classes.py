"""Action classes from primitive paths (thesis Alg. 5.4.1 and 5.4.2).

Distinct primitive paths are grouped into classes. ``grouping="equal"`` (Alg. 5.4.2): one
class per distinct path. ``grouping="subset"`` (Alg. 5.4.1, the thesis's default): a path
that is a prefix of a longer one belongs to the longer one's class, so pushing an object
one, two or three squares in one direction is one action. The class of a prefix shared by
several maximal paths is the one with the most training sequences (ties: the first in the
canonical order), which makes the grouping independent of the order of the data.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from typing import Optional

Path = tuple[str, ...]


@dataclass
class ActionClass:
    """One action class: its member paths (the longest first), its training sequences and,
    when labels were given, the majority label."""

    index: int
    paths: list[Path]
    n_train: int = 0
    label: str = ""
    label_counts: dict[str, int] = field(default_factory=dict)

    @property
    def path(self) -> Path:
        """The maximal path of the class."""
        return self.paths[0]


def _is_prefix(a: Path, b: Path) -> bool:
    return len(a) < len(b) and b[: len(a)] == a


def group_paths(
    train_paths: list[Path], grouping: str, y: Optional[list[str]] = None
) -> tuple[list[ActionClass], dict[Path, int]]:
    """Groups the primitive paths of the training sequences into classes.

    Returns the classes (canonically ordered by their maximal path) and a map from every
    distinct training path to its class index.
    """
    counts = Counter(p for p in train_paths if p)
    distinct = sorted(counts, key=lambda p: (-len(p), p))
    if grouping == "equal":
        heads = sorted(distinct)
    else:
        heads = sorted(p for p in distinct if not any(_is_prefix(p, q) for q in distinct))
    head_index = {h: i for i, h in enumerate(heads)}
    # training sequences per head, counting only exact members first
    head_weight = {h: counts[h] for h in heads}
    of: dict[Path, int] = {}
    for p in sorted(distinct, key=lambda p: (len(p), p)):
        if p in head_index:
            of[p] = head_index[p]
            continue
        cands = [h for h in heads if _is_prefix(p, h)]
        best = max(cands, key=lambda h: (head_weight[h], -head_index[h]))
        of[p] = head_index[best]
    classes = [ActionClass(index=i, paths=[h]) for i, h in enumerate(heads)]
    for p, c in sorted(of.items(), key=lambda kv: (-len(kv[0]), kv[0])):
        if p != classes[c].path:
            classes[c].paths.append(p)
    labels: dict[int, Counter] = {i: Counter() for i in range(len(classes))}
    for k, p in enumerate(train_paths):
        if not p:
            continue
        c = of[p]
        classes[c].n_train += 1
        if y is not None:
            labels[c][y[k]] += 1
    for ac in classes:
        if y is not None and labels[ac.index]:
            # majority label; ties go to the alphabetically first
            ac.label = min(labels[ac.index].items(), key=lambda kv: (-kv[1], kv[0]))[0]
            ac.label_counts = dict(labels[ac.index])
        else:
            ac.label = f"c{ac.index + 1}"
    return classes, of


def match_path(path: Path, classes: list[ActionClass], of: dict[Path, int], grouping: str) -> Optional[int]:
    """Class of a decoded primitive path by the thesis's literal rule: an exact known path,
    or under ``"subset"`` a prefix of a class's maximal path. None means unknown."""
    if path in of:
        return of[path]
    if grouping != "subset" or not path:
        return None
    cands = [c for c in classes if _is_prefix(path, c.path)]
    if not cands:
        return None
    return max(cands, key=lambda c: (c.n_train, -c.index)).index
