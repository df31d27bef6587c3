"""The workflow sub-commands of the command line: fit, predict, segment, stream, inspect,
report.

Each takes the parsed arguments and returns the exit code; bad input raises a
:class:`~primitives.PrimitivesError` (or ``OSError``) that the command line prints as one
line. Data files are read by :func:`primitives.io.read` (folders: every recording in them,
sorted by name).
"""

from __future__ import annotations

import argparse
import csv
import functools
import json
import os
import re
import sys
from collections.abc import Iterable, Sequence
from typing import Any, Optional

import numpy as np

from . import evaluate, plots
from . import io as pio
from .errors import InvalidInputError
from .learner import PrimitiveLearner
from .object_context import ObjectContextLearner
from .persistence import load

EXTENSIONS = (".bvh", ".c3d", ".trc", ".csv", ".tsv", ".tab", ".txt", ".npy", ".npz", ".h5", ".hdf5")


def add_reading_options(p: argparse.ArgumentParser) -> None:
    """The options of :func:`primitives.io.read`."""
    g = p.add_argument_group("reading the recordings")
    g.add_argument("--columns", help="table columns to use, comma-separated names or positions")
    g.add_argument("--markers", help="markers (C3D, TRC) or joints (BVH) to use, comma-separated")
    g.add_argument("--hand", help="hand marker / joint / 3 columns: the data are hand-object demonstrations")
    g.add_argument("--obj", help="object marker(s) / columns (with --hand)")
    g.add_argument("--key", help="the array of an .npz or HDF5 file")
    g.add_argument("--units", help="convert marker lengths to m, cm, mm, in or ft")


def _names(v: Optional[str]) -> Optional[list[Any]]:
    if v is None:
        return None
    out: list[Any] = []
    for part in v.split(","):
        part = part.strip()
        out.append(int(part) if re.fullmatch(r"-?\d+", part) else part)
    return out


def files_of(paths: Sequence[str]) -> list[str]:
    """The recordings named: files as given, folders by every recording file in them (sorted)."""
    out: list[str] = []
    for p in paths:
        if os.path.isdir(p):
            found = sorted(
                os.path.join(root, f)
                for root, _, files in os.walk(p)
                for f in files
                if f.lower().endswith(EXTENSIONS)
            )
            if not found:
                raise InvalidInputError(f"{p}: no recordings in this folder ({' '.join(EXTENSIONS)})")
            out.extend(found)
        elif os.path.isfile(p):
            out.append(p)
        else:
            raise InvalidInputError(f"{p}: no such file or folder")
    return out


def show_progress(args: argparse.Namespace) -> bool:
    """Progress bars go to standard error when it is a terminal and ``--quiet`` is not
    given (never into a pipe, a file or a log)."""
    if getattr(args, "quiet", False):
        return False
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):  # replaced or closed
        return False


def bar(args: argparse.Namespace, items: Sequence[Any], desc: str, unit: str) -> Any:
    """``items`` wrapped in a tqdm bar on standard error when :func:`show_progress`, else
    ``items`` themselves."""
    if not show_progress(args) or len(items) < 2:
        return items
    from tqdm import tqdm

    return tqdm(items, desc=desc, unit=unit, file=sys.stderr, leave=False, dynamic_ncols=True)


#: recordings predicted per call when a progress bar is shown
PREDICT_CHUNK = 32


def predict_all(model: Any, data: Sequence[Any], args: argparse.Namespace) -> list[Any]:
    """``model.predict(data, method=args.method)``, in chunks of :data:`PREDICT_CHUNK`
    recordings under a progress bar when one is shown (each recording is predicted on its
    own, so the labels are the same either way)."""
    if not show_progress(args) or len(data) <= PREDICT_CHUNK:
        return list(model.predict(list(data), method=args.method))
    chunks = [list(data[i : i + PREDICT_CHUNK]) for i in range(0, len(data), PREDICT_CHUNK)]
    out: list[Any] = []
    for chunk in bar(args, chunks, "predicting", "chunk"):
        out.extend(model.predict(chunk, method=args.method))
    return out


