"""Outline search: the chain boundary, loop chaining and the simplicity sweep."""
import numpy as np

from addon.core.polygon2d import is_simple
from addon.core.silhouette import boundary_edges, chain_loops, is_closed
from tests.helpers import cube_arrays, uv_sphere_arrays


def _edge_ids(faces):
    start, end = faces, np.roll(faces, -1, axis=1)
    lo, hi = np.minimum(start, end), np.maximum(start, end)
    _, inverse = np.unique(lo * (faces.max() + 1) + hi, return_inverse=True)
    return inverse.reshape(-1, 3)


def _canon(edges):
    return sorted(map(tuple, edges))


def test_edge_ids_give_the_same_boundary_as_sorting():
    v, f = uv_sphere_arrays(16, 8)
    rng = np.random.default_rng(0)
    subset = f[rng.random(len(f)) < 0.5]
    # Edge ids need not be dense or ordered: shuffle them.
    ids = _edge_ids(subset)
    ids = rng.permutation(ids.max() + 1)[ids] * 3 + 7
    assert _canon(boundary_edges(subset, len(v), ids)) == _canon(boundary_edges(subset, len(v)))


def test_closed_and_open_meshes():
    v, f = cube_arrays()
    assert is_closed(f, len(v)) and is_closed(f, len(v), _edge_ids(f))
    assert not is_closed(f[1:], len(v)) and not is_closed(f[1:], len(v), _edge_ids(f[1:]))
    assert len(boundary_edges(f, len(v))) == 0


def test_non_manifold_edge_is_repeated_and_refuses_to_chain():
    # Two triangles on the same side of one edge: the edge counts twice.
    f = np.array([[0, 1, 2], [0, 1, 3]])
    edges = boundary_edges(f, 4)
    assert _canon(edges).count((0, 1)) == 2
    assert chain_loops(edges, 4) is None


def test_chain_loops_follows_face_orientation():
    f = np.array([[0, 1, 2], [0, 2, 3]])
    loops = chain_loops(boundary_edges(f, 4), 4)
    assert len(loops) == 1
    loop = list(loops[0])
    k = loop.index(0)
    assert loop[k:] + loop[:k] == [0, 1, 2, 3]


def _brute_simple(p):
    k = len(p)
    a, b = p, np.roll(p, -1, axis=0)

    def cross(o, x, y):
        return (x[0] - o[0]) * (y[1] - o[1]) - (x[1] - o[1]) * (y[0] - o[0])

    for i in range(k):
        for j in range(i + 2, k):
            if i == 0 and j == k - 1:
                continue
            d1, d2 = cross(a[i], b[i], a[j]), cross(a[i], b[i], b[j])
            d3, d4 = cross(a[j], b[j], a[i]), cross(a[j], b[j], b[i])
            if not (d1 * d2 > 0) and not (d3 * d4 > 0):
                return False
    return True


def test_simplicity_sweep_agrees_with_brute_force():
    rng = np.random.default_rng(3)
    for trial in range(400):
        k = int(rng.integers(4, 14))
        if trial % 2:
            angle = np.sort(rng.uniform(0, 2 * np.pi, k))
            p = np.column_stack([np.cos(angle), np.sin(angle)]) * rng.uniform(0.5, 1.5, (k, 1))
        else:
            p = rng.normal(size=(k, 2))
        assert is_simple(p) == _brute_simple(p)


def test_triangulation_does_not_cut_across_a_vertex_on_the_diagonal():
    import numpy as np

    from addon.core.polygon2d import points_in_polygon, signed_area, triangulate
    # An L whose inner corner (1, 1) lies exactly on the diagonal from (2, 0) to (0, 2).
    ell = np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]], float)
    tris = triangulate(ell)
    assert len(tris) == 4
    assert all(signed_area(ell[t]) > 0 for t in tris)
    assert sum(signed_area(ell[t]) for t in tris) == 3.0
    centres = np.array([ell[t].mean(axis=0) for t in tris])
    assert points_in_polygon(centres, ell).all()
