"""Bad input raises InvalidInputError naming the sequence and the problem; never a panic."""

import functools

import numpy as np
import primitives as pm
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st


def line(n=20, d=2):
    return np.c_[np.linspace(0, 10, n), np.zeros((n, d - 1))]


CASES = [
    ([], "empty"),
    ([np.zeros((0, 2))], "sequence 0"),
    ([line(), np.zeros((1, 2))], "sequence 1: has 1 frame"),
    (
        [line(), np.where(np.arange(40).reshape(20, 2) == 7, np.nan, line())],
        "sequence 1: frame 3 dimension 1 is nan",
    ),
    ([line(), np.full((5, 2), np.inf)], "sequence 1: frame 0"),
    ([line(), line(d=3)], "sequence 1: has dimension 3"),
    ([line(), np.array([["a", "b"], ["c", "d"]])], "sequence 1"),
    ("abc", "string"),
    ([line(), np.arange(10.0)], "sequence 1: is 1-D"),
    ([line(), [[1.0, 2.0], [3.0]]], "sequence 1"),
]


@pytest.mark.parametrize("X,needle", CASES)
def test_fit_rejects(X, needle):
    with pytest.raises(pm.InvalidInputError) as e:
        pm.PrimitiveLearner().fit(X)
    assert needle in str(e.value)
    assert isinstance(e.value, ValueError) and isinstance(e.value, pm.PrimitivesError)


def test_lengths_must_sum():
    with pytest.raises(pm.InvalidInputError, match="sum to 30 but X has 20"):
        pm.PrimitiveLearner().fit(line(), lengths=[10, 20])
    with pytest.raises(pm.InvalidInputError, match="positive"):
        pm.PrimitiveLearner().fit(line(), lengths=[20, 0])


def test_labels_must_match():
    with pytest.raises(pm.InvalidInputError, match="2 labels for 1 sequences"):
        pm.PrimitiveLearner().fit([line()], ["a", "b"])


@pytest.mark.parametrize(
    "params,needle",
    [
        ({"covering": "cubes"}, "covering"),
        ({"merge": "blend"}, "merge"),
        ({"grouping": "any"}, "grouping"),
        ({"alpha": -1.0}, "alpha"),
        ({"alpha": float("nan")}, "alpha"),
        ({"theta": 0.0}, "theta"),
        ({"noise": [1.0, 2.0, 3.0]}, "noise"),
        ({"noise": -1.0}, "noise"),
        ({"n_augment": -2}, "n_augment"),
        ({"min_covar": -1.0}, "min_covar"),
        ({"segment_frames": 2.5, "covering": "equal"}, "segment_frames"),
        ({"probabilities": "zipf"}, "probabilities"),
    ],
)
def test_parameters_are_checked_at_fit(params, needle):
    with pytest.raises(pm.InvalidInputError, match=needle):
        pm.PrimitiveLearner(**params).fit([line(), line()])


def test_predict_and_decode_check_dimensions(curves_model):
    with pytest.raises(pm.InvalidInputError, match="sequence 0: has dimension 3"):
        curves_model.predict([np.zeros((5, 3))])
    with pytest.raises(pm.InvalidInputError, match="non-finite|nan"):
        curves_model.decode(np.array([[0.0, np.nan], [1.0, 1.0]]))
    with pytest.raises(pm.InvalidInputError):
        curves_model.predict([np.zeros((0, 2))])
    with pytest.raises(pm.InvalidInputError, match="method"):
        curves_model.predict([np.zeros((5, 2))], method="telepathy")


def test_constant_data_without_alpha():
    with pytest.raises(pm.InvalidInputError, match="zero arc length"):
        pm.PrimitiveLearner().fit([np.ones((10, 2)), np.ones((12, 2))])
    # with an explicit scale, constant sequences are one state each
    m = pm.PrimitiveLearner(alpha=1.0).fit([np.ones((10, 2)), np.ones((12, 2))])
    assert m.n_states_ == 1


def test_single_frame_prediction_is_fine(curves_model, two_curves):
    X, _ = two_curves
    assert curves_model.predict([X[0][:1]]).shape == (1,)


arrays = st.one_of(
    st.lists(
        st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), min_size=0, max_size=4),
        min_size=0,
        max_size=12,
    ),
    st.integers(),
    st.text(max_size=5),
    st.none(),
)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(arrays, min_size=0, max_size=4))
def test_random_input_gives_a_result_or_a_primitives_error(X):
    try:
        m = pm.PrimitiveLearner().fit(X)
    except pm.InvalidInputError as e:
        assert "internal error" not in str(e)
        return
    out = m.predict(X)
    assert len(out) == len(X)
    assert all(isinstance(v, str) for v in out)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-1e6, 1e6), min_size=2, max_size=40), st.integers(1, 3))
def test_random_finite_data_fits_or_errors_cleanly(vals, d):
    """Finite data: a model (the only clean refusal is constant data without alpha)."""
    n = len(vals) // d
    if n < 2:
        return
    x = np.asarray(vals[: n * d]).reshape(n, d)
    try:
        m = pm.PrimitiveLearner().fit([x, x[::-1]])
    except pm.InvalidInputError as e:
        assert "zero arc length" in str(e), str(e)
        return
    lp, states = m.decode(x)
    assert np.isfinite(lp)
    assert m.predict([x]).shape == (1,)


@pytest.mark.parametrize("offset", [0.0, 1e6, 1e9])
def test_large_offsets_keep_the_structure(offset):
    t = np.linspace(0, 1, 80)
    a, b = np.c_[10 * t, 3 * t**2], np.c_[10 * t, -3 * t**2]
    ref = pm.PrimitiveLearner().fit([a, b])
    m = pm.PrimitiveLearner().fit([a + offset, b + offset])
    assert len(m.primitives_) == len(ref.primitives_)
    assert m.n_states_ == ref.n_states_


