"""Incremental learning cost: ten ``partial_fit`` calls against one ``fit`` of the same data.

    python benches/partial_fit.py [--max 4]

For the built-in chess moves and the realistic tabletop simulator (simulated data; 1x, 2x, 4x
the Table 5.1 counts of simple actions, object-context learner), the demonstrations in a
shuffled order are given in ten equal chunks. Two settings:

* defaults: one ``fit`` derives the covering and chooses the granularity from all the data; the
  first ``partial_fit`` derives them from its chunk, later calls keep them. The models can
  differ; the grouping of the training demonstrations into primitive paths is compared
  with the adjusted Rand index.
* covering given (``fit_state().covering()`` of the one fit): every call builds the model one
  fit gives (checked: the same model file bytes at the end).

Each row prints the one fit's time, the ten calls' total and the ratio, and the time of the
first and the last call. A labelled call leaves the pooled model to be built at its first
use (``primitives._deferred``), so the last call's time includes the first use after it
(``n_states_``), which builds the model of all the data: ten calls cost ten coverings of a
tenth and one build. The third setting uses the model after every call (as a loop of
learning and recognising does): each use then builds from the statistics of every
sequence so far (exactness), so the cost grows with the data seen, about
``sum_k k/10 = 5.5`` builds of all the data plus ten coverings of a tenth.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from typing import Any, Callable

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import primitives as pm  # noqa: E402
from _common import machine  # noqa: E402
from primitives.experiments.thesis import make_split  # noqa: E402
from primitives.persistence import to_bytes  # noqa: E402
from sklearn.metrics import adjusted_rand_score  # noqa: E402


def inner_of(model: Any) -> Any:
    """The PrimitiveLearner of a model (an ObjectContextLearner's object-space learner)."""
    return getattr(model, "object_learner_", model)


def _paths_by_demo(model: Any, order: np.ndarray) -> list[tuple[str, ...]]:
    """The primitive path of each demonstration, in the order of the data set (``order`` is
    the order the model saw them in)."""
    inner = inner_of(model)
    out: list[tuple[str, ...]] = [()] * len(order)
    for k, i in enumerate(order):
        out[int(i)] = tuple(inner.paths_[k])
    return out


def _ari(a: list[tuple[str, ...]], b: list[tuple[str, ...]]) -> float:
    ids: dict[Any, int] = {}
    return float(
        adjusted_rand_score(
            [ids.setdefault(("a", p), len(ids)) for p in a], [ids.setdefault(("b", p), len(ids)) for p in b]
        )
    )


def run(title: str, make: Callable[..., Any], X: list[Any], y: list[str]) -> None:
    rng = np.random.default_rng(0)
    perm = rng.permutation(len(X))
    chunks = np.array_split(perm, 10)
    ident = np.arange(len(X))
    t0 = time.perf_counter()
    one = make().fit(X, y)
    t_fit = time.perf_counter() - t0
    cov = one.fit_state().covering()
    settings = (
        ("defaults", {}, False),
        ("covering given", cov, False),
        ("covering given, used after every call", cov, True),
    )
    for setting, kw, use_each in settings:
        ref, t_ref = one, t_fit
        if kw:
            t0 = time.perf_counter()
            ref = make(**kw).fit(X, y)
            t_ref = time.perf_counter() - t0
        inc = make(**kw)
        calls = []
        for k, c in enumerate(chunks):
            t0 = time.perf_counter()
            inc.partial_fit([X[i] for i in c], [y[i] for i in c])
            if use_each or k == len(chunks) - 1:
                # the first use builds a model the calls left unbuilt (primitives._deferred)
                _ = inner_of(inc).n_states_
            calls.append(time.perf_counter() - t0)
        total = sum(calls)
        same = (
            f"same file bytes: {to_bytes(inc) == to_bytes(ref)}"
            if kw
            else f"ARI {_ari(_paths_by_demo(inc, perm), _paths_by_demo(ref, ident)):.3f}"
        )
        print(
            f"| {title} | {len(X)} | {setting} | {t_ref:.2f} s | {total:.2f} s | {total / t_ref:.2f}x | "
            f"{calls[0]:.3f} s / {calls[-1]:.3f} s | {same} |",
            flush=True,
        )


def main(argv: Any = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--max", type=int, default=4, help="largest multiple of the Table 5.1 counts")
    args = p.parse_args(argv)
    print(f"ten partial_fit calls against one fit, {machine()}\n")
    print("| data | demonstrations | setting | one fit | ten calls | ratio | first / last call | result |")
    print("|---|---|---|---|---|---|---|---|")
    X, y = pm.datasets.chess_moves()
    run("chess moves", pm.PrimitiveLearner, list(X), [str(v) for v in y])
    mult = 1
    while mult <= args.max:
        sp = make_split(
            0,
            variant="realistic",
            rate=120.0,
            simple={k: v * mult for k, v in pm.datasets.TABLE_5_1_SIMPLE.items()},
        )
        demos, labels = sp.take(sp.train)
        run(
            f"tabletop realistic {mult}x (simulated)",
            lambda **kw: pm.ObjectContextLearner(rate=120.0, **kw),
            list(demos),
            [str(v) for v in labels],
        )
        mult *= 2
    four_chunks_on_recordings()
    return 0


def four_chunks_on_recordings() -> None:
    """The labelled real recordings aeon ships, in 4 shuffled chunks with default parameters:
    how far the grouping of the training recordings into primitive paths is from one fit's
    (the first call derives the covering and the granularity from its quarter)."""
    import warnings

    print("\n4 shuffled chunks, default parameters, real recordings (training splits):\n")
    print(
        "| data | recordings | ARI (seeds 0, 1) | granularity: one fit / first chunk | states: one fit / chunks |"
    )
    print("|---|---|---|---|---|")
    for name in ("BasicMotions", "GunPoint", "PickupGestureWiimoteZ", "JapaneseVowels"):
        tr = pm.datasets.archive(name, "train")
        X, y = list(tr.X), [str(v) for v in tr.y]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            one = pm.PrimitiveLearner().fit(X, y)
            aris, grans, states = [], [], []
            for seed in (0, 1):
                perm = np.random.default_rng(seed).permutation(len(X))
                inc = pm.PrimitiveLearner()
                for c in np.array_split(perm, 4):
                    inc.partial_fit([X[i] for i in c], [y[i] for i in c])
                aris.append(_ari(_paths_by_demo(inc, perm), _paths_by_demo(one, np.arange(len(X)))))
                grans.append(inc.fit_state_.granularity)
                states.append(inc.n_states_)
        print(
            f"| {name} | {len(X)} | {aris[0]:.3f}, {aris[1]:.3f} | {one.fit_state_.granularity:g} / "
            f"{', '.join(f'{g:g}' for g in grans)} | {one.n_states_} / {', '.join(map(str, states))} |",
            flush=True,
        )


if __name__ == "__main__":
    sys.exit(main())
