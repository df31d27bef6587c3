"""A pooled model built at its first use, so that ``partial_fit`` costs in proportion to the
new data.

A pooled model is a function of the segment statistics of every sequence seen so far
(:mod:`primitives._pooled`): its type profiles are trained over all of them, so no sum over
chunks gives it, and a call that built it after adding its sequences' statistics would cost
a build of all the data each time (ten calls about 5.5 builds). A labelled ``partial_fit``
call on a pooled model therefore only adds the statistics and leaves a :class:`Deferred`
build in their place; the first use of any fitted attribute builds the model, once, whoever
asks. Consecutive calls cost their coverings and the build is paid at the next use: a use
after every call still pays a build after every call. The model is the one the calls would
have built one by one (the same bytes; ``tests/test_deferred.py``).

How this keeps the snapshot rule of :mod:`primitives._snapshot`: the dictionary a deferring
call installs holds the parameters, the deferred build and the attributes the build cannot
change (the input dimension, the velocity features and the data scale), never an attribute
of an earlier model. The first reader that needs another attribute builds the model under
the build's own lock (other readers of the same state wait for it; learners and readers of
other models do not) and completes the dictionary it reads, in place, with the built
attributes, removing the marker last. A reader therefore reads either an attribute of the
built model or, where it is not there yet, waits for the build: every reader sees one model.
Copies of the dictionary (a learner's working copy, :meth:`single_process`) share the build
and complete themselves from its result.

A build that the data make impossible (an :class:`~primitives.errors.InvalidInputError`, such
as variances beyond the float64 range) puts back the model built before the deferred calls
and raises, naming the cause: the model is not lost, but the sequences of those calls are.
An interrupted build (Ctrl-C) leaves the build deferred: the next use starts it again.
"""

from __future__ import annotations

import threading
from typing import Any, Optional

from ._snapshot import LOCK_KEY
from .errors import InvalidInputError

#: the key of the deferred build in an estimator's attribute dictionary
KEY = "_deferred_build"
#: attributes a deferred dictionary keeps: the build cannot change them (the data scale is
#: set from the statistics' own, see :func:`defer`)
_KEPT = ("n_features_in_", "_model_dim", "_velocity")


class Deferred:
    """The statistics of a pooled model not built yet, the parameters to build it with (those
    of the call that deferred it: a later ``set_params`` does not change it, as it would not
    change a built model), and the attributes of the model built before it."""

    __slots__ = ("state", "params", "previous", "_lock", "_built", "_error")

    def __init__(self, state: dict[str, Any], params: dict[str, Any], previous: dict[str, Any]) -> None:
        self.state = state
        self.params = params
        self.previous = previous
        self._lock = threading.Lock()
        self._built: Optional[dict[str, Any]] = None
        self._error: Optional[InvalidInputError] = None

    def _build(self, cls: type) -> dict[str, Any]:
        work: Any = object.__new__(cls)
        work.__dict__ = dict(self.params)
        # the learner's build of stored statistics (partial_fit's eager path and from_state
        # end with it); it adds the fitted keys to its own copy of the state
        work._build(dict(self.state))
        return {k: v for k, v in work.__dict__.items() if k not in self.params}

    def complete(self, attrs: dict[str, Any], cls: type) -> None:
        """Completes ``attrs`` (a dictionary holding this build) with the built model's
        attributes, building it if no other dictionary of it has been completed yet."""
        with self._lock:
            if attrs.get(KEY) is not self:  # another thread completed it meanwhile
                return
            if self._built is None:
                try:
                    self._built = self._build(cls)
                except InvalidInputError as err:
                    self._built, self._error = self.previous, err
            attrs.update(self._built)
            del attrs[KEY]  # last: a reader that still finds it waits on the lock above
        if self._error is not None:
            raise InvalidInputError(
                "the sequences added by partial_fit since the model was last built could not be "
                f"built into a model ({self._error}); the model is back to the one before those calls"
            ) from self._error


def pending(est: Any) -> Optional[Deferred]:
    """The deferred build of ``est``, or None when its model is built (or absent)."""
    out: Optional[Deferred] = est.__dict__.get(KEY)
    return out


def complete(est: Any) -> bool:
    """Builds ``est``'s deferred model into its attribute dictionary; False if there is none."""
    deferred = pending(est)
    if deferred is None:
        return False
    deferred.complete(est.__dict__, type(est))
    return True


def defer(est: Any, state: dict[str, Any]) -> None:
    """Replaces ``est``'s fitted attributes (a learner's working copy, which no reader sees)
    by a deferred build of the pooled fit state ``state``."""
    params = est.get_params(deep=False)
    attrs = est.__dict__
    before = pending(est)
    previous = (
        before.previous
        if before is not None
        else {k: v for k, v in attrs.items() if k not in params and k != LOCK_KEY}
    )
    kept = {k: v for k, v in attrs.items() if k in params or k == LOCK_KEY or k in _KEPT}
    kept["scale_"] = float(state["scale"])
    kept[KEY] = Deferred(state, params, previous)
    attrs.clear()
    attrs.update(kept)
