"""A labelled pooled ``partial_fit`` leaves its model to be built at the first use
(primitives._deferred): the model is the one the calls build one by one, built once whoever
asks, never a mix of two, and never lost."""

import pickle
import threading

import numpy as np
import primitives as pm
import pytest
from primitives import _deferred
from primitives.experiments.thesis import make_split
from primitives.persistence import to_bytes


@pytest.fixture(scope="module")
def chunks(chess):
    X, y = list(chess.X), [str(v) for v in chess.y]
    cov = pm.PrimitiveLearner().fit(X, y).fit_state().covering()
    order = np.random.default_rng(3).permutation(len(X))
    parts = [([X[i] for i in c], [y[i] for i in c]) for c in np.array_split(order, 5)]
    return X, y, cov, parts


def _learn(cov, parts, use_between=False):
    m = pm.PrimitiveLearner(**cov)
    for X, y in parts:
        m.partial_fit(X, y)
        if use_between:
            assert m.n_states_ > 0  # builds
    return m


def test_the_calls_defer_the_build_and_the_first_use_builds_the_one_fit_model(chunks):
    X, y, cov, parts = chunks
    m = _learn(cov, parts)
    # nothing of an earlier model is left beside the statistics not yet built
    assert _deferred.pending(m) is not None
    assert "model_" not in m.__dict__ and "fit_state_" not in m.__dict__
    assert m.n_features_in_ == X[0].shape[1]
    labels = m.predict(X[:10])  # the first use
    assert _deferred.pending(m) is None and "model_" in m.__dict__
    one = pm.PrimitiveLearner(**cov).fit(X, y)
    assert to_bytes(m) == to_bytes(one)
    assert to_bytes(_learn(cov, parts, use_between=True)) == to_bytes(one)
    assert list(labels) == list(one.predict(X[:10]))


def test_the_model_is_built_once_for_every_reader_and_every_copy(chunks, monkeypatch):
    X, _, cov, parts = chunks
    m = _learn(cov, parts)
    builds = []
    original = _deferred.Deferred._build

    def counted(self, cls):
        builds.append(1)
        return original(self, cls)

    monkeypatch.setattr(_deferred.Deferred, "_build", counted)
    worker = m.single_process()  # a copy of the dictionary, sharing the build
    start = threading.Barrier(4)
    out: list = []

    def read():
        start.wait()
        out.append(tuple(m.predict(X[:20])))

    threads = [threading.Thread(target=read) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(set(out)) == 1 and len(out) == 4
    assert tuple(worker.predict(X[:20])) == out[0]
    assert builds == [1]
    assert worker.model_ is m.model_


def test_a_pickle_or_model_file_of_a_deferred_model_is_the_built_one(chunks, tmp_path):
    X, y, cov, parts = chunks
    m = _learn(cov, parts)
    back = pickle.loads(pickle.dumps(m))
    assert _deferred.pending(back) is None
    assert to_bytes(back) == to_bytes(pm.PrimitiveLearner(**cov).fit(X, y))
    m2 = _learn(cov, parts)
    m2.save(tmp_path / "m.json")
    assert to_bytes(pm.load(tmp_path / "m.json")) == to_bytes(back)


def test_later_calls_stack_on_the_deferred_statistics(chunks):
    X, y, cov, parts = chunks
    m = _learn(cov, parts[:2])
    first = m.predict(X[:5])  # built after two chunks
    assert _deferred.pending(m) is None
    for Xc, yc in parts[2:]:
        m.partial_fit(Xc, yc)
    assert _deferred.pending(m) is not None
    assert len(m.fit_state_.train_labels) == len(X)
    assert to_bytes(m) == to_bytes(pm.PrimitiveLearner(**cov).fit(X, y))
    assert len(first) == 5


def test_set_params_after_a_call_does_not_change_the_model_it_defers(chunks):
    X, _, cov, parts = chunks
    m = _learn(cov, parts)
    m.set_params(probabilities="counts")  # what the next fit would use, not this model
    assert m.probabilities == "counts"
    built = _learn(cov, parts)
    assert m.grammar_.to_string() == built.grammar_.to_string()


def test_fit_replaces_a_deferred_model(chunks):
    X, y, cov, parts = chunks
    m = _learn(cov, parts[:2])
    m.fit(parts[3][0], parts[3][1])
    assert _deferred.pending(m) is None
    assert len(m.fit_state_.train_labels) == len(parts[3][0])


def test_a_build_the_data_make_impossible_gives_back_the_model_before(chunks, monkeypatch):
    X, _, cov, parts = chunks
    m = _learn(cov, parts[:1])
    before = m.n_states_, len(m.fit_state_.train_labels)
    m.partial_fit(*parts[1])

    def impossible(self, state, new_seqs=None):
        raise pm.InvalidInputError("the data's variances exceed the float64 range")

    monkeypatch.setattr(pm.PrimitiveLearner, "_build", impossible)
    with pytest.raises(pm.InvalidInputError, match="back to the one before those calls"):
        m.predict(X[:3])
    monkeypatch.undo()
    assert _deferred.pending(m) is None
    assert (m.n_states_, len(m.fit_state_.train_labels)) == before
    assert len(m.predict(X[:3])) == 3


def test_an_interrupted_build_is_started_again_at_the_next_use(chunks, monkeypatch):
    X, y, cov, parts = chunks
    m = _learn(cov, parts)
    original = pm.PrimitiveLearner._build
    calls = []

    def interrupted_once(self, state, new_seqs=None):
        calls.append(1)
        if len(calls) == 1:
            raise KeyboardInterrupt
        return original(self, state, new_seqs)

    monkeypatch.setattr(pm.PrimitiveLearner, "_build", interrupted_once)
    with pytest.raises(KeyboardInterrupt):
        _ = m.n_states_
    assert _deferred.pending(m) is not None
    assert to_bytes(m) == to_bytes(pm.PrimitiveLearner(**cov).fit(X, y))
    assert len(calls) == 2


def test_unlabelled_calls_build_at_once(chunks):
    X, _, cov, parts = chunks
    m = pm.PrimitiveLearner(**cov)
    m.partial_fit(parts[0][0])
    m.partial_fit(parts[1][0])
    assert _deferred.pending(m) is None and "model_" in m.__dict__


def test_labels_stay_required_while_the_build_is_deferred(chunks):
    _, _, cov, parts = chunks
    m = _learn(cov, parts[:2])
    with pytest.raises(pm.InvalidInputError, match="fitted with labels"):
        m.partial_fit(parts[2][0])
    assert _deferred.pending(m) is not None


def test_object_context_classes_follow_the_deferred_object_learner():
    sp = make_split(0)
    demos, labels = sp.take(sp.train)
    demos, labels = list(demos), [str(v) for v in labels]
    one = pm.ObjectContextLearner().fit(demos, labels)
    cov = one.fit_state().covering()
    m = pm.ObjectContextLearner(**cov)
    half = len(demos) // 2
    m.partial_fit(demos[:half], labels[:half])
    m.partial_fit(demos[half:], labels[half:])
    assert _deferred.pending(m.object_learner_) is not None
    assert list(m.classes_) == sorted(set(labels))
    assert to_bytes(m) == to_bytes(pm.ObjectContextLearner(**cov).fit(demos, labels))
