"""Exception classes of the public contract.

Every error raised on purpose by primitives derives from :class:`PrimitivesError`; the
ones caused by bad arguments also derive from :class:`ValueError`, so code written for
scikit-learn style estimators keeps working. A bare :class:`PrimitivesError` whose message
begins "internal error in primitives" is a bug of the library (please report it); an
interrupted call raises ``KeyboardInterrupt`` and changes nothing.
"""

from __future__ import annotations

from sklearn.exceptions import NotFittedError as _SklearnNotFittedError


class PrimitivesError(Exception):
    """Base class of all errors raised by primitives."""


class InvalidInputError(PrimitivesError, ValueError):
    """Input data or a parameter is unusable; the message names the sequence and the problem."""


class NoPathError(InvalidInputError):
    """No state path of the model explains the sequence (its probability is 0 under every
    path): a model outcome for valid data, e.g. a stream the model cannot follow. Also an
    :class:`InvalidInputError`, the class such calls raised before it existed."""


class ResourceLimitError(InvalidInputError):
    """Valid input beyond a limit of the chosen method (a stream too long for cubic-time
    parsing of a general grammar, a beam whose back-pointers outgrow their store); the
    message says what to do instead. Also an :class:`InvalidInputError`."""


class NotFittedError(PrimitivesError, _SklearnNotFittedError):
    """The estimator has to be fitted before this call (also scikit-learn's NotFittedError,
    a ValueError and AttributeError, so ``sklearn.utils.validation`` helpers and code that
    catches scikit-learn's class see it)."""


class ModelFormatError(PrimitivesError, ValueError):
    """A saved model is damaged, truncated, foreign or from an unsupported format version."""


__all__ = [
    "PrimitivesError",
    "InvalidInputError",
    "NoPathError",
    "ResourceLimitError",
    "NotFittedError",
    "ModelFormatError",
]
