"""Command line: ``primitives demo`` runs the built-in studies end to end; ``fit``,
``predict``, ``segment``, ``stream`` and ``inspect`` work on your own recordings.

Progress bars (tqdm) go to standard error while it is a terminal, never into a pipe or a
file, and not with ``--quiet``.

Exit codes: 0 done, 1 bad input or an unreadable file or model (one line on standard error),
2 a wrong command line, 130 interrupted."""

from __future__ import annotations

import argparse
import logging
import os
import sys
import time
from collections import Counter
from collections.abc import Sequence
from typing import Callable, Optional

import numpy as np

from . import commands, datasets, evaluate
from .errors import PrimitivesError
from .learner import PrimitiveLearner


def _summary(m: PrimitiveLearner, n: int, seconds: float) -> str:
    return (
        f"{n} sequences -> {m.n_states_} states, {len(m.primitives_)} primitives "
        f"({len(m.shared_primitives_)} shared), {len(m.action_classes_)} action classes "
        f"[alpha={m.alpha_:.3g}, theta={m.theta_:.3g}, fit {seconds * 1000:.0f} ms]"
    )


def _paths_by_label(m: PrimitiveLearner, y: np.ndarray) -> list[str]:
    lines = []
    for lab in sorted(set(y), key=str):
        counts = Counter(p for p, v in zip(m.paths_, y) if v == lab)
        path, k = counts.most_common(1)[0]
        more = f"  (+{len(counts) - 1} variant{'s' if len(counts) > 2 else ''})" if len(counts) > 1 else ""
        lines.append(f"  {lab:>18}: {' '.join(path)}  x{k}{more}")
    return lines


def _grammar_excerpt(m: PrimitiveLearner, max_lines: int) -> list[str]:
    rules = m.grammar_.to_string().splitlines()
    out = ["  " + r for r in rules[:max_lines]]
    if len(rules) > max_lines:
        out.append(f"  ... ({len(rules) - max_lines} more nonterminals)")
    return out


def study_two_curves() -> list[str]:
    X, y = datasets.two_curves()
    t = time.perf_counter()
    m = PrimitiveLearner().fit(X, y)
    dt = time.perf_counter() - t
    lines = [
        "== Two mouse curves (thesis Fig. 4.6: expect 3 primitives, a shared head) ==",
        _summary(m, len(X), dt),
        "primitive paths:",
    ]
    lines += _paths_by_label(m, y)
    lines += ["grammar (NLTK PCFG text):"] + _grammar_excerpt(m, 10)
    return lines


def study_chess() -> list[str]:
    ds = datasets.chess_moves()
    X, y = ds
    rep = np.array([i["repetition"] for i in ds.info])
    t = time.perf_counter()
    m = PrimitiveLearner(grouping="equal").fit(X, y)
    dt = time.perf_counter() - t
    lines = [
        "== Chess moves (thesis Sec. 4.2.10: one-square primitives, knight = composition) ==",
        _summary(m, len(X), dt),
        "primitive paths per move:",
    ]
    lines += _paths_by_label(m, y)
    lines += ["grammar excerpt:"] + _grammar_excerpt(m, 8)
    train, test = rep < rep.max(), rep == rep.max()
    held = PrimitiveLearner(grouping="equal").fit([x for x, k in zip(X, train) if k], y[train])
    Xte = [x for x, k in zip(X, test) if k]
    acc = evaluate.accuracy(y[test], held.predict(Xte))
    strict = evaluate.accuracy(y[test], held.predict(Xte, strict=True))
    lines.append(
        f"held-out repetition ({int(test.sum())} moves): accuracy {acc:.3f} "
        f"(thesis's literal path matching, strict=True: {strict:.3f})"
    )
    return lines


def study_tabletop(out: str, progress: bool = False) -> list[str]:
    """The main job: the tabletop study of Sec. 5.6 on the built-in simulator (quick form:
    no parameter sweeps), with the report and figures written to ``out`` (a progress bar on
    standard error when ``progress``)."""
    from .experiments import thesis

    rep = thesis.run(out, quick=True, progress=progress)
    with open(os.path.join(out, "report.md")) as f:
        text = f.read().split("## Figures")[0].rstrip()
    files = ", ".join(os.path.basename(p) for p in rep.figures)
    where = f"report and figures ({files})" if rep.figures else "report"
    return [
        "== Tabletop object actions (thesis Sec. 5.6) ==",
        text,
        "",
        *rep.notes,
        f"{where} written to {os.path.abspath(out)}/",
    ]


STUDIES: dict[str, Callable[..., list[str]]] = {
    "tabletop": study_tabletop,
    "two_curves": study_two_curves,
    "chess": study_chess,
}


