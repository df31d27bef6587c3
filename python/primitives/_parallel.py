"""Recognition of many sequences in worker processes on one machine (the estimators'
``n_jobs``, :func:`primitives.distributed.stream_joblib`), and the native thread cap that
every worker process of ours applies (joblib, Dask, Ray alike).

The Rust core already decodes the sequences of one call in parallel (rayon, one thread per
core), so worker processes only pay where Python does per-sequence work (the object-context
gating and spike repair, the approximate method's pieces, stream recognisers); see
BENCHMARKS.md. A worker process that kept rayon's default pool would start one thread per
core, as would every other worker: each worker's pool is capped to its share of the cores
(``cap_threads``) before it does any native work.
"""

from __future__ import annotations

import os
from typing import Any, Callable, Optional, Sequence

from .errors import InvalidInputError


def cap_threads(threads: int) -> None:
    """Caps this process's native thread pools at ``threads`` (rayon reads
    ``RAYON_NUM_THREADS`` once, when the process first runs parallel work, so this must run
    before that; a value the user set in the environment is kept)."""
    os.environ.setdefault("RAYON_NUM_THREADS", str(int(threads)))
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def check_n_jobs(n_jobs: Any) -> None:
    """``n_jobs``: None (one process, the core's own threads) or a non-zero integer (joblib's
    meaning: worker processes, -1 for one per core, -2 for all but one, ...)."""
    if n_jobs is None:
        return
    if isinstance(n_jobs, bool) or not hasattr(n_jobs, "__index__") or int(n_jobs) == 0:
        raise InvalidInputError(
            f"invalid parameter `n_jobs`: None or a non-zero integer (-1: one worker per core), got {n_jobs!r}"
        )


def workers(n_jobs: Optional[int]) -> int:
    """The number of worker processes ``n_jobs`` asks for (1: work in this process)."""
    check_n_jobs(n_jobs)
    if n_jobs is None:
        return 1
    import joblib

    return int(joblib.effective_n_jobs(int(n_jobs)))


def spans(n: int, parts: int) -> list[tuple[int, int]]:
    """``parts`` contiguous ``[a, b)`` ranges covering ``0..n`` (sizes differ by at most one;
    none empty)."""
    parts = max(1, min(parts, n))
    base, extra = divmod(n, parts)
    out, a = [], 0
    for i in range(parts):
        b = a + base + (1 if i < extra else 0)
        out.append((a, b))
        a = b
    return out


def _in_worker(fn: Callable[..., Any], driver: int, threads: int, *args: Any) -> Any:
    if os.getpid() != driver:  # never cap the caller's own pool (threading backends)
        cap_threads(threads)
    return fn(*args)


def run(
    fn: Callable[..., Any],
    items: Sequence[Any],
    n_workers: int,
    *args: Any,
    verbose: bool = False,
) -> list[Any]:
    """``fn(items[a:b], a, *args)`` for contiguous chunks of ``items``, one per worker, in
    joblib worker processes (the backend of an enclosing ``joblib.parallel_config``, loky
    otherwise); the chunks' results in input order. Each worker caps its native threads at
    its share of the cores."""
    from joblib import Parallel, delayed

    driver = os.getpid()
    threads = max(1, (os.cpu_count() or 1) // n_workers)
    return Parallel(n_jobs=n_workers, verbose=10 if verbose else 0)(
        delayed(_in_worker)(fn, driver, threads, list(items[a:b]), a, *args)
        for a, b in spans(len(items), n_workers)
    )
