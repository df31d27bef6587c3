"""Fit and recognise on Dask and Ray (``pip install 'primitives[dask]'`` / ``'primitives[ray]'``).

Learning is a map and a reduce: every partition of the data is fitted on a worker into a
:class:`~primitives.FitState` (segment statistics, never frames), the states are merged
(associative and commutative, so any reduction tree gives the same state), and the model is
built once from the merged state. The result is the model ``learner.fit`` of all the data
gives with the covering the first partition derives (or the one the learner is given), bit
for bit; see :class:`~primitives.FitState` for why the covering must be shared.

Items are what the learners take, one recording each: an ``(T, d)`` array or ``(x, label)``
for a :class:`~primitives.PrimitiveLearner`; a :class:`~primitives.Demonstration`, a
``(hand, obj)`` pair or ``((hand, obj), label)`` for an
:class:`~primitives.ObjectContextLearner`. An item may also be a file path (or
``(path, label)``): the worker reads it with :func:`primitives.io.read` and ``read_options``,
so the frames never pass through the driver.

Recognition ships the model once (a dask delayed value / ``ray.put``), predicts a partition
at a time and returns the labels in input order; a recording that fails becomes a
:class:`RecordingError` in its place instead of failing the job. Each worker's native thread
pool is capped (``threads``, default 1 per worker) so that workers do not fight over cores.
``progress=True`` shows a bar of the finished partitions (Dask) or tasks (Ray) on standard
error.

Recorded streams (``stream_dask``, ``stream_ray``, and on one machine ``stream_joblib``):
every item is one recording of several actions in a row, fed whole to its own
``model.stream(**options)`` recogniser and closed, so its events (:class:`~primitives.Event`,
in the recording's frames) are exactly those of recognising it alone; one list of events per
item, in input order, a failed recording as a :class:`RecordingError`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any, Iterable, Optional, Sequence

import numpy as np

from . import _parallel
from ._parallel import cap_threads as _cap_threads
from ._types import Demonstration
from .errors import InvalidInputError, PrimitivesError
from .fit_state import FitState, plain_params
from .learner import PrimitiveLearner
from .object_context import ObjectContextLearner


@dataclass(frozen=True)
class RecordingError:
    """A recording that could not be predicted: its position in the input and the error."""

    index: int
    error: str

    def __str__(self) -> str:
        return f"error: {self.error}"


def _is_path(v: Any) -> bool:
    return isinstance(v, (str, os.PathLike))


def _split(item: Any) -> tuple[Any, Optional[str]]:
    """(recording, label or None) of one item."""
    if isinstance(item, Demonstration):
        return item, item.label
    if isinstance(item, tuple) and len(item) == 2 and isinstance(item[1], (str, np.str_)):
        return item[0], str(item[1])
    return item, None


def _load(rec: Any, read_options: dict[str, Any]) -> Any:
    if _is_path(rec):
        from . import io as pio

        return pio.read(rec, **read_options)
    return rec


def _learner_kind(learner: Any) -> tuple[Any, bool]:
    if learner is None:
        return PrimitiveLearner(), False
    if isinstance(learner, ObjectContextLearner):
        return learner, True
    if isinstance(learner, PrimitiveLearner):
        return learner, False
    raise InvalidInputError(
        f"learner: expected a PrimitiveLearner or ObjectContextLearner, got {type(learner).__name__}"
    )


def _part_data(items: Iterable[Any], read_options: dict[str, Any]) -> tuple[list[Any], Optional[list[str]]]:
    recs, labels = [], []
    for it in items:
        rec, label = _split(it)
        recs.append(_load(rec, read_options))
        labels.append(label)
    if not recs:
        return [], None
    given = [v is not None for v in labels]
    if any(given) and not all(given):
        raise InvalidInputError("items: give a label with every recording or with none")
    return recs, ([str(v) for v in labels] if all(given) else None)


def _fit_part(
    items: Iterable[Any], params: dict[str, Any], kind: str, read_options: dict[str, Any], threads: int
) -> list[Any]:
    """The FitState of one partition ([] for an empty one)."""
    _cap_threads(threads)
    recs, labels = _part_data(list(items), read_options)
    if not recs:
        return []
    # the statistics only: the partition's own model would be thrown away
    return [_estimator(kind, params).fit_state_of(recs, labels)]


def _covering_of_part(
    items: Iterable[Any], params: dict[str, Any], kind: str, read_options: dict[str, Any], threads: int
) -> dict[str, Any]:
    states = _fit_part(items, params, kind, read_options, threads)
    if not states:
        raise InvalidInputError("the first partition is empty: the covering cannot be derived from it")
    return states[0].covering()


def _covering_or_none(
    items: Iterable[Any], params: dict[str, Any], kind: str, read_options: dict[str, Any], threads: int
) -> Optional[dict[str, Any]]:
    states = _fit_part(items, params, kind, read_options, threads)
    return states[0].covering() if states else None


def _estimator(kind: str, params: dict[str, Any]) -> Any:
    if kind == "ObjectContextLearner":
        return ObjectContextLearner.from_plain_params(params)
    return PrimitiveLearner(**params)


def _with_covering(learner: Any, object_context: bool, covering: dict[str, Any]) -> dict[str, Any]:
    """The learner's parameters with the covering set (on the template learner of a composed
    ObjectContextLearner)."""
    p = plain_params(learner)
    cov = dict(covering)
    if object_context:
        p["velocity_threshold"] = cov.pop("velocity_threshold")
        if p.get("learner") is not None:
            p["learner"].update(cov)
            return p
    p.update(cov)
    return p


def _needs_covering(learner: Any, object_context: bool) -> bool:
    inner = learner.learner if object_context and learner.learner is not None else learner
    missing = (
        inner.alpha is None
        or inner.noise is None
        or inner.segment_frames is None
        or inner.granularity == "auto"
    )
    # velocity features (scalar signals by default) scale by the data unless given
    missing = missing or (inner.velocity_scale is None and inner.features != "positions")
    return missing or (object_context and learner.velocity_threshold is None)


def _merge_all(states: Iterable[Any]) -> Any:
    out = None
    for s in states:
        for t in s if isinstance(s, list) else [s]:
            out = t if out is None else FitState.merge(out, t)
    return [] if out is None else [out]


def _message(e: BaseException) -> str:
    return str(e) if isinstance(e, PrimitivesError) else f"{type(e).__name__}: {e}"


def _in_process(model: Any) -> Any:
    """The model as shipped to workers: recognising in the worker's own process (an
    estimator's ``n_jobs`` would start processes inside every worker)."""
    if not isinstance(model, (PrimitiveLearner, ObjectContextLearner)):
        raise InvalidInputError(
            f"model: expected a fitted PrimitiveLearner or ObjectContextLearner, got {type(model).__name__}"
        )
    return model.single_process()


