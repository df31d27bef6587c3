"""Learning and recognition on one estimator from several threads: each call sees the old
model or the new one, never a mix, and no learning call is lost."""

import pickle
import threading

import numpy as np
import primitives as pm
import pytest


def _hammer(n_threads, rounds, learn, read):
    """Runs ``n_threads`` threads that alternate ``learn(thread, round)`` and ``read()``;
    returns what every call raised that is not a PrimitivesError."""
    failures = []
    start = threading.Barrier(n_threads)

    def work(i):
        start.wait()
        for k in range(rounds):
            try:
                learn(i, k) if (i + k) % 2 else read()
            except pm.PrimitivesError:
                pass
            except Exception as e:  # the defect this file guards against
                failures.append(repr(e))

    threads = [threading.Thread(target=work, args=(i,)) for i in range(n_threads)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return failures


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_six_threads_alternating_predict_and_partial_fit(chess):
    X, y = list(chess.X), list(chess.y)
    first, rest = (X[:20], y[:20]), (X[20:], y[20:])
    m = pm.PrimitiveLearner().fit(*first)
    batches = [(rest[0][j::30], rest[1][j::30]) for j in range(30)]
    taken = iter(range(len(batches)))
    lock = threading.Lock()

    def learn(i, k):
        with lock:
            j = next(taken)
        m.partial_fit(*batches[j])

    def read():
        assert len(m.predict(X[:30])) == 30
        m.segment(X[0])
        m.transform(X[:5])

    rounds = 10  # 6 threads x 5 learning rounds = the 30 batches
    failures = _hammer(6, rounds, learn, read)
    assert failures == []
    # every batch landed: the model is the one the same calls give one after another
    assert len(m.fit_state_.train_labels) == len(X)
    sequential = pm.PrimitiveLearner().fit(*first)
    for b in batches:
        sequential.partial_fit(*b)
    assert m.n_states_ == sequential.n_states_
    np.testing.assert_array_equal(m.means_, sequential.means_)
    assert list(m.predict(X)) == list(sequential.predict(X))


def test_a_failed_partial_fit_leaves_the_model_as_it_was(two_curves):
    X, y = two_curves
    m = pm.PrimitiveLearner().fit(X, y)
    before = pickle.dumps(m)
    with pytest.raises(pm.InvalidInputError):
        m.partial_fit([X[0][:, :1]], [y[0]])  # one dimension fewer
    assert pickle.dumps(m) == before


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_recognition_started_before_learning_finishes_on_the_old_model(chess):
    X, y = list(chess.X), list(chess.y)
    m = pm.PrimitiveLearner().fit(X[:20], y[:20])
    stream = m.stream()  # made on the model of 20 demonstrations
    n_before = m.n_states_
    m.partial_fit(X[20:], y[20:])
    assert m.n_states_ != n_before
    events = stream.push(np.concatenate(X[:3])) + stream.close()
    assert any(e.kind == "action" for e in events)


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_object_context_learner_across_threads():
    data = pm.datasets.tabletop(simple={"mr": 10, "pr": 10}, complex={}, random_state=1)
    X, y = list(data.X), list(data.y)
    m = pm.ObjectContextLearner().fit(X[:8], y[:8])
    batches = [([X[j]], [y[j]]) for j in range(8, len(X))]
    taken = iter(range(len(batches)))
    lock = threading.Lock()

    def learn(i, k):
        with lock:
            j = next(taken, None)
        if j is not None:
            m.partial_fit(*batches[j])

    def read():
        m.predict(X[:6])
        m.segment(X[0])

    assert _hammer(4, 12, learn, read) == []
    assert len(m.gates_) == len(X)
    pickle.loads(pickle.dumps(m)).predict(X[:2])
