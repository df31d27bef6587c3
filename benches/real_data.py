"""Real recordings, side by side with the peers a user would pick instead, in one process.

    python benches/real_data.py            # every study
    python benches/real_data.py --only classification

Classification (standard train/test splits, default parameters everywhere):
  * BasicMotions (smart watch accelerometer + gyroscope, 6-D, 4 activities, 40/40),
    PickupGestureWiimoteZ (Wii remote z acceleration, 1-D, 10 gestures, 50/50),
    GunPoint (hand x position, 1-D, 2 gestures, 50/150): the UCR/UEA archive files shipped
    inside the aeon 1.6.0 wheel, read offline;
  * LASA handwriting (2-D, 30 shapes, 7 demonstrations each): 5 for training, 2 held out.
  Peers: 1-NN DTW (aeon's dtw_distance, full window), and hmmlearn's GaussianHMM fitted per
  class by EM (5 states, diagonal covariances, best of 3 seeds), the class of the highest
  log-likelihood.
Segmentation (unsupervised: no labels, one model of all the recordings):
  * CMU motion capture, subject 131 (data/cmu-bvh: start, walk or hop, stop), features: the
    root height and the joint angles (degrees); truth per frame from the root's horizontal
    speed (moving above 20 % of the recording's 95th percentile, smoothed over 0.5 s);
  * exercise routines made of BasicMotions test recordings (6 recordings each, activities in
    a seeded random order, repeats allowed).
  Score: the per-frame Hamming distance after the best one-to-one matching of our labels to
  the true ones (extra labels count as errors). Peer: hmmlearn EM with the true number of
  behaviours.
"""

from __future__ import annotations

import argparse
import logging
import os
import pathlib
import sys
import time
import warnings

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import primitives as pm  # noqa: E402
from _common import machine  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]


def dtw_1nn(Xtr, ytr, Xte):
    from aeon.distances import dtw_distance

    pred = []
    for x in Xte:
        d = [dtw_distance(np.ascontiguousarray(x.T), np.ascontiguousarray(z.T)) for z in Xtr]
        pred.append(ytr[int(np.argmin(d))])
    return np.asarray(pred, dtype=object)


def hmm_per_class(Xtr, ytr, Xte, k=5):
    from hmmlearn.hmm import GaussianHMM

    logging.getLogger("hmmlearn").setLevel(logging.ERROR)
    models = {}
    for c in sorted(set(ytr)):
        Xc = [x for x, v in zip(Xtr, ytr) if v == c]
        data, lens = np.concatenate(Xc), [len(x) for x in Xc]
        best = None
        for seed in range(3):
            m = GaussianHMM(
                n_components=min(k, min(lens)), covariance_type="diag", n_iter=50, random_state=seed
            )
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                try:
                    m.fit(data, lens)
                    s = m.score(data, lens)
                except (ValueError, np.linalg.LinAlgError):
                    continue
            if best is None or s > best[0]:
                best = (s, m)
        models[c] = best[1]
    pred = []
    for x in Xte:
        scores = {}
        for c, m in models.items():
            try:
                scores[c] = m.score(x)
            except ValueError:
                scores[c] = -np.inf
        pred.append(max(scores, key=scores.get))
    return np.asarray(pred, dtype=object)


def classification_sets():
    for name in ("BasicMotions", "PickupGestureWiimoteZ", "GunPoint"):
        tr, te = pm.datasets.archive(name, "train"), pm.datasets.archive(name, "test")
        yield name, tr.X, tr.y, te.X, te.y
    ds = pm.datasets.lasa(subsample=4)
    demo = np.array([i["demo"] for i in ds.info])
    tr = demo < 5
    yield (
        "LASA (5 train / 2 test per shape)",
        [x for x, t in zip(ds.X, tr) if t],
        ds.y[tr],
        [x for x, t in zip(ds.X, tr) if not t],
        ds.y[~tr],
    )


def timed(f):
    t = time.perf_counter()
    out = f()
    return out, time.perf_counter() - t


def study_classification(rows):
    print("\n## Classification (accuracy; fit + predict seconds)\n")
    print("| data | primitives | 1-NN DTW | hmmlearn GaussianHMM per class |")
    print("|---|---|---|---|")
    for name, Xtr, ytr, Xte, yte in classification_sets():
        ours, t_ours = timed(lambda: pm.PrimitiveLearner().fit(Xtr, ytr).predict(Xte))
        dtw, t_dtw = timed(lambda: dtw_1nn(Xtr, ytr, Xte))
        hmm, t_hmm = timed(lambda: hmm_per_class(Xtr, ytr, Xte))
        acc = [float(np.mean(p == yte)) for p in (ours, dtw, hmm)]
        rows.append((name, *acc))
        print(
            f"| {name} | {acc[0]:.3f} ({t_ours:.1f} s) | {acc[1]:.3f} ({t_dtw:.1f} s) | "
            f"{acc[2]:.3f} ({t_hmm:.1f} s) |",
            flush=True,
        )


