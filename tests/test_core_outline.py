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
    # The same with edge ids (a compiled pass), in the same order.
    np.testing.assert_array_equal(boundary_edges(f, 4, _edge_ids(f)), edges)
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


def test_chain_loops_splits_a_pinch_into_one_loop_per_part_given_the_plane():
    # Two counter-clockwise triangles (a bow tie) touching at corner 0, in either order.
    xy = np.array([[0, 0], [1, 0], [0, 1], [-1, 0], [0, -1]], float)
    for faces in (np.array([[0, 1, 2], [0, 3, 4]]), np.array([[0, 3, 4], [0, 1, 2]])):
        edges = boundary_edges(faces, 5)
        assert chain_loops(edges, 5) is None  # without the plane a pinch is not resolved
        loops = chain_loops(edges, 5, xy)
        assert sorted(sorted(map(int, loop)) for loop in loops) == [[0, 1, 2], [0, 3, 4]]
        for loop in loops:
            assert is_simple(xy[loop]) and _area(xy[loop]) > 0
    # Edges in along edges out (no corner between them): not resolved.
    line = np.array([[0, 0], [1, 0], [2, 0], [3, 0], [4, 0]], float)
    assert chain_loops(boundary_edges(np.array([[0, 1, 2], [0, 3, 4]]), 5), 5, line) is None


def _area(p):
    return 0.5 * float(np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1]))


def test_a_dense_sphere_whose_terminator_pinches_still_gets_its_outline():
    # A 400k-triangle UV sphere in float32 (as Blender stores it), under a sun where a
    # face almost edge-on to the light, turned to it by the float32 rounding alone,
    # touches the other light-facing faces at its corners only: the outline pinches
    # there.  It used to fall back to writing every light-facing triangle.
    from addon.core import ground_shadow as gs
    from addon.core.geometry import Light, Plane
    from addon.core.raster import rasterize
    from pipeline.scene_build import uv_sphere_arrays as dense_sphere
    v, f = dense_sphere(632, 316, 1.0, (0, 0, 1.5))
    v = v.astype(np.float32).astype(np.float64)
    el, az = np.radians(60.01458690520211), np.radians(100.94715287497438)
    light = Light.sun(np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)]))
    plane = Plane(np.array([0, 0, 1.0]), 0.0)
    xy = _on_plane(v, plane, light)
    a, b, c = xy[f[:, 0]], xy[f[:, 1]], xy[f[:, 2]]
    lit = f[(b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1]) > 0]
    edges = boundary_edges(lit, len(v))
    assert chain_loops(edges, len(v)) is None  # the case under test
    shadow = gs.ground_shadow(v, f, plane, light)
    assert shadow.mode == "outline" and shadow.mesh.n_faces == 1 and shadow.reason == ""
    # The same region as every light-facing triangle, pixel for pixel but for the border.
    faces = gs._face_mesh(lit, xy, 0.0)
    lo, hi = faces.vertices[:, :2].min(0) - 0.01, faces.vertices[:, :2].max(0) + 0.01

    def cover(mesh, tris):
        xy = (mesh.vertices[:, :2] - lo) / (hi - lo) * 2 - 1
        return rasterize(np.column_stack([xy, np.zeros(len(xy)), np.ones(len(xy))]), tris, 512, 512).covered
    outline = shadow.mesh
    outline_xy = plane.to_2d(outline.vertices)
    a = cover(type(outline)(np.column_stack([outline_xy, np.zeros(len(outline_xy))]), outline.corners, outline.sizes),
              outline.triangles())
    b = cover(faces, faces.corners.reshape(-1, 3))
    assert a.sum() > 10000 and (a != b).sum() <= 4


def _on_plane(v, plane, light):
    from addon.core.projection import apply_homogeneous, shadow_matrix
    origin, u, w = plane.basis()
    to_plane = np.array([np.append(u, -u @ origin), np.append(w, -w @ origin), [0.0, 0.0, 0.0, 1.0]])
    uvw = apply_homogeneous(to_plane @ shadow_matrix(plane, light), v)
    return uvw[:, :2] / uvw[:, 2:]
