"""fit / predict / segment / stream / inspect on recordings in files, as a user runs them:
results on standard output, one-line errors and exit codes a script can rely on."""

import csv
import io
import json
import subprocess
import sys

import numpy as np
import pytest


def cli(args, cwd, stdin=None):
    code = "import sys\nfrom primitives.cli import main\nsys.exit(main(sys.argv[1:]))\n"
    return subprocess.run(
        [sys.executable, "-c", code, *args], cwd=cwd, capture_output=True, text=True, input=stdin, timeout=600
    )


def _line(direction, n, rng):
    t = np.linspace(0, 1, n)[:, None]
    return t * 10 * np.asarray(direction, float) + 0.05 * rng.normal(size=(n, 2))


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    root = tmp_path_factory.mktemp("recordings")
    rng = np.random.default_rng(0)
    for i in range(4):
        for name, direction in (("right", (1, 0)), ("up", (0, 1))):
            x = _line(direction, 50 + 3 * i, rng)
            np.savetxt(root / f"{name}_{i:02d}.csv", x, delimiter=",", header="x,y", comments="")
    return root


@pytest.fixture(scope="module")
def model(folder, tmp_path_factory):
    out = tmp_path_factory.mktemp("model") / "m.prim"
    r = cli(["fit", str(folder), "-o", str(out), "--labels", "stem"], folder)
    assert r.returncode == 0, r.stderr
    assert "8 recordings" in r.stdout and "(right, up)" in r.stdout
    return out


def test_predict_in_three_formats(folder, model):
    files = sorted(str(p) for p in folder.glob("*.csv"))
    r = cli(["predict", str(model), *files, "--format", "csv"], folder)
    assert r.returncode == 0, r.stderr
    rows = list(csv.DictReader(io.StringIO(r.stdout)))
    assert [row["label"] for row in rows] == [("right" if "right" in f else "up") for f in files]
    r = cli(["predict", str(model), str(folder), "--format", "json"], folder)
    assert [d["label"] for d in json.loads(r.stdout)] == [row["label"] for row in rows]
    r = cli(["predict", str(model), files[0]], folder)
    assert r.stdout.splitlines()[0].split() == ["file", "label"] and r.stdout.split()[-1] == "right"


def test_segment_and_inspect(folder, model):
    f = str(sorted(folder.glob("up_*.csv"))[0])
    r = cli(["segment", str(model), f, "--format", "json"], folder)
    assert r.returncode == 0, r.stderr
    segs = json.loads(r.stdout)
    assert segs[0]["start"] == 0 and segs[-1]["stop"] == 50
    assert all(a["stop"] == b["start"] for a, b in zip(segs, segs[1:]))
    r = cli(["inspect", str(model)], folder)
    assert r.returncode == 0, r.stderr
    assert "PrimitiveLearner" in r.stdout and "action classes: 2" in r.stdout and "grammar:" in r.stdout


def test_stream_from_a_file_and_from_standard_input(folder, model):
    rng = np.random.default_rng(5)
    x = np.vstack([_line((1, 0), 52, rng), _line((0, 1), 52, rng) + [10, 0]])
    f = folder.parent / "session.csv"
    np.savetxt(f, x, delimiter=",", header="x,y", comments="")
    r = cli(["stream", str(model), str(f), "--chunk", "7"], folder)
    assert r.returncode == 0, r.stderr
    events = [line.split("\t") for line in r.stdout.splitlines()]
    assert events and all(e[0] in ("primitive", "action") for e in events)
    text = "x y\n" + "\n".join(f"{a} {b}" for a, b in x) + "\n"
    r2 = cli(["stream", str(model), "-"], folder, stdin=text)
    assert r2.returncode == 0, r2.stderr
    assert r2.stdout == r.stdout, "events do not depend on how the frames arrive"


