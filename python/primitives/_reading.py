"""How a fitted model reads state paths: its primitives, its action classes, the valid paths
of the grammar-constrained decoder and its grammar, as one value (:class:`Reading`).

Each kind of model derives it from its fit state in its own way: the thesis's
per-demonstration model from the training paths (:func:`thesis_reading`), a pooled model from
its types' paths (``_pooled.reading``), a behaviour model from its behaviours
(``_behaviours.reading``). ``PrimitiveLearner`` installs the result; nothing here writes to
an estimator.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from . import _extraction
from .classes import ActionClass, group_paths
from .grammar import Grammar, action_grammar
from .graph import PrimitiveGraph
from .record import TrainingRecord

PrimitivePath = tuple[str, ...]


@dataclass(frozen=True)
class Reading:
    """The primitives and classes of a fitted model (see the module doc)."""

    extraction: _extraction.Extraction
    names: list[str]  # primitive names; a primitive's id is its index
    state_prim: dict[int, tuple[int, int]]  # state -> (primitive id, offset in it)
    primitives: dict[str, tuple[int, ...]]  # each primitive's states
    shared: set[str]  # the shared primitives
    paths: list[PrimitivePath]  # every training sequence's primitive path, in training order
    classes: list[ActionClass]
    path_class: dict[PrimitivePath, int]  # the class of each known primitive path
    valid_states: list[list[int]]  # the decoder's valid state paths
    valid_class: list[int]  # the class of each valid path
    valid_prims: list[PrimitivePath]  # the primitive path of each valid path
    graph: PrimitiveGraph
    grammar: Grammar
    # the valid paths in the states of the recognition model, where one decodes (a pooled
    # model whose types share states); None: the valid paths themselves
    decoder_paths: Optional[list[list[int]]] = None
    # types whose every path another type claims (fit warns about them)
    lost_types: list[str] = field(default_factory=list)

    @property
    def labels(self) -> np.ndarray:
        """The class labels, sorted (a classifier's ``classes_``)."""
        return np.asarray(sorted({c.label for c in self.classes}), dtype=object)


def grammar_of(
    classes: list[ActionClass], paths: list[PrimitivePath], names: list[str], probabilities: str
) -> Grammar:
    """The action grammar of the classes, each path weighted by its training count."""
    counts: dict[PrimitivePath, int] = {}
    for p in paths:
        counts[p] = counts.get(p, 0) + 1
    return action_grammar(
        [(c.index, [(p, counts.get(p, 0)) for p in c.paths]) for c in classes], names, probabilities
    )


def grouped_reading(
    ext: _extraction.Extraction,
    names: list[str],
    state_prim: dict[int, tuple[int, int]],
    primitives: dict[str, tuple[int, ...]],
    shared: set[str],
    train: list[tuple[int, ...]],
    paths: list[PrimitivePath],
    labels: Optional[list[str]],
    grouping: str,
    probabilities: str,
) -> Reading:
    """The reading whose classes group the training paths (Alg. 5.4.1/5.4.2): the thesis's
    per-demonstration model and the behaviour models. ``train`` are the training sequences'
    state paths and ``paths`` their primitive paths; each distinct primitive path is a valid
    path of the decoder, as the first training sequence that took it went."""
    classes, path_class = group_paths(paths, grouping, labels)
    valid: dict[PrimitivePath, tuple[int, ...]] = {}
    for sp, pp in zip(train, paths):
        valid.setdefault(pp, sp)
    valid_prims = sorted(valid)
    graph = PrimitiveGraph(((c.label, p) for c in classes for p in c.paths), shared)
    return Reading(
        extraction=ext,
        names=names,
        state_prim=state_prim,
        primitives=primitives,
        shared=shared,
        paths=paths,
        classes=classes,
        path_class=path_class,
        valid_states=[list(valid[p]) for p in valid_prims],
        valid_class=[path_class[p] for p in valid_prims],
        valid_prims=valid_prims,
        graph=graph,
        grammar=grammar_of(classes, paths, names, probabilities),
    )


def thesis_reading(state: TrainingRecord, primitives: str, grouping: str, probabilities: str) -> Reading:
    """The reading of a per-demonstration model: the primitives partition the training
    demonstrations' paths ("shared" across their labels; without labels every distinct path
    its own owner) and the classes group them."""
    train = [tuple(p) for p in state.train_state_paths]
    labels = state.train_labels
    owner_names = [str(v) for v in labels] if labels is not None else [repr(p) for p in train]
    index = {v: i for i, v in enumerate(sorted(set(owner_names)))}
    ext = _extraction.extract(train, [index[v] for v in owner_names], primitives)
    return grouped_reading(
        ext,
        list(ext.names),
        ext.state_prim,
        dict(zip(ext.names, ext.states)),
        set(ext.shared),
        train,
        list(ext.paths),
        labels,
        grouping,
        probabilities,
    )
