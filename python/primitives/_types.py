"""Small value types of the public API."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Optional

import numpy as np


@dataclass(frozen=True)
class Segment:
    """A named part of a sequence: frames ``start`` to ``stop`` (exclusive)."""

    name: str
    start: int
    stop: int


@dataclass(frozen=True)
class Event:
    """A decision of a stream recogniser.

    ``kind`` is ``"primitive"`` or ``"action"``; ``start``/``stop`` are frame indices in
    stream coordinates (stop exclusive); ``logprob`` is a natural logarithm.
    """

    kind: str
    name: str
    start: int
    stop: int
    logprob: float


@dataclass
class Demonstration:
    """One recorded manipulation: hand positions ``(T, 3)`` and object features ``(T, k)``
    (``obj[:, :3]`` the object position), with an optional label and ground-truth segments."""

    hand: np.ndarray
    obj: np.ndarray
    label: Optional[str] = None
    segments: Optional[list[Segment]] = field(default=None)

    def __iter__(self) -> Any:
        yield self.hand
        yield self.obj
