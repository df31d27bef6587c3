"""Best-parse log-probabilities of the learned chess grammar: primitives' Rust right-linear
engine against NLTK's ViterbiParser, in one process: every training path, then streams of
1-12 actions under the stream grammar (S -> ACTION S | ACTION), then 10^3..10^6 primitives
(ours only). Run: python benches/grammar_vs_nltk.py"""

from __future__ import annotations

import math
import sys
import time

import nltk
import numpy as np
import primitives as pm
from _common import best_of, machine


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
    t_ours, t_nltk = best_of(ours_all), best_of(nltk_all, repeat=1)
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
        t_ours = best_of(lambda: stream.logprob(tokens))
        t0 = time.perf_counter()
        tree = next(iter(sparser.parse(tokens)), None)
        t_nltk = time.perf_counter() - t0
        assert tree is not None and abs(math.log(tree.prob()) - ours) < 1e-9
        print(
            f"stream of {k:2d} actions ({len(tokens):3d} primitives): ours {t_ours * 1e3:.3f} ms, "
            f"NLTK {t_nltk * 1e3:.1f} ms, ratio {t_nltk / t_ours:.0f}x, identical log-probabilities"
        )
    for n in (10**3, 10**4, 10**5, 10**6):
        tokens = []
        while len(tokens) < n:
            tokens.extend(paths[int(rng.integers(0, len(paths)))])
        t = best_of(lambda: stream.logprob(tokens), repeat=1 if n >= 10**6 else 3)
        print(f"{len(tokens):8d} primitives: {t * 1e3:8.1f} ms ({len(tokens) / t / 1e6:.1f} M primitives/s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
