"""How well "unknown" is calibrated, with default parameters:

    python benches/unknown.py

* false unknowns: the share of held-out recordings of *known* classes called "unknown"
  (standard test splits of BasicMotions, PickupGestureWiimoteZ, GunPoint; LASA 5/2; the
  tabletop simulator, clean and realistic);
* novel classes: each of (up to) three classes left out of training in turn, the share of
  its test recordings called "unknown" (a truly new action should be).

The thresholds are set on leave-one-out scores of the training recordings (see
``primitives._pooled.thresholds``).
"""

from __future__ import annotations

import os
import sys
import warnings

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import primitives as pm  # noqa: E402
from _common import machine  # noqa: E402
from primitives.experiments.thesis import make_split  # noqa: E402
from real_data import classification_sets  # noqa: E402


def main() -> int:
    warnings.filterwarnings("ignore")
    print(f"unknown calibration, {machine()}\n")
    print("| data | accuracy | known called unknown | novel called unknown (classes left out) |")
    print("|---|---|---|---|")
    for name, Xtr, ytr, Xte, yte in classification_sets():
        p = pm.PrimitiveLearner().fit(Xtr, ytr).predict(Xte)
        nov = []
        held_out = sorted(set(ytr))[:3]
        for held in held_out:
            k = ytr != held
            m = pm.PrimitiveLearner().fit([x for x, t in zip(Xtr, k) if t], ytr[k])
            pp = m.predict([x for x, v in zip(Xte, yte) if v == held])
            nov.append(float(np.mean(pp == "unknown")))
        print(
            f"| {name} | {np.mean(p == yte):.3f} | {np.mean(p == 'unknown'):.3f} | "
            f"{np.mean(nov):.2f} ({', '.join(held_out)}) |",
            flush=True,
        )
    for variant, rate in (("clean", 100.0), ("realistic", 120.0)):
        sp = make_split(0, variant=variant, rate=rate)
        demos, y = sp.take(sp.train)
        td, ty = sp.take(sp.test)
        p = pm.ObjectContextLearner(rate=rate).fit(demos, y).predict(td)
        nov = []
        for held in ("pr", "mf", "pd"):
            keep = y != held
            m = pm.ObjectContextLearner(rate=rate).fit([d for d, k in zip(demos, keep) if k], y[keep])
            pp = m.predict([d for d, t in zip(td, ty) if t == held])
            nov.append(float(np.mean(pp == "unknown")))
        print(
            f"| tabletop, {variant} (simulated) | {np.mean(p == ty):.3f} | {np.mean(p == 'unknown'):.3f} | "
            f"{np.mean(nov):.2f} (pr, mf, pd) |",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
