"""The figures: each writes a PNG of the documented size, draws what it
says it draws, and the primitive graph stays legible and within 4,000 pixels at any size."""

import numpy as np
import primitives as pm
import pytest
from primitives import plots
from primitives.experiments import thesis
from scipy import ndimage

PIL = pytest.importorskip("PIL.Image")


def pixels(path):
    with PIL.open(path) as im:
        return np.asarray(im.convert("RGB")).astype(int)


def rgb8(colour):
    return np.round(np.asarray(colour[:3], float) * 255).astype(int)


def colour_pixels(img, colour, tol=2):
    return int(np.all(np.abs(img - rgb8(colour)) <= tol, axis=-1).sum())


def count_boxes(img, fills, tol=1, min_area=60, min_side=4):
    """Connected regions whose colour is one of the node fills: one per node box drawn, as
    long as no two boxes touch (the holes of letters and the anti-aliased rows along a box's
    border are too small to count)."""
    code = (img[..., 0] << 16) | (img[..., 1] << 8) | img[..., 2]
    near = np.array(np.meshgrid(*[np.arange(-tol, tol + 1)] * 3)).reshape(3, -1).T
    wanted = np.array([rgb8(c) + d for c in fills for d in near])
    mask = np.isin(code, (wanted[:, 0] << 16) | (wanted[:, 1] << 8) | wanted[:, 2])
    labels, n = ndimage.label(mask)
    sizes = ndimage.sum(mask, labels, range(1, n + 1))
    count = 0
    for size, (rows, cols) in zip(sizes, ndimage.find_objects(labels)):
        sides = (rows.stop - rows.start, cols.stop - cols.start)
        count += size >= min_area and min(sides) >= min_side
    return count


def forest_graph(n_nodes, seed=0, n_roots=8, depth=6):
    """A PrimitiveGraph of ``n_nodes`` primitives: classes are the root-to-leaf paths (and
    some prefixes) of a random forest, inner nodes shared."""
    rng = np.random.default_rng(seed)
    children, frontier = {}, []
    names = [f"p{i + 1}" for i in range(n_nodes)]
    for r in names[:n_roots]:
        frontier.append((r, 0))
    for n in names[n_roots:]:
        while True:
            parent, d = frontier[rng.integers(len(frontier))]
            if d < depth:
                break
        children.setdefault(parent, []).append(n)
        frontier.append((n, d + 1))
    paths = []

    def walk(n, acc):
        acc = acc + [n]
        if n not in children:
            paths.append(tuple(acc))
            return
        for c in children[n]:
            walk(c, acc)
        if rng.random() < 0.2:
            paths.append(tuple(acc))

    for r in names[:n_roots]:
        walk(r, [])
    return pm.PrimitiveGraph([(f"c{i}", p) for i, p in enumerate(paths)], shared=children)


def boxes_apart(lay):
    w, h = lay.box
    pts = np.array(list(lay.pos.values()))
    dx = np.abs(pts[:, None, 0] - pts[None, :, 0])
    dy = np.abs(pts[:, None, 1] - pts[None, :, 1])
    clash = (dx < w) & (dy < h)
    np.fill_diagonal(clash, False)
    return not clash.any()


@pytest.fixture(scope="module")
def tabletop():
    split = thesis.make_split(0)
    return thesis.fit_object_model(split), split  # the demo's model


def test_the_tabletop_graph_is_small_and_legible(tabletop, tmp_path):
    model, _ = tabletop
    g = model.object_learner_.graph_
    colours = plots.primitive_colours(model)
    path = plots.graph_figure(g, str(tmp_path / "g.png"), colours=colours)
    img = pixels(path)
    assert max(img.shape[:2]) <= 4000  # it was 533 x 1387, names scattered, 1 of 4 edges drawn
    lay = plots.graph_layout(g)
    assert img.shape[1::-1] == lay.pixels and lay.labels and lay.fontsize >= 9 and lay.two_line
    assert boxes_apart(lay)
    assert count_boxes(img, [plots._tint(colours[n]) for n in g.nodes]) == len(g.nodes)
    for a, b in g.edges:  # edges run left to right
        assert lay.pos[a][0] < lay.pos[b][0] and lay.layer[a] < lay.layer[b]


def test_500_primitives_stay_named_and_apart_within_4000_pixels(tmp_path):
    g = forest_graph(500)
    lay = plots.graph_layout(g)
    assert max(lay.pixels) <= 4000 and lay.labels and lay.fontsize >= 6 and not lay.two_line
    assert len(lay.pos) == 500 and boxes_apart(lay)
    path = plots.graph_figure(g, str(tmp_path / "big.png"), layout=lay)
    img = pixels(path)
    assert img.shape[1::-1] == lay.pixels
    fills = {plots._tint(c) for c in plots._colours_for(list(g.nodes)).values()}
    assert count_boxes(img, fills) == 500
    assert all(lay.pos[a][0] < lay.pos[b][0] for a, b in g.edges)


