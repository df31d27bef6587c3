"""BVH motion capture.

``read_bvh`` reads Biovision Hierarchy files (the format of the CMU motion-capture database
conversions and of most animation tools): the channel values (root position in the file's
length unit, joint angles in degrees) and the joint positions by forward kinematics. It needs
only numpy.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Optional, Sequence

import numpy as np

from ..errors import InvalidInputError
from ._common import existing_file

_AXES = {"X": 0, "Y": 1, "Z": 2}


@dataclass
class BvhJoint:
    """One joint of a BVH skeleton: its parent (index, -1 for the root), its offset from the
    parent (file units) and its channel names in file order (e.g. ``Zrotation``)."""

    name: str
    parent: int
    offset: np.ndarray
    channels: list[str] = field(default_factory=list)
    end_site: Optional[np.ndarray] = None


@dataclass
class BvhMotion:
    """A BVH recording.

    ``channels`` is the ``(T, C)`` motion table as stored (positions in file units, angles in
    degrees), ``channel_names`` its column names (``"Hips.Xposition"``, ...), ``frame_time``
    the sampling period in seconds (``rate`` = 1 / frame_time Hz), ``joints`` the skeleton.
    """

    joints: list[BvhJoint]
    channels: np.ndarray
    channel_names: list[str]
    frame_time: float
    path: str = ""

    @property
    def rate(self) -> float:
        """Sampling rate in Hz."""
        return 1.0 / self.frame_time

    @property
    def joint_names(self) -> list[str]:
        return [j.name for j in self.joints]

    def joint_index(self, name: str) -> int:
        for i, j in enumerate(self.joints):
            if j.name == name:
                return i
        raise InvalidInputError(
            f"{self.path or 'BVH'}: no joint named {name!r}; the joints are {', '.join(self.joint_names)}"
        )

    def positions(self, joints: Optional[Sequence[str]] = None) -> np.ndarray:
        """Joint positions by forward kinematics: ``(T, J, 3)`` in file units, for the named
        joints (all by default, in file order)."""
        glob = _forward_kinematics(self)
        if joints is None:
            return glob
        return glob[:, [self.joint_index(n) for n in joints], :]

    def angles(self, joints: Optional[Sequence[str]] = None) -> np.ndarray:
        """The rotation channels (degrees) of the named joints (all by default), ``(T, k)``."""
        idx = []
        wanted = None if joints is None else {self.joint_index(n) for n in joints}
        col = 0
        for j, jt in enumerate(self.joints):
            for c in jt.channels:
                if c.endswith("rotation") and (wanted is None or j in wanted):
                    idx.append(col)
                col += 1
        return self.channels[:, idx]


def _rot(axis: int, deg: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(T, 3, 3)`` about one axis by angles in degrees."""
    a = np.radians(deg)
    c, s = np.cos(a), np.sin(a)
    m = np.zeros((len(a), 3, 3))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    m[:, axis, axis] = 1.0
    m[:, i, i] = c
    m[:, j, j] = c
    m[:, i, j] = -s
    m[:, j, i] = s
    return m


def _forward_kinematics(motion: BvhMotion) -> np.ndarray:
    t = motion.channels.shape[0]
    n = len(motion.joints)
    pos = np.zeros((t, n, 3))
    rot = np.zeros((t, n, 3, 3))
    col = 0
    for k, jt in enumerate(motion.joints):
        local_r = np.broadcast_to(np.eye(3), (t, 3, 3)).copy()
        trans = np.broadcast_to(jt.offset, (t, 3)).copy()
        for ch in jt.channels:
            v = motion.channels[:, col]
            col += 1
            axis = _AXES[ch[0].upper()]
            if ch.endswith("position"):
                trans[:, axis] += v
            else:  # channels compose in file order: R = R_1 R_2 R_3
                local_r = local_r @ _rot(axis, v)
        if jt.parent < 0:
            pos[:, k] = trans
            rot[:, k] = local_r
        else:
            pr = rot[:, jt.parent]
            pos[:, k] = pos[:, jt.parent] + np.einsum("tij,tj->ti", pr, trans)
            rot[:, k] = pr @ local_r
    return pos


