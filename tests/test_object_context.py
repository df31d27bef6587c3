"""Object context, recognition and the tabletop study (thesis Ch. 5)."""

import math
import pickle

import numpy as np
import primitives as pm
import pytest
from primitives.experiments import thesis


@pytest.fixture(scope="module")
def split():
    return thesis.make_split(0)


@pytest.fixture(scope="module")
def model(split):
    return thesis.fit_object_model(split)


def test_tabletop_follows_table_5_1():
    ds = pm.datasets.tabletop()
    counts = {lab: int(np.sum(ds.y == lab)) for lab in set(ds.y)}
    assert counts["pl"] == 64 and counts["md"] == 42 and counts["pf-pl"] == 6 and counts["pd-ml-pd"] == 2
    assert len(ds) == 381 + 29
    assert len({i["subject"] for i in ds.info}) == 13
    d = ds.X[0]
    assert d.hand.shape[1] == 3 and d.obj.shape == (len(d.hand), 3)
    assert d.segments[0].name == "approach" and d.segments[-1].name == "retrieve"
    assert d.segments[0].start == 0 and d.segments[-1].stop == len(d.hand)
    four = pm.datasets.tabletop(simple={"pr": 2}, complex={}, orientation=True)
    assert four.X[0].obj.shape[1] == 4
    again = pm.datasets.tabletop(simple={"pr": 2}, complex={})
    np.testing.assert_array_equal(
        again.X[1].hand, pm.datasets.tabletop(simple={"pr": 2}, complex={}).X[1].hand
    )


def test_recognition_floors(model, split):
    demos, y = split.take(split.test)
    exact = model.score(demos, y)
    approx = model.score(demos, y, "approximate")
    strict = model.score(demos, y, strict=True)
    print(f"tabletop exact {exact:.3f} approximate {approx:.3f} strict {strict:.3f}")
    assert exact >= 0.95
    assert approx >= 0.9
    # the thesis's literal path matching works on pooled models too: every demonstration of
    # an action follows a prefix of the action's path
    assert strict >= 0.9


def test_complex_sequences_split_into_actions(model, split):
    demos, y = split.take(split.complex_)
    pred = model.predict(demos, "approximate")
    acc = float(np.mean(pred == y))
    print(f"complex sequences (approximate): {acc:.3f}")
    assert acc >= 0.7
    assert any("-" in p for p in pred)
    # a sequence recognised right names its actions in order, one per part of its label
    right = [i for i in range(len(demos)) if pred[i] == y[i]]
    assert right
    for i in right[:3]:
        assert [a.name for a in model.recognise(demos[i])] == y[i].split("-")


def test_hand_only_baseline_is_clearly_worse(model, split):
    demos, y = split.take(split.train)
    tdemos, ty = split.take(split.test)
    hand = pm.PrimitiveLearner().fit([d.hand for d in demos], y).score([d.hand for d in tdemos], ty)
    assert hand < model.score(tdemos, ty) - 0.2


def test_segment_induces_the_hand_segmentation(model, split):
    from primitives import evaluate

    errs = []
    for i in split.test[:20]:
        d = split.demos[i]
        segs = model.segment(d)
        assert segs[0].name == "approach" and segs[0].start == 0
        assert segs[-1].name == "retrieve" and segs[-1].stop == len(d.hand)
        assert all(a.stop == b.start for a, b in zip(segs[:-1], segs[1:]))
        inner = [s for s in segs[1:-1]]
        assert inner and all(s.name.startswith("p") for s in inner)
        ours = [segs[0], pm.Segment("act", inner[0].start, inner[-1].stop), segs[-1]]
        errs.append(
            evaluate.boundary_error(
                ours,
                [d.segments[0], pm.Segment("act", d.segments[1].start, d.segments[-2].stop), d.segments[-1]],
            )
        )
    assert np.mean(errs) < 20, errs


def test_transform_gives_object_space_paths(model, split):
    demos, _ = split.take(split.test[:5])
    paths = model.transform(demos)
    assert len(paths) == 5 and all(isinstance(p, tuple) and p for p in paths)


