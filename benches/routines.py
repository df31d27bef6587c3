"""Unsupervised segmentation of exercise routines of many shapes, beside hmmlearn's EM given
the true number of activities: routines put together from BasicMotions test recordings
(2 to 10 routines of 3 to 8 activities, 40 to 100 frames of each, activities repeating or
each once in its own order; seeds 0 and 1), and routines in which no recording repeats (all
80 recordings, different sessions), default parameters. Hamming distance per frame
after the best one-to-one matching of labels (lower is better).

    python benches/routines.py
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
from real_data import frame_labels, hamming_after_matching, hmm_segment  # noqa: E402

# (routines, activities per routine, "repeat" or "once", fewest frames of an activity)
SHAPES = [
    (4, 6, "repeat", 100),
    (6, 4, "once", 100),
    (2, 6, "repeat", 100),
    (10, 6, "repeat", 60),
    (5, 3, "once", 100),
    (8, 6, "repeat", 40),
    (3, 8, "repeat", 50),
]


def make(te, n, per, mode, shortest, seed):
    """Routines of ``per`` activities, each a random stretch of 'shortest' to 100 frames of a
    test recording of that activity."""
    classes = sorted(set(te.y))
    rng = np.random.default_rng(seed)
    xs, truths = [], []
    for _ in range(n):
        order = rng.permutation(classes)[:per] if mode == "once" else rng.choice(classes, per)
        parts, truth = [], []
        for c in order:
            i = rng.choice(np.flatnonzero(te.y == c))
            k = int(rng.integers(shortest, 101))
            a = int(rng.integers(0, 101 - k))
            parts.append(te.X[i][a : a + k])
            truth += [c] * k
        xs.append(np.concatenate(parts))
        truths.append(np.array(truth, dtype=object))
    return xs, truths


def main() -> int:
    warnings.filterwarnings("ignore")
    te = pm.datasets.archive("BasicMotions", "test")
    print(f"exercise routines from BasicMotions, {machine()}\n")
    print(
        "| routines | activities | kind | frames each | seed | model | states | primitives | hmmlearn, true K | one label |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    wins = 0
    for n, per, mode, shortest in SHAPES:
        for seed in (0, 1):
            xs, truths = make(te, n, per, mode, shortest, seed)
            k = len(set(np.concatenate(truths)))
            t0 = time.perf_counter()
            model = pm.PrimitiveLearner().fit(xs)
            fit_s = time.perf_counter() - t0
            ours = np.mean(
                [
                    hamming_after_matching(t, frame_labels(model.segment(x), len(x)))
                    for x, t in zip(xs, truths)
                ]
            )
            hmm = np.mean([hamming_after_matching(t, p) for t, p in zip(truths, hmm_segment(xs, k))])
            const = np.mean([hamming_after_matching(t, np.zeros(len(t))) for t in truths])
            wins += ours <= hmm
            print(
                f"| {n} | {per} | {mode} | {shortest}-100 | {seed} | "
                f"{model.structure_} | {model.n_states_} | "
                f"{ours:.3f} ({fit_s:.2f} s) | {hmm:.3f} | {const:.3f} |",
                flush=True,
            )
    print(f"\nprimitives at least as good as hmmlearn with the true K in {wins} of {2 * len(SHAPES)}")
    distinct(te)
    return 0


def distinct(te):
    """Routines in which no recording repeats: all 80 BasicMotions recordings (train and
    test, 4 activities, different sessions) shuffled and cut into routines of 3, 4 or 6."""
    tr = pm.datasets.archive("BasicMotions", "train")
    xs_all, ys_all = list(tr.X) + list(te.X), list(tr.y) + list(te.y)
    print("\nevery recording once (80 recordings of 4 activities):\n")
    print("| activities per routine | seed | routines | states | primitives | hmmlearn, true K |")
    print("|---|---|---|---|---|---|")
    for per in (6, 4, 3):
        for seed in (0, 1):
            perm = np.random.default_rng(seed).permutation(len(xs_all))
            xs, truths = [], []
            for r in range(len(xs_all) // per):
                idx = perm[r * per : (r + 1) * per]
                xs.append(np.concatenate([xs_all[i] for i in idx]))
                truths.append(np.concatenate([[ys_all[i]] * len(xs_all[i]) for i in idx]).astype(object))
            model = pm.PrimitiveLearner().fit(xs)
            ours = np.mean(
                [
                    hamming_after_matching(t, frame_labels(model.segment(x), len(x)))
                    for x, t in zip(xs, truths)
                ]
            )
            hmm = np.mean([hamming_after_matching(t, p) for t, p in zip(truths, hmm_segment(xs, 4))])
            print(f"| {per} | {seed} | {len(xs)} | {model.n_states_} | {ours:.3f} | {hmm:.3f} |", flush=True)


if __name__ == "__main__":
    raise SystemExit(main())
