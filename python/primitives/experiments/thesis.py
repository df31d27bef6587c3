"""The thesis's tabletop experiments (Sec. 5.6) on the built-in simulator, with our numbers
beside the thesis's. ``python -m primitives.experiments.thesis --out DIR`` writes
``DIR/report.md`` and PNG figures.

Split: 70 % of the simple demonstrations of every label for learning (seeded), the other 30 %
and the complex sequences for recognition, as in Sec. 5.6.1.
"""

from __future__ import annotations

import argparse
import functools
import os
import sys
import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Callable, Optional

import numpy as np

from .. import datasets, evaluate
from .._types import Segment
from ..learner import PrimitiveLearner
from ..object_context import ObjectContextLearner
from . import further_studies as further

THESIS = {
    "exact": 138 / 165,
    "approximate": 132 / 165,
    "online": 114 / 165,
    "supervised_table_4_1": 0.758,
}
RATE = 100.0


@dataclass
class Split:
    demos: list
    y: np.ndarray
    train: np.ndarray
    test: np.ndarray
    complex_: np.ndarray

    def take(self, idx: np.ndarray) -> tuple[list, np.ndarray]:
        return [self.demos[i] for i in idx], self.y[idx]


def make_split(random_state: int = 0, **tabletop: Any) -> Split:
    ds = datasets.tabletop(random_state=random_state, **tabletop)
    y = ds.y
    cx = np.array([i["complex"] for i in ds.info])
    rng = np.random.default_rng(random_state)
    train: list[int] = []
    test: list[int] = []
    for lab in sorted(set(y[~cx])):
        idx = np.flatnonzero((y == lab) & ~cx)
        rng.shuffle(idx)
        k = int(round(0.7 * len(idx)))
        train.extend(idx[:k])
        test.extend(idx[k:])
    return Split(ds.X, y, np.array(sorted(train)), np.array(sorted(test)), np.flatnonzero(cx))


@dataclass
class Report:
    sections: list[str] = field(default_factory=list)
    figures: list[str] = field(default_factory=list)
    summary: dict[str, float] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    def add(self, title: str, *lines: str) -> None:
        self.sections.append("\n".join([f"## {title}", "", *lines, ""]))

    def write(self, out: str, header: str) -> str:
        path = os.path.join(out, "report.md")
        figs = [f"![{os.path.basename(f)}]({os.path.basename(f)})" for f in self.figures]
        figs += [f"*{n}*" for n in self.notes]
        with open(path, "w") as f:
            f.write("\n".join([header, "", *self.sections, "## Figures", "", *figs, ""]))
        return path


def _cm(y_true: Sequence[str] | np.ndarray, y_pred: Sequence[str] | np.ndarray, labels: Sequence[str]) -> str:
    return evaluate.confusion_matrix(y_true, y_pred, labels).to_markdown()


def fit_object_model(split: Split, idx: Optional[np.ndarray] = None, **params: Any) -> ObjectContextLearner:
    demos, y = split.take(split.train if idx is None else idx)
    return ObjectContextLearner(rate=RATE, **params).fit(demos, y)


def table_recognition(
    rep: Report,
    model: ObjectContextLearner,
    split: Split,
    name: str,
    method: str,
    thesis: Optional[float],
    table: str,
) -> float:
    demos, y = split.take(split.test)
    labels = sorted(set(y))
    t = time.perf_counter()
    ours = model.predict(demos, method)
    dt = (time.perf_counter() - t) / len(demos)
    strict = model.predict(demos, method, strict=True)
    acc, acc_s = evaluate.accuracy(y, ours), evaluate.accuracy(y, strict)
    rep.summary[name] = acc
    rep.summary[name + "_strict"] = acc_s
    rep.add(
        f"{table}: {name} recognition of held-out simple actions ({len(y)} demonstrations)",
        f"Ours, decoding under the grammar: **{acc:.3f}** ({int(round(acc * len(y)))}/{len(y)}); "
        f"the thesis's literal path matching (`strict=True`) on the same model: {acc_s:.3f}; "
        + (f"the thesis reports {thesis:.3f}. " if thesis is not None else "")
        + f"Recognition time {dt * 1e3:.2f} ms per demonstration.",
        "",
        "Ours (true labels in rows):",
        "",
        _cm(y, ours, labels),
        "",
        "Literal path matching (`strict=True`):",
        "",
        _cm(y, strict, labels),
    )
    return acc


