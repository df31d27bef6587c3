"""The unconstrained decoder: equal to hmmlearn's Viterbi on the same model, batch equal to
serial, beam equal to exact when wide, long sequences without T x N tables."""

import warnings

import numpy as np
import primitives as pm
import pytest


@pytest.fixture(scope="module")
def junction():
    X, y = pm.datasets.junction_paths()
    return X, y, pm.PrimitiveLearner().fit(X, y)


def test_paths_equal_hmmlearn(junction):
    hmm = pytest.importorskip("hmmlearn.hmm")
    X, _, m = junction
    ref = hmm.GaussianHMM(n_components=m.n_states_, covariance_type="full", init_params="", params="")
    ref.n_features = X[0].shape[1]
    ref.startprob_ = m.startprob_
    ref.transmat_ = m.transmat_.toarray()
    ref.means_ = m.means_
    ref.covars_ = m.covars_
    lengths = [len(x) for x in X[:6]]
    stream = np.concatenate(X[:6])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # log(0) of absent transitions
        lp_ref, path_ref = ref.decode(stream, lengths=lengths, algorithm="viterbi")
    lp, path = m.decode(stream, lengths=lengths)
    np.testing.assert_array_equal(path, path_ref)
    assert lp == pytest.approx(lp_ref, rel=1e-9)


def test_batch_equals_serial_and_beam_equals_exact(junction):
    X, _, m = junction
    lengths = [len(x) for x in X]
    lp, path = m.decode(np.concatenate(X), lengths=lengths)
    serial = [m.decode(x) for x in X]
    np.testing.assert_array_equal(path, np.concatenate([p for _, p in serial]))
    assert lp == pytest.approx(sum(v for v, _ in serial))
    wide = pm.PrimitiveLearner(beam=1000.0).fit(X[:1] + X[1:], None)
    np.testing.assert_array_equal(wide.decode(X[0])[1], wide.set_params(beam=None).decode(X[0])[1])


def test_long_sequences_decode_without_huge_tables(junction):
    X, _, m = junction
    # a long sequence: blocked emissions and compact back-pointers (checkpointing is tested in Rust)
    x = np.concatenate([X[0]] * (400_000 // len(X[0]) + 1))[:400_000]
    lp, path = m.decode(x)
    assert path.shape == (400_000,) and np.isfinite(lp)
    with pytest.raises(pm.InvalidInputError):
        m.model_.decode([np.ascontiguousarray(x[:10] / m.scale_)], -1.0)
