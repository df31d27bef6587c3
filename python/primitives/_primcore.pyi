"""Type stubs of the Rust extension (hand-written; checked with mypy.stubtest in CI)."""

from typing import Any, Optional, final

import numpy as np
import numpy.typing as npt

__version__: str
__all__ = [
    "derive_defaults",
    "longest_common",
    "extract_primitives",
    "extract_primitives_lcs",
    "smooth_window",
    "tokenise",
    "fit_model",
    "refit_model",
    "check_chains",
    "cover_segments",
    "repair_spikes",
    "check_segments",
    "fit_pooled",
    "lag_one_sums",
    "group_behaviours",
    "behaviour_model",
    "parse_grammar_text",
    "HmmModel",
    "FitResult",
    "PooledResult",
    "ValidPathDecoder",
    "StreamSpec",
    "OnlineStream",
    "GrammarAutomaton",
    "PcfgParser",
    "__version__",
]

_F64Array = npt.NDArray[np.float64]

# covering parameters, one mapping: covering ("arclength" | "equal"), alpha, segment_frames,
# noise (per dimension), min_covar, smooth_window, arc_step, and optionally max_frames
# (the dwelling cap of arc-length covering, 0: none)
_CoverArgs = dict[str, Any]
_I64Array = npt.NDArray[np.int64]

def derive_defaults(
    xs: list[_F64Array], alpha: Optional[float] = None, noise: Optional[list[float]] = None
) -> dict[str, Any]:
    """Parameters derived from the data: noise_floor (the per-dimension median of
    sequence_floors, each sequence's own), smooth_window, arc_step, alpha, noise,
    segment_frames, arc_lengths."""

def longest_common(strings: list[list[int]], owners: Optional[list[int]] = None) -> Optional[list[int]]:
    """Longest substring common to strings of at least two different owners."""

def extract_primitives(paths: list[list[int]]) -> tuple[list[list[int]], list[bool], list[list[int]]]:
    """(primitives as state lists, shared flags, primitive path of every input path)."""

def tokenise(states: npt.NDArray[np.int64], places: list[tuple[int, int]]) -> list[tuple[int, int, int, int]]:
    """Primitive tokens of a state path (primcore::tokens): (primitive id, -1 outside every
    primitive; first frame; end frame; first state) per token. ``places`` gives each
    state's (primitive id or 2**32 - 1, offset in the primitive)."""

def smooth_window(t_med: int) -> int:
    """The smoothing window (frames) the defaults give a data set of median length t_med."""

def extract_primitives_lcs(
    paths: list[list[int]], owners: list[int]
) -> tuple[list[list[int]], list[bool], list[list[int]]]:
    """The thesis's LCS extraction: shared primitives common to paths of two or more owners,
    the rest unique; (primitives, shared flags, primitive path of every input path)."""

def fit_model(
    xs: list[_F64Array],
    cover: _CoverArgs,
    *,
    n_augment: int,
    seed: int,
    theta: Optional[float],
    merge: str,
    online: bool = False,
) -> FitResult:
    """Covering, merging, decoding and pruning, without the GIL."""

# stored covering chains: d, lens (states per chain), frames and starts (per state),
# means (flat, states x d), covs (flat, states x d x d)
_ChainArgs = dict[str, Any]

def refit_model(
    chains: _ChainArgs,
    xs: list[_F64Array],
    cover: _CoverArgs,
    *,
    n_augment: int,
    seed: int,
    theta: Optional[float],
    merge: str,
) -> FitResult:
    """Exact incremental fit: the online-detection model of the stored chains and the new
    sequences, as one fit of all of them gives; logprob covers the new sequences only."""

def parse_grammar_text(text: str) -> tuple[list[tuple[str, list[tuple[str, bool]], float]], str]:
    """NLTK PCFG text as (rules, start symbol); errors name the line."""

def check_chains(chains: _ChainArgs) -> int:
    """Validates stored chains (ModelFormatError if damaged); returns their number."""