def test_order_of_the_data_does_not_matter(split):
    demos, y = split.take(split.train[::3])
    a = pm.ObjectContextLearner(rate=100.0).fit(demos, y)
    perm = np.random.default_rng(5).permutation(len(demos))
    b = pm.ObjectContextLearner(rate=100.0).fit([demos[i] for i in perm], y[perm])
    back = np.argsort(perm)
    assert a.object_learner_.primitives_ == b.object_learner_.primitives_
    assert [b.object_learner_.paths_[back[k]] for k in range(len(demos))] == a.object_learner_.paths_


def test_partial_fit_learns_without_earlier_data(split):
    demos, y = split.take(split.train)
    tdemos, ty = split.take(split.test)
    m = pm.ObjectContextLearner(rate=100.0)
    for part in np.array_split(np.arange(len(demos)), 3):
        m.partial_fit([demos[i] for i in part], y[part])
    assert len(m.object_learner_.paths_) == len(demos)
    assert m.score(tdemos, ty) >= 0.85


def test_chunked_partial_fit_writes_the_file_of_one_fit(split):
    """Default detection, the covering given: chunks in another order end in the model file
    one fit writes, and the inner learner keeps its parameters (the first call once set its
    detection to "online")."""
    from primitives.persistence import to_bytes

    demos, y = split.take(split.train[::2])
    cov = pm.ObjectContextLearner(rate=100.0).fit(demos, y).fit_state().covering()
    one = pm.ObjectContextLearner(rate=100.0, **cov).fit(demos, y)
    m = pm.ObjectContextLearner(rate=100.0, **cov)
    for part in np.array_split(np.random.default_rng(3).permutation(len(demos)), 4):
        m.partial_fit([demos[i] for i in part], y[part])
    assert m.object_learner_.get_params() == one.object_learner_.get_params()
    assert to_bytes(m) == to_bytes(one)


def _same_model(a, b):
    a, b = a.object_learner_, b.object_learner_
    np.testing.assert_array_equal(a.means_, b.means_)
    np.testing.assert_array_equal(a.covars_, b.covars_)
    assert (a.transmat_ != b.transmat_).nnz == 0
    np.testing.assert_equal(a.theta_, b.theta_)  # NaN for pooled models: no KL threshold
    assert a.primitives_ == b.primitives_
    assert a.shared_primitives_ == b.shared_primitives_


@pytest.mark.parametrize("pooling", ["type", "none"])
def test_chunked_partial_fit_equals_one_fit_in_any_order(split, model, pooling):
    """Sec. 5.6.3: the primitives depend on the data, not on its order or chunking. With the
    derived quantities that cover the data fixed (threshold, alpha, noise, segment frames),
    every chunking and
    order gives the bit-identical model of one fit (with online detection for the thesis's
    per-demonstration models)."""
    demos, y = split.take(split.train[::2])
    inner = model.object_learner_
    params = dict(
        rate=100.0,
        velocity_threshold=model.velocity_threshold_,
        alpha=inner.alpha_,
        noise=inner.noise_.tolist(),
        segment_frames=int(inner.fit_state_.segment_frames),
        detection="online",
        pooling=pooling,
    )
    one = pm.ObjectContextLearner(**params).fit(demos, y)
    rng = np.random.default_rng(1)
    for n_chunks in (2, 7, 20):
        perm = rng.permutation(len(demos))
        m = pm.ObjectContextLearner(**params)
        for part in np.array_split(perm, n_chunks):
            m.partial_fit([demos[i] for i in part], y[part])
        _same_model(one, m)
        # the same sequences got the same paths, wherever they came in
        back = np.argsort(perm)
        assert [m.object_learner_.paths_[back[k]] for k in range(len(demos))] == one.object_learner_.paths_
    # the model keeps per-sequence statistics (segments or chains), never frames
    st = m.object_learner_.fit_state_
    kept = st.segments["lens"] if pooling == "type" else st.chains["lens"]
    assert len(kept) == len(demos)
    assert sum(kept) < sum(len(d.hand) for d in demos) / 5


