"""Best-parse log-probabilities of the learned chess grammar: primitives' right-linear
parser against NLTK's ViterbiParser, in one process, on every training path and on streams
of several concatenated paths. Run: python benches/grammar_vs_nltk.py"""

from __future__ import annotations

import math
import sys

import nltk
import primitives as pm
from _common import best_of, machine
from primitives.grammar import Grammar


def main() -> int:
    print(machine())
    X, y = pm.datasets.chess_moves()
    g = pm.PrimitiveLearner(grouping="equal").fit(X, y).grammar_
    paths = sorted(set(pm.PrimitiveLearner(grouping="equal").fit(X, y).paths_))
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
    # streams: S -> PATH S | PATH
    text = g.to_string().replace("S ->", "A0 ->", 1)
    stream = Grammar.from_string("S -> A0 S [0.5] | A0 [0.5]\n" + text)
    for k in (1, 4, 12):
        tokens = [t for p in paths[:k] for t in p]
        t_ours = best_of(lambda: stream.parse(tokens))
        sp = nltk.ViterbiParser(stream.to_nltk())
        t_nltk = best_of(lambda: next(iter(sp.parse(tokens)), None), repeat=1)
        print(
            f"stream of {k:2d} actions ({len(tokens):3d} primitives): ours {t_ours * 1e3:.2f} ms "
            f"(NLTK route: grammar is not right-linear), NLTK {t_nltk * 1e3:.1f} ms"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
