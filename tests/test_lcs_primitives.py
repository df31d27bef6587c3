"""primitives="lcs": the thesis's extraction (Sec. 4.2.4, Alg. 4.2.1) beside the partition."""

import numpy as np
import primitives as pm
import pytest
from primitives import _extraction, persistence


def test_the_thesis_worked_example():
    ext = _extraction.extract([[1, 2, 3], [1, 2, 4], [5, 2, 3]], [0, 1, 2], "lcs")
    by_states = dict(zip(ext.states, ext.names))
    assert {s for s, n in by_states.items() if n in ext.shared} == {(1, 2), (3,)}
    assert {s for s, n in by_states.items() if n not in ext.shared} == {(4,), (5, 2)}
    assert [tuple(s for n in p for s in dict(zip(ext.names, ext.states))[n]) for p in ext.paths] == [
        (1, 2, 3),
        (1, 2, 4),
        (5, 2, 3),
    ]
    part = _extraction.extract([[1, 2, 3], [1, 2, 4], [5, 2, 3]], [0, 1, 2], "partition")
    assert len(part.states) == 5
    # a decoded path is read by the longest primitive that matches
    assert [ext.names[k] for k, _ in ext.read([5, 2, 3])] == [by_states[(5, 2)], by_states[(3,)]]
    assert ext.read([9]) == [(-1, 1)]


@pytest.mark.parametrize("pooling", ["type", "none"])
def test_lcs_models_decompose_every_path_and_recognise_as_the_partition(pooling):
    X, y = pm.datasets.chess_moves()
    kw = dict(pooling=pooling, grouping="equal")
    lcs = pm.PrimitiveLearner(primitives="lcs", **kw).fit(X, y)
    part = pm.PrimitiveLearner(**kw).fit(X, y)
    assert list(lcs.predict(X)) == list(part.predict(X))
    assert lcs.n_states_ == part.n_states_
    # every class path is a concatenation of whole primitives of its states
    for c in lcs.action_classes_:
        for p in c.paths:
            states = [s for name in p if name in lcs.primitives_ for s in lcs.primitives_[name]]
            assert states, p
    # shared means: in the paths of two or more labels
    holders = {}
    for c in lcs.action_classes_:
        for p in c.paths:
            for name in p:
                holders.setdefault(name, set()).add(c.label)
    assert all(len(holders.get(n, ())) >= 2 for n in lcs.shared_primitives_)
    # segments tile the frames
    segs = lcs.segment(X[0])
    assert segs[0].start == 0 and segs[-1].stop == len(X[0])
    assert all(a.stop == b.start for a, b in zip(segs, segs[1:]))
    again = persistence.from_bytes(persistence.to_bytes(lcs))
    assert again.primitives_ == lcs.primitives_ and again.primitives == "lcs"


def test_lcs_models_refuse_to_stream_and_bad_choices_are_named():
    X, y = pm.datasets.two_curves()
    m = pm.PrimitiveLearner(primitives="lcs").fit(X, y)
    assert len(m.primitives_) == 3 and len(m.shared_primitives_) == 1
    with pytest.raises(pm.InvalidInputError, match='needs primitives="partition"'):
        m.stream()
    with pytest.raises(pm.InvalidInputError, match="primitives"):
        pm.PrimitiveLearner(primitives="unitigs").fit(X, y)
    oc = pm.ObjectContextLearner(primitives="lcs")
    assert oc.get_params()["primitives"] == "lcs"
    assert np.isfinite(m.decode(X[0])[0])


def test_the_reader_prefers_a_whole_primitive_to_part_of_a_longer_one():
    ext = _extraction.Extraction(
        names=["p1", "p2"], states=[(1, 2, 3), (1, 2)], shared=set(), paths=[], method="lcs"
    )
    assert ext.read([1, 2]) == [(1, 2)]
    assert ext.read([1, 2, 3]) == [(0, 3)]
    assert ext.read([1, 2, 3, 1]) == [(0, 3), (0, 1)], "a path may end inside a primitive"
