"""Readers of C3D (files written by the reference ``c3d`` package), TRC (our writer and a file
as OpenSim documents it), CSV / TSV, NumPy and HDF5, and ``pm.io.read`` choosing by extension:
values, units, rates, occlusions as NaN, and bad files answered by InvalidInputError naming
the file."""

import warnings

import numpy as np
import primitives as pm
import pytest
from primitives import io as pio

c3d = pytest.importorskip("c3d", reason="the io extra (c3d) is part of the test extras")
h5py = pytest.importorskip("h5py", reason="the io extra (h5py) is part of the test extras")


def _tracks(t=40):
    s = np.linspace(0, 1, t)
    hand = np.c_[100 * s, 20 * np.sin(3 * s), 5 + 0 * s]
    box = np.c_[50 + 0 * s, 10 * s, 2 + s]
    return hand, box


def _write_c3d(path, tracks, labels, rate=120.0, hidden=()):
    w = c3d.Writer(point_rate=rate)
    frames = []
    for f in range(len(tracks[0])):
        p = np.zeros((len(tracks), 5), np.float32)
        for k, tr in enumerate(tracks):
            p[k, :3] = tr[f]
            p[k, 3] = -1.0 if (f, k) in hidden else 0.0
        frames.append((p, np.zeros((0, 0), np.float32)))
    w.add_frames(frames)
    w.set_point_labels(labels)
    with open(path, "wb") as fh, warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the writer's "no analog data": none asked for
        w.write(fh)


def test_c3d_written_by_the_reference_package(tmp_path):
    hand, box = _tracks()
    p = tmp_path / "session.c3d"
    _write_c3d(p, [hand, box], ["RHand", "Box"], rate=120.0, hidden={(5, 0)})
    md = pio.read_c3d(p)
    assert md.labels == ["RHand", "Box"] and md.rate == 120.0 and md.units == "mm"
    assert md.points.shape == (40, 2, 3)
    assert np.isnan(md.points[5, 0]).all(), "a negative residual is an occluded marker"
    ok = np.arange(40) != 5
    np.testing.assert_allclose(md.points[ok, 0], hand[ok], rtol=1e-6, atol=1e-4)
    np.testing.assert_allclose(md.positions(["box"], units="m"), box * 1e-3, rtol=1e-6, atol=1e-7)
    demo = pm.io.read(p, hand=["RHand"], obj=["Box"], label="push")
    assert isinstance(demo, pm.Demonstration) and demo.label == "push"
    assert demo.hand.shape == (40, 3) and demo.obj.shape == (40, 3)
    assert pm.io.read(p).shape == (40, 6)


def test_trc_round_trip_and_the_documented_layout(tmp_path):
    hand, box = _tracks(25)
    pts = np.stack([hand, box], axis=1)
    pts[3, 1] = np.nan
    p = tmp_path / "walk.trc"
    pio.write_trc(p, pio.MarkerData(pts, ["hand", "box"], 60.0, "mm"))
    md = pio.read_trc(p)
    assert md.labels == ["hand", "box"] and md.rate == 60.0 and md.units == "mm"
    np.testing.assert_array_equal(np.isnan(md.points), np.isnan(pts))
    np.testing.assert_allclose(md.points[~np.isnan(pts)], pts[~np.isnan(pts)])
    # the layout of OpenSim's documentation, written by hand: blank cells are occlusions
    doc = (
        "PathFileType\t4\t(X/Y/Z)\tsubject01.trc\n"
        "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n"
        "100\t100\t3\t2\tm\t100\t1\t3\n"
        "Frame#\tTime\tR.ASIS\t\t\tL.ASIS\t\t\n"
        "\t\tX1\tY1\tZ1\tX2\tY2\tZ2\n"
        "\n"
        "1\t0.00\t1.0\t2.0\t3.0\t4.0\t5.0\t6.0\n"
        "2\t0.01\t1.1\t2.1\t3.1\t\t\t\n"
        "3\t0.02\t1.2\t2.2\t3.2\t4.2\t5.2\t6.2\n"
    )
    q = tmp_path / "doc.trc"
    q.write_text(doc)
    md = pio.read_trc(q)
    assert md.labels == ["R.ASIS", "L.ASIS"] and md.units == "m" and md.rate == 100.0
    assert np.isnan(md.points[1, 1]).all() and md.points[2, 1, 2] == 6.2
    np.testing.assert_allclose(pm.io.read(q, markers=["R.ASIS"], units="mm")[:, 0], [1000, 1100, 1200])