def table_complex(
    rep: Report, model: ObjectContextLearner, split: Split, title: str, idx: np.ndarray, method: str
) -> float:
    demos, y = split.take(idx)
    pred = model.predict(demos, method)
    acc = evaluate.accuracy(y, pred)
    rep.summary[f"complex_{method}"] = acc
    wrong = Counter((a, b) for a, b in zip(y, pred) if a != b).most_common(6)
    rep.add(
        title,
        f"Accuracy **{acc:.3f}** ({int(round(acc * len(y)))}/{len(y)}), method `{method}`.",
        "",
        _cm(y, pred, sorted(set(y))),
        "",
        "Most frequent errors: " + (", ".join(f"{a} -> {b} ({n})" for (a, b), n in wrong) or "none"),
    )
    return acc


def section_paths(rep: Report, model: ObjectContextLearner, split: Split) -> list[str]:
    ol = model.object_learner_
    _, y = split.take(split.train)
    lines = [
        f"{ol.n_states_} states, {len(ol.primitives_)} primitives ({len(ol.shared_primitives_)} shared), "
        f"{len(ol.action_classes_)} action classes; alpha = {ol.alpha_:.3g} mm, "
        + (
            "states shared where the demonstrations cannot tell them apart"
            if np.isnan(ol.theta_)
            else f"theta = {ol.theta_:.3g} nats"
        )
        + f", velocity threshold = {model.velocity_threshold_:.3g} mm/s.",
        "",
        "| action | most common primitive path | share | distinct paths |",
        "|---|---|---|---|",
    ]
    for lab in sorted(set(y)):
        c = Counter(p for p, v in zip(ol.paths_, y) if v == lab)
        path, k = c.most_common(1)[0]
        lines.append(f"| {lab} | {' '.join(path)} | {k}/{sum(c.values())} | {len(c)} |")
    rep.add("Primitive paths per action (object space)", *lines)
    return lines


def section_grammar(rep: Report, model: ObjectContextLearner, n: int = 12) -> list[str]:
    text = model.object_learner_.grammar_.to_string().splitlines()
    excerpt = text[:n] + ([f"... ({len(text) - n} more nonterminals)"] if len(text) > n else [])
    rep.add("Grammar excerpt (NLTK PCFG text, Fig. 5.19)", "```", *excerpt, "```")
    return excerpt


def section_boundaries(rep: Report, model: ObjectContextLearner, split: Split) -> float:
    demos, _ = split.take(split.test)
    errs = []
    for d in demos:
        segs = model.segment(d)
        inner = [s for s in segs if s.name not in ("approach", "retrieve")]
        ours = [s for s in segs if s.name == "approach"]
        ours += [Segment("act", inner[0].start, inner[-1].stop)] if inner else []
        ours += [s for s in segs if s.name == "retrieve"]
        truth = [d.segments[0], Segment("act", d.segments[1].start, d.segments[-2].stop), d.segments[-1]]
        errs.append(evaluate.boundary_error(ours, truth))
    err = float(np.mean(errs))
    rep.summary["boundary_error_frames"] = err
    rep.add(
        "Approach / act / retrieve boundaries of the hand segmentation",
        f"Mean distance of the two ground-truth boundaries to ours: **{err:.1f} frames** "
        f"({err / RATE * 1000:.0f} ms at {RATE:.0f} Hz), over {len(demos)} held-out demonstrations.",
    )
    return err


def section_hand_only(rep: Report, split: Split) -> float:
    demos, y = split.take(split.train)
    tdemos, ty = split.take(split.test)
    m = PrimitiveLearner().fit([d.hand for d in demos], y)
    acc = m.score([d.hand for d in tdemos], ty)
    rep.summary["hand_only"] = acc
    rep.add(
        "Baseline without object context (hand trajectories only, Ch. 4 style)",
        f"Exact recognition of the held-out simple actions: **{acc:.3f}** "
        f"(object context: {rep.summary.get('exact', float('nan')):.3f}); "
        f"{m.n_states_} states, {len(m.primitives_)} primitives. Subjects stand at different places, "
        "so the same action gives different hand trajectories (Sec. 4.3).",
    )
    return acc


