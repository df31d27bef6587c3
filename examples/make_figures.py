"""The README's figures (docs/img/), drawn with the public API only: the tabletop study's
model (the one `primitives demo` learns) and the chess moves.

    python examples/make_figures.py [--out docs/img]
"""

import argparse
import os

import numpy as np
import primitives as pm
from primitives import plots


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "..", "docs", "img"))
    out = p.parse_args().out
    os.makedirs(out, exist_ok=True)
    where = lambda name: os.path.join(out, name)  # noqa: E731

    ds = pm.datasets.tabletop(random_state=0)
    simple = np.array([not i["complex"] for i in ds.info])
    train = simple & (np.arange(len(ds)) % 10 < 7)
    test = simple & ~train
    model = pm.ObjectContextLearner(rate=100.0).fit([d for d, t in zip(ds.X, train) if t], ds.y[train])
    colours = plots.primitive_colours(model)
    held, y = [d for d, t in zip(ds.X, test) if t], ds.y[test]
    one_each = [held[list(y).index(lab)] for lab in sorted(set(y))]
    written = [
        plots.trajectories_figure(
            model,
            one_each,
            where("tabletop_trajectories.png"),
            title="Hand trajectories coloured by primitive",
            axis_labels=("x (mm)", "y (mm)", "z (mm)"),
            dpi=80,
        ),
        plots.states_figure(
            model,
            where("tabletop_states_xz.png"),
            dims=(0, 2),
            title="Object-space states, x-z",
            axis_labels=("object x (mm)", "object z (mm)"),
            dpi=80,
        ),
        plots.graph_figure(model.object_learner_.graph_, where("tabletop_graph.png"), colours=colours),
    ]
    seq = next(d for d, s in zip(ds.X, simple) if not s)
    written.append(
        plots.segmentation_figure(
            seq.hand,
            model.segment(seq, "approximate"),
            seq.segments,
            where("tabletop_segmentation.png"),
            title=f"A '{seq.label}' sequence: primitives, actions and the ground truth",
            actions=model.recognise(seq),
            colours=colours,
            dpi=80,
        )
    )
    cm = pm.evaluate.confusion_matrix(y, model.predict(held))
    written.append(
        plots.confusion_figure(cm, where("tabletop_confusion.png"), title="Held-out simple actions", dpi=80)
    )

    X, labels = pm.datasets.chess_moves()
    chess = pm.PrimitiveLearner(grouping="equal").fit(X, labels)
    written.append(
        plots.graph_figure(
            chess.graph_, where("chess_graph.png"), colours=plots.primitive_colours(chess), dpi=80
        )
    )
    for f in written:
        print(f"{os.path.normpath(f)}: {os.path.getsize(f) // 1024} KB")


if __name__ == "__main__":
    main()
