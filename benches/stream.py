"""Stream recogniser throughput, latency and memory (target: >= 1,000,000 frames/s per
core on a typical learned model, flat memory over 10^7 frames, events equal to the offline
result). Streams are random sequences of held-out chess moves (2-D, 100 frames per square)
pushed in chunks of 1,000 frames; the process's peak resident memory is read after each 10x
step. Run: python benches/stream.py [--frames 10000000]"""

from __future__ import annotations

import argparse
import math
import resource
import sys
import time

import numpy as np
import primitives as pm
from _common import machine


def rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=10**7)
    args = ap.parse_args()
    print(machine())
    X, y = pm.datasets.chess_moves()
    model = pm.PrimitiveLearner(grouping="equal").fit(X, y)
    print(f"model: {model.n_states_} states, {len(set(map(tuple, model.paths_)))} distinct primitive paths")
    rng = np.random.default_rng(0)
    pool = np.concatenate([X[i] for i in rng.integers(0, len(X), 3000)])  # ~460k frames
    # equality with the offline decoding on a 50,000-frame stream, for every beam measured
    probe = pool[:50000]
    for beam in (math.inf, 500.0, 200.0):
        rec = model.stream(beam=beam)
        ev = []
        for a in range(0, len(probe), 1000):
            ev += rec.push(probe[a : a + 1000])
        ev += rec.close()
        off = model.stream(beam=beam).decode_offline(probe)
        exact = model.stream(beam=math.inf).decode_offline(probe)
        print(
            f"beam {beam:g}: online events == offline events: {ev == off}; == exact decoding: {ev == exact}"
            f" ({sum(e.kind == 'action' for e in ev)} actions)"
        )
    for beam in (math.inf, 500.0, 200.0):
        rec = model.stream(beam=beam)
        pushed, lag_max, lags = 0, 0, []
        t0 = time.perf_counter()
        next_report = 10**5
        base_rss = rss_mb()
        while pushed < args.frames:
            a = pushed % (len(pool) - 1000)
            rec.push(pool[a : a + 1000])
            pushed += 1000
            lag = rec.frames - rec.decided
            lag_max = max(lag_max, lag)
            lags.append(lag)
            if pushed >= next_report:
                dt = time.perf_counter() - t0
                print(
                    f"beam {beam:g}: {pushed:>11,} frames in {dt:6.1f} s ({pushed / dt:,.0f} frames/s), "
                    f"undecided frames: median {int(np.median(lags))}, max {lag_max}; "
                    f"peak RSS {rss_mb():.0f} MB (+{rss_mb() - base_rss:.0f})"
                )
                next_report *= 10
        rec.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