def test_errors_are_one_line_with_exit_code_1(folder, model, tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("x,y\n1,oops\n")
    for args in (
        ["predict", str(model), str(tmp_path / "missing.csv")],
        ["predict", str(model), str(bad)],
        ["inspect", str(bad)],
        ["fit", str(folder), "-o", str(tmp_path / "m.prim"), "--labels-file", str(bad)],
    ):
        r = cli(args, tmp_path)
        assert r.returncode == 1, (args, r.stdout, r.stderr)
        assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
        assert r.stderr.startswith("primitives: error: ")
    r = cli(["stream", str(model), "-"], tmp_path, stdin="1 2\n1 2 3\n")
    assert r.returncode == 1 and "Traceback" not in r.stderr
    r = cli(["predict"], tmp_path)
    assert r.returncode == 2


def test_labels_from_a_file_and_hand_object_recordings(tmp_path):
    import primitives as pm

    data = pm.datasets.tabletop(random_state=0)
    demos = [d for d in data.X if d.label in ("pr", "pf")][:16]
    rows = []
    for i, d in enumerate(demos):
        p = tmp_path / f"rec{i}.npy"
        np.save(p, np.c_[d.hand, d.obj])
        rows.append(f"rec{i}.npy,{d.label}")
    (tmp_path / "labels.csv").write_text("file,label\n" + "\n".join(rows) + "\n")
    out = tmp_path / "ocl.prim"
    r = cli(
        [
            "fit",
            str(tmp_path),
            "-o",
            str(out),
            "--labels-file",
            str(tmp_path / "labels.csv"),
            "--hand",
            "0,1,2",
            "--obj",
            "3,4,5",
            "--rate",
            "100",
        ],
        tmp_path,
    )
    assert r.returncode == 0, r.stderr
    r = cli(
        [
            "predict",
            str(out),
            str(tmp_path / "rec0.npy"),
            str(tmp_path / "rec1.npy"),
            "--hand",
            "0,1,2",
            "--obj",
            "3,4,5",
            "--format",
            "json",
        ],
        tmp_path,
    )
    assert r.returncode == 0, r.stderr
    assert [d["label"] for d in json.loads(r.stdout)] == [demos[0].label, demos[1].label]
    r = cli(["inspect", str(out)], tmp_path)
    assert "ObjectContextLearner" in r.stdout


def test_report_with_predictions_confusion_matrix_and_figures(folder, model, tmp_path):
    out = tmp_path / "rep"
    r = cli(["report", str(model), str(folder), "--labels", "stem", "--out", str(out)], folder)
    assert r.returncode == 0, r.stderr
    text = (out / "report.md").read_text()
    assert "Accuracy 1.000 over 8 recordings." in text and "| true \\ predicted |" in text
    for png in ("states.png", "primitive_graph.png", "trajectories.png", "segmentation.png", "confusion.png"):
        assert (out / png).stat().st_size > 1000 and f"({png})" in text
    r = cli(["report", str(model), "--out", str(tmp_path / "bare")], folder)
    assert r.returncode == 0 and "action classes: 2" in (tmp_path / "bare" / "report.md").read_text()


def on_a_terminal(args, cwd):
    """Runs the command line with standard error on a pseudo-terminal: (stdout, what the
    terminal showed)."""
    import fcntl
    import os
    import pty
    import struct
    import termios

    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))  # 24 x 100 characters
    code = "import sys\nfrom primitives.cli import main\nsys.exit(main(sys.argv[1:]))\n"
    with subprocess.Popen(
        [sys.executable, "-c", code, *args], cwd=cwd, stdout=subprocess.PIPE, stderr=slave, text=True
    ) as proc:
        os.close(slave)
        shown = b""
        while True:
            try:
                chunk = os.read(master, 4096)
            except OSError:  # the terminal closed with the process
                break
            if not chunk:
                break
            shown += chunk
        out = proc.stdout.read()
        assert proc.wait(timeout=600) == 0, shown
    os.close(master)
    return out, shown.decode(errors="replace")


