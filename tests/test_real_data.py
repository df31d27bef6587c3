"""Default parameters on real recordings (the UCR/UEA archive files shipped with aeon), with
the floors the studies in benches/real_data.py measure."""

import primitives as pm
import pytest

pytest.importorskip("aeon")


@pytest.mark.parametrize(
    "name, floor", [("BasicMotions", 0.95), ("PickupGestureWiimoteZ", 0.70), ("GunPoint", 0.93)]
)
def test_archive_recognition_floors(name, floor):
    tr, te = pm.datasets.archive(name), pm.datasets.archive(name, "test")
    m = pm.PrimitiveLearner().fit(tr.X, tr.y)
    acc = m.score(te.X, te.y)
    print(f"{name}: {acc:.3f}")
    assert acc >= floor
    assert len(m.action_classes_) <= 2 * len(set(tr.y))
