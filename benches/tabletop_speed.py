"""Speed on the built-in tabletop set (Table 5.1, 410 demonstrations, 100 Hz; targets: fit
well under 5 s, one demonstration under 1 ms): fitting the full set, and recognising one
demonstration (exact, approximate, and exact with a beam). Run: python benches/tabletop_speed.py"""

from __future__ import annotations

import sys
import time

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
    # the decoder's beam, set on the fitted model's learner (read at every call)
    ref = [m.predict([d])[0] for d in demos]
    for beam in (None, 500.0, 200.0):
        m.object_learner_.set_params(beam=beam)
        t = time.perf_counter()
        out = [m.predict([d])[0] for d in demos]
        dt = (time.perf_counter() - t) / len(demos)
        same = sum(a == b for a, b in zip(ref, out))
        print(
            f"exact, beam {'none' if beam is None else f'{beam:g} nats'}: {dt * 1e3:.3f} ms per demonstration, "
            f"{same}/{len(demos)} labels as without a beam"
        )
    m.object_learner_.set_params(beam=None)
    return 0


if __name__ == "__main__":
    sys.exit(main())
