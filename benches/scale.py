"""Scale study: recognition and the map-reduce fit of 10^3, 10^4 and 10^5
recordings, in one process (serial), with joblib worker processes, on a 2-worker Dask
LocalCluster and on a local Ray (num_cpus=2); time, and peak memory of the driver and of the
largest worker process.

The recordings are the built-in chess moves (96 recordings, 2-D, about 150 frames each,
``pm.datasets.chess_moves``) recycled with fresh marker noise (0.3 mm, seeded by the
recording's number), one ``.npy`` file each, so that every engine reads its own files:
serial and joblib read them in batches of 5,000 in the driver (``PrimitiveLearner(n_jobs=2)``
for joblib), Dask and Ray on the workers (``predict_dask`` / ``predict_ray`` on the paths).
The fit is one ``PrimitiveLearner(**covering).fit`` of all of them (the covering of the 96
base recordings) against the map-reduce on the engines (``fit_dask``, ``fit_ray``; joblib:
``fit_state`` of chunks in worker processes, ``sum``, ``from_state``); the check compares
the model files (``model.save``) and the predictions.

Every measurement runs in a fresh process (memory peaks are its own); times exclude starting
the cluster and a warm-up call on 200 recordings (given apart as "setup"). Memory: resident
set sampled every 20 ms (psutil): the driver's peak and its growth over its size before the
call, and the largest worker process's peak.

Run: python benches/scale.py [--quick] [--sizes 1000,10000] [--engines serial,dask]
[--ops predict,fit] [--dir DIR] (--quick: sizes up to 10^4, a few minutes; the files are
kept in DIR, default $TMPDIR/primitives-scale, and reused).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
import warnings
from typing import Any

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from _common import machine  # noqa: E402

ENGINES = ("serial", "joblib", "dask", "ray")
BATCH = 5000  # recordings read and predicted at a time in the driver (serial, joblib)
NOISE = 0.3  # mm of marker noise added to a recycled recording
WORKERS = 2


# ---------------------------------------------------------------------------- data
def _base() -> tuple[list[np.ndarray], list[str]]:
    import primitives as pm

    X, y = pm.datasets.chess_moves()
    return list(X), [str(v) for v in y]


def make_files(root: str, n: int) -> tuple[list[str], list[str]]:
    """``n`` recordings as .npy files under ``root/n{n}`` (written once, then reused): the
    base set recycled, recording ``i`` = base ``i % 96`` plus noise seeded by ``i``."""
    X, y = _base()
    folder = os.path.join(root, f"n{n}")
    paths = [os.path.join(folder, f"{i // 1000:04d}", f"{i:07d}.npy") for i in range(n)]
    labels = [y[i % len(X)] for i in range(n)]
    done = os.path.join(folder, "complete")
    if not os.path.exists(done):
        for i, p in enumerate(paths):
            if i % 1000 == 0:
                os.makedirs(os.path.dirname(p), exist_ok=True)
            x = X[i % len(X)]
            np.save(p, x + np.random.default_rng(i).normal(0, NOISE, x.shape))
        open(done, "w").close()
    return paths, labels


def prepare(root: str) -> None:
    """The model every run recognises with and the covering every fit shares."""
    import primitives as pm

    X, y = _base()
    os.makedirs(root, exist_ok=True)
    base = pm.PrimitiveLearner().fit(X, y)
    base.save(os.path.join(root, "model.prim"))
    with open(os.path.join(root, "covering.json"), "w") as f:
        json.dump(base.fit_state().covering(), f)


# ---------------------------------------------------------------------------- memory
class Sampler(threading.Thread):
    """Peak resident set of this process and of its largest worker process."""

    def __init__(self) -> None:
        import psutil

        super().__init__(daemon=True)
        self.me = psutil.Process()
        self.start_rss = self.me.memory_info().rss
        self.driver = self.start_rss
        self.worker = 0
        self.stop_event = threading.Event()

    @staticmethod
    def _is_worker(p: Any) -> bool:
        try:
            cmd = " ".join(p.cmdline())
        except Exception:
            return False
        if "resource_tracker" in cmd:
            return False
        return cmd.startswith("ray::") or "loky" in cmd or "spawn_main" in cmd

    def run(self) -> None:
        while not self.stop_event.is_set():
            try:
                self.driver = max(self.driver, self.me.memory_info().rss)
                for c in self.me.children(recursive=True):
                    if self._is_worker(c):
                        self.worker = max(self.worker, c.memory_info().rss)
            except Exception:
                pass
            time.sleep(0.02)

    def stop(self) -> dict[str, float]:
        self.stop_event.set()
        self.join()
        mb = 1 / 2**20
        return {
            "driver_peak_mb": self.driver * mb,
            "driver_growth_mb": (self.driver - self.start_rss) * mb,
            "worker_peak_mb": self.worker * mb,
        }


# ---------------------------------------------------------------------------- one run
def _batches(seq: list[Any], size: int) -> Any:
    for a in range(0, len(seq), size):
        yield seq[a : a + size]


def _fit_state_of_files(paths: list[str], labels: list[str], cover: dict[str, Any]) -> Any:
    import primitives as pm

    return pm.PrimitiveLearner(**cover).fit([np.load(p) for p in paths], labels).fit_state()


def _digest(labels: Any) -> str:
    return hashlib.sha256("|".join(str(v) for v in labels).encode()).hexdigest()


def child(engine: str, op: str, n: int, root: str) -> dict[str, Any]:
    """One measurement, in this (fresh) process."""
    warnings.simplefilter("ignore")
    import primitives as pm
    from primitives import distributed as pdist

    paths, labels = make_files(root, n)
    model = pm.load(os.path.join(root, "model.prim"))
    with open(os.path.join(root, "covering.json")) as f:
        cover = json.load(f)
    parts = max(2 * WORKERS, n // BATCH)
    t0 = time.perf_counter()
    client = cluster = None
    if engine == "dask":
        import dask.bag as db
        import distributed

        cluster = distributed.LocalCluster(
            n_workers=WORKERS, threads_per_worker=1, processes=True, dashboard_address=None
        )
        client = distributed.Client(cluster)
        pdist.predict_dask(model, db.from_sequence(paths[:200], npartitions=WORKERS))
    elif engine == "ray":
        import ray

        ray.init(num_cpus=WORKERS, include_dashboard=False, log_to_driver=False)
        pdist.predict_ray(model, paths[:200])
    elif engine == "joblib":
        model.set_params(n_jobs=WORKERS)
        model.predict([np.load(p) for p in paths[:200]])
    setup = time.perf_counter() - t0
    out: dict[str, Any] = {"engine": engine, "op": op, "n": n, "setup_s": setup}
    sampler = Sampler()
    sampler.start()
    t0 = time.perf_counter()
    if op == "predict":
        if engine in ("serial", "joblib"):
            pred: list[Any] = []
            for batch in _batches(paths, BATCH):
                pred.extend(model.predict([np.load(p) for p in batch]))
        elif engine == "dask":
            import dask.bag as db

            pred = pdist.predict_dask(model, db.from_sequence(paths, npartitions=parts))
        else:
            pred = pdist.predict_ray(model, paths, parts=parts)
        out["time_s"] = time.perf_counter() - t0
        out["errors"] = sum(isinstance(v, pdist.RecordingError) for v in pred)
        out["digest"] = _digest(pred)
    else:
        template = pm.PrimitiveLearner(**cover)
        if engine == "serial":
            fitted = template.fit([np.load(p) for p in paths], labels)
        elif engine == "joblib":
            from joblib import Parallel, delayed

            spans = [(a, min(a + BATCH, n)) for a in range(0, n, BATCH)]
            states = Parallel(n_jobs=WORKERS)(
                delayed(_fit_state_of_files)(paths[a:b], labels[a:b], cover) for a, b in spans
            )
            fitted = pm.PrimitiveLearner.from_state(sum(states))
        elif engine == "dask":
            import dask.bag as db

            fitted = pdist.fit_dask(db.from_sequence(list(zip(paths, labels)), npartitions=parts), template)
        else:
            fitted = pdist.fit_ray(list(zip(paths, labels)), template, parts=parts)
        out["time_s"] = time.perf_counter() - t0
        path = os.path.join(root, f"fit-{engine}-{n}.prim")
        fitted.save(path)
        out["model_file"] = path
        X, _ = _base()
        out["digest"] = _digest(fitted.predict(X))
        out["states"] = int(fitted.n_states_)
    out.update(sampler.stop())
    if client is not None:
        client.close()
        cluster.close()
    if engine == "ray":
        import ray

        ray.shutdown()
    return out


def compare_fits(mine: str, one: str) -> str:
    """ "bytes" when a map-reduce model file is the one fit's, byte for byte (a model file
    stores the training sequences in canonical order, so it does not depend on how the
    model was reduced), "DIFFERENT" otherwise."""
    with open(mine, "rb") as f, open(one, "rb") as g:
        return "bytes" if f.read() == g.read() else "DIFFERENT"


# ---------------------------------------------------------------------------- driver
def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="sizes up to 10^4 (a few minutes)")
    ap.add_argument("--sizes", default=None, help="comma-separated numbers of recordings")
    ap.add_argument("--engines", default=",".join(ENGINES))
    ap.add_argument("--ops", default="predict,fit")
    ap.add_argument("--repeat", type=int, default=1, help="runs per cell (the best time is kept)")
    ap.add_argument("--dir", default=os.path.join(tempfile.gettempdir(), "primitives-scale"))
    ap.add_argument("--child", nargs=4, metavar=("ENGINE", "OP", "N", "ROOT"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        engine, op, n, root = args.child
        print(json.dumps(child(engine, op, int(n), root)))
        return 0
    sizes = (
        [int(v) for v in args.sizes.split(",")]
        if args.sizes
        else ([1000, 10000] if args.quick else [1000, 10000, 100000])
    )
    engines = [e for e in args.engines.split(",") if e]
    ops = [o for o in args.ops.split(",") if o]
    print(f"scale study, {machine()}; {WORKERS} workers; files in {args.dir}")
    prepare(args.dir)
    rows = []
    ok = True
    for n in sizes:
        make_files(args.dir, n)
        for op in ops:
            ref: dict[str, Any] = {}
            for engine in engines:
                best: dict[str, Any] = {}
                for _ in range(args.repeat):
                    res = subprocess.run(
                        [sys.executable, __file__, "--child", engine, op, str(n), args.dir],
                        capture_output=True,
                        text=True,
                    )
                    if res.returncode != 0:
                        print(res.stderr[-3000:], file=sys.stderr)
                        raise SystemExit(f"{engine} {op} {n}: failed")
                    r = json.loads(res.stdout.strip().splitlines()[-1])
                    if not best or r["time_s"] < best["time_s"]:
                        best = r
                r = best
                if engine == engines[0]:
                    ref = r
                r["same"] = r["digest"] == ref["digest"]
                if op == "fit":
                    r["file"] = compare_fits(r["model_file"], ref["model_file"])
                    r["same"] = r["same"] and r["file"] != "DIFFERENT"
                ok = ok and r["same"] and not r.get("errors")
                r["vs_serial"] = r["time_s"] / ref["time_s"]
                rows.append(r)
                print(
                    f"  {op:7s} {n:>7d} {engine:6s} {r['time_s']:8.2f} s  x{r['vs_serial']:.2f}  "
                    f"driver {r['driver_peak_mb']:.0f} MB (+{r['driver_growth_mb']:.0f})  "
                    f"worker {r['worker_peak_mb']:.0f} MB  setup {r['setup_s']:.1f} s  "
                    f"{'equal' if r['same'] else 'DIFFERENT'} {r.get('file', '')}",
                    flush=True,
                )
    print()
    print(
        "| op | recordings | engine | time | per recording | vs serial | driver peak (growth) | "
        "largest worker | setup | result |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        result = "equal to serial" if r["same"] else "DIFFERENT"
        if r["op"] == "fit" and r["engine"] != engines[0]:
            result += ", same file bytes" if r["file"] == "bytes" else ", DIFFERENT file"
        worker = f"{r['worker_peak_mb']:.0f} MB" if r["worker_peak_mb"] else "-"
        print(
            f"| {r['op']} | {r['n']:,} | {r['engine']} | {r['time_s']:.2f} s | "
            f"{1e3 * r['time_s'] / r['n']:.3f} ms | {r['vs_serial']:.2f}x | "
            f"{r['driver_peak_mb']:.0f} MB (+{r['driver_growth_mb']:.0f}) | {worker} | "
            f"{r['setup_s']:.1f} s | {result} |"
        )
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