def test_progress_bars_on_a_terminal_only(folder, model, tmp_path):
    import shutil

    many = tmp_path / "many"
    many.mkdir()
    for k in range(5):  # 40 recordings: more than one chunk of predictions
        for f in folder.glob("*.csv"):
            shutil.copy(f, many / f"{f.stem}_{k}.csv")
    args = ["predict", str(model), str(many), "--format", "csv"]
    piped = cli(args, tmp_path)
    assert piped.returncode == 0 and piped.stderr == ""  # no bar into a pipe
    out, shown = on_a_terminal(args, tmp_path)
    assert "reading:" in shown and "0/40" in shown and "predicting:" in shown and "0/2" in shown
    assert out == piped.stdout  # the same labels, predicted in chunks under the bar
    out, shown = on_a_terminal([*args, "--quiet"], tmp_path)
    assert shown == "" and out == piped.stdout
    out, shown = on_a_terminal(
        ["fit", str(many), "-o", str(tmp_path / "m.prim"), "--labels", "stem"], tmp_path
    )
    assert "fitting 40 recordings" in shown and "40 recordings" in out


def test_the_round_trip_on_real_bvh_and_on_c3d_files(tmp_path):
    import pathlib
    import warnings

    c3d = pytest.importorskip("c3d", reason="the io extra (c3d) is part of the test extras")
    bvh = pathlib.Path(__file__).resolve().parents[1] / "data" / "cmu-bvh"
    model = tmp_path / "walk.prim"
    r = cli(["fit", str(bvh), "-o", str(model), "--markers", "Hips"], tmp_path)
    assert r.returncode == 0, r.stderr
    first = str(sorted(bvh.glob("*.bvh"))[0])
    for args in (
        ["predict", str(model), str(bvh), "--markers", "Hips"],
        ["segment", str(model), first, "--markers", "Hips"],
        ["inspect", str(model)],
        ["report", str(model), str(bvh), "--markers", "Hips", "--out", str(tmp_path / "rep")],
        ["stream", str(model), first, "--markers", "Hips"],
    ):
        r = cli(args, tmp_path)
        assert r.returncode == 0 and r.stdout.strip(), (args, r.stderr)
    # C3D files written by the reference package: hand-object demonstrations by marker name
    data = pm_tabletop()
    folder = tmp_path / "c3d"
    folder.mkdir()
    for i, d in enumerate(data):
        w = c3d.Writer(point_rate=100.0)
        frames = []
        for f in range(len(d.hand)):
            p = np.zeros((2, 5), np.float32)
            p[0, :3], p[1, :3] = d.hand[f], d.obj[f, :3]
            frames.append((p, np.zeros((0, 0), np.float32)))
        w.add_frames(frames)
        w.set_point_labels(["RHand", "Box"])
        with open(folder / f"{d.label}_{i:02d}.c3d", "wb") as fh, warnings.catch_warnings():
            warnings.simplefilter("ignore")
            w.write(fh)
    model = tmp_path / "push.prim"
    r = cli(
        [
            "fit",
            str(folder),
            "-o",
            str(model),
            "--labels",
            "stem",
            "--hand",
            "RHand",
            "--obj",
            "Box",
            "--rate",
            "100",
        ],
        tmp_path,
    )
    assert r.returncode == 0, r.stderr
    r = cli(
        ["predict", str(model), str(folder), "--hand", "RHand", "--obj", "Box", "--format", "json"], tmp_path
    )
    assert r.returncode == 0, r.stderr
    got = [d["label"] for d in json.loads(r.stdout)]
    assert (
        np.mean(
            [
                g == pathlib.Path(f).name.split("_")[0]
                for g, f in zip(got, sorted(str(p) for p in folder.glob("*.c3d")))
            ]
        )
        >= 0.9
    )
    r = cli(["predict", str(model), str(folder), "--hand", "Wrist", "--obj", "Box"], tmp_path)
    assert r.returncode == 1 and "no marker 'Wrist'" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def pm_tabletop():
    import primitives as pm

    data = pm.datasets.tabletop(simple={"pr": 5, "pf": 5}, complex={}, random_state=4)
    return list(data.X)
