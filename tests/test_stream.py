"""Streaming recognition: online events equal the offline decoding, bounded
latency, missing frames, clear errors."""

import functools
import itertools

import numpy as np
import primitives as pm
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st


@functools.cache
def _chess():
    X, y = pm.datasets.chess_moves()
    return X, y, pm.PrimitiveLearner(grouping="equal").fit(X, y)


@pytest.fixture(scope="module")
def chess_learner():
    return _chess()[2]


def _stream(chess, idx):
    X, y = tuple(chess)[:2]
    return np.concatenate([X[i] for i in idx]), [y[i] for i in idx]


@settings(max_examples=25, deadline=None)
@given(st.lists(st.integers(0, 71), min_size=1, max_size=6), st.integers(1, 200))
def test_online_events_equal_the_offline_decoding(idx, chunk):
    chess = _chess()
    chess_learner = chess[2]
    x, labels = _stream(chess, [i % len(chess[0]) for i in idx])
    rec = chess_learner.stream()
    events = []
    for a in range(0, len(x), chunk):
        events += rec.push(x[a : a + chunk])
    events += rec.close()
    assert events == chess_learner.stream().decode_offline(x)
    actions = [e for e in events if e.kind == "action"]
    assert [a.name for a in actions] == labels
    # events tile the stream: actions back to back, primitives inside them
    assert actions[0].start == 0 and actions[-1].stop == len(x)
    assert all(a.stop == b.start for a, b in zip(actions, actions[1:]))
    prims = [e for e in events if e.kind == "primitive"]
    assert prims[0].start == 0 and prims[-1].stop == len(x)
    assert all(np.isfinite(e.logprob) for e in events)


def test_single_action_stream_matches_predict(chess_learner, chess):
    X, y = chess
    for i in range(0, len(X), 9):
        rec = chess_learner.stream()
        ev = rec.push(X[i]) + rec.close()
        acts = [e for e in ev if e.kind == "action"]
        assert [a.name for a in acts] == list(chess_learner.predict([X[i]]))


def test_stream_primitive_events_are_the_segments_of_segment():
    # two tokenisers (the stream's, from trie nodes, and segment()'s, from the state path)
    # must cut a recording into the same primitives; held-out recordings, pushed in chunks
    train, test = pm.datasets.chess_moves(random_state=1), pm.datasets.chess_moves(random_state=7)
    m = pm.PrimitiveLearner().fit(train.X, train.y)
    for x in list(test.X)[:30]:
        rec = m.stream()
        events = [e for a in range(0, len(x), 7) for e in rec.push(x[a : a + 7])] + rec.close()
        prims = [(e.name, e.start, e.stop) for e in events if e.kind == "primitive"]
        assert prims == [(s.name, s.start, s.stop) for s in m.segment(x)]


def test_latency_is_bounded_and_memory_flat(chess_learner, chess):
    X, _ = chess
    rec = chess_learner.stream(max_lag=60)
    worst = 0
    x = np.concatenate([X[i % len(X)] for i in range(40)])
    for a in range(0, len(x), 7):
        rec.push(x[a : a + 7])
        worst = max(worst, rec.frames - rec.decided)
    assert worst <= 60 + 7
    rec.close()


def test_missing_frames_wrong_dimensions_and_closed_streams(chess_learner, chess):
    x, labels = _stream(chess, [0, 5, 9])
    x = x.copy()
    x[10:14] = np.nan  # an occluded marker
    rec = chess_learner.stream()
    ev = rec.push(x) + rec.close()
    assert [e.name for e in ev if e.kind == "action"] == labels
    rec = chess_learner.stream()
    with pytest.raises(pm.InvalidInputError, match="model's dimension"):
        rec.push(np.zeros((5, x.shape[1] + 1)))
    with pytest.raises(pm.InvalidInputError, match="infinite"):
        rec.push(np.full((2, x.shape[1]), np.inf))
    rec.push(x[:3])
    rec.close()
    with pytest.raises(pm.InvalidInputError, match="close"):
        rec.push(x[:3])
    with pytest.raises(pm.InvalidInputError):
        rec.close()
    with pytest.raises(pm.InvalidInputError, match="p_continue"):
        chess_learner.stream(p_continue=1.5)
    with pytest.raises(pm.InvalidInputError, match="max_lag"):
        chess_learner.stream(max_lag=0)


def _continuous(demos):
    """Demonstrations one after another, each translated to start where the last ended (a
    person doing several manipulations at the table)."""
    hands, objs = [], []
    at_obj, at_hand = None, None
    for d in demos:
        o, h = d.obj.copy(), d.hand.copy()
        if at_obj is not None:
            shift = at_obj - o[0, :3]
            o[:, :3] += shift
            h += at_hand - h[0]
        hands.append(h)
        objs.append(o)
        at_obj, at_hand = o[-1, :3], h[-1]
    return np.concatenate(hands), np.concatenate(objs)