def test_tables(tmp_path):
    csv = tmp_path / "imu.csv"
    csv.write_text("# exported\ntime,ax,ay\n0,1.5,2\n0.01,,3\n0.02,4,5e-1\n")
    data, names = pio.read_csv(csv)
    assert names == ["time", "ax", "ay"] and data.shape == (3, 3) and np.isnan(data[1, 1])
    np.testing.assert_array_equal(pm.io.read(csv, columns=["ax", "ay"])[[0, 2]], [[1.5, 2], [4, 0.5]])
    tsv = tmp_path / "imu.tsv"
    tsv.write_text("a\tb\n1\t2\n3\t4\n")
    np.testing.assert_array_equal(pm.io.read(tsv), [[1, 2], [3, 4]])
    semi = tmp_path / "semi.txt"
    semi.write_text("a;b\n1;2\n")
    np.testing.assert_array_equal(pm.io.read(semi, columns=[1]), [[2]])
    x = np.random.default_rng(0).normal(size=(30, 4))
    np.save(tmp_path / "x.npy", x)
    np.testing.assert_array_equal(pm.io.read(tmp_path / "x.npy"), x)
    np.savez(tmp_path / "xy.npz", x=x, y=x[:, :2])
    np.testing.assert_array_equal(pm.io.read(tmp_path / "xy.npz", key="y"), x[:, :2])
    with h5py.File(tmp_path / "r.h5", "w") as f:
        f.create_dataset("session/hand", data=x[:, :3])
    np.testing.assert_array_equal(pm.io.read(tmp_path / "r.h5"), x[:, :3])
    demo = pm.io.read(tmp_path / "x.npy", hand=[0, 1, 2], obj=[3])
    assert demo.hand.shape == (30, 3) and demo.obj.shape == (30, 1)


def test_a_fitted_model_from_files(tmp_path):
    rng = np.random.default_rng(1)
    paths, y = [], []
    for i in range(6):
        t = np.linspace(0, 1, 60)[:, None]
        direction = np.array([1.0, 0.0]) if i % 2 else np.array([0.0, 1.0])
        x = t * 10 * direction + 0.05 * rng.normal(size=(60, 2))
        p = tmp_path / f"d{i}.csv"
        p.write_text("x,y\n" + "\n".join(f"{a},{b}" for a, b in x))
        paths.append(p)
        y.append("right" if i % 2 else "up")
    X = [pm.io.read(p) for p in paths]
    m = pm.PrimitiveLearner().fit(X, y)
    assert list(m.predict(X)) == y


@pytest.mark.parametrize(
    "name, text, message",
    [
        ("bad.csv", "a,b\n1,x\n", "row 2, column 'b': 'x' is not a number"),
        ("short.csv", "a,b\n", "header line and at least one row"),
        ("wide.csv", "a,b\n1,2,3\n", "3 values for 2 columns"),
        ("inf.csv", "a\ninf\n", "infinite"),
        ("bad.trc", "hello\n1\n2\n3\n4\n", "not a TRC file"),
        (
            "count.trc",
            "PathFileType\t4\nDataRate\tNumMarkers\n100\t3\nFrame#\tTime\ta\t\t\n\n1\t0\t1\t2\t3\n",
            "1 marker names for NumMarkers 3",
        ),
        ("bad.c3d", "not a c3d file at all, just text" * 20, "not a readable C3D file"),
        ("bad.npy", "text", "not a"),
        ("bad.h5", "text", "not a readable HDF5 file"),
        ("x.xyz", "1", "unknown extension"),
    ],
)
def test_bad_files_name_the_file_and_the_problem(tmp_path, name, text, message):
    p = tmp_path / name
    p.write_text(text)
    with pytest.raises(pm.InvalidInputError) as e:
        pm.io.read(p)
    assert str(p) in str(e.value) and message in str(e.value), str(e.value)