def section_merge_variants(rep: Report, split: Split) -> None:
    lines = [
        "| pooling | merge | states | primitives | classes | exact | approximate |",
        "|---|---|---|---|---|---|---|",
    ]
    demos, y = split.take(split.test)
    for pooling, merge in (("type", "fusion"), ("none", "fusion"), ("none", "moment"), ("none", "mixture")):
        m = fit_object_model(split, merge=merge, pooling=pooling)
        ol = m.object_learner_
        lines.append(
            f"| {pooling} | {merge} | {ol.n_states_} | {len(ol.primitives_)} | {len(ol.action_classes_)} | "
            f"{m.score(demos, y):.3f} | {m.score(demos, y, 'approximate'):.3f} |"
        )
    lines += [
        "",
        '`pooling="type"` (default) pools each action\'s demonstrations into one chain of states '
        'trained on all of them; `pooling="none"` is the thesis\'s procedure, every demonstration '
        "merged into the model on its own with the merge rule shown (Eq. 5.3/5.4 fusion, moment "
        "matching, Ch. 4 mixtures).",
    ]
    rep.add("Pooling and merge variants", *lines)


def section_order(rep: Report, split: Split) -> None:
    demos, y = split.take(split.train)
    base = ObjectContextLearner(rate=RATE).fit(demos, y)
    ol = base.object_learner_
    fixed = {
        "alpha": ol.alpha_,
        "noise": list(ol.noise_),
        "segment_frames": int(ol.fit_state_.segment_frames),
        "velocity_threshold": base.velocity_threshold_,
    }
    ref = ObjectContextLearner(rate=RATE, **fixed).fit(demos, y).object_learner_
    rng = np.random.default_rng(1)
    same = []
    for _ in range(3):
        perm = rng.permutation(len(demos))
        m = ObjectContextLearner(rate=RATE, **fixed).fit([demos[i] for i in perm], y[perm]).object_learner_
        back = np.argsort(perm)
        same.append(
            all(m.paths_[back[k]] == ref.paths_[k] for k in range(len(demos)))
            and m.primitives_ == ref.primitives_
        )
    tdemos, ty = split.take(split.test)
    rows = []
    for pooling, incremental in (("type", "exact"), ("none", "exact"), ("none", "greedy")):
        ref_fit = ObjectContextLearner(rate=RATE, detection="online", pooling=pooling, **fixed).fit(demos, y)
        ro = ref_fit.object_learner_
        if incremental == "exact":
            rows.append(
                f"| `pooling={pooling!r}`: fit (all at once{', online detection' if pooling == 'none' else ''}) | "
                f"{ro.n_states_} | {len(ro.primitives_)} | {ref_fit.score(tdemos, ty):.3f} | reference |"
            )
        for chunks in (2, 5, 20):
            m = ObjectContextLearner(rate=RATE, incremental=incremental, pooling=pooling, **fixed)
            perm = rng.permutation(len(demos))
            t0 = time.perf_counter()
            for part in np.array_split(perm, chunks):
                m.partial_fit([demos[i] for i in part], y[part])
            dt = time.perf_counter() - t0
            mo = m.object_learner_
            ident = (
                mo.means_.shape == ro.means_.shape
                and np.array_equal(mo.means_, ro.means_)
                and np.array_equal(mo.covars_, ro.covars_)
                and mo.primitives_ == ro.primitives_
            )
            what = f"`pooling={pooling!r}`" + (f", `{incremental}`" if pooling == "none" else "")
            rows.append(
                f"| {what}: partial_fit, {chunks} shuffled chunks ({dt:.1f} s) | {mo.n_states_} | "
                f"{len(mo.primitives_)} | {m.score(tdemos, ty):.3f} | {'**bit-identical**' if ident else 'differs'} |"
            )
    rep.add(
        "Order independence and sequential learning (Sec. 5.6.3)",
        f"`fit` on 3 random permutations of the training set: identical primitives and paths: "
        f"**{all(same)}** (fit merges in a canonical order derived from the data).",
        "",
        "| model | states | primitives | exact accuracy | model vs one fit |",
        "|---|---|---|---|---|",
        f"| fit, batch detection (all at once) | {ref.n_states_} | {len(ref.primitives_)} | "
        f"{ObjectContextLearner(rate=RATE, **fixed).fit(demos, y).score(tdemos, ty):.3f} | |",
        *rows,
        "",
        "`partial_fit` never sees earlier frames. Pooled models (default) keep every sequence's "
        "segment statistics (frame count, mean and scatter of each covering segment) and rebuild "
        'from all of them; `pooling="none"` with `incremental="exact"` keeps each sequence\'s '
        "covering chain and merges all chains again in the canonical order; either way any "
        'chunking and order gives the model of one fit. `incremental="greedy"` is the thesis\'s '
        "procedure (merge only the new chains; no chains kept, but every sequence's path, label "
        "and score, so not constant memory): which repetitions came first "
        "still decides some merges. Alpha, noise, segment_frames and the velocity threshold are "
        "fixed here; left at None they are derived from the first chunk (with its granularity).",
    )


