"""Longest substring common to two state paths: the generalised suffix automaton of
primcore (O(n + m)) against the O(n m) dynamic programme of thesis Alg. 4.2.1, in one
process. Run: python benches/lcs_vs_dp.py"""

from __future__ import annotations

import sys

import numpy as np
from _common import best_of, machine
from primitives import longest_common


def dp_lcs(a: list[int], b: list[int]) -> list[int]:
    """Alg. 4.2.1 (Fig. 4.3), two rows of the table."""
    prev = [0] * (len(b) + 1)
    best, end = 0, 0
    for i, x in enumerate(a, 1):
        cur = [0] * (len(b) + 1)
        for j, y in enumerate(b, 1):
            if x == y:
                v = prev[j - 1] + 1
                cur[j] = v
                if v > best:
                    best, end = v, i
        prev = cur
    return a[end - best : end]


def main() -> int:
    print(machine())
    rng = np.random.default_rng(1)
    for n in [300, 3000, 30000]:
        a = rng.integers(0, 50, n).tolist()
        b = rng.integers(0, 50, n).tolist()
        b[n // 3 : n // 3 + 25] = a[n // 2 : n // 2 + 25]
        ours = longest_common([a, b])
        t_ours = best_of(lambda: longest_common([a, b]))
        if n <= 3000:
            ref = dp_lcs(a, b)
            assert len(ref) == len(ours), (len(ref), len(ours))
            t_dp = best_of(lambda: dp_lcs(a, b), repeat=1)
            print(
                f"n = m = {n:6d}: suffix automaton {t_ours * 1e3:8.2f} ms, DP {t_dp * 1e3:9.1f} ms, "
                f"ratio {t_dp / t_ours:7.0f}x, same length {len(ours)}"
            )
        else:
            print(f"n = m = {n:6d}: suffix automaton {t_ours * 1e3:8.2f} ms (DP skipped: O(nm))")
    return 0


if __name__ == "__main__":
    sys.exit(main())