def _predict_part(
    items: Iterable[Any], model: Any, read_options: dict[str, Any], method: str, threads: int
) -> list[Any]:
    """Labels of one partition, a failed recording as a RecordingError (index within the
    partition; the caller makes it global)."""
    _cap_threads(threads)
    recs: list[Any] = []
    out: list[Any] = []
    for i, it in enumerate(items):
        rec, _ = _split(it)
        try:
            recs.append(_load(rec, read_options))
            out.append(None)
        except Exception as e:  # a bad item or file is reported, never the job's end
            recs.append(None)
            out.append(RecordingError(i, _message(e)))
    ok = [i for i, v in enumerate(out) if v is None]
    try:
        labels = model.predict([recs[i] for i in ok], method=method) if ok else []
        for i, v in zip(ok, labels):
            out[i] = str(v)
    except Exception:
        for i in ok:  # find the recordings that fail, one at a time
            try:
                out[i] = str(model.predict([recs[i]], method=method)[0])
            except Exception as e:
                out[i] = RecordingError(i, str(e))
    return out


def _stream_one(model: Any, rec: Any, options: dict[str, Any]) -> list[Any]:
    """The events of one recorded stream, recognised alone: pushed whole, then closed."""
    recogniser = model.stream(**options)
    if isinstance(model, ObjectContextLearner):
        if isinstance(rec, Demonstration):
            hand, obj = rec.hand, rec.obj
        elif isinstance(rec, (tuple, list)) and len(rec) == 2:
            hand, obj = rec
        else:
            raise InvalidInputError(
                "a stream of an ObjectContextLearner is a pm.Demonstration or a (hand, obj) pair"
            )
        return recogniser.push(hand, obj) + recogniser.close()
    return recogniser.push(rec) + recogniser.close()


