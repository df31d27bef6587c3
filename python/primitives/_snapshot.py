"""A fitted model replaced atomically, so that learning and recognition can share an estimator
across threads.

Learning new demonstrations while recognising live ones is what incremental learning is for,
so ``partial_fit`` in one thread and ``predict``, ``segment`` or a stream in others must each
see the old model or the new one, never a mix of the two (a decoder of one model with the
thresholds of the next). The rule that gives this without a lock on the readers:

- a method that learns (:func:`learns`) works on a shallow copy of the estimator's attribute
  dictionary and, once it has succeeded, installs the finished dictionary in one assignment.
  It never changes the installed dictionary or an object inside it in place. Learning calls on
  one estimator are serialised by a lock, so none of them is lost; a learning call that fails
  or is interrupted leaves the estimator as it was.
- a method that reads (:func:`reads`) takes the installed dictionary once, at its start, and
  runs on a view of it: everything it reads belongs to one model, however long it runs.
  Readers never wait for each other or for a learner, except for the build of a model a
  learning call left to be built at its first use (:mod:`primitives._deferred`): the first
  reader builds it, others of the same model wait for that build.

Fitted sub-estimators (attributes ending in ``_`` that follow the same rule, such as the
object-space learner of :class:`~primitives.ObjectContextLearner`) are copied along with the
dictionary, so that learning them cannot change the installed model either.
"""

from __future__ import annotations

import functools
import threading
from typing import Any, Callable, TypeVar

F = TypeVar("F", bound=Callable[..., Any])

#: the key of a learner's learning lock in its attribute dictionary (never copied or pickled)
LOCK_KEY = "_learning_lock"
_lock_creation = threading.Lock()


class Snapshotted:
    """Marks an estimator whose fitted state follows the rule of this module; its pickles and
    copies leave the learning lock out (a new one is made when it is first needed)."""

    def __getstate__(self) -> dict[str, Any]:
        state: dict[str, Any] = dict(super().__getstate__())  # type: ignore[misc]
        state.pop(LOCK_KEY, None)
        return state


def _learning_lock(est: Any) -> threading.RLock:
    # created on first use: scikit-learn's __init__ sets parameters only, and the lock is
    # not a parameter (it is also left out of pickles and copies, see the estimators'
    # __getstate__, and made again here)
    lock = est.__dict__.get(LOCK_KEY)
    if lock is None:
        with _lock_creation:
            lock = est.__dict__.get(LOCK_KEY)
            if lock is None:
                lock = threading.RLock()
                est.__dict__[LOCK_KEY] = lock
    return lock


def view(est: Any, attrs: dict[str, Any]) -> Any:
    """An estimator of ``est``'s class whose attribute dictionary is ``attrs`` (no copy)."""
    out = object.__new__(type(est))
    out.__dict__ = attrs
    return out


def _working_copy(est: Any) -> Any:
    """A shallow copy of ``est`` whose fitted sub-estimators are copies too."""
    attrs = dict(est.__dict__)
    for key, value in attrs.items():
        if key.endswith("_") and isinstance(value, Snapshotted):
            attrs[key] = view(value, dict(value.__dict__))
    return view(est, attrs)


def learns(method: F) -> F:
    """Runs a learning method on a working copy and installs its result atomically."""

    @functools.wraps(method)
    def run(self: Any, *args: Any, **kwargs: Any) -> Any:
        with _learning_lock(self):
            work = _working_copy(self)
            out = method(work, *args, **kwargs)
            self.__dict__ = work.__dict__  # the one step other threads can observe
        return self if out is work else out

    return run  # type: ignore[return-value]


def reads(method: F) -> F:
    """Runs a reading method on the model installed when it starts."""

    @functools.wraps(method)
    def run(self: Any, *args: Any, **kwargs: Any) -> Any:
        return method(view(self, self.__dict__), *args, **kwargs)

    return run  # type: ignore[return-value]
