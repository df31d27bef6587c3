"""Best-parse log-probabilities of the learned chess grammar: primitives' Rust right-linear
engine against NLTK's ViterbiParser, in one process: every training path, then streams of
1-12 actions under the stream grammar (S -> ACTION S | ACTION), then 10^3..10^6 primitives
(ours only); then the same streams under the stream grammar as people write it in NLTK text
(S -> ACT S | ACT, ACT -> A0 | A1 | ..., A0 -> 'p1' A0_1, ...: regular, not right-linear),
which runs as a compiled automaton. Run: python benches/grammar_vs_nltk.py"""

from __future__ import annotations

import math
import sys
import time

import nltk
import numpy as np
import primitives as pm
from _common import best_of, machine


def per_call(fn, n: int = 2000) -> float:
    """Mean seconds per call over n calls (best of 3 rounds): single calls of a few
    microseconds are below the timer's resolution."""
    best = math.inf
    for _ in range(3):
        t = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t) / n)
    return best


def nltk_style_stream_grammar(paths: list[tuple[str, ...]], p_continue: float = 0.5) -> pm.Grammar:
    """The stream grammar of ``paths`` (equally likely actions) in the shape users write."""
    w = pm.grammar.format_prob(1.0 / len(paths))
    lines = [f"S -> ACT S [{p_continue}] | ACT [{1 - p_continue}]"]
    lines.append("ACT -> " + " | ".join(f"A{i} [{w}]" for i in range(len(paths))))
    for i, prims in enumerate(paths):
        names = [f"A{i}"] + [f"A{i}_{k}" for k in range(1, len(prims))]
        for k, prim in enumerate(prims):
            rhs = f"'{prim}'" + (f" {names[k + 1]}" if k + 1 < len(prims) else "")
            lines.append(f"{names[k]} -> {rhs} [1.0]")
    # the equal weights are rounded to 10 digits: let the grammar normalise them
    return pm.Grammar.from_string("\n".join(lines) + "\n")


def main() -> int:
    print(machine())
    X, y = pm.datasets.chess_moves()
    model = pm.PrimitiveLearner(grouping="equal").fit(X, y)
    g = model.grammar_
    paths = sorted(set(model.paths_))
    parser = nltk.ViterbiParser(g.to_nltk())

    def ours_all() -> list[float]:
        return [g.logprob(p) for p in paths]

    def nltk_all() -> list[float]:
        return [math.log(next(iter(parser.parse(list(p)))).prob()) for p in paths]

    a, b = ours_all(), nltk_all()
    assert all(abs(u - v) < 1e-9 for u, v in zip(a, b)), "identical best-parse probabilities"
    t_ours, t_nltk = per_call(ours_all, 200), best_of(nltk_all, repeat=1)
    print(
        f"{len(paths)} training paths: ours {t_ours * 1e3:.2f} ms, NLTK {t_nltk * 1e3:.1f} ms, "
        f"ratio {t_nltk / t_ours:.0f}x, identical log-probabilities"
    )
    stream = g.stream(0.5)
    sparser = nltk.ViterbiParser(stream.to_nltk())
    rng = np.random.default_rng(0)
    for k in (1, 4, 12):
        tokens = [t for i in rng.integers(0, len(paths), k) for t in paths[i]]
        ours = stream.logprob(tokens)
        t_ours = per_call(lambda: stream.logprob(tokens))
        t0 = time.perf_counter()
        tree = next(iter(sparser.parse(tokens)), None)
        t_nltk = time.perf_counter() - t0
        assert tree is not None and abs(math.log(tree.prob()) - ours) < 1e-9
        print(
            f"stream of {k:2d} actions ({len(tokens):3d} primitives): ours {t_ours * 1e3:.3f} ms, "
            f"NLTK {t_nltk * 1e3:.1f} ms, ratio {t_nltk / t_ours:.0f}x, identical log-probabilities"
        )
    # a general (not right-linear) grammar: Rust CKY against NLTK's ViterbiParser
    gen = pm.Grammar.from_string(
        "S -> NP VP [1.0]\nVP -> V NP [0.6] | VP PP [0.3] | 'runs' [0.1]\n"
        "NP -> 'the' N [0.5] | NP PP [0.2] | 'it' [0.3]\nPP -> 'near' NP [1.0]\n"
        "N -> 'robot' [0.4] | 'box' [0.3] | 'table' [0.3]\nV -> 'pushes' [0.5] | 'moves' [0.5]\n"
    )
    gparser = nltk.ViterbiParser(gen.to_nltk())
    for k in (1, 3, 6):
        tokens = "the robot pushes the box".split() + "near the table".split() * k
        ours = gen.parse(tokens)
        t_ours = per_call(lambda: gen.parse(tokens), 50)
        t0 = time.perf_counter()
        tree = next(iter(gparser.parse(tokens)), None)
        t_nltk = time.perf_counter() - t0
        assert tree is not None and ours is not None and abs(math.log(tree.prob()) - ours.logprob) < 1e-9
        t_in = per_call(lambda: gen.inside_logprob(tokens), 50)
        print(
            f"general grammar, {len(tokens):2d} tokens: CKY best parse {t_ours * 1e3:.3f} ms, NLTK "
            f"{t_nltk * 1e3:.1f} ms, ratio {t_nltk / t_ours:.0f}x, identical; inside {t_in * 1e3:.3f} ms"
        )
    for n in (10**3, 10**4, 10**5, 10**6):
        tokens = []
        while len(tokens) < n:
            tokens.extend(paths[int(rng.integers(0, len(paths)))])
        t = best_of(lambda: stream.logprob(tokens), repeat=1 if n >= 10**6 else 3)
        print(f"{len(tokens):8d} primitives: {t * 1e3:8.1f} ms ({len(tokens) / t / 1e6:.1f} M primitives/s)")
    # the stream grammar as NLTK users write it: regular, compiled to an automaton
    users = nltk_style_stream_grammar(paths)
    assert users.is_regular and not users.is_right_linear
    uparser = nltk.ViterbiParser(users.to_nltk())
    for k in (1, 4, 12):
        tokens = [t for i in rng.integers(0, len(paths), k) for t in paths[i]]
        ours = users.logprob(tokens)
        t_ours = per_call(lambda: users.logprob(tokens))
        t_tree = per_call(lambda: users.parse(tokens), 200)
        t0 = time.perf_counter()
        tree = next(iter(uparser.parse(tokens)), None)
        t_nltk = time.perf_counter() - t0
        assert tree is not None and abs(math.log(tree.prob()) - ours) < 1e-9
        print(
            f"NLTK-style stream grammar, {k:2d} actions ({len(tokens):3d} primitives): ours "
            f"{t_ours * 1e3:.3f} ms ({t_tree * 1e3:.3f} ms with the tree), NLTK {t_nltk * 1e3:.1f} ms, "
            f"ratio {t_nltk / t_ours:.0f}x ({t_nltk / t_tree:.0f}x), identical log-probabilities"
        )
    for n in (10**3, 10**4, 10**5, 10**6):
        tokens = []
        while len(tokens) < n:
            tokens.extend(paths[int(rng.integers(0, len(paths)))])
        t = best_of(lambda: users.logprob(tokens), repeat=1 if n >= 10**6 else 3)
        t_tree = best_of(lambda: users.parse(tokens), repeat=1)
        print(
            f"NLTK-style stream grammar, {len(tokens):8d} primitives: {t * 1e3:8.1f} ms "
            f"({len(tokens) / t / 1e6:.1f} M primitives/s); best parse with its tree {t_tree:.2f} s"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