def demo(studies: Sequence[str], out: str, progress: bool = False) -> int:
    for name in studies:
        lines = study_tabletop(out, progress) if name == "tabletop" else STUDIES[name]()
        print("\n".join(lines))
        print()
    return 0


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog="primitives", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p_demo = sub.add_parser(
        "demo", help="run the tabletop study on the built-in data: primitives, paths, grammar, recognition"
    )
    p_demo.add_argument(
        "--study",
        choices=["all", *STUDIES],
        default="tabletop",
        help="which study (default: the tabletop study; 'all' adds two curves and chess)",
    )
    p_demo.add_argument("--out", default="primitives-demo", help="folder for report.md and the figures")
    p_demo.add_argument("-v", "--verbose", action="store_true", help="log progress")
    p_demo.add_argument("-q", "--quiet", action="store_true", help="no progress bar")

    p_fit = sub.add_parser("fit", help="learn a model from recordings (files or folders)")
    p_fit.add_argument("data", nargs="+", help="recordings: files, or folders of them")
    p_fit.add_argument("-o", "--output", required=True, help="the model file to write")
    p_fit.add_argument(
        "--labels",
        choices=["stem", "folder", "none"],
        default="none",
        help="labels from file names (push_03.csv -> push), from folder names, or none (default)",
    )
    p_fit.add_argument("--labels-file", help="a CSV file of file,label rows")
    p_fit.add_argument("--rate", type=float, help="frames per second (hand-object demonstrations)")
    p_fit.add_argument(
        "--nan-policy", choices=["raise", "interpolate"], default="raise", help="what NaN frames do"
    )
    p_predict = sub.add_parser("predict", help="the action label of every recording")
    p_predict.add_argument("model", help="a model file written by fit")
    p_predict.add_argument("data", nargs="+", help="recordings: files, or folders of them")
    p_segment = sub.add_parser("segment", help="the primitive segments of one recording")
    p_segment.add_argument("model", help="a model file written by fit")
    p_segment.add_argument("data", help="one recording")
    for p in (p_predict, p_segment):
        p.add_argument("--method", choices=["exact", "approximate"], default="exact")
        p.add_argument("--format", choices=["table", "csv", "json"], default="table")
    p_stream = sub.add_parser(
        "stream", help="recognise a stream of frames (a file, or - for standard input: one frame a line)"
    )
    p_stream.add_argument("model", help="a model file written by fit")
    p_stream.add_argument(
        "data", nargs="?", default="-", help="a recording, or - (default) for standard input"
    )
    p_stream.add_argument("--chunk", type=int, default=256, help="frames pushed at a time from a file")
    p_stream.add_argument("--format", choices=["table", "json"], default="table")
    p_inspect = sub.add_parser("inspect", help="states, primitives, classes and grammar of a model")
    p_inspect.add_argument("model", help="a model file written by fit")
    p_inspect.add_argument("--max", type=int, default=20, help="at most this many of each (default 20)")
    p_report = sub.add_parser("report", help="report.md and figures for a model (and recordings)")
    p_report.add_argument("model", help="a model file written by fit")
    p_report.add_argument("data", nargs="*", help="recordings to predict and draw (files or folders)")
    p_report.add_argument("--out", default="primitives-report", help="folder for report.md and the figures")
    p_report.add_argument(
        "--labels",
        choices=["stem", "folder", "none"],
        default="none",
        help="true labels from file or folder names, for the confusion matrix",
    )
    p_report.add_argument("--labels-file", help="a CSV file of file,label rows")
    p_report.add_argument("--method", choices=["exact", "approximate"], default="exact")
    p_report.add_argument("--max", type=int, default=20, help="at most this many of each (default 20)")
    for p in (p_fit, p_predict, p_segment, p_stream, p_report):
        commands.add_reading_options(p)
    for p in (p_fit, p_predict, p_segment, p_stream, p_inspect, p_report):
        p.add_argument("-v", "--verbose", action="store_true", help="log progress")
        p.add_argument("-q", "--quiet", action="store_true", help="print only results and errors")
    args = parser.parse_args(argv)
    if args.verbose:
        logging.basicConfig(level=logging.INFO, format="%(name)s: %(message)s")
    elif args.quiet:
        logging.getLogger("primitives").setLevel(logging.ERROR)
    run = {
        "fit": commands.fit,
        "predict": commands.predict,
        "segment": commands.segment,
        "stream": commands.stream,
        "inspect": commands.inspect,
        "report": commands.report,
    }
    try:
        if args.command == "demo":
            studies = list(STUDIES) if args.study == "all" else [args.study]
            return demo(studies, args.out, progress=commands.show_progress(args))
        if getattr(args, "chunk", 1) < 1:
            parser.error("--chunk must be at least 1")
        return run[args.command](args)
    except KeyboardInterrupt:
        print("primitives: interrupted", file=sys.stderr)
        return 130
    except (PrimitivesError, OSError, ImportError) as e:
        # bad input, a damaged model file, an unwritable folder, a reader's missing extra:
        # one line, not a traceback
        print(f"primitives: error: {e}", file=sys.stderr)
        return 1
    return 2  # pragma: no cover - argparse rejects unknown commands


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
