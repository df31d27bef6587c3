"""Viterbi decoding against hmmlearn (target: >= 150x on the same 200-state 6-D model,
identical paths). Fits a left-right model on 6-D repetitions, builds the identical
hmmlearn.GaussianHMM from our means_, covars_, transmat_ and startprob_, decodes the same
long stream with both in one process, checks that the paths agree and prints the ratio; then
shows how our cost grows over 10x steps of the stream length.
Run: python benches/viterbi_vs_hmmlearn.py [--frames 20000]"""

from __future__ import annotations

import os

# OpenBLAS worker threads spin for a while after every numpy call and steal the second core
# from our decoding threads; hmmlearn's Viterbi is single-threaded C and does not use them.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402

import numpy as np  # noqa: E402
import primitives as pm  # noqa: E402
from _common import machine  # noqa: E402


def trajectories(n_proto: int, reps: int, t: int, seed: int) -> tuple[list[np.ndarray], list[str]]:
    """Noisy repetitions of smooth random 6-D paths (joint angles or marker sets)."""
    rng = np.random.default_rng(seed)
    X, y = [], []
    for p in range(n_proto):
        steps = np.cumsum(rng.normal(size=(t, 6)) * 0.3, axis=0)
        proto = np.cumsum(steps, axis=0) / t * 4
        for _ in range(reps):
            warp = np.clip(np.linspace(0, 1, t) + 0.02 * np.sin(np.linspace(0, 3, t) + rng.normal()), 0, 1)
            idx = (warp * (t - 1)).round().astype(int)
            X.append(proto[idx] + rng.normal(scale=0.05, size=(t, 6)))
            y.append(f"a{p}")
    return X, y


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=20000, help="stream length decoded by hmmlearn")
    args = ap.parse_args()
    from hmmlearn import hmm

    print(machine())
    X_all, y_all = trajectories(8, 15, 300, 0)
    # 12 repetitions of each path to learn, 3 held out for the stream
    X = [x for i, x in enumerate(X_all) if i % 15 < 12]
    y = [v for i, v in enumerate(y_all) if i % 15 < 12]
    Xt = [x for i, x in enumerate(X_all) if i % 15 >= 12]
    model = pm.PrimitiveLearner(alpha=1.3).fit(X, y)  # about 200 states
    n = model.n_states_
    print(f"model: {n} states, 6-D, {model.transmat_.nnz} transitions (left-right, merged)")
    ref = hmm.GaussianHMM(n_components=n, covariance_type="full", init_params="", params="")
    ref.n_features = 6
    ref.startprob_ = model.startprob_
    ref.transmat_ = model.transmat_.toarray()
    ref.means_ = model.means_
    ref.covars_ = model.covars_
    rng = np.random.default_rng(2)
    stream = np.concatenate([Xt[i] for i in rng.integers(0, len(Xt), args.frames // 300 + 1)])[: args.frames]
    # one action after another as one long sequence: our model has no loop back to the start,
    # so decode each 300-frame action separately in both (a list of sequences = hmmlearn's lengths=)
    lengths = [300] * (len(stream) // 300)
    stream = stream[: sum(lengths)]
    parts = np.split(stream, np.cumsum(lengths)[:-1])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # log(0) of the absent transitions
        t0 = time.perf_counter()
        lp_ref, path_ref = ref.decode(stream, lengths=lengths, algorithm="viterbi")
        t_ref = time.perf_counter() - t0
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        lp_ours, path_ours = model.decode(stream, lengths=lengths)
        best = min(best, time.perf_counter() - t0)
    t0 = time.perf_counter()
    serial = [model.decode(x) for x in parts]
    t_serial = time.perf_counter() - t0
    assert np.array_equal(np.concatenate([p for _, p in serial]), path_ours), "parallel == serial"
    print(
        f"one call per sequence (serial): {t_serial * 1e3:.1f} ms; batch with lengths= (parallel): {best * 1e3:.1f} ms"
    )
    same = int(np.sum(path_ours == path_ref))
    print(
        f"{len(stream)} frames: hmmlearn {t_ref:.2f} s ({len(stream) / t_ref:,.0f} frames/s), "
        f"primitives {best * 1e3:.1f} ms ({len(stream) / best:,.0f} frames/s), ratio {t_ref / best:.0f}x; "
        f"paths identical on {same}/{len(stream)} frames, log-probabilities {lp_ref:.6f} vs {lp_ours:.6f}"
    )
    assert same == len(stream), "paths differ"
    assert abs(lp_ref - lp_ours) <= 1e-6 * abs(lp_ref)
    for beam in (100.0, 30.0):
        model.set_params(beam=beam)
        best_b = np.inf
        for _ in range(3):
            t0 = time.perf_counter()
            lp_b, path_b = model.decode(stream, lengths=lengths)
            best_b = min(best_b, time.perf_counter() - t0)
        model.set_params(beam=None)
        print(
            f"  with beam={beam:g} nats: {best_b * 1e3:.1f} ms ({len(stream) / best_b:,.0f} frames/s), "
            f"ratio {t_ref / best_b:.0f}x; paths identical to hmmlearn on "
            f"{int(np.sum(path_b == path_ref))}/{len(stream)} frames, log-probability {lp_b:.6f}"
        )
    # cost growth of our decoder: one long sequence, 10x steps
    long = np.concatenate([Xt[i] for i in rng.integers(0, len(Xt), 34000)])
    for t in (10**4, 10**5, 10**6, 10**7):
        x = long[:t] if t <= len(long) else np.concatenate([long] * (t // len(long) + 1))[:t]
        t0 = time.perf_counter()
        lp, _ = model.model_.decode([np.ascontiguousarray(x / model.scale_)])[0]
        dt = time.perf_counter() - t0
        print(f"one sequence of {t:>10,} frames: {dt:7.2f} s ({t / dt:,.0f} frames/s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
