"""Viterbi decoding against hmmlearn (target: >= 150x, identical paths), side by side in one
process. Two learned left-right 6-D models, each with the identical hmmlearn.GaussianHMM built
from our means_, covars_, transmat_ and startprob_:

- about 200 states: held-out repetitions as many 300-frame sequences (``lengths=``);
- about 100 states: one sequence of 10^5 frames.

Each case runs hmmlearn and ours in alternation (two rounds; ours best of 3 per round) and
takes the best time of each, so both see the same state of a shared machine; paths must be
identical. Then beams, and how our cost grows over 10x steps of one sequence.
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


def learned(n_proto: int) -> tuple[pm.PrimitiveLearner, list[np.ndarray], object]:
    """Our model fitted on 12 repetitions of each of ``n_proto`` random paths, the held-out
    repetitions, and the identical hmmlearn model."""
    from hmmlearn import hmm

    X_all, y_all = trajectories(n_proto, 15, 300, 0)
    X = [x for i, x in enumerate(X_all) if i % 15 < 12]
    y = [v for i, v in enumerate(y_all) if i % 15 < 12]
    Xt = [x for i, x in enumerate(X_all) if i % 15 >= 12]
    model = pm.PrimitiveLearner(alpha=1.3).fit(X, y)
    n = model.n_states_
    ref = hmm.GaussianHMM(n_components=n, covariance_type="full", init_params="", params="")
    ref.n_features = 6
    ref.startprob_ = model.startprob_
    ref.transmat_ = model.transmat_.toarray()
    ref.means_ = model.means_
    ref.covars_ = model.covars_
    return model, Xt, ref


def side_by_side(model: pm.PrimitiveLearner, ref: object, x: np.ndarray, lengths: list[int] | None) -> tuple:
    """Best times of hmmlearn and ours over two alternating rounds, and both results."""
    t_ref = t_ours = np.inf
    for _ in range(2):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # log(0) of the absent transitions
            t0 = time.perf_counter()
            lp_ref, path_ref = ref.decode(x, lengths=lengths, algorithm="viterbi")
            t_ref = min(t_ref, time.perf_counter() - t0)
        for _ in range(3):
            t0 = time.perf_counter()
            lp_ours, path_ours = model.decode(x, lengths=lengths)
            t_ours = min(t_ours, time.perf_counter() - t0)
    same = int(np.sum(path_ours == path_ref))
    print(
        f"{len(x)} frames: hmmlearn {t_ref:.2f} s ({len(x) / t_ref:,.0f} frames/s), "
        f"primitives {t_ours * 1e3:.1f} ms ({len(x) / t_ours:,.0f} frames/s), ratio {t_ref / t_ours:.0f}x; "
        f"paths identical on {same}/{len(x)} frames, log-probabilities {lp_ref:.6f} vs {lp_ours:.6f}"
    )
    assert same == len(x), "paths differ"
    assert abs(lp_ref - lp_ours) <= 1e-9 * abs(lp_ref)
    return t_ref, path_ref


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=20000, help="frames of the many-sequence case")
    args = ap.parse_args()

    print(machine())
    model, Xt, ref = learned(8)  # about 200 states
    print(f"model: {model.n_states_} states, 6-D, {model.transmat_.nnz} transitions (left-right, merged)")
    rng = np.random.default_rng(2)
    stream = np.concatenate([Xt[i] for i in rng.integers(0, len(Xt), args.frames // 300 + 1)])[: args.frames]
    # one action after another: our model has no loop back to the start, so each 300-frame
    # action is its own sequence in both (a list of sequences = hmmlearn's lengths=)
    lengths = [300] * (len(stream) // 300)
    stream = stream[: sum(lengths)]
    parts = np.split(stream, np.cumsum(lengths)[:-1])
    print(f"{len(lengths)} sequences of 300 frames, decoded in one call (lengths=; both cores):")
    t_ref, path_ref = side_by_side(model, ref, stream, lengths)
    t0 = time.perf_counter()
    serial = [model.decode(x) for x in parts]
    t_serial = time.perf_counter() - t0
    _, path_ours = model.decode(stream, lengths=lengths)
    assert np.array_equal(np.concatenate([p for _, p in serial]), path_ours), "parallel == serial"
    print(
        f"  one call per sequence instead (one core): {t_serial * 1e3:.1f} ms, ratio {t_ref / t_serial:.0f}x"
    )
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
    # one long sequence on a model of about 100 states: emissions computed ahead on the
    # second core while the first runs the recursion
    small, Xs, ref_small = learned(4)
    print(f"model: {small.n_states_} states, 6-D, {small.transmat_.nnz} transitions; one sequence:")
    one = np.concatenate([Xs[i] for i in rng.integers(0, len(Xs), 10**5 // 300 + 1)])[: 10**5]
    side_by_side(small, ref_small, one, None)
    # cost growth of our decoder: one long sequence, 10x steps
    long = np.concatenate([Xt[i] for i in rng.integers(0, len(Xt), 34000)])
    for t in (10**4, 10**5, 10**6, 10**7):
        x = long[:t] if t <= len(long) else np.concatenate([long] * (t // len(long) + 1))[:t]
        t0 = time.perf_counter()
        model.decode(x)
        dt = time.perf_counter() - t0
        print(f"one sequence of {t:>10,} frames: {dt:7.2f} s ({t / dt:,.0f} frames/s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
