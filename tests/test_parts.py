"""The public pieces other modules (and users' own tooling) build on: a fitted model as parts,
the model a stream decodes with, the in-process copy shipped to workers, the position
columns of the approximate method, and the longest common substring of paths."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import primitives as pm
import pytest
from hypothesis import given
from hypothesis import strategies as st
from primitives.fit_state import ModelParts


def test_a_model_rebuilt_from_its_parts_predicts_as_it_does(chess_model, chess):
    X, _ = chess
    parts = chess_model.to_parts()
    assert isinstance(parts, ModelParts)
    assert parts.params == chess_model.get_params(deep=False)
    with pytest.raises(dataclasses.FrozenInstanceError):
        parts.params = {}  # type: ignore[misc]
    back = pm.PrimitiveLearner.from_parts(parts)
    assert back is not chess_model and back.n_states_ == chess_model.n_states_
    assert list(back.predict(X)) == list(chess_model.predict(X))
    assert list(back.predict(X[:4], method="approximate")) == list(
        chess_model.predict(X[:4], method="approximate")
    )
    assert back.transform(X) == chess_model.transform(X)


def test_parts_are_checked_against_the_model(chess_model):
    parts = chess_model.to_parts()
    bad = dataclasses.replace(parts, params=dict(parts.params, shift_columns=[0, 7]))
    with pytest.raises(pm.InvalidInputError, match="shift_columns"):
        pm.PrimitiveLearner.from_parts(bad)
    with pytest.raises(pm.NotFittedError):
        pm.PrimitiveLearner().to_parts()


def test_the_fit_state_is_a_frozen_typed_record(chess_model, chess):
    X, _ = chess
    rec = chess_model.fit_state_
    assert isinstance(rec, pm.TrainingRecord) and rec.is_pooled and not rec.is_behaviours
    assert rec.n_sequences == len(chess_model.paths_) and rec.n_features == chess_model.means_.shape[1]
    with pytest.raises(dataclasses.FrozenInstanceError):
        rec.alpha = 1.0  # type: ignore[misc]
    # the dict form (a model file's fit_state) round-trips, and from_parts takes it too
    as_dict = rec.to_dict()
    assert pm.TrainingRecord.from_dict(as_dict) == rec
    assert "recognition_of" in as_dict and "chains" not in as_dict  # None fields are left out
    assert "velocity" in as_dict and as_dict["velocity"] is None  # ... except these two
    back = pm.PrimitiveLearner.from_parts(dataclasses.replace(chess_model.to_parts(), fit_state=as_dict))
    assert list(back.predict(X[:10])) == list(chess_model.predict(X[:10]))
    changed = rec.replace(granularity=0.5)
    assert changed.granularity == 0.5 and rec.granularity == 1.0
    with pytest.raises(pm.ModelFormatError, match="unknown fields in the fit state: \\['bogus'\\]"):
        pm.TrainingRecord.from_dict(dict(as_dict, bogus=1))
    with pytest.raises(pm.ModelFormatError, match="lacks \\['alpha'\\]"):
        pm.TrainingRecord.from_dict({k: v for k, v in as_dict.items() if k != "alpha"})


def test_a_pickle_is_the_parameters_and_the_parts(chess_model, chess):
    import pickle

    X, _ = chess
    state = chess_model.__getstate__()
    # no derived attribute travels: the record and the core models rebuild them all
    assert set(state) == set(chess_model.get_params(deep=False)) | {"__parts__"}
    assert state["__parts__"]["fit_state"] is chess_model.fit_state_
    back = pickle.loads(pickle.dumps(chess_model))
    assert back.fit_state_ == chess_model.fit_state_
    assert list(back.predict(X)) == list(chess_model.predict(X))
    # pickles of earlier releases: the fit state as a dict beside the model's parts
    old = {k: v for k, v in state.items() if k != "__parts__"}
    old.update(
        fit_state_=chess_model.fit_state_.to_dict(),
        __model_parts__=state["__parts__"]["model"],
        __recognition_parts__=state["__parts__"]["recognition"],
    )
    legacy = pm.PrimitiveLearner.__new__(pm.PrimitiveLearner)
    legacy.__setstate__(old)
    assert legacy.fit_state_ == chess_model.fit_state_
    assert list(legacy.predict(X)) == list(chess_model.predict(X))
    unfitted = pickle.loads(pickle.dumps(pm.PrimitiveLearner(alpha=2.0)))
    assert unfitted.alpha == 2.0 and not hasattr(unfitted, "fit_state_")


def test_the_stream_model_is_the_model_streams_decode_with(chess_model, chess):
    X, _ = chess
    sm = chess_model.stream_model()
    assert isinstance(sm, pm.StreamModel)
    assert sm.n_features == X[0].shape[1] and sm.model_dim == chess_model.n_features_in_
    assert sm.prior is None or len(sm.prior) == len(sm.paths)
    assert sm.primitive_names and all(n in chess_model.primitives_ for n in sm.primitive_names)
    assert all(0 <= s < sm.decoder.n_states for p in sm.paths for s in p)
    # the label rule is the learner's: a decoded training sequence gets its class
    long = np.concatenate(X[:5])
    built = pm.StreamRecognizer(chess_model)
    events = built.push(long) + built.close()
    stream = chess_model.stream()
    assert [repr(e) for e in events] == [repr(e) for e in stream.push(long) + stream.close()]
    actions = [e.name for e in events if e.kind == "action"]
    assert actions == list(chess_model.predict(X[:5]))


def test_a_stream_keeps_its_model_while_the_learner_learns(chess):
    X, y = chess
    learner = pm.PrimitiveLearner(random_state=0).fit(X[:30], y[:30])
    stream = learner.stream()
    before = stream.model
    learner.partial_fit(X[30:], y[30:])
    assert learner.stream_model().decoder is not before.decoder
    assert stream.model is before  # decides with the model it was opened on
    events = stream.push(np.concatenate(X[:3])) + stream.close()
    assert [e.name for e in events if e.kind == "action"] == list(y[:3])


def test_single_process_is_the_same_model_recognising_in_this_process(chess):
    X, y = chess
    learner = pm.PrimitiveLearner(n_jobs=2, verbose=True).fit(X, y)
    local = learner.single_process()
    assert local.n_jobs is None and local.verbose is False
    assert learner.n_jobs == 2 and learner.verbose is True  # unchanged
    assert local.model_ is learner.model_  # shared, not copied
    assert list(local.predict(X[:6])) == list(learner.predict(X[:6]))
    with pytest.raises(pm.NotFittedError):
        pm.PrimitiveLearner().single_process()


def test_structure_says_what_the_model_is(chess_model):
    assert chess_model.structure_ == "actions"


def test_shift_columns_default_is_every_column(chess):
    X, y = chess
    d = X[0].shape[1]
    default = pm.PrimitiveLearner(random_state=0).fit(X, y)
    every = pm.PrimitiveLearner(random_state=0, shift_columns=list(range(d))).fit(X, y)
    assert list(every.predict(X[:6], method="approximate")) == list(
        default.predict(X[:6], method="approximate")
    )
    assert "shift_columns" in default.get_params()
    for bad in ([d], [0, 0], [], "x", [True]):
        with pytest.raises(pm.InvalidInputError, match="shift_columns"):
            pm.PrimitiveLearner(shift_columns=bad).fit(X, y)


def test_the_object_space_learner_translates_the_object_position():
    data = pm.datasets.tabletop(simple={"pr": 2, "pl": 2}, complex={}, n_subjects=2, random_state=0)
    model = pm.ObjectContextLearner(random_state=0).fit(data.X, data.y)
    assert model.object_learner_.shift_columns == [0, 1, 2]
    assert "shift_columns" not in model.get_params()  # not an option of the composed learner
    back = pm.ObjectContextLearner.from_state(model.fit_state())
    assert back.object_learner_.shift_columns == [0, 1, 2]


def test_fit_state_of_takes_lengths_like_fit(chess):
    X, y = chess
    learner = pm.PrimitiveLearner(random_state=0)
    flat, lengths = np.concatenate(X[:20]), [len(x) for x in X[:20]]
    a = learner.fit_state_of(flat, y[:20], lengths=lengths)
    b = learner.fit_state_of(X[:20], y[:20])
    assert [s.digest() for s in a.sequences] == [s.digest() for s in b.sequences]
    assert a.covering() == b.covering()


def _lcs_by_dp(paths: list[list[int]], owners: list[int]) -> int:
    """Alg. 4.2.1 over every pair of paths of different owners: the longest length."""
    best = 0
    for (a, oa), (b, ob) in itertools.combinations(zip(paths, owners), 2):
        if oa == ob:
            continue
        prev = [0] * (len(b) + 1)
        for x in a:
            cur = [0] * (len(b) + 1)
            for j, v in enumerate(b, 1):
                if x == v:
                    cur[j] = prev[j - 1] + 1
                    best = max(best, cur[j])
            prev = cur
    return best


@given(
    st.lists(st.lists(st.integers(0, 4), min_size=1, max_size=12), min_size=1, max_size=5),
    st.data(),
)
def test_longest_common_is_the_longest_substring_two_owners_share(paths, data):
    owners = data.draw(st.lists(st.integers(0, 2), min_size=len(paths), max_size=len(paths)))
    got = pm.longest_common(paths, owners)
    want = _lcs_by_dp(paths, owners)
    if want == 0:
        assert got is None
        return
    assert got is not None and len(got) == want
    holders = {o for p, o in zip(paths, owners) if any(p[i : i + want] == got for i in range(len(p)))}
    assert len(holders) >= 2


def test_longest_common_refuses_what_is_not_a_path():
    with pytest.raises(pm.InvalidInputError, match="state ids"):
        pm.longest_common([[1, -2], [1]])
    with pytest.raises(pm.InvalidInputError, match="state ids"):
        pm.longest_common([["a"], [1]])
    with pytest.raises(pm.InvalidInputError, match="one per path"):
        pm.longest_common([[1], [1]], [0])
