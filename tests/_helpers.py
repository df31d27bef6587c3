"""Helpers shared by the test modules (imported as ``from _helpers import ...``)."""

import numpy as np


def model_arrays(m):
    """Everything a fitted PrimitiveLearner's model is, as bytes and values: two models are
    the same model, bit for bit, when these are equal."""
    return (
        m.n_states_,
        np.asarray(m.means_).tobytes(),
        np.asarray(m.covars_).tobytes(),
        m.transmat_.toarray().tobytes(),
        m.startprob_.tobytes(),
        m.primitives_,
        tuple(m.classes_),
    )
