"""BVH reader: real CMU recordings, forward kinematics against a hand-computed skeleton,
and damaged files answered by InvalidInputError naming the file."""

import pathlib

import numpy as np
import primitives as pm
import pytest
from primitives.io import read_bvh

DATA = pathlib.Path(__file__).resolve().parents[1] / "data" / "cmu-bvh"

SMALL = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT Knee
  {
    OFFSET 0 -2 0
    CHANNELS 3 Zrotation Yrotation Xrotation
    End Site
    {
      OFFSET 0 -3 0
    }
  }
}
MOTION
Frames: 3
Frame Time: 0.01
0 10 0  0 0 0   0 0 0
1 10 0  90 0 0  0 0 0
0 10 5  0 0 0   0 0 90
"""


def write(tmp_path, text, name="x.bvh"):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def test_small_skeleton_forward_kinematics(tmp_path):
    m = read_bvh(write(tmp_path, SMALL))
    assert m.joint_names == ["Hips", "Knee"]
    assert m.channels.shape == (3, 9) and m.rate == pytest.approx(100.0)
    pos = m.positions()
    assert pos.shape == (3, 2, 3)
    # frame 0: no rotation, the knee hangs 2 below the hips
    np.testing.assert_allclose(pos[0], [[0, 10, 0], [0, 8, 0]], atol=1e-12)
    # frame 1: hips turned 90 degrees about z: the offset (0, -2, 0) becomes (2, 0, 0)
    np.testing.assert_allclose(pos[1], [[1, 10, 0], [3, 10, 0]], atol=1e-12)
    # frame 2: root moved in z, knee rotation does not move the knee itself
    np.testing.assert_allclose(pos[2], [[0, 10, 5], [0, 8, 5]], atol=1e-12)
    assert m.angles(["Knee"]).shape == (3, 3)


def test_cmu_recordings_read_with_rigid_bones():
    for f in sorted(DATA.glob("*.bvh")):
        m = read_bvh(str(f))
        assert len(m.joints) == 31 and m.channels.shape[1] == 96
        assert m.rate == pytest.approx(120.0, rel=1e-4)
        pos = m.positions()
        assert np.isfinite(pos).all()
        # forward kinematics keeps every bone's length fixed over time
        for j, jt in enumerate(m.joints):
            if jt.parent >= 0:
                length = np.linalg.norm(pos[:, j] - pos[:, jt.parent], axis=1)
                np.testing.assert_allclose(length, np.linalg.norm(jt.offset), rtol=1e-9, atol=1e-9)
        # the root position is the first three channels
        np.testing.assert_allclose(pos[:, 0], m.channels[:, :3])
    frames = {f.name: read_bvh(str(f)).channels.shape[0] for f in DATA.glob("*.bvh")}
    assert frames == {"131_01.bvh": 994, "131_02.bvh": 1247, "131_03.bvh": 1102}


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda s: s.replace("HIERARCHY", "HIERARCH"), "not a BVH file"),
        (lambda s: s.replace("CHANNELS 3", "CHANNELS 4"), "CHANNELS says 4"),
        (lambda s: s.replace("Frames: 3", "Frames: 5"), "says 5 frames"),
        (lambda s: s.replace("0 10 5", "0 10 x"), "not a number"),
        (lambda s: s.replace("0 10 5  0 0 0   0 0 90", "0 10 5  0 0 0   0 0"), "8 values"),
        (lambda s: s.replace("Xrotation\n  JOINT", "Wrotation\n  JOINT"), "unknown channel"),
        (lambda s: s.split("MOTION")[0], "no MOTION"),
        (lambda s: s.replace("Frame Time: 0.01", "Frame Time: 0"), "positive 'Frame Time:'"),
        (lambda s: s.replace("0 10 5", "0 10 nan"), "non-finite"),
    ],
)
def test_damaged_files_name_the_problem(tmp_path, edit, message):
    path = write(tmp_path, edit(SMALL))
    with pytest.raises(pm.InvalidInputError, match=message) as e:
        read_bvh(path)
    assert path in str(e.value)


def test_missing_file_and_unknown_joint(tmp_path):
    with pytest.raises(pm.InvalidInputError, match="no such file"):
        read_bvh(str(tmp_path / "nope.bvh"))
    m = read_bvh(write(tmp_path, SMALL))
    with pytest.raises(pm.InvalidInputError, match="no joint named 'Head'"):
        m.positions(["Head"])
