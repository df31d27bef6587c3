"""Primitives from state paths, the two ways a learner can take them (``primitives=``):

* ``"partition"`` (default): every state in exactly one primitive — the longest common
  substrings of Alg. 4.2.1 cut the paths, and the paths are cut again at every branch, so
  each primitive is a maximal unbranched run (``primcore::primitives::extract``). A decoded
  state path reads as primitives state by state.
* ``"lcs"``: the thesis's extraction as written (Sec. 4.2.4): the longest substring common
  to paths of two or more action types is cut out again and again and kept as a shared
  primitive, the pieces left are unique primitives (``extract_lcs``). A state may lie in
  several primitives (on paths [1,2,3], [1,2,4], [5,2,3]: [1,2] and [3] shared, [4] and
  [5,2] unique), so a decoded state path is read by the longest primitive that matches at
  each point (the training paths by their own decomposition).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

from . import _primcore
from .errors import InvalidInputError

METHODS = ("partition", "lcs")


def longest_common(
    paths: Sequence[Sequence[int]], owners: Optional[Sequence[int]] = None
) -> Optional[list[int]]:
    """The longest substring common to paths of two different owners (thesis Alg. 4.2.1,
    the step primitive extraction repeats), or None when no state is common to two owners.

    ``paths`` are sequences of state ids (non-negative integers); ``owners`` gives each
    path's owner (an action type), and substrings within one owner's paths do not count
    (default: every path its own owner). A generalised suffix automaton: O(total length),
    where the dynamic programme of Alg. 4.2.1 costs O(n m) per pair (see BENCHMARKS.md)."""
    if owners is not None and len(owners) != len(paths):
        raise InvalidInputError(f"owners: one per path ({len(paths)}), got {len(owners)}")
    try:  # the core converts (and checks) every id: u32 states, usize owners
        return _primcore.longest_common(list(paths), None if owners is None else list(owners))  # type: ignore[arg-type]
    except (TypeError, OverflowError):
        raise InvalidInputError(
            "paths must be sequences of state ids (integers in [0, 2^32)) and owners non-negative integers"
        ) from None


@dataclass
class Extraction:
    names: list[str]
    states: list[tuple[int, ...]]
    shared: set[str]
    paths: list[tuple[str, ...]]  # primitive path of every input path
    method: str

    def __post_init__(self) -> None:
        # states that may trail a primitive without starting another (a rest after a motion)
        self.tails: dict[int, set[int]] = {}
        # state -> (primitive, offset): the first primitive holding the state
        self.state_prim: dict[int, tuple[int, int]] = {}
        for k, p in enumerate(self.states):
            for off, s in enumerate(p):
                self.state_prim.setdefault(s, (k, off))
        self._starting: dict[int, list[int]] = {}
        for k, p in enumerate(self.states):
            self._starting.setdefault(p[0], []).append(k)
        for ks in self._starting.values():
            ks.sort(key=lambda k: (-len(self.states[k]), k))

    def read(self, runs: Sequence[int]) -> list[tuple[int, int]]:
        """``(primitive or -1, number of runs)`` covering a collapsed state path, left to
        right (``"lcs"``: the longest primitive that matches; one that the path ends inside
        of is taken when nothing matches whole; -1 for a state in no primitive)."""
        out: list[tuple[int, int]] = []
        i = 0
        while i < len(runs):
            best: Optional[tuple[int, int]] = None
            starting = self._starting.get(runs[i], [])
            for k in starting:  # whole matches first, longest first
                p = self.states[k]
                if tuple(runs[i : i + len(p)]) == p:
                    best = (k, len(p))
                    break
            if best is None:  # then one the path ends inside of
                for k in starting:
                    p = self.states[k]
                    n = len(runs) - i
                    if n < len(p) and tuple(runs[i:]) == p[:n]:
                        best = (k, n)
                        break
            if best is None:
                best = (-1, 1)
            k, n = best
            while k >= 0 and i + n < len(runs) and runs[i + n] in self.tails.get(k, ()):
                n += 1
            out.append((k, n))
            i += n
        return out


def extract(paths: Sequence[Sequence[int]], owners: Sequence[int], method: str) -> Extraction:
    """Primitives of collapsed state paths; ``owners`` (the action type of each path) decide
    what "shared" means for ``"lcs"`` (the partition calls a primitive shared when it lies
    in two or more distinct paths)."""
    lists = [list(p) for p in paths]
    if method == "lcs":
        prims, shared, ppaths = _primcore.extract_primitives_lcs(lists, [int(v) for v in owners])
    else:
        prims, shared, ppaths = _primcore.extract_primitives(lists)
    names = [f"p{i + 1}" for i in range(len(prims))]
    return Extraction(
        names=names,
        states=[tuple(p) for p in prims],
        shared={n for n, s in zip(names, shared) if s},
        paths=[tuple(names[k] for k in pp) for pp in ppaths],
        method=method,
    )
