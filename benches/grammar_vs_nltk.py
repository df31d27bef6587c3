"""Best-parse log-probabilities of the learned chess grammar: primitives' right-linear
parser against NLTK's ViterbiParser, in one process, on every training path.
Run: python benches/grammar_vs_nltk.py"""

from __future__ import annotations

import math
import sys

import nltk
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
    return 0


if __name__ == "__main__":
    sys.exit(main())