def read_all(files: Sequence[str], args: argparse.Namespace) -> list[Any]:
    """Every file read with the reading options (a progress bar on a terminal)."""
    opts: dict[str, Any] = {
        "columns": _names(args.columns),
        "markers": _names(args.markers),
        "hand": _names(args.hand),
        "obj": _names(args.obj),
        "key": args.key,
        "units": args.units,
    }
    given = {k: v for k, v in opts.items() if v is not None}
    return [pio.read(f, **given) for f in bar(args, files, "reading", "file")]


def label_of(path: str, rule: str) -> str:
    """The label a file's name gives: ``stem`` its name without extension and without a
    trailing run number (``push_03.csv`` -> ``push``), ``folder`` its folder's name."""
    if rule == "folder":
        return os.path.basename(os.path.dirname(os.path.abspath(path)))
    stem = os.path.splitext(os.path.basename(path))[0]
    return re.sub(r"[\s_\-.]*\d+$", "", stem) or stem


def labels_from_file(path: str, files: Sequence[str]) -> list[str]:
    """Labels from a CSV file of ``file,label`` rows (file names as given or their base names)."""
    table: dict[str, str] = {}
    with open(path, encoding="utf-8", newline="") as rows:
        for row in csv.reader(rows):
            if len(row) >= 2 and row[0].strip() and row[0].strip().lower() != "file":
                table[row[0].strip()] = row[1].strip()
    out = []
    for f in files:
        v = table.get(f, table.get(os.path.basename(f)))
        if v is None:
            raise InvalidInputError(f"{path}: no label for {f}")
        out.append(v)
    return out


def recordings_and_labels(args: argparse.Namespace) -> tuple[list[str], Optional[list[str]]]:
    """The recordings named on the command line (a labels file among them left out) and their
    labels by ``--labels-file`` or ``--labels`` (None: no labels)."""
    files = files_of(args.data)
    if args.labels_file:
        files = [f for f in files if os.path.abspath(f) != os.path.abspath(args.labels_file)]
        return files, labels_from_file(args.labels_file, files)
    if args.labels == "none":
        return files, None
    return files, [label_of(f, args.labels) for f in files]


def fit(args: argparse.Namespace) -> int:
    files, y = recordings_and_labels(args)
    data = read_all(files, args)
    if args.hand:
        model: Any = ObjectContextLearner(rate=args.rate, nan_policy=args.nan_policy)
    else:
        model = PrimitiveLearner(nan_policy=args.nan_policy)
    if show_progress(args):  # one call into the engine: the bar shows the time it takes
        from tqdm import tqdm

        with tqdm(total=1, desc=f"fitting {len(data)} recordings", file=sys.stderr, leave=False) as t:
            model.fit(data, y)
            t.update(1)
    else:
        model.fit(data, y)
    model.save(args.output)
    inner = model.object_learner_ if args.hand else model
    if not args.quiet:
        print(
            f"{args.output}: {len(files)} recordings, {inner.n_states_} states, {len(inner.primitives_)} "
            f"primitives, {len(inner.action_classes_)} action classes"
            + (f" ({', '.join(str(c) for c in inner.classes_)})" if y is not None else "")
        )
    return 0


def _load(path: str) -> Any:
    return load(path)