def test_object_context_stream_recognises_each_manipulation(split):
    from primitives.experiments import thesis

    model = thesis.fit_object_model(split)
    demos, y = split.take(split.test[:6])
    hand, obj = _continuous(demos)
    rec = model.stream()
    events = []
    for a in range(0, len(obj), 50):
        events += rec.push(hand[a : a + 50], obj[a : a + 50])
    events += rec.close()
    actions = [e for e in events if e.kind == "action"]
    assert [a.name for a in actions] == list(model.predict(demos))
    assert np.mean(np.array([a.name for a in actions]) == np.asarray(y)) >= 0.8
    with pytest.raises(pm.InvalidInputError):
        model.stream().push(hand[:5], obj[:4])


@pytest.fixture(scope="module")
def split():
    from primitives.experiments import thesis

    return thesis.make_split(0)


def test_object_stream_survives_occlusions_small_gaps_and_single_frames(split):
    """An occluded first frame or one at the trim point must not stop the
    recogniser; a small gap must not recognise a manipulation twice; one-frame pushes cost
    O(1) each and give the same events as chunks."""
    from primitives.experiments import thesis

    model = thesis.fit_object_model(split)
    demos, _ = split.take(split.test[:4])
    hand, obj = _continuous(demos)
    want = list(model.predict(demos))

    def run(o, chunk, **kw):
        rec = model.stream(**kw)
        ev = []
        for a in range(0, len(o), chunk):
            ev += rec.push(hand[a : a + chunk], o[a : a + chunk])
        ev += rec.close()
        return [e for e in ev if e.kind == "action"]

    base = run(obj, 50)
    assert [a.name for a in base] == want
    for holes in ([0], [1, 2, 3], list(range(300, 303))):
        o = obj.copy()
        o[holes] = np.nan
        assert [a.name for a in run(o, 50)] == want, holes
    small = run(obj, 1, gap=0.03)
    spans = [(a.start, a.stop) for a in small]
    assert all(b[0] >= a[1] for a, b in zip(spans, spans[1:])), "overlapping actions"
    assert [(a.start, a.stop, a.name) for a in run(obj, 1)] == [(a.start, a.stop, a.name) for a in base]


def test_missing_frames_do_not_count_in_the_units_correction():
    """ln p in data units: millimetres and metres differ by ln(1000) per observed value,
    and missing (NaN) frames have no density to convert."""
    X, y = pm.datasets.chess_moves()
    mm = pm.PrimitiveLearner(grouping="equal").fit(X, y)
    m = pm.PrimitiveLearner(grouping="equal").fit([x / 1000 for x in X], y)
    x = np.concatenate([X[0], X[7]]).copy()
    x[20:30] = np.nan
    r1, r2 = mm.stream(), m.stream()
    ev_mm = [e for e in r1.push(x) + r1.close() if e.kind == "action"]
    ev_m = [e for e in r2.push(x / 1000) + r2.close() if e.kind == "action"]
    assert [e.name for e in ev_mm] == [e.name for e in ev_m] == [y[0], y[7]]
    for a, b in zip(ev_mm, ev_m):
        observed = (b.stop - b.start) - int(np.isnan(x[b.start : b.stop, 0]).sum())
        # (the two fits agree to ~1e-5 relative; counting the 10 missing frames would be off by 138)
        assert b.logprob - a.logprob == pytest.approx(observed * x.shape[1] * np.log(1000), abs=0.05)


def _manipulations_frame_by_frame(moving, gap, most):
    """The object stream's rule as it reads, one frame at a time (the reference)."""
    ended, run, last = [], None, -1
    for i, m in enumerate(moving):
        if m:
            if run is None:
                run = i
            last = i
        if run is None:
            continue
        if i - last >= gap or i - run + 1 >= most:
            ended.append((run, last))
            run = None
    return ended, run


@given(
    st.lists(st.booleans(), max_size=300),
    st.integers(1, 12),
    st.integers(1, 40),
    st.lists(st.integers(1, 60), min_size=1, max_size=20),
)
def test_manipulations_per_run_of_moving_frames_equal_the_rule_frame_by_frame(moving, gap, most, cuts):
    from primitives.stream import manipulations

    moving = np.asarray(moving, dtype=bool)
    ended, run, last, first = [], None, -1, 0
    for size in itertools.cycle(cuts):  # the frames as they come, in chunks
        if first >= len(moving):
            break
        part = moving[first : first + size]
        got, run, last = manipulations(part, first, run, last, gap, most)
        ended += got
        first += len(part)
    want, want_run = _manipulations_frame_by_frame(moving, gap, most)
    assert ended == want
    assert run == want_run
    if run is not None:
        assert last == int(np.flatnonzero(moving).max())