@pytest.mark.parametrize("scale", [1e-60, 1e-20, 1e20, 1e60])
def test_extreme_scales_give_the_same_model_or_a_clear_error(scale):
    t = np.linspace(0, 1, 80)
    a, b = np.c_[10 * t, 3 * t**2], np.c_[10 * t, -3 * t**2]
    ref = pm.PrimitiveLearner().fit([a, b])
    m = pm.PrimitiveLearner().fit([a * scale, b * scale])
    assert m.n_states_ == ref.n_states_ and len(m.primitives_) == len(ref.primitives_)
    np.testing.assert_allclose(m.means_ / scale, ref.means_, rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize(
    "params",
    [
        {"random_state": -1},
        {"random_state": 2**70},
        {"segment_frames": 2**64, "covering": "equal"},
        {"alpha": 10**400},
        {"n_augment": 10**9},
        {"alpha": 1e-300},
    ],
)
def test_parameter_errors_are_invalid_input(params):
    t = np.linspace(0, 1, 80)
    with pytest.raises(pm.InvalidInputError):
        pm.PrimitiveLearner(**params).fit([np.c_[10 * t, t], np.c_[10 * t, -t]])


def test_decoding_against_unknown_states_is_a_clear_error(curves_model, two_curves):
    with pytest.raises(pm.InvalidInputError, match="state the model does not have"):
        curves_model.model_.decode_paths([two_curves.X[0]], [[999]])
    with pytest.raises(pm.InvalidInputError, match="beam"):
        curves_model.model_.decode_paths([two_curves.X[0]], [[0]], beam=-1.0)
    with pytest.raises(pm.InvalidInputError, match="sequence 0: sequence has dimension 1"):
        curves_model.model_.decode_paths([np.ascontiguousarray(two_curves.X[0][:, :1])], [[0]])


def test_nan_policy_interpolates_occluded_frames(two_curves):
    X, y = two_curves
    holey = [x.copy() for x in X]
    holey[0][5:9, 0] = np.nan  # an occluded marker for four frames
    with pytest.raises(pm.InvalidInputError, match=r"sequence 0: frame 5 dimension 0 is nan"):
        pm.PrimitiveLearner().fit(holey, y)
    m = pm.PrimitiveLearner(nan_policy="interpolate").fit(holey, y)
    ref = pm.PrimitiveLearner().fit(X, y)
    assert m.n_states_ == ref.n_states_
    assert list(m.predict(holey)) == list(y)
    with pytest.raises(pm.InvalidInputError, match="nan_policy"):
        pm.PrimitiveLearner(nan_policy="drop").fit(X, y)
    allnan = [x.copy() for x in X]
    allnan[1][:, 1] = np.nan
    with pytest.raises(pm.InvalidInputError, match="sequence 1: dimension 1 is NaN in every frame"):
        pm.PrimitiveLearner(nan_policy="interpolate").fit(allnan, y)
    inf = [x.copy() for x in X]
    inf[0][3, 0] = np.inf
    with pytest.raises(pm.InvalidInputError, match="inf"):
        pm.PrimitiveLearner(nan_policy="interpolate").fit(inf, y)


@functools.cache
def _fitted_curves():
    X, y = pm.datasets.two_curves(n_per_curve=2, random_state=1)
    return pm.PrimitiveLearner().fit(X, y)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(arrays)
def test_every_entry_point_gives_a_result_or_a_primitives_error(x):
    """Random shapes, dtypes and values thrown at predict, transform, decode, segment,
    score, partial_fit and a stream: a result, or a PrimitivesError with a message."""
    m = _fitted_curves()
    calls = [
        lambda: m.predict([x]),
        lambda: m.predict([x], method="approximate"),
        lambda: m.transform([x]),
        lambda: m.decode(x),
        lambda: m.segment(x),
        lambda: m.score([x], ["curve1"]),
        lambda: m.stream().push(x),
    ]
    for call in calls:
        try:
            call()
        except pm.PrimitivesError as e:
            assert str(e) and "internal error" not in str(e)


@settings(max_examples=200, deadline=None)
@given(st.text(max_size=120))
def test_random_grammar_text_parses_or_errors(text):
    try:
        g = pm.Grammar.from_string(text)
    except pm.InvalidInputError as e:
        assert str(e)
        return
    for probe in (g.terminals[:1], g.terminals[:3]):
        g.parse(probe)
        g.next_symbols(probe)


def test_misaligned_arrays_are_read():
    """Arrays read back from buffers (Dask, Ray, memory maps) may start at any byte."""
    x = np.linspace(0, 1, 120).reshape(60, 2) * [10, 3]
    raw = np.zeros(x.nbytes + 1, dtype=np.uint8)
    odd = np.frombuffer(raw.data, dtype=np.uint8, count=x.nbytes, offset=1).view(np.float64).reshape(60, 2)
    odd[:] = x
    assert not odd.flags.aligned
    m = pm.PrimitiveLearner().fit([x, x[::-1]])
    assert m.decode(odd)[0] == m.decode(x)[0]
    oc = pm.datasets.tabletop(simple={"pr": 2}, complex={}, random_state=0).X[0]
    hand = np.frombuffer(bytearray(oc.hand.nbytes + 1), dtype=np.uint8, count=oc.hand.nbytes, offset=1)
    hand = hand.view(np.float64).reshape(oc.hand.shape)
    hand[:] = oc.hand
    pm.ObjectContextLearner(rate=100.0).fit([(hand, oc.obj), (oc.hand, oc.obj)])
