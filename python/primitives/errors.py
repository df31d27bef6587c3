"""Exception classes of the public contract.

Every error raised on purpose by primitives derives from :class:`PrimitivesError`; the
ones caused by bad arguments also derive from :class:`ValueError`, so code written for
scikit-learn style estimators keeps working.
"""

from __future__ import annotations

from sklearn.exceptions import NotFittedError as _SklearnNotFittedError


class PrimitivesError(Exception):
    """Base class of all errors raised by primitives."""


class InvalidInputError(PrimitivesError, ValueError):
    """Input data or a parameter is unusable; the message names the sequence and the problem."""


class NotFittedError(PrimitivesError, _SklearnNotFittedError):
    """The estimator has to be fitted before this call (also scikit-learn's NotFittedError,
    a ValueError and AttributeError, so ``sklearn.utils.validation`` helpers and code that
    catches scikit-learn's class see it)."""


class ModelFormatError(PrimitivesError, ValueError):
    """A saved model is damaged, truncated, foreign or from an unsupported format version."""


__all__ = ["PrimitivesError", "InvalidInputError", "NotFittedError", "ModelFormatError"]
