"""Readers for motion recordings, each giving what the learners take: a ``(T, d)`` array, or
a :class:`primitives.Demonstration` (hand and object tracks) when the hand and the object
are named.

=================  ==================  ======================================================
format             reader              gives
=================  ==================  ======================================================
BVH                :func:`read_bvh`    channels (angles in degrees), joint positions by
                                       forward kinematics (file units), rate
C3D                :func:`read_c3d`    marker trajectories (file units, usually mm), rate
                                       (needs ``pip install 'primitives[io]'``)
TRC (OpenSim)      :func:`read_trc`    marker trajectories, units, rate
CSV / TSV          :func:`read_csv`    the table under a header line, column names
.npy / .npz        :func:`read_npy`    the array (never unpickled)
HDF5               :func:`read_hdf5`   one dataset (needs ``pip install 'primitives[io]'``)
=================  ==================  ======================================================

:func:`read` picks the reader by the file's extension. Occluded markers and empty cells are
NaN: fit with ``nan_policy="interpolate"`` (streams treat them as missing observations).
"""

from __future__ import annotations

import os
from typing import Optional, Sequence, Union

import numpy as np

from .._types import Demonstration
from ..errors import InvalidInputError
from .bvh import BvhJoint, BvhMotion, read_bvh
from .markers import MarkerData, read_c3d, read_trc, write_trc
from .tables import pick_columns, read_csv, read_hdf5, read_npy

__all__ = [
    "BvhJoint",
    "BvhMotion",
    "MarkerData",
    "read",
    "read_bvh",
    "read_c3d",
    "read_csv",
    "read_hdf5",
    "read_npy",
    "read_trc",
    "write_trc",
]

Names = Optional[Sequence[Union[str, int]]]
_TABLES = (".csv", ".tsv", ".tab", ".txt")


def read(
    path: str | os.PathLike[str],
    *,
    markers: Names = None,
    hand: Names = None,
    obj: Names = None,
    columns: Names = None,
    key: Optional[str] = None,
    units: Optional[str] = None,
    label: Optional[str] = None,
) -> Union[np.ndarray, Demonstration]:
    """Reads one recording by its extension (``.bvh``, ``.c3d``, ``.trc``, ``.csv`` /
    ``.tsv`` / ``.txt``, ``.npy`` / ``.npz``, ``.h5`` / ``.hdf5``).

    Without ``hand`` and ``obj``: a ``(T, d)`` array — the positions of ``markers`` (marker
    files; joint names for BVH; all by default, x y z side by side), or the ``columns`` of a
    table (``key`` names the array of an ``.npz`` or HDF5 file). With ``hand`` and ``obj``
    (marker or joint names, or table columns): a :class:`~primitives.Demonstration` whose
    ``hand`` is ``(T, 3)`` and ``obj`` ``(T, k)``, labelled ``label``. ``units`` converts
    marker lengths (``"m"``, ``"cm"``, ``"mm"``, ``"in"``, ``"ft"``; BVH files state no unit,
    so they are never converted)."""
    p = os.fspath(path)
    ext = os.path.splitext(p)[1].lower()
    if (hand is None) != (obj is None):
        raise InvalidInputError(f"{p}: give both hand= and obj= (a Demonstration), or neither")

    def demo(h: np.ndarray, o: np.ndarray) -> Demonstration:
        if h.shape[1] != 3:
            raise InvalidInputError(
                f"{p}: hand= must name one marker or three columns (x, y, z), got {h.shape[1]}"
            )
        return Demonstration(hand=h, obj=o, label=label)

    if ext in (".bvh", ".c3d", ".trc") and (columns is not None or key is not None):
        raise InvalidInputError(
            f"{p}: columns= and key= are for tables; name markers or joints with markers="
        )
    if ext == ".bvh":
        if units is not None:
            raise InvalidInputError(f"{p}: BVH files state no length unit; convert the array yourself")
        m = read_bvh(p)
        if hand is not None:
            return demo(
                m.positions([str(v) for v in hand]).reshape(len(m.channels), -1),
                m.positions([str(v) for v in obj or []]).reshape(len(m.channels), -1),
            )
        return m.positions(None if markers is None else [str(v) for v in markers]).reshape(
            len(m.channels), -1
        )
    if ext in (".c3d", ".trc"):
        md = read_c3d(p) if ext == ".c3d" else read_trc(p)
        if hand is not None:
            return demo(
                md.positions([str(v) for v in hand], units), md.positions([str(v) for v in obj or []], units)
            )
        return md.positions(None if markers is None else [str(v) for v in markers], units)
    if markers is not None or units is not None:
        raise InvalidInputError(
            f"{p}: markers= and units= are for marker files (.c3d, .trc, .bvh); use columns="
        )
    if ext in _TABLES:
        table, names = read_csv(p)
    elif ext in (".npy", ".npz"):
        table, names = read_npy(p, key), []
    elif ext in (".h5", ".hdf5"):
        table, names = read_hdf5(p, key), []
    else:
        raise InvalidInputError(
            f"{p}: unknown extension {ext!r} (known: .bvh .c3d .trc .csv .tsv .tab .txt .npy .npz .h5 .hdf5)"
        )
    if hand is not None:
        return demo(pick_columns(table, names, hand, p)[0], pick_columns(table, names, obj, p)[0])
    return pick_columns(table, names, columns, p)[0]
