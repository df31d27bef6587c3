"""Reading real motion capture: the three CMU recordings in data/cmu-bvh (BVH, 120 Hz).

Joint angles as stored, joint positions by forward kinematics, the root's horizontal speed
(standing, then walking or hopping, then standing), and a model over the hips' path.

    python examples/read_bvh.py [FOLDER]
"""

import pathlib
import sys

import numpy as np
import primitives as pm

folder = pathlib.Path(
    sys.argv[1] if len(sys.argv) > 1 else pathlib.Path(__file__).parents[1] / "data" / "cmu-bvh"
)
files = sorted(folder.glob("*.bvh"))

for f in files:
    m = pm.io.read_bvh(f)  # a BvhMotion: skeleton, (T, C) channels, frame time
    joints = m.positions(["Hips", "RightWrist"])  # (T, 2, 3) by forward kinematics, file units
    step = np.linalg.norm(np.diff(joints[:, 0, [0, 2]], axis=0), axis=1)  # y is up: x-z is the floor
    speed = np.convolve(step, np.ones(30) / 30, mode="same") * m.rate  # units per second, 1/4 s mean
    moving = speed > 0.3 * np.percentile(speed, 95)
    print(
        f"{f.name}: {len(m.channels)} frames at {m.rate:.0f} Hz, {len(m.joints)} joints, "
        f"{m.channels.shape[1]} channels ({m.angles().shape[1]} angles); "
        f"hips moving over the floor in frames {np.argmax(moving)}-{len(moving) - np.argmax(moving[::-1])}, "
        f"right wrist {np.ptp(joints[:, 1, 1]):.1f} units up and down"
    )

# pm.io.read gives the (T, 3) path of the named joint; fit on the hips of all three
X = [pm.io.read(f, markers=["Hips"]) for f in files]
model = pm.PrimitiveLearner().fit(X)
print(
    f"hips model: {model.n_states_} states, {len(model.primitives_)} primitives, {len(model.action_classes_)} classes"
)
segs = model.segment(X[2])
print(
    f"{files[2].name}: {len(segs)} primitive segments, the first {segs[0].name} over frames {segs[0].start}-{segs[0].stop}"
)
