"""What every reader checks first."""

from __future__ import annotations

import importlib
import os
from types import ModuleType

from ..errors import InvalidInputError


def existing_file(path: str | os.PathLike[str]) -> str:
    """``path`` as a string, or InvalidInputError when no such file exists."""
    p = os.fspath(path)
    if not os.path.isfile(p):
        raise InvalidInputError(f"{p}: no such file")
    return p


def optional(module: str, what: str) -> ModuleType:
    """The optional package ``module``, or an ImportError naming the extra that brings it."""
    try:
        return importlib.import_module(module)
    except ImportError:
        raise ImportError(
            f"reading {what} needs the {module} package: pip install 'primitives[io]'"
        ) from None
