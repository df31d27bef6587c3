"""Classification on the other labelled sets aeon 1.6.0 ships, beside 1-NN DTW: speech
coefficients (JapaneseVowels, 12-D) and 1-D series that are not motions (ArrowHead and
OSULeaf outlines, ItalyPowerDemand), default parameters, standard splits, at most 300 test
series (a fixed sample). Where the library stands outside the motions it is made for.

    python benches/other_sets.py
"""

from __future__ import annotations

import os
import sys
import time
import warnings

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import primitives as pm  # noqa: E402
from _common import machine  # noqa: E402
from real_data import dtw_1nn  # noqa: E402

SETS = ("JapaneseVowels", "ArrowHead", "OSULeaf", "ItalyPowerDemand")


def main() -> int:
    warnings.filterwarnings("ignore")
    print(f"other aeon sets, {machine()}\n")
    print("| data | train | d | frames | primitives (fit + predict) | called unknown | 1-NN DTW |")
    print("|---|---|---|---|---|---|---|")
    for name in SETS:
        tr, te = pm.datasets.archive(name, "train"), pm.datasets.archive(name, "test")
        Xtr, ytr, Xte, yte = list(tr.X), list(tr.y), list(te.X), np.asarray(te.y)
        if len(Xte) > 300:
            idx = np.random.default_rng(0).choice(len(Xte), 300, replace=False)
            Xte, yte = [Xte[i] for i in idx], yte[idx]
        t0 = time.perf_counter()
        pred = np.asarray(pm.PrimitiveLearner().fit(Xtr, ytr).predict(Xte))
        t_ours = time.perf_counter() - t0
        t0 = time.perf_counter()
        dtw = np.asarray(dtw_1nn(Xtr, ytr, Xte))
        t_dtw = time.perf_counter() - t0
        lens = [len(x) for x in Xtr]
        print(
            f"| {name} | {len(Xtr)} | {Xtr[0].shape[1]} | {min(lens)}-{max(lens)} | "
            f"{np.mean(pred == yte):.3f} ({t_ours:.1f} s) | {np.mean(pred == 'unknown'):.2f} | "
            f"{np.mean(dtw == yte):.3f} ({t_dtw:.1f} s) |",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
