"""The command line as a user runs it: exit codes, output, and no tracebacks."""

import os
import subprocess
import sys

import pytest


def run_cli(args, cwd, block_matplotlib=False):
    """Runs ``primitives ...`` in a fresh interpreter; with ``block_matplotlib`` the import of
    matplotlib fails there, as in an environment where it is missing or broken."""
    prelude = "import sys\n"
    if block_matplotlib:
        prelude += "sys.modules['matplotlib'] = None\n"  # import matplotlib -> ImportError
    code = prelude + "from primitives.cli import main\nsys.exit(main(sys.argv[1:]))\n"
    return subprocess.run(
        [sys.executable, "-c", code, *args], cwd=cwd, capture_output=True, text=True, timeout=600
    )


def test_demo_two_curves_prints_the_study(tmp_path):
    r = run_cli(["demo", "--study", "two_curves"], tmp_path)
    assert r.returncode == 0, r.stderr
    assert "Two mouse curves" in r.stdout
    assert "primitive paths:" in r.stdout
    assert "Traceback" not in r.stderr


@pytest.mark.parametrize("block", [False, True], ids=["with-matplotlib", "without-matplotlib"])
def test_demo_writes_the_report_and_degrades_without_matplotlib(tmp_path, block):
    out = tmp_path / "out"
    r = run_cli(["demo", "--out", str(out)], tmp_path, block_matplotlib=block)
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr
    assert "Tabletop object actions" in r.stdout
    report = (out / "report.md").read_text()
    assert "| exact |" in report
    pngs = sorted(p for p in os.listdir(out) if p.endswith(".png"))
    if block:
        assert pngs == []
        notes = [line for line in r.stdout.splitlines() if line.startswith("figures skipped:")]
        assert len(notes) == 1 and "matplotlib" in notes[0]
        assert "figures skipped:" in report
    else:
        assert pngs == [
            "confusion_exact.png",
            "hand_trajectories.png",
            "object_states.png",
            "object_states_xz.png",
            "primitive_graph.png",
            "segmentation.png",
        ]
        for p in pngs:
            assert (out / p).stat().st_size > 1000
            assert f"]({p})" in report
        from PIL import Image

        with Image.open(out / "primitive_graph.png") as im:  # at most 4,000 pixels
            assert max(im.size) <= 4000


def test_unwritable_output_folder_is_one_line(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    r = run_cli(["demo", "--out", str(blocker / "sub")], tmp_path)
    assert r.returncode == 1
    assert "Traceback" not in r.stderr
    assert r.stderr.startswith("primitives: error:") and r.stderr.count("\n") == 1