def section_sweeps(rep: Report, split: Split) -> None:
    demos, y = split.take(split.test)
    base = fit_object_model(split)
    a0 = base.object_learner_.alpha_
    t0 = fit_object_model(split, pooling="none").object_learner_.theta_
    lines = ["| alpha (x derived) | alpha (mm) | states | primitives | exact |", "|---|---|---|---|---|"]
    for f in (0.5, 1.0, 2.0, 4.0):
        m = fit_object_model(split, alpha=a0 * f)
        lines.append(
            f"| {f:g} | {a0 * f:.3g} | {m.object_learner_.n_states_} | "
            f"{len(m.object_learner_.primitives_)} | {m.score(demos, y):.3f} |"
        )
    lines += [
        "",
        "Theta, the KL threshold of the thesis's merging (a given theta also replaces the",
        "statistical sharing test of pooled models), around the thesis's rule of Sec. 5.6.5 on",
        'the per-demonstration model (`pooling="none"`):',
        "",
        "| theta (x derived) | theta (nats) | states | primitives | exact |",
        "|---|---|---|---|---|",
    ]
    for f in (0.25, 0.5, 1.0, 2.0, 4.0):
        m = fit_object_model(split, theta=t0 * f)
        lines.append(
            f"| {f:g} | {t0 * f:.3g} | {m.object_learner_.n_states_} | "
            f"{len(m.object_learner_.primitives_)} | {m.score(demos, y):.3f} |"
        )
    rep.add("Effect of alpha and theta (Sec. 5.6.5)", *lines)


def figures(rep: Report, model: ObjectContextLearner, split: Split, out: str) -> None:
    """Draws the study's figures into ``out``; without a working matplotlib the report says
    so in one line (``rep.notes``) and the study's numbers stand."""
    from .. import plots

    try:
        plots.pyplot()
    except plots.PlottingUnavailable as e:
        rep.notes.append(f"figures skipped: {e}")
        return
    ol = model.object_learner_
    colours = plots.primitive_colours(model)
    where = functools.partial(os.path.join, out)
    mm = ("object x (mm)", "object y (mm)", "object z (mm)")
    rep.figures.append(plots.states_figure(ol, where("object_states.png"), axis_labels=mm[:2]))
    rep.figures.append(
        plots.states_figure(
            ol,
            where("object_states_xz.png"),
            dims=(0, 2),
            title="States in the object space, x-z (moves are lifted)",
            axis_labels=(mm[0], mm[2]),
        )
    )
    test, y = split.take(split.test)
    one_each = [test[list(y).index(lab)] for lab in sorted(set(y))]
    rep.figures.append(
        plots.trajectories_figure(
            model,
            one_each,
            where("hand_trajectories.png"),
            title="One held-out demonstration of each action, hand coloured by primitive",
            axis_labels=("x (mm)", "y (mm)", "z (mm)"),
        )
    )
    cx = split.complex_
    d = split.demos[cx[0]] if len(cx) else split.demos[split.test[0]]
    ours = model.segment(d, "approximate")
    acts = model.recognise(d)
    rep.figures.append(
        plots.segmentation_figure(
            d.hand,
            ours,
            d.segments,
            where("segmentation.png"),
            title=f"Hand trajectory of a '{d.label}' sequence, coloured by primitive",
            actions=acts,
            colours=colours,
        )
    )
    rep.figures.append(plots.graph_figure(ol.graph_, where("primitive_graph.png"), colours=colours))
    cm = evaluate.confusion_matrix(y, model.predict(test), sorted(set(y)))
    rep.figures.append(
        plots.confusion_figure(
            cm, where("confusion_exact.png"), title="Table 5.2: held-out simple actions, exact method"
        )
    )


