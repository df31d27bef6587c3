"""PrimitiveLearner.fit cost: 400 sequences x 300 frames x 3-D, then 10x more sequences and
10x longer sequences. Run: python benches/fit_speed.py"""

from __future__ import annotations

import sys

import numpy as np
import primitives as pm
from _common import best_of, machine, repetitions


def main() -> int:
    print(machine())
    rng = np.random.default_rng(0)
    rows = []
    for n_seq, frames in [(40, 300), (400, 300), (4000, 300), (400, 3000)]:
        X = repetitions(n_seq, frames, rng)
        repeat = 3 if n_seq * frames <= 200_000 else 1
        model = pm.PrimitiveLearner()
        t = best_of(lambda: model.fit(X), repeat=repeat)
        # without the test for recurring behaviours (structure="auto" runs it on unlabelled
        # data; these are single-action sequences, so it keeps the action model)
        actions = pm.PrimitiveLearner(structure="actions")
        t_actions = best_of(lambda: actions.fit(X), repeat=repeat)
        rows.append((n_seq, frames, t, model.n_states_, len(model.primitives_)))
        print(
            f"fit {n_seq:5d} x {frames:5d} x 3-D: {t:7.3f} s  "
            f"({n_seq * frames / t / 1e6:.2f} M frames/s, {model.n_states_} states, "
            f"{len(model.primitives_)} primitives); structure='actions' {t_actions:.3f} s",
            flush=True,
        )
    base = rows[1][2]
    print(f"10x sequences: {rows[2][2] / base:.1f}x time; 10x frames: {rows[3][2] / base:.1f}x time")
    return 0


if __name__ == "__main__":
    sys.exit(main())
