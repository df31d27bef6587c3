"""Helpers shared by the test modules (imported as ``from _helpers import ...``)."""

import hashlib
import json
import struct

import numpy as np
from primitives import persistence

# a model file's header: magic, format version, payload length, payload SHA-256
_HEADER = struct.Struct("<8sIQ32s")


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


def model_doc(model):
    """The JSON document of a fitted model's file (what damage tests change)."""
    return json.loads(persistence.to_bytes(model)[_HEADER.size :])


def model_file(payload, version=persistence.FORMAT_VERSION):
    """File bytes with a valid header around ``payload`` (a document, or its bytes)."""
    if not isinstance(payload, bytes):
        payload = json.dumps(payload).encode()
    return _HEADER.pack(persistence.MAGIC, version, len(payload), hashlib.sha256(payload).digest()) + payload
