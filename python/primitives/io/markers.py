"""Marker recordings: C3D (the motion-capture industry's binary format) and TRC (OpenSim's
tab-separated marker text).

Both give :class:`MarkerData`: marker trajectories ``(T, M, 3)`` in the file's length unit,
the marker names and the frame rate. Occluded markers (a negative residual in C3D, empty
cells in TRC) are NaN; the learners take them with ``nan_policy="interpolate"``, the stream
recognisers as missing observations.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from ..errors import InvalidInputError
from ._common import existing_file, optional

# metres per unit
_LENGTH = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254, "ft": 0.3048}


def length_factor(source: str, target: Optional[str], where: str) -> float:
    """The factor that takes lengths in ``source`` units to ``target`` units (1 without a
    target)."""
    if target is None:
        return 1.0
    src, dst = source.strip().lower(), target.strip().lower()
    for u in (src, dst):
        if u not in _LENGTH:
            raise InvalidInputError(f"{where}: unknown length unit {u!r} (known: {', '.join(_LENGTH)})")
    return _LENGTH[src] / _LENGTH[dst]


@dataclass
class MarkerData:
    """Marker trajectories: ``points`` ``(T, M, 3)`` (NaN where a marker was not seen),
    ``labels`` the M marker names, ``rate`` frames per second, ``units`` the length unit of
    ``points`` (``"mm"``, ``"m"``, ...)."""

    points: np.ndarray
    labels: list[str]
    rate: float
    units: str
    path: str = ""

    def index(self, name: str) -> int:
        """Position of marker ``name`` (exact, then case-insensitive)."""
        if name in self.labels:
            return self.labels.index(name)
        low = [v.lower() for v in self.labels]
        if name.lower() in low:
            return low.index(name.lower())
        raise InvalidInputError(
            f"{self.path or 'recording'}: no marker {name!r}; markers: {', '.join(self.labels)}"
        )

    def positions(self, markers: Optional[Sequence[str]] = None, units: Optional[str] = None) -> np.ndarray:
        """``(T, 3 k)`` positions of the named markers (all of them by default), side by side,
        converted to ``units`` if given."""
        idx = list(range(len(self.labels))) if markers is None else [self.index(m) for m in markers]
        f = length_factor(self.units, units, self.path or "recording")
        return self.points[:, idx, :].reshape(len(self.points), -1) * f


def read_c3d(path: str | os.PathLike[str]) -> MarkerData:
    """Reads the 3-D points of a C3D file (needs the ``c3d`` package: ``pip install
    'primitives[io]'``). Analog channels are not read."""
    c3d = optional("c3d", "C3D files")
    path = existing_file(path)
    import warnings

    try:
        with open(path, "rb") as f, warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "no analog data found": not an error for us
            reader = c3d.Reader(f)
            labels = [str(v).strip() for v in reader.point_labels]
            units_param = reader.get("POINT:UNITS")
            units = units_param.string_value.strip() if units_param is not None else "mm"
            rate = float(reader.point_rate)
            frames = []
            for _, pts, _ in reader.read_frames():
                p = np.asarray(pts[:, :3], dtype=float)
                p[np.asarray(pts[:, 3]) < 0] = np.nan  # negative residual: not seen
                frames.append(p)
    except InvalidInputError:
        raise
    except Exception as e:  # the reader raises assorted errors on damaged files
        raise InvalidInputError(f"{path}: not a readable C3D file ({type(e).__name__}: {e})") from None
    if not frames:
        raise InvalidInputError(f"{path}: no frames")
    points = np.stack(frames)
    labels = labels[: points.shape[1]] + [f"M{i + 1}" for i in range(len(labels), points.shape[1])]
    return MarkerData(points, labels, rate, units or "mm", path)


def read_trc(path: str | os.PathLike[str]) -> MarkerData:
    """Reads an OpenSim TRC marker file (``PathFileType 4``): five header lines (file type,
    the rate / frame-count / units table, marker names, X1 Y1 Z1 ... column names), then one
    tab-separated row per frame: frame number, time, then x y z per marker. Empty cells are
    NaN (an occluded marker)."""
    path = existing_file(path)
    with open(path, encoding="utf-8", errors="replace") as f:
        lines = f.read().splitlines()
    if len(lines) < 5 or not lines[0].startswith("PathFileType"):
        raise InvalidInputError(f"{path}: not a TRC file (the first line must start with PathFileType)")
    keys = lines[1].split("\t")
    vals = lines[2].split("\t")
    table = {k.strip(): v.strip() for k, v in zip(keys, vals)}
    try:
        rate = float(table.get("DataRate") or table["CameraRate"])
        n_markers = int(table["NumMarkers"])
    except (KeyError, ValueError):
        raise InvalidInputError(f"{path}, line 3: DataRate and NumMarkers must be numbers") from None
    if not (rate > 0 and np.isfinite(rate)) or n_markers < 1:
        raise InvalidInputError(
            f"{path}, line 3: DataRate {rate} and NumMarkers {n_markers} must be positive"
        )
    units = table.get("Units", "mm") or "mm"
    names = [v.strip() for v in lines[3].split("\t")[2:] if v.strip()]
    if len(names) != n_markers:
        raise InvalidInputError(f"{path}, line 4: {len(names)} marker names for NumMarkers {n_markers}")
    rows = []
    for i, line in enumerate(lines[5:], start=6):
        if not line.strip():
            continue
        cells = line.split("\t")[2 : 2 + 3 * n_markers]
        cells += [""] * (3 * n_markers - len(cells))
        try:
            rows.append([float(c) if c.strip() else np.nan for c in cells])
        except ValueError:
            raise InvalidInputError(f"{path}, line {i}: a value that is not a number") from None
    if not rows:
        raise InvalidInputError(f"{path}: no frames")
    points = np.asarray(rows, dtype=float).reshape(len(rows), n_markers, 3)
    if np.isinf(points).any():
        raise InvalidInputError(f"{path}: infinite coordinates")
    return MarkerData(points, names, rate, units, path)


def write_trc(path: str | os.PathLike[str], data: MarkerData) -> None:
    """Writes ``data`` as an OpenSim TRC file (NaN as empty cells), atomically."""
    path = os.fspath(path)
    t, m, _ = data.points.shape
    head = [
        f"PathFileType\t4\t(X/Y/Z)\t{os.path.basename(path)}",
        "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames",
        f"{data.rate:g}\t{data.rate:g}\t{t}\t{m}\t{data.units}\t{data.rate:g}\t1\t{t}",
        "Frame#\tTime\t" + "\t".join(f"{name}\t\t" for name in data.labels),
        "\t\t" + "\t".join(f"X{k + 1}\tY{k + 1}\tZ{k + 1}" for k in range(m)),
    ]
    body = []
    for f in range(t):
        vals = ["" if not np.isfinite(v) else repr(float(v)) for v in data.points[f].ravel()]
        body.append(f"{f + 1}\t{f / data.rate:.6f}\t" + "\t".join(vals))
    tmp = path + ".tmp"
    with open(tmp, "w", encoding="utf-8") as fh:
        fh.write("\n".join(head + body) + "\n")
    os.replace(tmp, path)
