"""Issue-3 speed bars on the built-in tabletop set (Table 5.1, 410 demonstrations, 100 Hz):
fitting the full set, and recognising one demonstration (exact, approximate, and the exact
decoder with a beam). Run: python benches/tabletop_speed.py"""

from __future__ import annotations

import sys
import time

import numpy as np
import primitives as pm
from _common import best_of, machine
from primitives.experiments import thesis


def main() -> int:
    print(machine())
    sp = thesis.make_split(0)
    t_fit = best_of(lambda: pm.ObjectContextLearner(rate=100.0).fit(sp.demos, sp.y), repeat=3)
    print(f"fit the full Table 5.1 set ({len(sp.demos)} demonstrations, simple and complex): {t_fit:.2f} s")
    m = thesis.fit_object_model(sp)
    demos, y = sp.take(sp.test)
    for method in ("exact", "approximate"):
        t = time.perf_counter()
        for d in demos:
            m.predict([d], method)
        dt = (time.perf_counter() - t) / len(demos)
        print(f"recognise one demonstration, {method}: {dt * 1e3:.2f} ms (one call per demonstration)")
    ol = m.object_learner_
    X = ol._inputs(m._prepare(demos)[2])
    ref = ol._decoder.decode(X)
    for beam in (np.inf, 500.0, 200.0):
        t = time.perf_counter()
        out = [ol._decoder.decode([x], beam)[0] for x in X]
        dt = (time.perf_counter() - t) / len(X)
        same = sum(a[0] == b[0] and abs(a[1] - b[1]) < 1e-9 for a, b in zip(ref, out))
        print(
            f"grammar-constrained decoder, beam {beam:g} nats: {dt * 1e3:.3f} ms per demonstration, "
            f"{same}/{len(X)} identical to exact"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