# stored segment statistics: d, lens (segments per sequence), n (frames per segment),
# means (flat, segments x d), scatter (flat, segments x d x d)
_SegmentArgs = dict[str, Any]

def cover_segments(xs: list[_F64Array], cover: _CoverArgs) -> tuple[_SegmentArgs, _SegmentArgs, list[float]]:
    """The frame statistics, shape statistics and arc length of every covering segment."""

def repair_spikes(x: _F64Array, window: int = 3) -> tuple[_F64Array, int]:
    """Ghost-marker spikes replaced by interpolation: the repaired copy and how many frames."""

def check_segments(segments: _SegmentArgs) -> int:
    """Validates stored segment statistics (ModelFormatError if damaged); returns the number
    of sequences."""

def lag_one_sums(xs: list[_F64Array], counts: list[list[int]]) -> list[tuple[float, float]]:
    """Per sequence the lag-1 sums (cross, square) of its frames about their segment means;
    ``counts[i]`` are the frame counts of sequence i's segments."""

def group_behaviours(
    segments: _SegmentArgs, eff: float, floor: float, cap: int, held_out: bool
) -> tuple[list[list[int]], int, list[float], list[float]]:
    """The behaviour group of every segment per sequence (at most ``cap`` segments grouped
    exactly, the others joining the groups found), the number of groups, and for every
    clustered sequence
    sequence's share of frames returning to a group it showed earlier, and how far the order
    of its groups disagrees with that of the sequence most like it."""

def behaviour_model(
    segments: _SegmentArgs,
    labels: list[list[int]],
    k: int,
    *,
    prior: list[float],
    shrink: float,
    min_covar: float,
) -> tuple[HmmModel, list[float]]:
    """The looping HMM of grouped segments (one state per group) and every sequence's
    emission log-likelihood per frame along its groups."""

def fit_pooled(
    segments: _SegmentArgs,
    shapes: _SegmentArgs,
    arcs: list[float],
    types: list[int],
    *,
    prior: list[float],
    shrink: float,
    min_covar: float,
    scale: list[float],
    theta: Optional[float],
    merge: str,
    share: bool,
    split: bool,
    iters: int = ...,
) -> PooledResult:
    """The pooled model (type profiles merged where types share states), without the GIL."""

@final
class PooledResult:
    @property
    def model(self) -> HmmModel: ...
    @property
    def types(self) -> list[int]: ...
    @property
    def parents(self) -> list[int]: ...
    @property
    def theta(self) -> float: ...
    @property
    def paths(self) -> list[list[int]]: ...
    @property
    def type_paths(self) -> list[list[int]]: ...
    @property
    def loo(self) -> list[float]: ...
    @property
    def train(self) -> list[float]: ...
    @property
    def trans(self) -> list[float]: ...
    @property
    def floors(self) -> list[float]: ...
    @property
    def still(self) -> list[bool]: ...
    @property
    def recognition(self) -> Optional[HmmModel]: ...
    @property
    def recognition_of(self) -> list[int]: ...
    @property
    def recognition_paths(self) -> list[list[int]]: ...

@final
class FitResult:
    @property
    def model(self) -> HmmModel: ...
    @property
    def theta(self) -> float: ...
    @property
    def paths(self) -> list[list[int]]: ...
    @property
    def logprob(self) -> list[float]: ...
    @property
    def new_type(self) -> list[bool]: ...
    @property
    def types(self) -> list[list[int]]: ...
    @property
    def chains(self) -> _ChainArgs: ...

_RawEvent = tuple[str, int, int, int, float, int]

@final
class StreamSpec:
    """The fixed part of a stream recogniser (primcore::stream)."""
    def open(self) -> OnlineStream: ...
    def decode_offline(self, x: _F64Array) -> list[_RawEvent]: ...

