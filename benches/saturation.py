"""Model size and fit cost as the demonstrations grow, on the tabletop simulator (simulated
data), defaults, pooled models (the default) beside the thesis's per-demonstration merging
(``pooling="none"``):

    python benches/saturation.py [--variant realistic|clean] [--max 8]

For 1x, 2x, 4x, 8x the Table 5.1 counts of simple actions (70 % of each for training): states,
action classes (Alg. 5.4.1), fit seconds, and exact recognition of the held-out 30 %.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import primitives as pm  # noqa: E402
from _common import machine  # noqa: E402
from primitives.experiments.thesis import make_split  # noqa: E402


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--variant", default="realistic", choices=["realistic", "clean"])
    p.add_argument("--max", type=int, default=8, help="largest multiple of the Table 5.1 counts")
    args = p.parse_args(argv)
    rate = 120.0 if args.variant == "realistic" else 100.0
    print(f"saturation on the {args.variant} tabletop simulator (simulated data), {machine()}\n")
    print("| demonstrations | pooling | states | classes | fit (s) | s per demo | exact |")
    print("|---|---|---|---|---|---|---|")
    mult = 1
    while mult <= args.max:
        sp = make_split(
            0,
            variant=args.variant,
            rate=rate,
            simple={k: v * mult for k, v in pm.datasets.TABLE_5_1_SIMPLE.items()},
        )
        demos, y = sp.take(sp.train)
        td, ty = sp.take(sp.test)
        for pooling in ("type", "none"):
            t = time.perf_counter()
            m = pm.ObjectContextLearner(rate=rate, pooling=pooling).fit(demos, y)
            dt = time.perf_counter() - t
            ol = m.object_learner_
            acc = float(np.mean(m.predict(td) == ty))
            print(
                f"| {len(demos)} ({mult}x) | {pooling} | {ol.n_states_} | {len(ol.action_classes_)} | "
                f"{dt:.2f} | {1e3 * dt / len(demos):.1f} ms | {acc:.3f} |",
                flush=True,
            )
        mult *= 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