def test_any_size_stays_within_the_cap_and_cycles_are_drawn(tmp_path):
    huge = plots.graph_layout(forest_graph(4000, n_roots=40, depth=3))
    assert max(huge.pixels) <= 4000
    small = plots.graph_layout(forest_graph(300), max_pixels=1000)
    assert max(small.pixels) <= 1000 and boxes_apart(small)
    loop = pm.PrimitiveGraph([("a", ("p1", "p2", "p1", "p3")), ("b", ("p4", "p2"))], shared=["p2"])
    lay = plots.graph_layout(loop)
    assert lay.back_edges == [("p2", "p1")] and boxes_apart(lay)
    img = pixels(plots.graph_figure(loop, str(tmp_path / "loop.png"), layout=lay))
    fills = [plots._tint(c) for c in plots._colours_for(list(loop.nodes)).values()]
    assert count_boxes(img, fills) == 4


def test_trajectories_in_2d_and_3d_coloured_by_primitive(tabletop, chess_model, chess, tmp_path):
    X, _ = chess
    path = plots.trajectories_figure(chess_model, X[:6], str(tmp_path / "t2.png"))
    img = pixels(path)
    assert img.shape[:2] == (660, 880)
    colours = plots.primitive_colours(chess_model)
    seen = {s.name for x in X[:6] for s in chess_model.segment(x)}
    for name in chess_model.primitives_:
        drawn = colour_pixels(img, colours[name]) > 20
        assert drawn == (name in seen), name
    model, split = tabletop
    demos, _ = split.take(split.test[:4])
    img = pixels(plots.trajectories_figure(model, demos, str(tmp_path / "t3.png")))  # hand in 3-D
    colours = plots.primitive_colours(model)
    names = {s.name for d in demos for s in model.segment(d)}
    assert {"approach", "retrieve"} <= names
    assert all(colour_pixels(img, colours[n]) > 20 for n in names)
    with pytest.raises(ValueError, match="dims"):
        plots.trajectories_figure(chess_model, X[:1], str(tmp_path / "x.png"), dims=(0, 5))


def test_states_segmentation_and_confusion_figures(tabletop, curves_model, tmp_path):
    img = pixels(plots.states_figure(curves_model, str(tmp_path / "s.png")))
    assert img.shape[:2] == (660, 770)
    colours = plots.primitive_colours(curves_model)
    assert len(curves_model.primitives_) == 3  # Fig. 4.6: each of the three drawn
    assert all(colour_pixels(img, colours[n]) > 20 for n in curves_model.primitives_)
    model, split = tabletop
    colours = plots.primitive_colours(model)
    img = pixels(plots.states_figure(model, str(tmp_path / "s3.png"), dims=(0, 2)))
    assert img.shape[:2] == (660, 770)
    d = split.demos[split.complex_[0]]
    segs = model.segment(d, "approximate")
    path = plots.segmentation_figure(
        d.hand, segs, d.segments, str(tmp_path / "seg.png"), actions=model.recognise(d), colours=colours
    )
    img = pixels(path)
    assert img.shape[:2] == (660, 990)
    assert all(colour_pixels(img, colours[s.name]) > 50 for s in segs)
    demos, y = split.take(split.test)
    cm = pm.evaluate.confusion_matrix(y, model.predict(demos))
    img = pixels(plots.confusion_figure(cm, str(tmp_path / "cm.png")))
    # one cell per count: the diagonal in blue, the rest in red, shaded by the row's fraction
    blue = np.all(np.abs(img - rgb8((0.12, 0.35, 0.7))) <= 2, axis=-1)
    labels, n = ndimage.label(blue)
    full_rows = int((ndimage.sum(blue, labels, range(1, n + 1)) >= 100).sum())  # not the holes of digits
    assert full_rows == sum(1 for i in range(len(cm.labels)) if cm.matrix[i, i] == cm.matrix[i].sum())
    many = pm.evaluate.confusion_matrix([f"c{i}" for i in range(300)], [f"c{i}" for i in range(300)])
    assert max(pixels(plots.confusion_figure(many, str(tmp_path / "cm300.png"))).shape[:2]) <= 4000


def test_primitive_colours_are_shared_by_every_figure_of_a_model(chess_model):
    colours = plots.primitive_colours(chess_model)
    assert set(chess_model.primitives_) <= set(colours) and {"approach", "retrieve"} <= set(colours)
    rgb = [tuple(rgb8(colours[n])) for n in chess_model.primitives_]
    assert len(set(rgb)) == len(rgb)  # one colour each
    assert plots._colours_for(list(chess_model.graph_.nodes)) == colours