def read_bvh(path: str | os.PathLike[str]) -> BvhMotion:
    """Reads a BVH file (see :class:`BvhMotion`). Errors name the file and the line."""
    path = existing_file(path)
    with open(path, encoding="utf-8", errors="replace") as f:
        lines = f.read().splitlines()
    joints: list[BvhJoint] = []
    stack: list[int] = []
    names: list[str] = []
    i = 0

    def fail(msg: str) -> InvalidInputError:
        return InvalidInputError(f"{path}, line {i + 1}: {msg}")

    def numbers(parts: list[str], k: int) -> np.ndarray:
        try:
            v = np.array([float(p) for p in parts], dtype=float)
        except ValueError:
            raise fail(f"expected {k} numbers, got {' '.join(parts)!r}") from None
        if v.size != k or not np.isfinite(v).all():
            raise fail(f"expected {k} finite numbers, got {' '.join(parts)!r}")
        return v

    if not lines or lines[0].strip().upper() != "HIERARCHY":
        raise InvalidInputError(f"{path}: not a BVH file (it does not start with HIERARCHY)")
    i = 1
    in_end = False
    while i < len(lines):
        tok = lines[i].split()
        i += 1
        if not tok:
            continue
        key = tok[0].upper()
        if key in ("ROOT", "JOINT"):
            if len(tok) < 2:
                raise fail("joint without a name")
            parent = stack[-1] if stack else -1
            if key == "ROOT" and joints:
                raise fail("a second ROOT (only one skeleton per file is read)")
            joints.append(BvhJoint(" ".join(tok[1:]), parent, np.zeros(3)))
        elif key == "END":
            in_end = True
        elif key == "{":
            if in_end:
                continue
            if not joints:
                raise fail("'{' before any joint")
            stack.append(len(joints) - 1)
        elif key == "}":
            if in_end:
                in_end = False
                continue
            if not stack:
                raise fail("unbalanced '}'")
            stack.pop()
        elif key == "OFFSET":
            v = numbers(tok[1:], 3)
            if in_end:
                joints[-1].end_site = v
            elif joints:
                joints[-1].offset = v
        elif key == "CHANNELS":
            if not joints:
                raise fail("CHANNELS before any joint")
            try:
                k = int(tok[1])
            except (IndexError, ValueError):
                raise fail("CHANNELS needs a count") from None
            chans = tok[2:]
            if len(chans) != k:
                raise fail(f"CHANNELS says {k} but lists {len(chans)}")
            for c in chans:
                if c[0].upper() not in _AXES or not (c.endswith("position") or c.endswith("rotation")):
                    raise fail(f"unknown channel {c!r}")
            joints[-1].channels = chans
            names.extend(f"{joints[-1].name}.{c}" for c in chans)
        elif key == "MOTION":
            break
        else:
            raise fail(f"unexpected {tok[0]!r} in the hierarchy")
    else:
        raise InvalidInputError(f"{path}: no MOTION section")
    if stack or not joints:
        raise InvalidInputError(f"{path}: the hierarchy is incomplete")
    n_frames: Optional[int] = None
    frame_time: Optional[float] = None
    while i < len(lines) and (n_frames is None or frame_time is None):
        tok = lines[i].replace(":", " : ").split()
        i += 1
        if not tok:
            continue
        try:
            if tok[0].lower() == "frames":
                n_frames = int(tok[-1])
            elif tok[0].lower() == "frame" and tok[1].lower() == "time":
                frame_time = float(tok[-1])
            else:
                raise fail(f"expected 'Frames:' and 'Frame Time:', got {lines[i - 1]!r}")
        except (ValueError, IndexError):
            raise fail(f"bad header line {lines[i - 1]!r}") from None
    if n_frames is None or frame_time is None or not (frame_time > 0 and np.isfinite(frame_time)):
        raise InvalidInputError(f"{path}: the MOTION header needs 'Frames:' and a positive 'Frame Time:'")
    rows = [ln.split() for ln in lines[i:] if ln.strip()]
    if len(rows) < n_frames:
        raise InvalidInputError(f"{path}: the header says {n_frames} frames but the file has {len(rows)}")
    rows = rows[:n_frames]
    width = len(names)
    for r, row in enumerate(rows):
        if len(row) != width:
            raise InvalidInputError(
                f"{path}, line {i + r + 1}: {len(row)} values, but the hierarchy has {width} channels"
            )
    try:
        table = np.array(rows, dtype=float).reshape(n_frames, width)
    except ValueError as e:
        raise InvalidInputError(f"{path}: a motion value is not a number ({e})") from None
    if not np.isfinite(table).all():
        raise InvalidInputError(f"{path}: the motion table holds non-finite values")
    return BvhMotion(joints, table, names, float(frame_time), path)


__all__ = ["BvhJoint", "BvhMotion", "read_bvh"]
