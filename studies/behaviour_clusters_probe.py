import sys, time; sys.path.insert(0, "/work/main/benches"); sys.path.insert(0, "/tmp/w")
import numpy as np, primitives as pm, warnings
warnings.filterwarnings("ignore")
from primitives import _primcore
from primitives.learner import _covering_args
from real_data import cmu_recordings, hamming_after_matching
from rout2 import routines

def analyse(Xs, capf=0.5, truths=None, title=""):
    t0 = time.time()
    m = pm.PrimitiveLearner().fit(Xs)
    tf = time.time() - t0
    st = dict(m.fit_state_)
    st2 = dict(st, max_frames=max(3, int(st["segment_frames"] * capf)))
    xs = [x / m.scale_ for x in Xs]
    t = time.time()
    segs, shapes, arcs = _primcore.cover_segments(xs, _covering_args("arclength", st2))
    n = np.asarray(segs["n"]); d = segs["d"]
    lens = np.asarray(segs["lens"]); offs = np.r_[0, np.cumsum(lens)]
    counts = [[int(v) for v in n[offs[i]:offs[i+1]]] for i in range(len(xs))]
    sums = _primcore.lag_one_sums(xs, counts)
    num = sum(sorted(a for a, _ in sums)); den = sum(sorted(b for _, b in sums))
    rho = min(max(num / den, 0), 0.999); eff = (1 - rho) / (1 + rho)
    floor = st["min_covar_abs"]
    lab = np.asarray(_primcore.recurrence_clusters(segs, eff, floor))
    K = lab.max() + 1
    rec = 0
    for i in range(len(xs)):
        l = lab[offs[i]:offs[i+1]]
        runs = [l[0]] + [v for p, v in zip(l[:-1], l[1:]) if v != p]
        if len(set(runs)) < len(runs): rec += 1
    # BIC of both
    N = sum(len(x) for x in xs); P = d + d * (d + 1) / 2
    mu = np.asarray(segs["means"]).reshape(-1, d); S = np.asarray(segs["scatter"]).reshape(-1, d, d)
    ll = 0.0
    for k in range(K):
        idx = lab == k; nk = n[idx].sum(); mk = (n[idx, None] * mu[idx]).sum(0) / nk
        Sk = S[idx].sum(0) + ((mu[idx] - mk)[:, :, None] * (mu[idx] - mk)[:, None, :] * n[idx, None, None]).sum(0)
        C = Sk / nk + np.eye(d) * floor
        ll += -0.5 * (nk * np.linalg.slogdet(C)[1] + nk * d * np.log(2 * np.pi) + np.trace(np.linalg.solve(C, Sk)))
    tc = np.zeros((K, K))
    for i in range(len(xs)):
        fl = np.concatenate([[lab[j]] * int(n[j]) for j in range(offs[i], offs[i+1])])
        np.add.at(tc, (fl[:-1], fl[1:]), 1)
    rows = tc.sum(1, keepdims=True); nz = tc > 0
    ll += (tc[nz] * np.log((tc / np.maximum(rows, 1))[nz])).sum()
    bic_b = -2 * eff * ll + (K * P + nz.sum()) * np.log(eff * N)
    llt = sum(s * len(x) for s, x in zip(st["train_scores"], xs))
    nnz = m.transmat_.nnz if hasattr(m.transmat_, "nnz") else (m.transmat_ > 0).sum()
    bic_t = -2 * eff * llt + (m.n_states_ * P + nnz) * np.log(eff * N)
    out = f"{title:>12} cap {st2['max_frames']} segs {len(n)} eff {eff:.3f} K {K} rec {rec}/{len(xs)} states {m.n_states_} BICb {bic_b:.0f} BICt {bic_t:.0f} -> {'BEH' if bic_b < bic_t else 'type'} ({time.time()-t:.1f}s, fit {tf:.1f}s)"
    if truths is not None:
        hs = []
        for i, tr in enumerate(truths):
            fl = np.concatenate([[lab[j]] * int(n[j]) for j in range(offs[i], offs[i+1])])
            hs.append(hamming_after_matching(tr, fl))
        out += f" hamming {np.mean(hs):.3f}"
    print(out, flush=True)

if __name__ == "__main__":
    capf = float(sys.argv[1]) if len(sys.argv) > 1 else 0.5
    for title, recs in (("cmu", cmu_recordings()), ("routines", routines())):
        analyse([x for _, x, _ in recs], capf, [t for _, _, t in recs], title)
    X, y = pm.datasets.two_curves(); analyse(list(X), capf, None, "two_curves")
    X, y = pm.datasets.chess_moves(); analyse(list(X), capf, None, "chess")
    ds = pm.datasets.lasa(subsample=4); analyse(list(ds.X), capf, None, "lasa")
    for nm in ("BasicMotions", "PickupGestureWiimoteZ", "GunPoint"):
        a = pm.datasets.archive(nm, "train"); analyse(list(a.X), capf, None, nm[:12])
    from primitives.experiments.thesis import make_split
    sp = make_split(0, variant="realistic", rate=120.0); demos, yy = sp.take(sp.train)
    analyse([np.asarray(getattr(dm, "hand", dm)) for dm in demos][:200], capf, None, "tabletop-h")
