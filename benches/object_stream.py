"""The object-context stream on a long tabletop session: 200 manipulations one after another
(each starting where the last left the object and the hand, as a person at the table does),
recognised live by ``ObjectContextLearner.stream()``, pushed in chunks of a given number of
frames (best of three runs per chunk size). Reports frames per second, the edit
accuracy of the recognised actions against the truth, and the latency from an action's end
to its event. Simulated data (``pm.datasets.tabletop``), 100 Hz.

    python benches/object_stream.py [--actions 200] [--chunks 1000,100,10]
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np
import primitives as pm
from _common import machine

RATE = 100.0


def session(demos: list[pm.Demonstration]) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """The demonstrations as one continuous recording (hand, object) and the stream frame at
    which each one ends."""
    hands, objs, ends = [], [], []
    at_obj, at_hand, n = None, None, 0
    for d in demos:
        o, h = d.obj.copy(), d.hand.copy()
        if at_obj is not None:
            o[:, :3] += at_obj - o[0, :3]
            h += at_hand - h[0]
        hands.append(h)
        objs.append(o)
        at_obj, at_hand = o[-1, :3], h[-1]
        n += len(o)
        ends.append(n)
    return np.concatenate(hands), np.concatenate(objs), ends


def edit_accuracy(truth: list[str], got: list[str]) -> float:
    """1 - Levenshtein distance / len(truth)."""
    prev = list(range(len(got) + 1))
    for i, a in enumerate(truth, 1):
        cur = [i] + [0] * len(got)
        for j, b in enumerate(got, 1):
            cur[j] = min(prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + (a != b))
        prev = cur
    return 1.0 - prev[-1] / len(truth)


def run(
    model: pm.ObjectContextLearner, hand: np.ndarray, obj: np.ndarray, chunk: int
) -> tuple[float, list, list[int]]:
    """Seconds, the action events, and for each the stream frame count when it came out."""
    rec = model.stream()
    actions, emitted = [], []
    t = time.perf_counter()
    for a in range(0, len(obj), chunk):
        for e in rec.push(hand[a : a + chunk], obj[a : a + chunk]):
            if e.kind == "action":
                actions.append(e)
                emitted.append(min(a + chunk, len(obj)))
    for e in rec.close():
        if e.kind == "action":
            actions.append(e)
            emitted.append(len(obj))
    return time.perf_counter() - t, actions, emitted


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--actions", type=int, default=200)
    ap.add_argument("--chunks", default="1000,100,10")
    args = ap.parse_args(argv)
    print(machine())
    train = pm.datasets.tabletop(random_state=0, complex={})
    model = pm.ObjectContextLearner(rate=RATE).fit(train.X, train.y)
    # new demonstrations of new subjects, simple actions, in a random order
    test = pm.datasets.tabletop(random_state=1, complex={}, n_subjects=26)
    order = np.random.default_rng(0).permutation(len(test.X))[: args.actions]
    demos = [test.X[i] for i in order]
    truth = [str(test.y[i]) for i in order]
    hand, obj, _ = session(demos)
    minutes = len(obj) / RATE / 60
    print(
        f"session: {len(demos)} manipulations, {len(obj)} frames ({minutes:.1f} min at {RATE:g} Hz); "
        f"model fitted on {len(train.X)} demonstrations"
    )
    offline = list(model.predict(demos))
    print(f"predict() of the demonstrations one by one: accuracy {np.mean(np.array(offline) == truth):.3f}")
    print(
        "| chunk (frames) | time | frames/s | actions found | edit accuracy | latency after the action's end, median / max |"
    )
    print("|---|---|---|---|---|---|")
    for chunk in [int(v) for v in args.chunks.split(",")]:
        runs = [run(model, hand, obj, chunk) for _ in range(3)]  # the best of three
        secs = min(r[0] for r in runs)
        _, actions, emitted = runs[0]
        names = [e.name for e in actions]
        lag = np.asarray(emitted) - np.asarray([e.stop for e in actions])
        print(
            f"| {chunk} | {secs:.2f} s | {len(obj) / secs / 1e3:.0f} k | {len(actions)} of {len(truth)} "
            f"| {edit_accuracy(truth, names):.3f} | {np.median(lag) / RATE:.2f} s / {lag.max() / RATE:.2f} s |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