def _emit(rows: list[dict[str, Any]], fmt: str, out: Any = None) -> None:
    out = out or sys.stdout
    if fmt == "json":
        json.dump(rows, out, indent=1)
        out.write("\n")
        return
    if not rows:
        return
    keys = list(rows[0])
    if fmt == "csv":
        w = csv.DictWriter(out, fieldnames=keys, lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
        return
    width = {k: max(len(k), *(len(str(r[k])) for r in rows)) for k in keys}
    out.write("  ".join(k.ljust(width[k]) for k in keys).rstrip() + "\n")
    for r in rows:
        out.write("  ".join(str(r[k]).ljust(width[k]) for k in keys).rstrip() + "\n")


def predict(args: argparse.Namespace) -> int:
    model = _load(args.model)
    files = files_of(args.data)
    labels = predict_all(model, read_all(files, args), args)
    _emit([{"file": f, "label": str(v)} for f, v in zip(files, labels)], args.format)
    return 0


def segment(args: argparse.Namespace) -> int:
    model = _load(args.model)
    files = files_of([args.data])
    if len(files) != 1:
        raise InvalidInputError(f"{args.data}: segment takes one recording, this folder holds {len(files)}")
    x = read_all(files, args)[0]
    segs = model.segment(x, method=args.method)
    _emit([{"name": s.name, "start": s.start, "stop": s.stop} for s in segs], args.format)
    return 0


def _frames_of_text(lines: Iterable[str]) -> Iterable[np.ndarray]:
    """Frames from text lines of numbers (commas, semicolons, tabs or spaces between them);
    blank lines and lines starting with # are skipped, a line of names first is skipped."""
    first = True
    for no, line in enumerate(lines, start=1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        parts = [v for v in re.split(r"[,;\s]+", s) if v]
        try:
            yield np.asarray([float(v) if v.lower() != "nan" else np.nan for v in parts], dtype=float)
        except ValueError:
            if first:
                first = False
                continue  # a header line
            raise InvalidInputError(f"standard input, line {no}: {s!r} is not a row of numbers") from None
        first = False


def stream(args: argparse.Namespace) -> int:
    model = _load(args.model)
    rec = model.stream()
    hand_dim = 3 if isinstance(model, ObjectContextLearner) else 0

    def push(frames: np.ndarray) -> list[Any]:
        if hand_dim:
            return list(rec.push(frames[:, :hand_dim], frames[:, hand_dim:]))
        return list(rec.push(frames))

    def show(events: list[Any]) -> None:
        for e in events:
            if args.format == "json":
                print(
                    json.dumps(
                        {
                            "kind": e.kind,
                            "name": e.name,
                            "start": e.start,
                            "stop": e.stop,
                            "logprob": float(e.logprob),
                        }
                    ),
                    flush=True,
                )
            else:
                print(f"{e.kind}\t{e.name}\t{e.start}\t{e.stop}\t{float(e.logprob):.3f}", flush=True)

    if args.data in (None, "-"):
        for frame in _frames_of_text(sys.stdin):
            show(push(frame[None, :]))
    else:
        x = read_all([args.data], args)[0]
        if hasattr(x, "hand"):
            x = np.c_[x.hand, x.obj]
        for a in range(0, len(x), args.chunk):
            show(push(np.asarray(x[a : a + args.chunk], dtype=float)))
    show(list(rec.close()))
    return 0


def summary(model: Any, name: str, most: int) -> list[str]:
    """What ``inspect`` prints: states, primitives, classes and the grammar, at most ``most``
    of each."""
    inner = model.object_learner_ if isinstance(model, ObjectContextLearner) else model
    lines = [
        f"{name}: {type(model).__name__}, {inner.n_states_} states in {inner.means_.shape[1]} dimensions"
        + (
            " (a behaviour model: every primitive a recurring behaviour)"
            if inner.structure_ == "behaviours"
            else ""
        ),
        f"primitives: {len(inner.primitives_)} ({len(inner.shared_primitives_)} shared)",
    ]
    own = inner.fit_state_.recognition_of
    if own is not None:
        lines.insert(
            1, f"recognition: {len(own)} states (a state shared between types is one state per type)"
        )
    for prim, states in list(inner.primitives_.items())[:most]:
        shared = " shared" if prim in inner.shared_primitives_ else ""
        lines.append(f"  {prim}: {len(states)} states{shared}")
    if len(inner.primitives_) > most:
        lines.append(f"  ... {len(inner.primitives_) - most} more")
    lines.append(f"action classes: {len(inner.action_classes_)}")
    for c in inner.action_classes_[:most]:
        lines.append(
            f"  {c.label}: {c.n_train} training sequences, path {' '.join(c.paths[0]) if c.paths else '-'}"
        )
    rules = inner.grammar_.to_string().splitlines()
    lines.append(f"grammar: {len(rules)} rules")
    lines.extend(f"  {r}" for r in rules[:most])
    return lines


def inspect(args: argparse.Namespace) -> int:
    print("\n".join(summary(_load(args.model), args.model, args.max)))
    return 0


def _report_figures(
    model: Any,
    files: Sequence[str],
    data: Sequence[Any],
    truth: Optional[Sequence[str]],
    pred: Optional[Sequence[str]],
    args: argparse.Namespace,
) -> list[str]:
    """The report's figures: the states, the primitive graph, the recordings coloured by
    primitive, the segmentation of the first one, and the confusion matrix when the true
    labels are known. Raises ``ImportError`` without a working matplotlib."""
    plots.pyplot()
    inner = getattr(model, "object_learner_", model)
    colours = plots.primitive_colours(model)
    out: list[str] = []
    where = functools.partial(os.path.join, args.out)
    if inner.means_.shape[1] >= 2:
        out.append(plots.states_figure(inner, where("states.png"), title="States and primitives"))
    out.append(plots.graph_figure(inner.graph_, where("primitive_graph.png"), colours=colours))
    if not data:
        return out
    dims = plots.points_of(data[0]).shape[1]
    if dims >= 2:
        out.append(
            plots.trajectories_figure(
                model,
                data,
                where("trajectories.png"),
                method=args.method,
                title=f"The first {min(len(data), 12)} recordings coloured by primitive",
            )
        )
        first = data[0]
        segs = model.segment(first, method=args.method)
        out.append(
            plots.segmentation_figure(
                plots.points_of(first)[:, :2],
                segs,
                [],
                where("segmentation.png"),
                title=f"Primitives of {os.path.basename(files[0])}",
                colours=colours,
                axis_labels=("dimension 0", "dimension 1"),
            )
        )
    if truth and pred is not None:
        cm = evaluate.confusion_matrix(truth, pred)
        out.append(plots.confusion_figure(cm, where("confusion.png"), title=f"{len(files)} recordings"))
    return out


def report(args: argparse.Namespace) -> int:
    """``report.md`` and figures for a model (and recordings, with their labels if named):
    the model's summary, the predictions and the confusion matrix, and the figures of
    :func:`_report_figures`."""
    model = _load(args.model)
    os.makedirs(args.out, exist_ok=True)
    md = ["# Model report", "", "```", *summary(model, os.path.basename(args.model), args.max), "```", ""]
    files, truth = recordings_and_labels(args) if args.data else ([], None)
    data = read_all(files, args) if files else []
    figures: list[str] = []
    pred: list[str] = []
    if files:
        pred = [str(v) for v in predict_all(model, data, args)]
        md += [
            "## Predictions",
            "",
            "| recording | predicted |" + (" true |" if truth else ""),
            "|---|---|" + ("---|" if truth else ""),
        ]
        for i, (f, v) in enumerate(zip(files, pred)):
            md.append(f"| {os.path.basename(f)} | {v} |" + (f" {truth[i]} |" if truth else ""))
        md.append("")
        if truth:
            cm = evaluate.confusion_matrix(truth, pred)
            md += [
                f"Accuracy {evaluate.accuracy(truth, pred):.3f} over {len(files)} recordings.",
                "",
                cm.to_markdown(),
                "",
            ]
    try:
        figures += _report_figures(model, files, data, truth, pred if files else None, args)
    except ImportError as e:  # matplotlib missing or broken: the report without figures
        md += [f"(no figures: {e})", ""]
    if figures:
        md += (
            ["## Figures", ""] + [f"![{os.path.basename(f)}]({os.path.basename(f)})" for f in figures] + [""]
        )
    path = os.path.join(args.out, "report.md")
    tmp = path + ".tmp"
    with open(tmp, "w", encoding="utf-8") as fh:
        fh.write("\n".join(md))
    os.replace(tmp, path)
    if not args.quiet:
        print(f"report written to {os.path.abspath(path)} ({len(figures)} figures)")
    return 0
