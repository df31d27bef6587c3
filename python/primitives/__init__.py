"""primitives: learn action primitives from observed motion, without labels.

Cover trajectories with Gaussians, merge them into one HMM, find the primitives shared by
several actions and those unique to one, derive a stochastic grammar over them, and
recognise actions in new recordings. The numeric engine is written in Rust (primcore).
"""

from __future__ import annotations

from . import datasets, evaluate, io
from ._extraction import longest_common
from ._types import Demonstration, Event, Segment
from .errors import (
    InvalidInputError,
    ModelFormatError,
    NoPathError,
    NotFittedError,
    PrimitivesError,
    ResourceLimitError,
)
from .fit_state import FitState, ModelParts
from .grammar import Grammar, Parse
from .graph import PrimitiveGraph
from .learner import PrimitiveLearner
from .object_context import ObjectContextLearner
from .persistence import load
from .record import TrainingRecord
from .stream import ObjectStreamRecognizer, StreamModel, StreamRecognizer

__version__ = "0.1.0"

__all__ = [
    "PrimitiveLearner",
    "ObjectContextLearner",
    "StreamRecognizer",
    "ObjectStreamRecognizer",
    "Grammar",
    "Parse",
    "PrimitiveGraph",
    "Segment",
    "Event",
    "Demonstration",
    "FitState",
    "ModelParts",
    "TrainingRecord",
    "StreamModel",
    "PrimitivesError",
    "InvalidInputError",
    "NoPathError",
    "ResourceLimitError",
    "NotFittedError",
    "ModelFormatError",
    "datasets",
    "evaluate",
    "io",
    "load",
    "longest_common",
]
