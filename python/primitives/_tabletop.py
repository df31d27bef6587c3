"""A seeded simulator of the thesis's Vicon object-action set (Sec. 5.6, Table 5.1).

13 subjects stand at different places along the near edge of a table (x to the right, y away
from the subjects, z up, millimetres, 100 Hz). A box lies at a random place in front of the
subject. Each demonstration starts and ends with the hand resting on the table: approach,
contact, the act (the object is *pushed*, sliding on the table, or *moved*, lifted and placed,
to the right / left / forward / down (towards the subject) over 100-350 mm), release, retrieve.
Motion is human-like: minimum-jerk profiles with per-subject and per-trial speed and
duration, lateral wobble, rests, and marker noise on every coordinate.

The *realistic* variant (:class:`Realism`) adds what recordings of people show and the clean
simulator leaves out: directions spread around the table axes (people do not push along the
axes), pushes that tip or lift the box a few millimetres (the thesis's main error source),
low lifts, ghost-marker spikes (a marker swapped with a reflection for a few frames), and a
120 Hz camera rate. Complex sequences chain
several acts with a re-grasp in between (Table 5.1). Ground truth: the label and the segments
(``approach``, one segment per act named by its label, ``retrieve``) in frame indices.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from ._types import Demonstration, Segment

SIMPLE_COUNTS = {"md": 42, "mf": 37, "ml": 46, "mr": 38, "pd": 49, "pf": 44, "pl": 64, "pr": 61}
COMPLEX_COUNTS = {
    "ml-pd": 2,
    "pd-ml-pd": 2,
    "pd-pl": 3,
    "pf-pl": 6,
    "pl-pd": 5,
    "pl-pf": 4,
    "pr-pd": 4,
    "pf-pr": 3,
}
DIRECTIONS = {"r": (1.0, 0.0), "l": (-1.0, 0.0), "f": (0.0, 1.0), "d": (0.0, -1.0)}
BOX_HALF = 40.0  # box half-width (mm)
BOX_Z = 30.0  # height of the box's centre above the table (mm)


def _mj(tau: np.ndarray) -> np.ndarray:
    tau = np.clip(tau, 0.0, 1.0)
    return 10 * tau**3 - 15 * tau**4 + 6 * tau**5


def _bump(tau: np.ndarray) -> np.ndarray:
    """Smooth 0 -> 1 -> 0 profile (peak 1 at tau = 0.5)."""
    tau = np.clip(tau, 0.0, 1.0)
    return 64 * tau**3 * (1 - tau) ** 3


def _wobble(n: int, rng: np.random.Generator, amp: float) -> np.ndarray:
    """Low-frequency 3-D deviation that vanishes at both ends."""
    t = np.linspace(0, 1, n)[:, None]
    f = rng.uniform(0.5, 1.5, size=3)
    ph = rng.uniform(0, 2 * np.pi, size=3)
    return amp * np.sin(np.pi * t) * np.sin(2 * np.pi * f * t + ph)


def _reach(
    a: np.ndarray, b: np.ndarray, n: int, rng: np.random.Generator, lift: float, wobble: float
) -> np.ndarray:
    """A hand movement from a to b: minimum-jerk, lifted in the middle, with wobble."""
    tau = np.linspace(0, 1, n)[:, None]
    p = a + (b - a) * _mj(tau)
    p[:, 2] += lift * _bump(tau[:, 0])
    return p + _wobble(n, rng, wobble)


@dataclass(frozen=True)
class Realism:
    """Variability of recordings of people, off in the clean simulator.

    direction_spread: half-width (degrees) of the uniform spread of each act's direction
    around its table axis. push_lift: the largest height (mm) a push tips or lifts the box by.
    lift_range: (low, high) lift heights (mm) of moves, per trial (the clean simulator uses
    one lift of 70-140 mm per subject). spike_rate: ghost-marker spikes per frame and marker;
    spike_size: their displacement (mm); spike_frames: their longest duration (frames)."""

    direction_spread: float = 0.0
    push_lift: float = 0.0
    lift_range: Optional[tuple[float, float]] = None
    spike_rate: float = 0.0
    spike_size: tuple[float, float] = (40.0, 150.0)
    spike_frames: int = 3


CLEAN = Realism()
REALISTIC = Realism(direction_spread=20.0, push_lift=6.0, lift_range=(20.0, 140.0), spike_rate=0.002)


def _spikes(x: np.ndarray, rng: np.random.Generator, real: Realism) -> np.ndarray:
    """Ghost-marker spikes: for a few frames the marker reads a reflection elsewhere."""
    if real.spike_rate <= 0:
        return x
    x = x.copy()
    n = rng.binomial(len(x), real.spike_rate)
    for _ in range(n):
        t = int(rng.integers(0, len(x)))
        k = int(rng.integers(1, real.spike_frames + 1))
        v = np.asarray(rng.normal(size=x.shape[1]), dtype=float)
        v[3:] = 0.0  # orientation columns are not marker positions
        low, high = real.spike_size
        v *= rng.uniform(low, high) / max(float(np.linalg.norm(v)), 1e-12)
        x[t : t + k] += v
    return x


class _Subject:
    def __init__(self, rng: np.random.Generator, k: int, n: int):
        self.x = 250.0 + 1100.0 * (k + rng.uniform(0.2, 0.8)) / n  # place along the edge
        self.speed = rng.uniform(0.8, 1.25)  # duration factor
        self.wobble = rng.uniform(2.0, 6.0)
        self.lift = rng.uniform(70.0, 140.0)
        self.reach_lift = rng.uniform(40.0, 100.0)


def _heading(direction: str, rng: np.random.Generator, real: Realism) -> np.ndarray:
    """Unit direction of one act: the table axis, turned by up to ``direction_spread``."""
    dx, dy = DIRECTIONS[direction]
    a = (
        np.radians(rng.uniform(-real.direction_spread, real.direction_spread))
        if real.direction_spread
        else 0.0
    )
    c, s = np.cos(a), np.sin(a)
    return np.array([c * dx - s * dy, s * dx + c * dy, 0.0])


def _act(
    kind: str,
    d: np.ndarray,
    start: np.ndarray,
    dist: float,
    n: int,
    subj: _Subject,
    rng: np.random.Generator,
    real: Realism,
) -> np.ndarray:
    """Object centre during one act (n frames) along the unit heading ``d``."""
    tau = np.linspace(0, 1, n)
    if kind == "p":
        prog = _mj(tau)
        obj = start + dist * prog[:, None] * d
        side = np.array([-d[1], d[0], 0.0])
        obj += side * (rng.uniform(1.0, 4.0) * np.sin(np.pi * tau) * rng.choice([-1, 1]))[:, None]
        if real.push_lift > 0:  # the box tips or is lifted a little by the push
            obj[:, 2] += rng.uniform(0.0, real.push_lift) * _bump(tau) ** 0.5
    else:  # lifted, carried, placed: horizontal progress inside the lift
        prog = _mj((tau - 0.15) / 0.7)
        obj = start + dist * prog[:, None] * d
        lift = subj.lift if real.lift_range is None else rng.uniform(*real.lift_range)
        obj[:, 2] += lift * _bump(tau) ** 0.7
    return obj


def _contact(kind: str, d: np.ndarray) -> np.ndarray:
    """Hand position (centre of the hand markers) relative to the object centre in an act
    along the unit heading ``d``."""
    if kind == "m":
        return np.array([0.0, 0.0, BOX_Z + 40.0])
    return -d * (BOX_HALF + 25.0) + np.array([0.0, 0.0, 10.0])


def _demo(
    label: str,
    subj: _Subject,
    rng: np.random.Generator,
    rate: float,
    noise: float,
    orientation: bool,
    real: Realism = CLEAN,
) -> Demonstration:
    acts = [(a[0], a[1]) for a in label.split("-")]
    s = subj.speed
    frames = lambda sec: max(3, int(round(sec * rate)))  # noqa: E731
    rest = np.array([subj.x + rng.uniform(-60, 60), rng.uniform(60, 140), 20.0])
    obj_pos = np.array([subj.x + rng.uniform(-250, 250), rng.uniform(280, 520), BOX_Z])
    yaw0 = rng.uniform(-0.3, 0.3)
    hand_parts = [np.repeat(rest[None], frames(rng.uniform(0.3, 0.9)), axis=0)]
    obj_parts = [np.repeat(obj_pos[None], len(hand_parts[0]), axis=0)]
    yaw_parts = [np.full(len(hand_parts[0]), yaw0)]
    segments = []
    t = len(hand_parts[0])
    hand = rest
    yaw = yaw0
    for k, (kind, direction) in enumerate(acts):
        heading = _heading(direction, rng, real)
        target = obj_pos + _contact(kind, heading)
        n = frames(rng.uniform(0.7, 1.3) * s) if k == 0 else frames(rng.uniform(0.5, 0.9) * s)
        reach = _reach(hand, target, n, rng, subj.reach_lift if k == 0 else 40.0, subj.wobble)
        pause = np.repeat(target[None], frames(rng.uniform(0.15, 0.4)), axis=0)
        for part in (reach, pause):
            hand_parts.append(part)
            obj_parts.append(np.repeat(obj_pos[None], len(part), axis=0))
            yaw_parts.append(np.full(len(part), yaw))
        t += len(reach) + len(pause)
        if k == 0:
            segments.append(Segment("approach", 0, t))
        dist = rng.uniform(100.0, 350.0)
        n_act = frames((0.6 + dist / 400.0) * s * rng.uniform(0.85, 1.15))
        obj = _act(kind, heading, obj_pos, dist, n_act, subj, rng, real)
        grip = _contact(kind, heading)
        hand_act = obj + grip + _wobble(n_act, rng, 0.3 * subj.wobble)
        turn = rng.uniform(-0.08, 0.08) if kind == "p" else rng.uniform(-0.15, 0.15)
        yaws = yaw + turn * _mj(np.linspace(0, 1, n_act))
        hand_parts.append(hand_act)
        obj_parts.append(obj)
        yaw_parts.append(yaws)
        segments.append(Segment(f"{kind}{direction}", t, t + n_act))
        t += n_act
        obj_pos = obj[-1].copy()
        obj_pos[2] = BOX_Z
        yaw = yaws[-1]
        hand = hand_act[-1]
        pause = np.repeat(hand[None], frames(rng.uniform(0.15, 0.4)), axis=0)
        hand_parts.append(pause)
        obj_parts.append(np.repeat(obj_pos[None], len(pause), axis=0))
        yaw_parts.append(np.full(len(pause), yaw))
        t += len(pause)
    back = np.array([subj.x + rng.uniform(-60, 60), rng.uniform(60, 140), 20.0])
    retrieve = _reach(hand, back, frames(rng.uniform(0.7, 1.3) * s), rng, subj.reach_lift, subj.wobble)
    tail = np.repeat(back[None], frames(rng.uniform(0.3, 0.9)), axis=0)
    for part in (retrieve, tail):
        hand_parts.append(part)
        obj_parts.append(np.repeat(obj_pos[None], len(part), axis=0))
        yaw_parts.append(np.full(len(part), yaw))
    segments.append(Segment("retrieve", segments[-1].stop, t + len(retrieve) + len(tail)))
    hand_xyz = np.vstack(hand_parts)
    obj_feat = np.vstack(obj_parts)
    hand_xyz = hand_xyz + rng.normal(0, noise, size=hand_xyz.shape)
    obj_feat = obj_feat + rng.normal(0, noise, size=obj_feat.shape)
    if orientation:
        yaw_col = np.concatenate(yaw_parts) + rng.normal(0, noise / 200.0, size=len(obj_feat))
        obj_feat = np.c_[obj_feat, yaw_col]
    hand_xyz = _spikes(hand_xyz, rng, real)
    obj_feat = _spikes(obj_feat, rng, real)
    return Demonstration(np.ascontiguousarray(hand_xyz), np.ascontiguousarray(obj_feat), label, segments)


def tabletop_demos(
    simple: Optional[dict[str, int]] = None,
    complex: Optional[dict[str, int]] = None,
    n_subjects: int = 13,
    rate: float = 100.0,
    noise: float = 1.0,
    orientation: bool = False,
    random_state: int = 0,
    realism: Realism = CLEAN,
) -> tuple[list[Demonstration], list[dict]]:
    rng = np.random.default_rng(random_state)
    subjects = [_Subject(rng, k, n_subjects) for k in range(n_subjects)]
    simple = SIMPLE_COUNTS if simple is None else simple
    complex = COMPLEX_COUNTS if complex is None else complex
    jobs = [(lab, False) for lab, n in simple.items() for _ in range(n)]
    jobs += [(lab, True) for lab, n in complex.items() for _ in range(n)]
    demos, info = [], []
    for i, (lab, is_complex) in enumerate(jobs):
        k = i % n_subjects
        demos.append(_demo(lab, subjects[k], rng, rate, noise, orientation, realism))
        info.append({"subject": k, "complex": is_complex})
    return demos, info
