"""Velocity features: scalar signals get their causal velocity by default, computed frame by
frame in streams exactly as on whole recordings, kept by model files and fit states."""

import numpy as np
import primitives as pm
import pytest
from primitives import _features, persistence


def _gestures(n=6, seed=0):
    # up-then-down and down-then-up over the same values: told apart only by direction
    rng = np.random.default_rng(seed)
    X, y = [], []
    for i in range(n):
        t = np.linspace(0, 1, 80 + 4 * i)
        up = np.where(t < 0.5, t, 1 - t) * 2
        for name, sig in (("rise-fall", up), ("fall-rise", 1 - up)):
            X.append((sig + 0.01 * rng.normal(size=t.size))[:, None])
            y.append(name)
    return X, y


def test_online_velocity_equals_the_whole_recording():
    x = np.random.default_rng(1).normal(size=(50, 2)).cumsum(axis=0)
    whole = _features.with_velocity(x, 5, [2.0, 3.0])
    online = _features.Online(5, [2.0, 3.0])
    parts = [online.push(x[a:b]) for a, b in ((0, 1), (1, 7), (7, 30), (30, 50))]
    np.testing.assert_array_equal(np.vstack(parts), whole)
    gap = _features.Online(5, [1.0, 1.0]).push(np.array([[0.0, 0.0], [np.nan, 1.0], [1.0, 1.0]]))
    assert np.isnan(gap[1]).all() and np.isfinite(gap[[0, 2]]).all()


def test_scalar_signals_get_velocity_and_it_tells_direction():
    X, y = _gestures()
    m = pm.PrimitiveLearner().fit(X, y)
    assert m.n_features_in_ == 1 and m.means_.shape[1] == 2
    assert m.fit_state_.velocity["window"] == 5
    assert list(m.predict(X)) == y
    plain = pm.PrimitiveLearner(features="positions").fit(X, y)
    assert plain.means_.shape[1] == 1 and plain.fit_state_.velocity is None
    two_d = pm.PrimitiveLearner().fit([np.c_[x, x] for x in X], y)
    assert two_d.means_.shape[1] == 2, "auto adds velocity to scalar signals only"
    forced = pm.PrimitiveLearner(features="velocity").fit([np.c_[x, x] for x in X], y)
    assert forced.means_.shape[1] == 4
    with pytest.raises(pm.InvalidInputError, match="has dimension 2 but the model was fitted on 1"):
        m.predict([np.c_[X[0], X[0]]])
    with pytest.raises(pm.InvalidInputError, match="features"):
        pm.PrimitiveLearner(features="speed").fit(X, y)
    with pytest.raises(pm.InvalidInputError, match="velocity_scale"):
        pm.PrimitiveLearner(velocity_scale=-1.0).fit(X, y)


def test_streams_files_and_fit_states_keep_the_velocity():
    X, y = _gestures()
    m = pm.PrimitiveLearner().fit(X, y)
    session = np.vstack([X[0], X[1] + (X[0][-1] - X[1][0]), X[2] + (X[0][-1] - X[2][0])])
    events = []
    s = m.stream()
    for a in range(0, len(session), 13):
        events += s.push(session[a : a + 13])
    events += s.close()
    whole = m.stream()
    assert events == whole.push(session) + whole.close()
    assert any(e.kind == "action" for e in events)
    again = persistence.from_bytes(persistence.to_bytes(m))
    assert list(again.predict(X)) == list(m.predict(X)) and again.fit_state_.velocity == m.fit_state_.velocity
    cov = m.fit_state().covering()
    assert cov["velocity_scale"] == m.fit_state_.velocity["scale"]
    parts = [pm.PrimitiveLearner(**cov).fit(X[a:b], y[a:b]).fit_state() for a, b in ((0, 5), (5, 12))]
    one = pm.PrimitiveLearner(**cov).fit(X, y)
    merged = pm.PrimitiveLearner.from_state(sum(parts))
    assert np.asarray(merged.means_).tobytes() == np.asarray(one.means_).tobytes()


def test_stream_log_probabilities_count_every_modelled_column():
    X, y = _gestures()
    small = pm.PrimitiveLearner().fit(X, y)
    big = pm.PrimitiveLearner().fit([x * 1024.0 for x in X], y)  # a power of two: exact
    session = np.vstack([X[0], X[1] + (X[0][-1] - X[1][0])])
    a, b = small.stream(), big.stream()
    ea = a.push(session) + a.close()
    eb = b.push(session * 1024.0) + b.close()
    assert [(e.kind, e.name, e.start, e.stop) for e in ea] == [(e.kind, e.name, e.start, e.stop) for e in eb]
    for u, v in zip(ea, eb):
        # densities in the data's units: 2 modelled columns (the signal and its velocity)
        assert v.logprob == pytest.approx(
            u.logprob - (u.stop - u.start) * 2 * np.log(1024.0), rel=1e-9, abs=1e-6
        )