def _real(state: dict[str, Any], key: str) -> str:
    v = state.get("realistic", {}).get(key)
    return "" if v is None else f"{v:.3f}"


def run(out: str, quick: bool = False, progress: bool = True, random_state: int = 0) -> Report:
    """Runs the study; ``quick`` (the demo) skips the sweeps and variants."""
    os.makedirs(out, exist_ok=True)
    rep = Report()
    steps: list[tuple[str, Callable[[], Any]]] = []
    state: dict[str, Any] = {}

    def learn() -> None:
        state["split"] = make_split(random_state)
        state["model"] = fit_object_model(state["split"])

    def complex_models() -> None:
        sp = state["split"]
        table_complex(
            rep,
            state["model"],
            sp,
            "Table 5.7: complex sequences, approximate method, model learned from simple actions only",
            sp.complex_,
            "approximate",
        )
        rng = np.random.default_rng(random_state)
        cx = sp.complex_.copy()
        rng.shuffle(cx)
        k = int(round(0.7 * len(cx)))
        mixed = fit_object_model(sp, np.concatenate([sp.train, cx[:k]]))
        test = np.sort(np.concatenate([sp.test, cx[k:]]))
        demos, y = sp.take(test)
        for method, table in (("exact", "Table 5.5"), ("approximate", "Table 5.6")):
            pred = mixed.predict(demos, method)
            acc = evaluate.accuracy(y, pred)
            rep.summary[f"mixed_{method}"] = acc
            rep.add(
                f"{table}: model learned with simple and complex sequences, {method} method",
                f"Accuracy **{acc:.3f}** on {len(y)} held-out sequences (simple and complex).",
                "",
                _cm(y, pred, sorted(set(y))),
            )

    def realistic() -> None:
        # the same study on recordings with the variability of people (directions spread
        # +-20 degrees, lifting pushes, low lifts, ghost-marker spikes, 120 Hz): simulated too
        sp = make_split(random_state, variant="realistic", rate=120.0)
        demos, y = sp.take(sp.train)
        model = ObjectContextLearner(rate=120.0).fit(demos, y)
        td, ty = sp.take(sp.test)
        cd, cy = sp.take(sp.complex_)
        rs = {
            "exact": evaluate.accuracy(ty, model.predict(td)),
            "approximate": evaluate.accuracy(ty, model.predict(td, "approximate")),
            "complex_approximate": evaluate.accuracy(cy, model.predict(cd, "approximate")),
        }
        state["realistic"] = rs
        ol = model.object_learner_
        rep.add(
            "Realistic variant (simulated recordings with the variability of people)",
            "Directions spread +-20 degrees around the table axes, pushes that lift the box up to "
            "6 mm, lifts of 20-140 mm, ghost-marker spikes on 0.2 % of the frames, 120 Hz "
            '(`pm.datasets.tabletop(variant="realistic", rate=120.0)`), default parameters: '
            f"exact **{rs['exact']:.3f}**, approximate **{rs['approximate']:.3f}**, complex sequences "
            f"(approximate) **{rs['complex_approximate']:.3f}**; {ol.n_states_} states, "
            f"{len(ol.primitives_)} primitives, {len(ol.action_classes_)} action classes.",
        )

    steps.append(("learn the object-space model", learn))
    steps.append(
        (
            "Table 5.2 (exact)",
            lambda: table_recognition(
                rep, state["model"], state["split"], "exact", "exact", THESIS["exact"], "Table 5.2"
            ),
        )
    )
    steps.append(
        (
            "Table 5.3 (approximate)",
            lambda: table_recognition(
                rep,
                state["model"],
                state["split"],
                "approximate",
                "approximate",
                THESIS["approximate"],
                "Table 5.3",
            ),
        )
    )
    steps.append(("Tables 5.5-5.7 (complex sequences)", complex_models))
    steps.append(
        (
            "primitive paths and grammar",
            lambda: (
                section_paths(rep, state["model"], state["split"]),
                section_grammar(rep, state["model"]),
            ),
        )
    )
    steps.append(
        ("hand segmentation boundaries", lambda: section_boundaries(rep, state["model"], state["split"]))
    )
    steps.append(("hand-only baseline", lambda: section_hand_only(rep, state["split"])))
    steps.append(("realistic variant", realistic))
    if not quick:
        steps.append(
            (
                "Table 5.4 (online primitives)",
                lambda: table_recognition(
                    rep,
                    fit_object_model(state["split"], detection="online"),
                    state["split"],
                    "online",
                    "exact",
                    THESIS["online"],
                    "Table 5.4",
                ),
            )
        )
        steps.append(("merge variants", lambda: section_merge_variants(rep, state["split"])))
        steps.append(("order independence (5.6.3)", lambda: section_order(rep, state["split"])))
        steps.append(("alpha and theta sweeps (5.6.5)", lambda: section_sweeps(rep, state["split"])))
        steps.append(
            ("Table 4.1 (supervised baseline)", lambda: further.supervised_baseline(rep, state["split"]))
        )
        steps.append(
            ("Fig. 5.18 (sequential)", lambda: further.sequential_learning(rep, state["split"], out))
        )
        steps.append(("Fig. 5.21 (alpha)", lambda: further.alpha_sweep(rep)))
        steps.append(("Sec. 4.2.9 (LASA) and velocity features", lambda: further.gestures_and_features(rep)))
    steps.append(("figures", lambda: figures(rep, state["model"], state["split"], out)))
    it: Any = steps
    if progress:
        from tqdm.auto import tqdm

        it = tqdm(steps, desc="tabletop study", unit="step")
    for name, fn in it:
        if progress:
            it.set_postfix_str(name)
        fn()
    header = (
        "# Tabletop study (thesis Sec. 5.6) on the built-in simulator\n\n"
        f"{len(state['split'].train)} simple demonstrations for learning, {len(state['split'].test)} held out, "
        f"{len(state['split'].complex_)} complex sequences (Table 5.1 counts). "
        "Reproduce: `python -m primitives.experiments.thesis --out DIR`.\n\n"
        "Our numbers come from the seeded simulator, the thesis's from its Vicon recordings: "
        "they measure the same procedure on different data and are not comparable as scores.\n\n"
        "| measure | ours, clean (simulated) | ours, realistic (simulated) | thesis (recorded) |\n"
        "|---|---|---|---|\n"
        + "".join(
            f"| {k} | {rep.summary[k]:.3f} | {_real(state, k)} | {THESIS[t]:.3f} |\n"
            if t
            else f"| {k} | {rep.summary[k]:.3f} | {_real(state, k)} | |\n"
            for k, t in (
                ("exact", "exact"),
                ("exact_strict", "exact"),
                ("approximate", "approximate"),
                ("approximate_strict", "approximate"),
                ("online", "online"),
                ("complex_approximate", None),
                ("mixed_exact", None),
                ("mixed_approximate", None),
                ("hand_only", None),
                ("supervised_hmm", None),
            )
            if k in rep.summary
        )
    )
    rep.write(out, header)
    return rep


def main(argv: Optional[Sequence[str]] = None) -> int:
    p = argparse.ArgumentParser(prog="python -m primitives.experiments.thesis", description=__doc__)
    p.add_argument("--out", default="thesis-report", help="output folder (report.md and figures)")
    p.add_argument("--quick", action="store_true", help="skip the sweeps and variants")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    rep = run(args.out, quick=args.quick, random_state=args.seed)
    for k, v in rep.summary.items():
        print(f"{k:>24}: {v:.3f}")
    print(f"wrote {os.path.join(args.out, 'report.md')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
