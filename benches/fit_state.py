"""Fit states as map and reduce: the realistic tabletop set (410 demonstrations) fitted in 4
shuffled parts, merged, and built once, against one fit with the same covering; the size of
the merged state. Run: python benches/fit_state.py"""

from __future__ import annotations

import pickle
import time
import warnings

import numpy as np
import primitives as pm
from _common import machine


def arrays(m: pm.PrimitiveLearner) -> tuple:
    return (
        m.n_states_,
        np.asarray(m.means_).tobytes(),
        np.asarray(m.covars_).tobytes(),
        m.transmat_.toarray().tobytes(),
    )


def main() -> int:
    warnings.simplefilter("ignore")
    print(f"fit states, {machine()}")
    ds = pm.datasets.tabletop(variant="realistic", rate=120.0, random_state=0)
    demos, y = list(ds.X), list(ds.y)
    cover = pm.ObjectContextLearner(rate=120.0).fit(demos[:50], y[:50]).fit_state().covering()
    t = time.perf_counter()
    one = pm.ObjectContextLearner(rate=120.0, **cover).fit(demos, y)
    t_one = time.perf_counter() - t
    parts = np.array_split(np.random.default_rng(0).permutation(len(demos)), 4)
    t = time.perf_counter()
    states = [
        pm.ObjectContextLearner(rate=120.0, **cover).fit([demos[i] for i in p], [y[i] for i in p]).fit_state()
        for p in parts
    ]
    merged = sum(states)
    m = pm.ObjectContextLearner.from_state(merged)
    t_parts = time.perf_counter() - t
    same = arrays(m.object_learner_) == arrays(one.object_learner_)
    agree = float(np.mean(m.predict(demos) == one.predict(demos)))
    print(f"{len(demos)} demonstrations, one fit {t_one:.2f} s; 4 parts + merge + build {t_parts:.2f} s")
    print(
        f"states {m.object_learner_.n_states_} (one fit {one.object_learner_.n_states_}); model arrays identical: {same}"
    )
    print(
        f"predictions equal on {agree:.3f} of the demonstrations; merged state {len(pickle.dumps(merged)) / 1e6:.2f} MB pickled"
    )
    return 0 if same and agree == 1.0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