def test_greedy_partial_fit_keeps_no_covering_chains(split):
    demos, y = split.take(split.train[::4])
    m = pm.ObjectContextLearner(rate=100.0, incremental="greedy", pooling="none")
    for part in np.array_split(np.arange(len(demos)), 3):
        m.partial_fit([demos[i] for i in part], y[part])
    assert m.object_learner_.fit_state_.chains is None
    assert len(m.object_learner_.paths_) == len(demos)
    tdemos, ty = split.take(split.test[::3])
    assert m.score(tdemos, ty) >= 0.8


def test_every_learner_parameter_reaches_the_object_learner():
    from primitives.learner import PrimitiveLearner

    # all but shift_columns: the object-space learner translates the object's position
    shared = set(PrimitiveLearner().get_params()) - {"shift_columns"}
    assert shared <= set(pm.ObjectContextLearner().get_params())
    assert "shift_columns" not in pm.ObjectContextLearner().get_params()
    demos = [_demo(), _demo()]
    m = pm.ObjectContextLearner(rate=100.0, detection="online", beam=300.0, merge="moment").fit(demos)
    inner = m.object_learner_.get_params()
    assert inner["detection"] == "online" and inner["beam"] == 300.0 and inner["merge"] == "moment"


def test_the_keyword_form_takes_exactly_the_learner_parameters_with_their_defaults():
    import inspect

    from primitives.learner import PrimitiveLearner

    # one list of parameters, PrimitiveLearner's: the signature shows them with its defaults
    sig = inspect.signature(pm.ObjectContextLearner)
    for name, p in inspect.signature(PrimitiveLearner).parameters.items():
        if name != "shift_columns":  # the object's position, not an option (see _OBJECT_POSITION)
            assert sig.parameters[name].default == p.default or name == "n_jobs", name
    assert pm.ObjectContextLearner().get_params()["alpha"] is None
    assert (
        repr(pm.ObjectContextLearner(alpha=3.0, rate=100.0)) == "ObjectContextLearner(alpha=3.0, rate=100.0)"
    )
    with pytest.raises(TypeError, match="unexpected keyword arguments: alphaa"):
        pm.ObjectContextLearner(alphaa=1.0)


def test_online_primitive_detection(split):
    demos, y = split.take(split.train)
    m = pm.ObjectContextLearner(rate=100.0, detection="online").fit(demos, y)
    tdemos, ty = split.take(split.test)
    assert m.score(tdemos, ty) >= 0.85


def test_pickle_and_save(model, split, tmp_path):
    demos, y = split.take(split.test[:30])
    back = pickle.loads(pickle.dumps(model))
    assert list(back.predict(demos, "approximate")) == list(model.predict(demos, "approximate"))
    model.save(tmp_path / "ocl.prim")
    loaded = pm.load(tmp_path / "ocl.prim")
    assert isinstance(loaded, pm.ObjectContextLearner)
    assert list(loaded.predict(demos)) == list(model.predict(demos))
    assert list(loaded.predict(demos, "approximate")) == list(model.predict(demos, "approximate"))


def _demo(T=200, k=3):
    t = np.linspace(0, 1, T)
    obj = np.zeros((T, k))
    obj[:, 0] = 200 * (10 * t**3 - 15 * t**4 + 6 * t**5)
    hand = obj[:, :3] + 5.0
    return hand, obj


@pytest.mark.parametrize(
    "mutate,needle",
    [
        (lambda h, o: (h[:-5], o), "hand has 195 frames but obj has 200"),
        (lambda h, o: (h, o[:, :2]), "at least the 3 position columns"),
        (lambda h, o: (h, np.zeros_like(o)), "never moves"),
        (
            lambda h, o: (h, np.where(np.arange(o.size).reshape(o.shape) == 30, np.nan, o)),
            "obj frame 10 column 0 is nan",
        ),
        (lambda h, o: (h[:, :2], o), "hand must have 3 columns"),
        (lambda h, o: ("hand", o), "string"),
    ],
)
def test_bad_demonstrations_are_named(mutate, needle):
    good = _demo()
    bad = mutate(*_demo())
    with pytest.raises(pm.InvalidInputError, match=needle) as e:
        pm.ObjectContextLearner(rate=100.0).fit([good, bad])
    assert "demonstration 1" in str(e.value)