def hamming_after_matching(truth, pred):
    """Per-frame error after the best one-to-one matching of predicted to true labels."""
    from scipy.optimize import linear_sum_assignment

    t_labels, p_labels = sorted(set(truth)), sorted(set(pred))
    ti = {v: i for i, v in enumerate(t_labels)}
    pi = {v: i for i, v in enumerate(p_labels)}
    c = np.zeros((len(p_labels), len(t_labels)))
    for a, b in zip(pred, truth):
        c[pi[a], ti[b]] += 1
    r, k = linear_sum_assignment(-c)
    return 1.0 - c[r, k].sum() / len(truth)


def frame_labels(segments, n):
    out = np.empty(n, dtype=object)
    out[:] = "?"
    for s in segments:
        out[s.start : s.stop] = s.name
    return out


def hmm_segment(Xs, k):
    from hmmlearn.hmm import GaussianHMM

    logging.getLogger("hmmlearn").setLevel(logging.ERROR)
    data, lens = np.concatenate(Xs), [len(x) for x in Xs]
    best = None
    for seed in range(3):
        m = GaussianHMM(n_components=k, covariance_type="diag", n_iter=100, random_state=seed)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            m.fit(data, lens)
        s = m.score(data, lens)
        if best is None or s > best[0]:
            best = (s, m)
    return [best[1].predict(x) for x in Xs]


def cmu_recordings():
    from primitives.io import read_bvh

    out = []
    for f in sorted((ROOT / "data" / "cmu-bvh").glob("*.bvh")):
        m = read_bvh(str(f))
        pos = m.positions(["Hips"])[:, 0]
        feats = np.c_[pos[:, 1], m.angles()]
        speed = np.linalg.norm(np.diff(pos[:, [0, 2]], axis=0), axis=1) * m.rate
        speed = np.r_[speed[:1], speed]
        w = int(0.5 * m.rate)
        smooth = np.convolve(speed, np.ones(w) / w, mode="same")
        moving = smooth > 0.2 * np.quantile(smooth, 0.95)
        kind = "hop" if f.name == "131_03.bvh" else "walk"
        truth = np.where(moving, kind, "stand").astype(object)
        out.append((f.name, feats, truth))
    return out


def routines(n_routines=4, per=6, seed=0):
    te = pm.datasets.archive("BasicMotions", "test")
    rng = np.random.default_rng(seed)
    out = []
    for r in range(n_routines):
        idx = rng.choice(len(te.X), size=per, replace=False)
        x = np.concatenate([te.X[i] for i in idx])
        truth = np.concatenate([[te.y[i]] * len(te.X[i]) for i in idx]).astype(object)
        out.append((f"routine {r + 1}", x, truth))
    return out


def permuted_routines(n_routines=6, seed=0):
    """Routines in which every activity comes once, each routine in its own order."""
    te = pm.datasets.archive("BasicMotions", "test")
    rng = np.random.default_rng(seed)
    classes = sorted(set(te.y))
    out = []
    for r in range(n_routines):
        idx = [int(rng.choice(np.flatnonzero(te.y == c))) for c in rng.permutation(classes)]
        x = np.concatenate([te.X[i] for i in idx])
        truth = np.concatenate([[te.y[i]] * len(te.X[i]) for i in idx]).astype(object)
        out.append((f"routine {r + 1}", x, truth))
    return out


def study_segmentation(rows):
    print("\n## Unsupervised segmentation (Hamming distance after matching; lower is better)\n")
    print("| recordings | primitives (segment) | hmmlearn EM, true K | one label for every frame |")
    print("|---|---|---|---|")
    for title, recs in (
        ("CMU 131 start-walk/hop-stop", cmu_recordings()),
        ("BasicMotions routines", routines()),
        ("BasicMotions routines, each activity once", permuted_routines()),
    ):
        Xs = [x for _, x, _ in recs]
        truths = [t for _, _, t in recs]
        k = len(set(np.concatenate(truths)))
        model = pm.PrimitiveLearner().fit(Xs)
        ours = [hamming_after_matching(t, frame_labels(model.segment(x), len(x))) for x, t in zip(Xs, truths)]
        hmm = [hamming_after_matching(t, p) for t, p in zip(truths, hmm_segment(Xs, k))]
        const = [hamming_after_matching(t, np.zeros(len(t), dtype=int)) for t in truths]
        rows.append((title, float(np.mean(ours)), float(np.mean(hmm))))
        print(
            f"| {title} ({len(recs)}, K={k}) | {np.mean(ours):.3f} | {np.mean(hmm):.3f} | "
            f"{np.mean(const):.3f} |",
            flush=True,
        )


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--only", choices=["classification", "segmentation"])
    args = p.parse_args(argv)
    print(f"real-data study on {machine()}")
    rows: list = []
    if args.only in (None, "classification"):
        study_classification(rows)
    if args.only in (None, "segmentation"):
        study_segmentation(rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