@final
class OnlineStream:
    """One live stream: (kind, id, start, stop, ln p, observed frames) events."""
    def push(self, x: _F64Array) -> list[_RawEvent]: ...
    def close(self) -> list[_RawEvent]: ...
    @property
    def frames(self) -> int: ...
    @property
    def decided(self) -> int: ...

@final
class ValidPathDecoder:
    """Grammar-constrained decoder compiled for a model and its valid state paths."""
    @property
    def n_nodes(self) -> int: ...
    def decode(self, xs: list[_F64Array], beam: float = ...) -> list[tuple[int, float, _I64Array]]:
        """(best valid path index or -1, ln P(x, path), HMM state per frame) per sequence."""

@final
class HmmModel:
    @property
    def n_states(self) -> int: ...
    @property
    def dim(self) -> int: ...
    def means(self) -> _F64Array: ...
    def covars(self) -> _F64Array: ...
    def transitions(self) -> tuple[_I64Array, _I64Array, _F64Array]: ...
    def startprob(self) -> _F64Array: ...
    def labels(self) -> list[list[int]]: ...
    def decode(self, xs: list[_F64Array], beam: float = ...) -> list[tuple[float, _I64Array]]: ...
    def decode_paths(
        self, xs: list[_F64Array], paths: list[list[int]], beam: float = ...
    ) -> list[tuple[int, float, _I64Array]]: ...
    def path_decoder(
        self, paths: list[list[int]], prior: Optional[list[float]] = None
    ) -> ValidPathDecoder: ...
    def approximate(
        self,
        xs: list[_F64Array],
        cover: _CoverArgs,
        *,
        theta: float,
        shift_cols: list[int],
        origin: list[float],
        floors: Optional[list[float]] = None,
    ) -> list[list[tuple[int, int, list[int]]]]: ...
    def partial_fit(
        self, xs: list[_F64Array], cover: _CoverArgs, *, n_augment: int, seed: int, theta: float
    ) -> tuple[HmmModel, list[int], list[list[int]], list[bool], list[list[int]]]: ...
    def stream_spec(
        self,
        paths: list[list[int]],
        prior: Optional[list[float]],
        state_prim: list[tuple[int, int]],
        *,
        p_continue: float,
        beam: float,
        max_lag: int,
    ) -> StreamSpec: ...
    def to_parts(self) -> dict[str, Any]: ...
    @staticmethod
    def from_parts(
        *,
        d: int,
        rule: str,
        min_covar: float,
        n_types: int,
        state_n: list[int],
        state_labels: list[list[int]],
        rank: list[int],
        comp_state: list[int],
        comp_weight: _F64Array,
        comp_mean: _F64Array,
        comp_cov: _F64Array,
        trans: list[tuple[int, int, float]],
        start: list[tuple[int, float]],
    ) -> HmmModel: ...

@final
class GrammarAutomaton:
    @staticmethod
    def compile(
        rules: list[tuple[str, list[tuple[str, bool]], float]], start: str
    ) -> Optional[GrammarAutomaton]: ...
    @property
    def right_linear(self) -> bool: ...
    def best(self, tokens: list[str]) -> Optional[tuple[float, list[str]]]: ...
    def derivation(self, tokens: list[str]) -> Optional[tuple[float, list[int]]]: ...
    def best_logprob(self, tokens: list[str]) -> float: ...
    def inside(self, tokens: list[str]) -> float: ...
    def next_symbols(self, prefix: list[str]) -> list[tuple[str, float]]: ...

@final
class PcfgParser:
    @staticmethod
    def compile(rules: list[tuple[str, list[tuple[str, bool]], float]], start: str) -> PcfgParser: ...
    def best(self, tokens: list[str]) -> Optional[tuple[float, Any]]: ...
    def inside(self, tokens: list[str]) -> float: ...
    def prefix(self, prefix: list[str]) -> float: ...
    def next_symbols(self, prefix: list[str]) -> list[tuple[str, float]]: ...