def test_choices_that_do_not_exist(tmp_path):
    hand, box = _tracks()
    p = tmp_path / "s.c3d"
    _write_c3d(p, [hand, box], ["RHand", "Box"])
    with pytest.raises(pm.InvalidInputError, match="no marker 'Head'; markers: RHand, Box"):
        pm.io.read(p, markers=["Head"])
    with pytest.raises(pm.InvalidInputError, match="unknown length unit 'furlong'"):
        pm.io.read(p, units="furlong")
    with pytest.raises(pm.InvalidInputError, match="both hand= and obj="):
        pm.io.read(p, hand=["RHand"])
    np.savez(tmp_path / "two.npz", a=np.zeros((3, 1)), b=np.zeros((3, 1)))
    with pytest.raises(pm.InvalidInputError, match="say which with key="):
        pm.io.read(tmp_path / "two.npz")
    np.save(tmp_path / "obj.npy", np.array([{"a": 1}], dtype=object))
    with pytest.raises(pm.InvalidInputError, match="not a numeric NumPy file"):
        pm.io.read(tmp_path / "obj.npy")
    (tmp_path / "c.csv").write_text("a,b\n1,2\n")
    with pytest.raises(pm.InvalidInputError, match="no column 'z'; columns: a, b"):
        pm.io.read(tmp_path / "c.csv", columns=["z"])
    with pytest.raises(pm.InvalidInputError, match="markers= and units= are for marker files"):
        pm.io.read(tmp_path / "c.csv", markers=["a"])
    with pytest.raises(pm.InvalidInputError, match="no such file"):
        pm.io.read(tmp_path / "missing.trc")


def test_bvh_by_extension_gives_joint_positions():
    import pathlib

    f = sorted((pathlib.Path(__file__).resolve().parents[1] / "data" / "cmu-bvh").glob("*.bvh"))[0]
    m = pio.read_bvh(str(f))
    hips = pm.io.read(f, markers=["Hips"])
    np.testing.assert_array_equal(hips, m.positions(["Hips"])[:, 0])
    assert pm.io.read(f).shape == (len(m.channels), 3 * len(m.positions(None)[0]))
    hand = next(j.name for j in m.joints if "hand" in j.name.lower())
    demo = pm.io.read(f, hand=[hand], obj=["Hips"])
    assert demo.hand.shape == demo.obj.shape == (len(m.channels), 3)
    with pytest.raises(pm.InvalidInputError, match="BVH files state no length unit"):
        pm.io.read(f, units="m")


def test_a_missing_extra_is_named(tmp_path, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "c3d", None)
    monkeypatch.setitem(sys.modules, "h5py", None)
    with pytest.raises(ImportError, match=r"pip install 'primitives\[io\]'"):
        pio.read_c3d(tmp_path / "x.c3d")
    with pytest.raises(ImportError, match=r"pip install 'primitives\[io\]'"):
        pio.read_hdf5(tmp_path / "x.h5")


def test_a_table_without_a_header_keeps_its_first_frame(tmp_path):
    p = tmp_path / "plain.csv"
    p.write_text("1.0,2.0\n3.0,4.0\n5.0,6.0\n")
    data, names = pio.read_csv(p)
    np.testing.assert_array_equal(data, [[1, 2], [3, 4], [5, 6]])
    assert names == ["column 0", "column 1"]
    x = np.arange(12.0).reshape(6, 2) + 0.5
    np.savetxt(tmp_path / "saved.txt", x, header="x y")  # the header as a '# x y' comment
    np.testing.assert_array_equal(pm.io.read(tmp_path / "saved.txt"), x)
    (tmp_path / "pandas.csv").write_text("0,1\n7,8\n")  # pandas's names of unnamed columns
    np.testing.assert_array_equal(pm.io.read(tmp_path / "pandas.csv"), [[7, 8]])
    with pytest.raises(pm.InvalidInputError, match="columns= and key= are for tables"):
        pm.io.read(tmp_path / "missing.trc", columns=[0])