def _stream_part(
    items: Iterable[Any],
    model: Any,
    read_options: dict[str, Any],
    options: dict[str, Any],
    threads: Optional[int],
) -> list[Any]:
    """Events of every recording of one partition (a failed one as a RecordingError, index
    within the partition). ``threads=None``: the process's thread pools are left alone."""
    if threads is not None:
        _cap_threads(threads)
    out: list[Any] = []
    for i, it in enumerate(items):
        try:
            out.append(_stream_one(model, _load(_split(it)[0], read_options), options))
        except Exception as e:  # a bad item or file is reported, never the job's end
            out.append(RecordingError(i, _message(e)))
    return out


def _stream_model(model: Any, options: Optional[dict[str, Any]]) -> tuple[Any, dict[str, Any]]:
    """The model to ship and the recogniser options, checked once here (a bad option fails
    the call, not every recording)."""
    shipped = _in_process(model)
    opts = dict(options or {})
    shipped.stream(**opts)
    return shipped, opts


def _globalise(parts: Sequence[list[Any]]) -> list[Any]:
    out: list[Any] = []
    for part in parts:
        base = len(out)
        out.extend(
            RecordingError(base + v.index, v.error) if isinstance(v, RecordingError) else v for v in part
        )
    return out


def _dask_compute(parts: list[Any], progress: bool, desc: str) -> list[Any]:
    """``dask.compute(*parts)``; with ``progress``, a bar over the finished partitions on
    standard error (through the distributed client's futures when one is active, else
    dask's local progress bar)."""
    import dask

    if not progress:
        return list(dask.compute(*parts))
    try:
        from distributed import as_completed, get_client

        client = get_client()
    except (ImportError, ValueError):  # no distributed client: the local schedulers
        from dask.diagnostics import ProgressBar

        with ProgressBar():
            return list(dask.compute(*parts))
    from tqdm.auto import tqdm

    futures = client.compute(parts)
    for _ in tqdm(as_completed(futures), total=len(futures), desc=desc, unit="partition"):
        pass
    return list(client.gather(futures))


def _ray_get(refs: list[Any], progress: bool, desc: str) -> list[Any]:
    """``ray.get(refs)`` in order; with ``progress``, a bar over the finished tasks on
    standard error."""
    import ray

    if progress:
        from tqdm.auto import tqdm

        pending = list(refs)
        with tqdm(total=len(refs), desc=desc, unit="task") as bar:
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                bar.update(len(done))
    return list(ray.get(refs))


