"""Shared helpers of the Python benchmark scripts."""

from __future__ import annotations

import os
import platform
import subprocess
import time
from typing import Any, Callable

import numpy as np


def _commit_of(folder: str) -> str:
    try:
        return (
            subprocess.run(
                ["git", "rev-parse", "--short", "HEAD"],
                capture_output=True,
                text=True,
                check=False,
                cwd=folder,
            ).stdout.strip()
            or "?"
        )
    except OSError:
        return "?"


def machine() -> str:
    """The machine, and the commit of the primitives package the script imports: the
    checkout of an editable install, else the installed version (a wheel or a copy of a
    checkout may be another commit than the benches' own)."""
    import primitives

    here = _commit_of(os.path.dirname(os.path.abspath(__file__)))
    package = os.path.dirname(os.path.abspath(primitives.__file__))
    ours = _commit_of(package) if os.path.isdir(os.path.join(package, "..", "..", ".git")) else "?"
    which = (
        f"commit {ours}"
        if ours != "?"
        else f"installed primitives {primitives.__version__} (benches at {here})"
    )
    return f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, {which}"


def best_of(fn: Callable[[], Any], repeat: int = 3) -> float:
    """Best wall-clock time of `repeat` runs, in seconds."""
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def prototypes(n_types: int, rng: np.random.Generator, d: int = 3) -> list[np.ndarray]:
    out = []
    for _ in range(n_types):
        ctrl = rng.normal(0, 100, size=(5, d))
        ctrl[0] = 0
        out.append(ctrl)
    return out


def repetitions(
    n_seq: int, frames: int, rng: np.random.Generator, n_types: int = 8, noise: float = 0.5, d: int = 3
) -> list[np.ndarray]:
    """`n_seq` noisy repetitions (minimum-jerk timing) of `n_types` random 3-D paths."""
    protos = prototypes(n_types, rng, d)
    t = np.linspace(0, 1, frames)
    s = 10 * t**3 - 15 * t**4 + 6 * t**5
    X = []
    for i in range(n_seq):
        c = protos[i % n_types]
        idx = s * (len(c) - 1)
        pts = np.array([np.interp(idx, np.arange(len(c)), c[:, k]) for k in range(d)]).T
        X.append(pts + rng.normal(0, noise, size=pts.shape))
    return X