from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.integers(0, 40),
    st.integers(0, 40),
    st.integers(0, 5),
    st.sampled_from([0.0, 1e-3, 1.0, 1e3, np.nan, np.inf]),
    st.integers(0, 2**32 - 1),
)
def test_random_demonstrations_give_a_result_or_a_clean_error(t_hand, t_obj, k, value, seed):
    rng = np.random.default_rng(seed)
    hand = rng.normal(size=(t_hand, 3))
    with np.errstate(invalid="ignore", over="ignore"):
        obj = np.cumsum(rng.normal(size=(t_obj, k)) * value, axis=0) if k else np.zeros((t_obj, 0))
    good = _demo()
    try:
        m = pm.ObjectContextLearner(rate=100.0).fit([good, (hand, obj)])
    except pm.InvalidInputError as e:
        assert "internal error" not in str(e) and "demonstration" in str(e)
        return
    assert m.predict([good, (hand, obj)]).shape == (2,)


def test_stream_grammar_parses_segmented_recordings(model, split):
    """The segment tokens of several manipulations in a row parse as one stream."""
    g = model.stream_grammar(0.5)
    tokens, ok = [], 0
    for i in split.test[:6]:
        names = [s.name for s in model.segment(split.demos[i])]
        ok += model.grammar_.accepts(names[1:-1])
        tokens.extend(names)
    assert ok == 6
    assert g.accepts(tokens) and g.logprob(tokens) > -math.inf
    assert not g.accepts(tokens[:-1])


def test_the_composed_form_equals_the_keyword_form(tmp_path):
    import pickle

    from sklearn.base import clone

    data = pm.datasets.tabletop(simple={"pr": 6, "pf": 6}, complex={}, random_state=1)
    demos, y = list(data.X), list(data.y)
    composed = pm.ObjectContextLearner(learner=pm.PrimitiveLearner(granularity="derived"), rate=100.0)
    keyword = pm.ObjectContextLearner(granularity="derived", rate=100.0)
    composed.fit(demos, y)
    keyword.fit(demos, y)
    assert list(composed.predict(demos)) == list(keyword.predict(demos))
    assert composed.object_learner_.n_states_ == keyword.object_learner_.n_states_
    assert composed.learner.get_params()["granularity"] == "derived"
    assert not hasattr(composed.learner, "model_"), "the template is cloned, never fitted"
    params = composed.get_params(deep=True)
    assert params["learner__granularity"] == "derived" and params["learner__alpha"] is None
    c = clone(composed).set_params(learner__alpha=25.0)
    assert c.learner.alpha == 25.0 and composed.learner.alpha is None
    c.fit(demos, y)
    assert c.object_learner_.alpha_ == 25.0
    back = pm.load(_saved(composed, tmp_path))
    assert back.learner.granularity == "derived"
    assert list(back.predict(demos)) == list(composed.predict(demos))
    assert list(pickle.loads(pickle.dumps(composed)).predict(demos)) == list(composed.predict(demos))
    with pytest.raises(pm.InvalidInputError, match="in learner= or as keywords, not both: alpha"):
        pm.ObjectContextLearner(learner=pm.PrimitiveLearner(), alpha=3.0).fit(demos, y)
    online = pm.ObjectContextLearner(learner=pm.PrimitiveLearner(pooling="none"), rate=100.0)
    online.partial_fit(demos[:6], y[:6])
    # the first call starts the thesis's online detection, as PrimitiveLearner.partial_fit
    # does, without changing any learner's parameters
    assert online.object_learner_.detection == "batch" and online.learner.detection == "batch"
    ref = pm.ObjectContextLearner(learner=pm.PrimitiveLearner(pooling="none", detection="online"), rate=100.0)
    assert online.object_learner_.paths_ == ref.fit(demos[:6], y[:6]).object_learner_.paths_


def _saved(model, folder):
    path = str(folder / "m.prim")
    model.save(path)
    return path
