"""Data readers: the time-series archive format, the aeon-shipped recordings, and the
realistic variant of the tabletop simulator."""

import numpy as np
import primitives as pm
import pytest
from primitives.datasets import read_ts

TS = """# a comment
@problemName Tiny
@univariate false
@dimensions 2
@equalLength false
@classLabel true a b
@data
1,2,3:4,5,6:a
7,?,9,10:11,12,13,14:b
"""


def test_read_ts_multivariate_unequal_lengths_and_missing(tmp_path):
    p = tmp_path / "t.ts"
    p.write_text(TS)
    X, y = read_ts(str(p))
    assert list(y) == ["a", "b"]
    np.testing.assert_array_equal(X[0], [[1, 4], [2, 5], [3, 6]])
    assert X[1].shape == (4, 2) and np.isnan(X[1][1, 0]) and X[1][3, 1] == 14


@pytest.mark.parametrize(
    "body, message",
    [("1,2,3:4,5:a\n", "unequal length"), ("1,x:a\n", "line 8"), ("", "no @data section or no series")],
)
def test_read_ts_errors_name_the_line(tmp_path, body, message):
    p = tmp_path / "t.ts"
    p.write_text(TS.split("@data")[0] + "@data\n" + body)
    with pytest.raises(pm.InvalidInputError, match=message):
        read_ts(str(p))


def test_archive_sets_have_their_published_shapes():
    pytest.importorskip("aeon")
    tr, te = pm.datasets.archive("BasicMotions"), pm.datasets.archive("BasicMotions", "test")
    assert len(tr) == len(te) == 40 and tr.X[0].shape == (100, 6)
    assert sorted(set(tr.y)) == ["Badminton", "Running", "Standing", "Walking"]
    pg = pm.datasets.archive("PickupGestureWiimoteZ")
    assert len(pg) == 50 and len(set(pg.y)) == 10 and pg.X[0].shape[1] == 1
    lengths = [len(x) for x in pg.X + pm.datasets.archive("PickupGestureWiimoteZ", "test").X]
    assert min(lengths) == 29 and max(lengths) == 361
    with pytest.raises(pm.InvalidInputError, match="no archive set"):
        pm.datasets.archive("NoSuchSet")
    with pytest.raises(pm.InvalidInputError, match="split"):
        pm.datasets.archive("BasicMotions", "validation")


def test_realistic_tabletop_spreads_directions_and_adds_spikes():
    clean = pm.datasets.tabletop(simple={"pr": 30}, complex={}, random_state=3)
    real = pm.datasets.tabletop(
        simple={"pr": 30}, complex={}, random_state=3, variant="realistic", rate=120.0
    )
    assert list(clean.y) == list(real.y) == ["pr"] * 30

    def heading(d):
        obj = d.obj[:, :2]
        move = obj[-1] - obj[0]
        return np.degrees(np.arctan2(move[1], move[0]))

    hc = np.array([heading(d) for d in clean.X])
    hr = np.array([heading(d) for d in real.X])
    assert np.abs(hc).max() < 3.0  # along the table axis
    assert 8.0 < np.abs(hr).max() <= 22.0  # spread up to +-20 degrees (+ noise)
    # ghost-marker spikes: frame-to-frame jumps far beyond any hand speed
    jumps = [np.linalg.norm(np.diff(d.hand, axis=0), axis=1).max() for d in real.X]
    assert max(jumps) > 35.0
    assert max(np.linalg.norm(np.diff(d.hand, axis=0), axis=1).max() for d in clean.X) < 25.0
    with pytest.raises(pm.InvalidInputError, match="variant"):
        pm.datasets.tabletop(variant="noisy")


def test_the_tabletop_defaults_are_the_table_5_1_counts():
    from collections import Counter

    data = pm.datasets.tabletop(complex={}, random_state=1)
    assert dict(Counter(data.y)) == pm.datasets.TABLE_5_1_SIMPLE
    # a copy: changing it changes no default
    pm.datasets.TABLE_5_1_SIMPLE["pr"] = 1
    try:
        assert Counter(pm.datasets.tabletop(complex={}, random_state=1).y)["pr"] == 61
    finally:
        pm.datasets.TABLE_5_1_SIMPLE["pr"] = 61
