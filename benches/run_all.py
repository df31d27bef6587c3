"""Every benchmark at one commit: runs the scripts of ``benches/`` one after another in fresh
processes (and, with ``--rust``, the criterion kernels), prints what each printed, and writes
it all to one file. BENCHMARKS.md quotes these outputs.

    python benches/run_all.py [--quick] [--rust] [--out benches/results.md]

``--quick`` runs the scale study up to 10^4 recordings and the saturation study up to 4x
(about 15 minutes on 2 cores instead of about 30). The machine should be otherwise idle: the
scripts time themselves.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import machine  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


def scripts(quick: bool) -> list[tuple[str, list[str]]]:
    """(script, arguments) in the order BENCHMARKS.md presents them."""
    return [
        ("real_data.py", []),
        ("other_sets.py", []),
        ("routines.py", []),
        ("scale.py", ["--quick"] if quick else ["--sizes", "1000,10000,100000"]),
        ("partial_fit.py", ["--max", "4"]),
        ("fit_state.py", []),
        ("saturation.py", ["--max", "4" if quick else "8"]),
        ("unknown.py", []),
        ("fit_speed.py", []),
        ("tabletop_speed.py", []),
        ("object_stream.py", []),
        ("viterbi_vs_hmmlearn.py", []),
        ("stream.py", ["--frames", "1000000" if quick else "10000000"]),
        ("grammar_vs_nltk.py", []),
        ("lcs_vs_dp.py", []),
    ]


def run(cmd: list[str], cwd: str) -> tuple[int, str, float]:
    t0 = time.perf_counter()
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")  # as the scripts set for themselves
    res = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, env=env)
    out = res.stdout + (f"\n[stderr, exit {res.returncode}]\n{res.stderr[-4000:]}" if res.returncode else "")
    return res.returncode, out, time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="smaller scale and saturation studies")
    ap.add_argument("--rust", action="store_true", help="also the criterion kernels (cargo bench)")
    ap.add_argument("--out", default=os.path.join(HERE, "results.md"))
    ap.add_argument("--only", default=None, help="comma-separated script names to run")
    args = ap.parse_args(argv)
    head = f"# Benchmark outputs\n\n{machine()}\n"
    dirty = subprocess.run(
        ["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT, capture_output=True, text=True
    )
    if dirty.stdout.strip():
        head += "\n(uncommitted changes in the working tree)\n"
    parts = [head]
    failed = []
    todo = scripts(args.quick)
    if args.only:
        keep = set(args.only.split(","))
        todo = [(s, a) for s, a in todo if s in keep or s.removesuffix(".py") in keep]
    for name, extra in todo:
        cmd = [sys.executable, os.path.join(HERE, name), *extra]
        print(f"== {name} {' '.join(extra)}", flush=True)
        code, out, dt = run(cmd, HERE)
        print(out, flush=True)
        parts.append(
            f"\n## `python benches/{name} {' '.join(extra)}`".rstrip()
            + f" ({dt:.0f} s)\n\n```\n{out.strip()}\n```\n"
        )
        if code:
            failed.append(name)
    if args.rust:
        cmd = ["cargo", "bench", "-p", "primcore", "--bench", "kernels"]
        print("== cargo bench", flush=True)
        code, out, dt = run(cmd, ROOT)
        lines = [
            ln for ln in out.splitlines() if "time:" in ln or ln and not ln.startswith((" ", "Benchmarking"))
        ]
        print("\n".join(lines), flush=True)
        parts.append(
            f"\n## `cargo bench -p primcore --bench kernels` ({dt:.0f} s)\n\n```\n"
            + "\n".join(lines)
            + "\n```\n"
        )
        if code:
            failed.append("cargo bench")
    with open(args.out, "w", encoding="utf-8") as f:
        f.write("".join(parts))
    print(f"written to {args.out}" + (f"; FAILED: {', '.join(failed)}" if failed else ""))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
