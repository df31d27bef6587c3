"""Where a pooled model shares states between types, recognition decodes with every type's
own states (primcore::pool::Recognition) and reports the shared model's states and
primitives: the structure is the shared model's, the evidence each type's own."""

import pickle

import numpy as np
import primitives as pm
import pytest
from _helpers import model_doc, model_file
from primitives import persistence


def test_a_sharing_model_keeps_its_structure_and_reports_its_own_states(chess_model, chess):
    X, y = chess
    m = chess_model
    assert m.shared_primitives_, "chess moves share their first squares"
    assert "recognition" in model_doc(m), "a model that shares states stores the types' own ones"
    names = set(m.primitives_)
    for x in X[::16]:
        segs = m.segment(x)
        assert segs and segs[0].start == 0 and segs[-1].stop == len(x)
        assert all(s.name in names for s in segs)
        # the segments follow the shared model's state path of the same decoding
        assert all(a.stop == b.start for a, b in zip(segs, segs[1:]))
    paths = m.transform(X)
    known = {p for c in m.action_classes_ for p in c.paths}
    assert all(p in known for p in paths)
    assert np.mean(m.predict(X) == np.asarray(y)) >= 0.99


def test_the_stream_decodes_as_predict_and_segment_do(chess_model, chess):
    X, y = chess
    for x, label in list(zip(X, y))[::8]:
        events = chess_model.stream().decode_offline(x)
        actions = [e.name for e in events if e.kind == "action"]
        assert actions == [chess_model.predict([x])[0]], (label, actions)
        prims = [(e.name, e.start, e.stop) for e in events if e.kind == "primitive"]
        assert prims == [(s.name, s.start, s.stop) for s in chess_model.segment(x)]


def test_files_and_pickles_keep_the_recognition_model(chess_model, chess, tmp_path):
    X, _ = chess
    path = tmp_path / "chess.prim"
    chess_model.save(path)
    back = pm.load(path)
    want = chess_model.predict(X)
    assert list(back.predict(X)) == list(want)
    assert persistence.to_bytes(back) == persistence.to_bytes(chess_model)
    again = pickle.loads(pickle.dumps(chess_model))
    assert list(again.predict(X)) == list(want)
    assert [s.name for s in again.segment(X[3])] == [s.name for s in chess_model.segment(X[3])]


@pytest.mark.parametrize(
    "damage, match",
    [
        (lambda d: d.pop("recognition"), "go together"),
        (lambda d: d["fit_state"].pop("recognition_of"), "go together"),
        (lambda d: d["fit_state"]["recognition_of"].__setitem__(0, 10**6), "do not map"),
        (lambda d: d["fit_state"]["recognition_paths"].pop(), "damaged"),
        (
            lambda d: d["fit_state"]["recognition_paths"].__setitem__(
                0, list(reversed(d["fit_state"]["recognition_paths"][0]))
            ),
            "do not follow",
        ),
    ],
)
def test_a_damaged_recognition_model_is_refused(chess_model, damage, match):
    doc = model_doc(chess_model)
    damage(doc)
    with pytest.raises(pm.ModelFormatError, match=match):
        persistence.from_bytes(model_file(doc))


def test_a_model_without_shared_states_has_no_second_model():
    rng = np.random.default_rng(0)
    t = np.linspace(0, 1, 80)[:, None]
    right = [np.c_[10 * t, 0 * t] + 0.05 * rng.normal(size=(80, 2)) for _ in range(6)]
    far = [np.c_[0 * t, 50 + 10 * t] + 0.05 * rng.normal(size=(80, 2)) for _ in range(6)]
    m = pm.PrimitiveLearner().fit(right + far, ["right"] * 6 + ["far"] * 6)
    assert not m.shared_primitives_
    assert "recognition" not in model_doc(m)
    assert m.fit_state_.recognition_of is None
    assert list(m.predict(right[:2] + far[:2])) == ["right", "right", "far", "far"]


def test_inspect_names_the_recognition_states(chess_model):
    from primitives.commands import summary

    lines = summary(chess_model, "chess", 3)
    own = len(chess_model.fit_state_.recognition_of)
    assert own > chess_model.n_states_
    assert lines[1] == f"recognition: {own} states (a state shared between types is one state per type)"


def test_a_pickle_missing_its_recognition_model_is_refused(chess_model):
    state = chess_model.__getstate__()
    state["__parts__"] = dict(state["__parts__"], recognition=None)
    clone = object.__new__(type(chess_model))
    with pytest.raises(pm.ModelFormatError, match="recognition"):
        clone.__setstate__(state)