# ---------------------------------------------------------------------------- Dask
def fit_dask(
    bag: Any,
    learner: Any = None,
    *,
    read_options: Optional[dict[str, Any]] = None,
    threads: int = 1,
    progress: bool = False,
) -> Any:
    """The learner fitted on a ``dask.bag`` of items (module doc), partition by partition on
    the workers. ``learner`` (default ``PrimitiveLearner()``) is a template: it is not
    changed. Without a complete covering in its parameters (alpha, noise, segment_frames,
    granularity, the velocity scale unless ``features="positions"``; the velocity threshold
    of an object-context learner) the first partition's is derived on a worker and used for
    all."""
    import dask

    template, oc = _learner_kind(learner)
    kind = type(template).__name__
    ro = dict(read_options or {})
    params = plain_params(template)
    if _needs_covering(template, oc):
        covering = None
        for part in bag.to_delayed():  # the first partition that holds recordings
            covering = dask.delayed(_covering_or_none)(part, params, kind, ro, threads).compute()
            if covering is not None:
                break
        if covering is None:
            raise InvalidInputError("fit_dask: the bag holds no recordings")
        params = _with_covering(template, oc, covering)
    merged = _dask_compute(
        [bag.map_partitions(_fit_part, params, kind, ro, threads).reduction(_merge_all, _merge_all)],
        progress,
        "fit_dask",
    )[0]
    if not merged:
        raise InvalidInputError("fit_dask: the bag holds no recordings")
    return type(template).from_state(merged[0])


def predict_dask(
    model: Any,
    bag: Any,
    *,
    method: str = "exact",
    read_options: Optional[dict[str, Any]] = None,
    threads: int = 1,
    progress: bool = False,
) -> list[Any]:
    """The label of every item of a ``dask.bag``, in input order (a failed recording: a
    :class:`RecordingError` in its place). The model is shipped once to each worker."""
    import dask

    shipped = dask.delayed(_in_process(model), traverse=False)
    parts = [
        dask.delayed(_predict_part)(p, shipped, dict(read_options or {}), method, threads)
        for p in bag.to_delayed()
    ]
    return _globalise(_dask_compute(parts, progress, "predict_dask"))


def stream_dask(
    model: Any,
    bag: Any,
    *,
    options: Optional[dict[str, Any]] = None,
    read_options: Optional[dict[str, Any]] = None,
    threads: int = 1,
    progress: bool = False,
) -> list[Any]:
    """The events of every recorded stream of a ``dask.bag`` (items as in the module doc:
    ``(T, d)`` arrays, demonstrations or paths), each recognised alone by
    ``model.stream(**options)``: one list of :class:`~primitives.Event` per item, in input
    order (frames of that recording), a failed recording as a :class:`RecordingError`. The
    model is shipped once to each worker."""
    import dask

    m, opts = _stream_model(model, options)
    shipped = dask.delayed(m, traverse=False)
    parts = [
        dask.delayed(_stream_part)(p, shipped, dict(read_options or {}), opts, threads)
        for p in bag.to_delayed()
    ]
    return _globalise(_dask_compute(parts, progress, "stream_dask"))


