"""The scikit-learn tags both learners share."""

from __future__ import annotations

from typing import Any


class SequenceInputTags:
    """Says that the input is a list of variable-length ``(T_i, d)`` sequences with one label
    each: a 2-D array is one sequence (or several with ``lengths=``), not ``n_samples`` rows,
    so scikit-learn's checks that fit ``(n_samples, n_features)`` arrays do not apply
    (``tests/test_sklearn.py`` runs the ones that do)."""

    def __sklearn_tags__(self) -> Any:
        tags = super().__sklearn_tags__()  # type: ignore[misc]
        tags.input_tags.two_d_array = False
        return tags
