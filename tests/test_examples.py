"""The scripts in examples/ run as a user runs them, quickly, and say what they should."""

import os
import pathlib
import shutil
import subprocess
import sys

import pytest

EXAMPLES = pathlib.Path(__file__).resolve().parents[1] / "examples"


def run(args, tmp_path, timeout=120):
    env = dict(os.environ, PYTHON=sys.executable, MPLBACKEND="Agg")
    env["PATH"] = os.path.dirname(sys.executable) + os.pathsep + env.get("PATH", "")  # its `primitives`
    r = subprocess.run(args, cwd=tmp_path, capture_output=True, text=True, timeout=timeout, env=env)
    assert r.returncode == 0, r.stderr
    return r.stdout


def test_folder_to_predictions(tmp_path):
    out = run([sys.executable, str(EXAMPLES / "folder_to_predictions.py"), str(tmp_path / "rec")], tmp_path)
    assert "accuracy on the 32 held-out files: 1.000" in out
    assert "loaded back: same predictions" in out
    assert len(list((tmp_path / "rec").glob("*.csv"))) == 96


@pytest.mark.skipif(shutil.which("bash") is None, reason="needs bash")
def test_cli_workflow(tmp_path):
    out = run(["bash", str(EXAMPLES / "cli_workflow.sh"), str(tmp_path / "w")], tmp_path)
    assert "72 recordings" in out and "24 action classes" in out
    predicted = [line.split(",") for line in out.splitlines() if "_02.csv," in line]  # predict --format csv
    assert len(predicted) == 8 and all(os.path.basename(f).startswith(lab + "_") for f, lab in predicted)
    actions = [line.split("\t")[1] for line in out.splitlines() if line.startswith("action\t")]
    assert actions == ["right-1", "up-2"]
    assert "(5 figures)" in out
    for png in ("states.png", "primitive_graph.png", "trajectories.png", "segmentation.png", "confusion.png"):
        assert (tmp_path / "w" / "report" / png).stat().st_size > 1000


def test_streaming(tmp_path):
    out = run([sys.executable, str(EXAMPLES / "streaming.py")], tmp_path)
    assert "recognised: up-2 down-1 diag-dr-2" in out
    assert "same events as pushing the whole stream at once: True" in out


def test_object_context(tmp_path):
    out = run([sys.executable, str(EXAMPLES / "object_context.py")], tmp_path)
    assert "8 action classes" in out and "held-out simple actions: accuracy 1.000" in out
    assert "complex sequences: 1.000 correct" in out
    lines = [line.split() for line in out.splitlines() if line.startswith("   ") and "-" in line]
    assert lines[0][0] == "approach" and lines[-1][0] == "retrieve"


def test_read_bvh(tmp_path):
    out = run([sys.executable, str(EXAMPLES / "read_bvh.py")], tmp_path)
    for name, frames in (("131_01", 994), ("131_02", 1247), ("131_03", 1102)):
        assert f"{name}.bvh: {frames} frames at 120 Hz, 31 joints, 96 channels (93 angles)" in out
    assert "hips model:" in out and "131_03.bvh:" in out


def test_make_figures(tmp_path):
    from PIL import Image

    out = run([sys.executable, str(EXAMPLES / "make_figures.py"), "--out", str(tmp_path / "img")], tmp_path)
    names = sorted(p.name for p in (tmp_path / "img").glob("*.png"))
    assert names == sorted(
        f"{n}.png"
        for n in (
            "chess_graph",
            "tabletop_confusion",
            "tabletop_graph",
            "tabletop_segmentation",
            "tabletop_states_xz",
            "tabletop_trajectories",
        )
    )
    for n in names:
        with Image.open(tmp_path / "img" / n) as im:
            assert max(im.size) <= 4000 and n in out