# ---------------------------------------------------------------------------- Ray
def _chunks(items: Sequence[Any], n: int) -> list[list[Any]]:
    k = max(1, -(-len(items) // max(1, n)))
    return [list(items[a : a + k]) for a in range(0, len(items), k)]


def _ray_parts(items: Sequence[Any], parts: Optional[int]) -> list[list[Any]]:
    import ray

    if not ray.is_initialized():
        raise InvalidInputError("Ray is not running: call ray.init() first")
    n = parts or max(1, int(ray.cluster_resources().get("CPU", 1)))
    return _chunks(list(items), n)


def fit_ray(
    items: Sequence[Any],
    learner: Any = None,
    *,
    parts: Optional[int] = None,
    read_options: Optional[dict[str, Any]] = None,
    threads: int = 1,
    progress: bool = False,
) -> Any:
    """:func:`fit_dask` on Ray tasks: ``items`` (module doc) split into ``parts`` (default:
    one per CPU of the cluster), each fitted into a FitState by a task, merged on the
    driver."""
    import ray

    template, oc = _learner_kind(learner)
    kind = type(template).__name__
    ro = dict(read_options or {})
    chunks = _ray_parts(items, parts)
    if not chunks:
        raise InvalidInputError("fit_ray: no recordings")
    opts: dict[str, Any] = {"num_cpus": 1, "runtime_env": {"env_vars": {"RAYON_NUM_THREADS": str(threads)}}}
    params = plain_params(template)
    if _needs_covering(template, oc):
        covering: dict[str, Any] = ray.get(
            ray.remote(**opts)(_covering_of_part).remote(chunks[0], params, kind, ro, threads)
        )
        params = _with_covering(template, oc, covering)
    task = ray.remote(**opts)(_fit_part)
    states = _ray_get([task.remote(c, params, kind, ro, threads) for c in chunks], progress, "fit_ray")
    merged = _merge_all(states)
    if not merged:
        raise InvalidInputError("fit_ray: no recordings")
    return type(template).from_state(merged[0])


def predict_ray(
    model: Any,
    items: Sequence[Any],
    *,
    method: str = "exact",
    parts: Optional[int] = None,
    read_options: Optional[dict[str, Any]] = None,
    threads: int = 1,
    progress: bool = False,
) -> list[Any]:
    """:func:`predict_dask` on Ray tasks: the model put once into the object store, labels in
    input order."""
    import ray

    chunks = _ray_parts(items, parts)
    ref = ray.put(_in_process(model))
    task = ray.remote(num_cpus=1, runtime_env={"env_vars": {"RAYON_NUM_THREADS": str(threads)}})(
        _predict_part
    )
    return _globalise(
        _ray_get(
            [task.remote(c, ref, dict(read_options or {}), method, threads) for c in chunks],
            progress,
            "predict_ray",
        )
    )


def stream_ray(
    model: Any,
    items: Sequence[Any],
    *,
    options: Optional[dict[str, Any]] = None,
    parts: Optional[int] = None,
    read_options: Optional[dict[str, Any]] = None,
    threads: int = 1,
    progress: bool = False,
) -> list[Any]:
    """:func:`stream_dask` on Ray tasks: ``items`` split into ``parts`` (default: one per CPU
    of the cluster), the model put once into the object store; one list of events per item,
    in input order."""
    import ray

    chunks = _ray_parts(items, parts)
    m, opts = _stream_model(model, options)
    ref = ray.put(m)
    task = ray.remote(num_cpus=1, runtime_env={"env_vars": {"RAYON_NUM_THREADS": str(threads)}})(_stream_part)
    refs = [task.remote(c, ref, dict(read_options or {}), opts, threads) for c in chunks]
    return _globalise(_ray_get(refs, progress, "stream_ray"))


# ---------------------------------------------------------------------------- joblib
def _stream_chunk(
    items: list[Any], offset: int, model: Any, read_options: dict[str, Any], options: dict[str, Any]
) -> list[Any]:
    # the thread cap is _parallel.run's (the worker's share of the cores)
    return _stream_part(items, model, read_options, options, threads=None)


def stream_joblib(
    model: Any,
    items: Sequence[Any],
    *,
    n_jobs: Optional[int] = -1,
    options: Optional[dict[str, Any]] = None,
    read_options: Optional[dict[str, Any]] = None,
) -> list[Any]:
    """:func:`stream_dask` on one machine: ``items`` split into one contiguous chunk per
    joblib worker process (``n_jobs`` as in joblib, -1: one per core; None or 1: in this
    process), each worker's native threads capped at its share of the cores; one list of
    events per item, in input order."""
    m, opts = _stream_model(model, options)
    items = list(items)
    k = min(_parallel.workers(n_jobs), len(items))
    ro = dict(read_options or {})
    if k <= 1:
        return _stream_part(items, m, ro, opts, threads=None)
    return _globalise(_parallel.run(_stream_chunk, items, k, m, ro, opts))


__all__ = [
    "RecordingError",
    "fit_dask",
    "predict_dask",
    "stream_dask",
    "fit_ray",
    "predict_ray",
    "stream_ray",
    "stream_joblib",
]
