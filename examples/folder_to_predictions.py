"""From a folder of recordings to predictions, in Python.

Writes a folder of CSV recordings (chess moves on a board, in mm: ``right-1_00.csv``, ...),
reads every file with ``pm.io.read``, takes the label from the file name, learns the
primitives from the first two repetitions of each move and recognises the third.

    python examples/folder_to_predictions.py [FOLDER]
"""

import os
import re
import sys
import tempfile

import numpy as np
import primitives as pm


def write_recordings(folder: str) -> None:
    X, y = pm.datasets.chess_moves()  # 3 repetitions of every move, (T, 2) arrays in mm
    seen: dict[str, int] = {}
    for x, label in zip(X, y):
        k = seen[label] = seen.get(label, -1) + 1
        path = os.path.join(folder, f"{label}_{k:02d}.csv")
        np.savetxt(path, x, delimiter=",", header="x_mm,y_mm", comments="", fmt="%.3f")


def main() -> None:
    folder = sys.argv[1] if len(sys.argv) > 1 else tempfile.mkdtemp(prefix="recordings-")
    os.makedirs(folder, exist_ok=True)
    write_recordings(folder)
    files = sorted(f for f in os.listdir(folder) if f.endswith(".csv"))
    X = [pm.io.read(os.path.join(folder, f), columns=["x_mm", "y_mm"]) for f in files]
    labels = np.array([re.sub(r"_\d+$", "", os.path.splitext(f)[0]) for f in files])
    repetition = np.array([int(f.rsplit("_", 1)[1][:2]) for f in files])
    train, test = repetition < 2, repetition == 2

    model = pm.PrimitiveLearner(grouping="equal").fit([x for x, t in zip(X, train) if t], labels[train])
    print(
        f"learnt from {train.sum()} files: {model.n_states_} states, {len(model.primitives_)} primitives "
        f"({len(model.shared_primitives_)} shared), {len(model.action_classes_)} action classes"
    )
    held_out = [x for x, t in zip(X, test) if t]
    predicted = model.predict(held_out)
    for f, p in list(zip(np.array(files)[test], predicted))[:5]:
        print(f"  {f:>22} -> {p}")
    print(f"accuracy on the {test.sum()} held-out files: {pm.evaluate.accuracy(labels[test], predicted):.3f}")
    model.save(os.path.join(folder, "chess.prim"))
    again = pm.load(os.path.join(folder, "chess.prim"))
    assert list(again.predict(held_out)) == list(predicted)
    print(f"model saved to {os.path.join(folder, 'chess.prim')} and loaded back: same predictions")


if __name__ == "__main__":
    main()
