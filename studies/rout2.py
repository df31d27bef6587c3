import sys; sys.path.insert(0, "/work/main/benches")
import numpy as np, primitives as pm
from real_data import hamming_after_matching, hmm_segment, frame_labels
def routines(n_routines=4, per=6, seed=0):
    te = pm.datasets.archive("BasicMotions", "test")
    rng = np.random.default_rng(seed)
    out = []
    for r in range(n_routines):
        idx = rng.choice(len(te.X), size=per, replace=False)
        parts, truth = [], []
        for i in idx:
            n = int(rng.integers(40, 101)); a = int(rng.integers(0, 101 - n))
            parts.append(te.X[i][a:a + n]); truth += [te.y[i]] * n
        out.append((f"routine {r+1}", np.concatenate(parts), np.array(truth, dtype=object)))
    return out
if __name__ == "__main__":
    recs = routines()
    Xs = [x for _, x, _ in recs]; truths = [t for _, _, t in recs]
    k = len(set(np.concatenate(truths)))
    print("hmm", np.mean([hamming_after_matching(t, p) for t, p in zip(truths, hmm_segment(Xs, k))]))
    print("const", np.mean([hamming_after_matching(t, np.zeros(len(t))) for t in truths]))
    m = pm.PrimitiveLearner().fit(Xs)
    print("ours", np.mean([hamming_after_matching(t, frame_labels(m.segment(x), len(x))) for x, t in zip(Xs, truths)]))
    print([len(x) for x in Xs], [len(set(t)) for t in truths])
