"""Tables of numbers: CSV / TSV with a header, NumPy ``.npy`` / ``.npz`` and HDF5.

Each gives a ``(T, d)`` float array and the names of its columns where the file has them.
Empty cells and ``nan`` are NaN (missing frames, see ``nan_policy``); anything else that is
not a number is an error naming the line.
"""

from __future__ import annotations

import csv
import os
from typing import Optional, Sequence, Union

import numpy as np

from ..errors import InvalidInputError
from ._common import existing_file, optional

Columns = Optional[Sequence[Union[str, int]]]


def pick_columns(
    data: np.ndarray, names: list[str], columns: Columns, where: str
) -> tuple[np.ndarray, list[str]]:
    """The chosen columns (by name or position) of a 2-D table."""
    if columns is None:
        return data, names
    idx = []
    for c in columns:
        if isinstance(c, (int, np.integer)) and not isinstance(c, bool):
            if not -data.shape[1] <= int(c) < data.shape[1]:
                raise InvalidInputError(f"{where}: column {c} out of range (the table has {data.shape[1]})")
            idx.append(int(c) % data.shape[1])
        elif isinstance(c, str) and c in names:
            idx.append(names.index(c))
        else:
            raise InvalidInputError(
                f"{where}: no column {c!r}; columns: {', '.join(names) or '(none named)'}"
            )
    return data[:, idx], [names[i] for i in idx] if names else []


def _as_table(a: np.ndarray, where: str) -> np.ndarray:
    a = np.asarray(a)
    if a.dtype.kind not in "fiu" or a.dtype == bool:
        raise InvalidInputError(f"{where}: expected numbers, got dtype {a.dtype}")
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2 or a.shape[0] == 0:
        raise InvalidInputError(f"{where}: expected a (T, d) table, got shape {a.shape}")
    a = a.astype(float)
    if np.isinf(a).any():
        raise InvalidInputError(f"{where}: infinite values")
    return a


def _is_number(v: str) -> bool:
    try:
        float(v)
    except ValueError:
        return False
    return True


def read_csv(
    path: str | os.PathLike[str], columns: Columns = None, *, delimiter: Optional[str] = None
) -> tuple[np.ndarray, list[str]]:
    """Reads a delimited text table whose first line names the columns (or, when it is a row
    of numbers other than pandas's ``0, 1, ...``, is the first frame; the columns are then
    named ``column 0``, ...): ``(data (T, d), names)``. The delimiter is a tab for ``.tsv`` / ``.tab`` files and otherwise sniffed
    (comma, semicolon, tab or space) unless given. ``columns`` picks columns by name or
    position."""
    path = existing_file(path)
    with open(path, encoding="utf-8-sig", errors="replace", newline="") as f:
        text = f.read()
    lines = [v for v in text.splitlines() if v.strip() and not v.lstrip().startswith("#")]
    if not lines:
        raise InvalidInputError(f"{path}: expected a header line and at least one row")
    if delimiter is None:
        if path.lower().endswith((".tsv", ".tab")):
            delimiter = "\t"
        else:
            try:
                delimiter = csv.Sniffer().sniff(lines[0], delimiters=",;\t ").delimiter
            except csv.Error:
                delimiter = ","
    rows = list(csv.reader(lines, delimiter=delimiter, skipinitialspace=True))
    names = [v.strip() for v in rows[0]]
    # a first line of numbers is a frame (no header), unless it is 0, 1, ..., d - 1: the
    # column names pandas writes for an unnamed table
    if all(_is_number(v) for v in names) and names != [str(j) for j in range(len(names))]:
        names = [f"column {j}" for j in range(len(names))]
        rows = [names] + rows
    if len(rows) < 2:
        raise InvalidInputError(f"{path}: expected a header line and at least one row")
    out = np.full((len(rows) - 1, len(names)), np.nan)
    for i, r in enumerate(rows[1:]):
        if len(r) > len(names) and any(v.strip() for v in r[len(names) :]):
            raise InvalidInputError(f"{path}, row {i + 2}: {len(r)} values for {len(names)} columns")
        for j, v in enumerate(r[: len(names)]):
            v = v.strip()
            if v:
                try:
                    out[i, j] = float(v)
                except ValueError:
                    raise InvalidInputError(
                        f"{path}, row {i + 2}, column {names[j]!r}: {v!r} is not a number"
                    ) from None
    if np.isinf(out).any():
        raise InvalidInputError(f"{path}: infinite values")
    return pick_columns(out, names, columns, path)


def read_npy(path: str | os.PathLike[str], key: Optional[str] = None, columns: Columns = None) -> np.ndarray:
    """A ``(T, d)`` table from ``.npy`` or from array ``key`` of an ``.npz`` (the only array
    when there is one). Never unpickles: object arrays are refused."""
    path = existing_file(path)
    try:
        loaded = np.load(path, allow_pickle=False)
    except ValueError as e:
        raise InvalidInputError(f"{path}: not a numeric NumPy file ({e})") from None
    except Exception as e:
        raise InvalidInputError(f"{path}: not a readable NumPy file ({type(e).__name__}: {e})") from None
    if isinstance(loaded, np.lib.npyio.NpzFile):
        with loaded:
            keys = list(loaded.keys())
            if key is None:
                if len(keys) != 1:
                    raise InvalidInputError(f"{path}: holds {', '.join(keys)}; say which with key=")
                key = keys[0]
            if key not in keys:
                raise InvalidInputError(f"{path}: no array {key!r}; arrays: {', '.join(keys)}")
            a = loaded[key]
    else:
        a = loaded
    t = _as_table(a, path)
    return pick_columns(t, [], columns, path)[0]


def read_hdf5(path: str | os.PathLike[str], key: Optional[str] = None, columns: Columns = None) -> np.ndarray:
    """A ``(T, d)`` table from dataset ``key`` of an HDF5 file (the only dataset when there is
    one; needs ``h5py``: ``pip install 'primitives[io]'``)."""
    h5py = optional("h5py", "HDF5 files")
    path = existing_file(path)
    try:
        with h5py.File(path, "r") as f:
            found: list[str] = []
            f.visititems(lambda name, obj: found.append(name) if isinstance(obj, h5py.Dataset) else None)
            if key is None:
                if len(found) != 1:
                    raise InvalidInputError(
                        f"{path}: holds datasets {', '.join(found) or '(none)'}; say which with key="
                    )
                key = found[0]
            if key not in found:
                raise InvalidInputError(f"{path}: no dataset {key!r}; datasets: {', '.join(found)}")
            a = np.asarray(f[key][()])
    except InvalidInputError:
        raise
    except OSError as e:
        raise InvalidInputError(f"{path}: not a readable HDF5 file ({e})") from None
    t = _as_table(a, f"{path}:{key}")
    return pick_columns(t, [], columns, path)[0]
