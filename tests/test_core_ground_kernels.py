"""The ground shadow's compiled passes (addon.core.ground_kernels) against the numpy
functions they stand in for: same edges in the same order, same hull, same bits."""
import numpy as np
import pytest

from addon.core import ground_kernels as gk
from addon.core.ground_shadow import ground_shadow
from addon.core.geometry import Light, Plane
from addon.core.polygon2d import convex_hull
from addon.core.projection import apply_homogeneous, divided
from addon.core.silhouette import boundary_edges, is_closed
from tests.helpers import cube_arrays, uv_sphere_arrays


def _blender_ids(faces, rng):
    """Edge ids as Blender gives them: one per undirected edge, in no particular order."""
    ids = gk.edge_ids(faces, int(faces.max()) + 1)
    return rng.permutation(int(ids.max()) + 1)[ids]


def _gathered(faces, side):
    """The light-facing faces as ground_shadow used to gather them: front, then back turned round."""
    return np.concatenate([faces[side > 0], faces[side < 0][:, ::-1]])


@pytest.mark.parametrize("seed", range(4))
def test_lit_boundary_is_the_boundary_of_the_gathered_faces(seed):
    rng = np.random.default_rng(seed)
    v, f = uv_sphere_arrays(24, 12)
    # Faces on, off and turned round at random, so the boundary has every kind of edge.
    side = rng.choice(np.array([-1, 0, 1], dtype=np.int8), len(f))
    ids = _blender_ids(f, rng)
    lit = _gathered(f, side)
    lit_ids = np.concatenate([ids[side > 0], ids[side < 0][:, [1, 0, 2]]])
    got = gk.lit_boundary(f, ids, side)
    assert len(got) > 0
    np.testing.assert_array_equal(got, boundary_edges(lit, len(v), lit_ids))
    # Ids by rank of the vertex pair give the sort-based search's order too.
    np.testing.assert_array_equal(gk.lit_boundary(f, gk.edge_ids(f, len(v)), side), boundary_edges(lit, len(v)))


def test_lit_boundary_repeats_a_non_manifold_edge():
    f = np.array([[0, 1, 2], [0, 1, 3], [1, 0, 4]])
    side = np.ones(3, dtype=np.int8)
    got = gk.lit_boundary(f, gk.edge_ids(f, 5), side)
    np.testing.assert_array_equal(got, boundary_edges(f, 5))
    assert sum(1 for a, b in got if (a, b) == (0, 1)) == 1  # two faces forward, one back: once


def test_is_closed_matches_the_sort():
    v, f = cube_arrays()
    rng = np.random.default_rng(3)
    assert gk.is_closed(f, _blender_ids(f, rng)) and is_closed(f, len(v))
    assert not gk.is_closed(f[1:], _blender_ids(f[1:], rng))
    flipped = f.copy()
    flipped[0] = flipped[0, ::-1]  # every edge there twice, but one face turned the wrong way
    assert not gk.is_closed(flipped, _blender_ids(flipped, rng)) and not is_closed(flipped, len(v))


def test_sides_and_narrow_faces_are_the_numpy_expressions():
    rng = np.random.default_rng(5)
    v, f = uv_sphere_arrays(32, 16)
    xy = v[:, :2] + rng.normal(scale=1e-3, size=(len(v), 2))
    x, y = xy[:, 0], xy[:, 1]
    area2 = (x[f[:, 1]] - x[f[:, 0]]) * (y[f[:, 2]] - y[f[:, 0]]) - (x[f[:, 2]] - x[f[:, 0]]) * (y[f[:, 1]] - y[f[:, 0]])
    eps2 = 1e-6
    np.testing.assert_array_equal(gk.face_sides(f, xy, eps2, False), (area2 > eps2).astype(np.int8))
    both = gk.face_sides(f, xy, eps2, True)
    np.testing.assert_array_equal(both, np.where(area2 > eps2, 1, np.where(area2 < -eps2, -1, 0)))
    tri = xy[_gathered(f, both)]
    a2 = (tri[:, 1, 0] - tri[:, 0, 0]) * (tri[:, 2, 1] - tri[:, 0, 1]) - \
        (tri[:, 1, 1] - tri[:, 0, 1]) * (tri[:, 2, 0] - tri[:, 0, 0])
    longest = np.sqrt(np.max([np.einsum("ij,ij->i", d, d) for d in
                              (tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 1], tri[:, 0] - tri[:, 2])], axis=0))
    floor = float(np.median(a2 / longest))
    narrow = gk.narrow_faces(f, both, xy, floor)
    assert not narrow[both == 0].any()
    np.testing.assert_array_equal(np.concatenate([narrow[both > 0], narrow[both < 0]]), ~(a2 > floor * longest))


def test_divided_is_apply_homogeneous_then_the_division():
    rng = np.random.default_rng(7)
    m = rng.normal(size=(3, 4))
    m[2] = [0.01, -0.02, 0.03, 1.0]
    for n in (10, 50_000):  # the serial and the parallel kernel
        p = rng.normal(size=(n, 3))
        h = apply_homogeneous(m, p)
        np.testing.assert_array_equal(divided(m, p), h[:, :2] / h[:, 2:])


@pytest.mark.parametrize("n", [0, 1, 2, 3, 7, 64, 65, 500, 20_000])
def test_convex_hull_is_polygon2d_s(n):
    rng = np.random.default_rng(n)
    t = rng.uniform(0, 2 * np.pi, n)
    sets = [rng.normal(size=(n, 2)),
            np.round(rng.normal(size=(n, 2)) * 2) / 2,  # duplicates and collinear corners
            np.column_stack([np.cos(t), np.sin(t)]),  # every point on the hull
            np.column_stack([rng.integers(0, 4, n), np.zeros(n)]).astype(float),  # a segment
            np.tile([[1.0, 2.0]], (n, 1))]
    for pts in sets:
        np.testing.assert_array_equal(gk.convex_hull(pts), convex_hull(pts))


def test_a_point_light_in_a_closed_caster_is_refused_and_one_beside_it_is_not():
    # The winding number is summed only where the light is inside the caster's box.
    from addon.core.errors import LightPlacementError
    v, f = uv_sphere_arrays(24, 12)
    v = v + np.array([0.0, 0.0, 2.0])
    plane = Plane(np.array([0.0, 0.0, 1.0]), 0.0)
    with pytest.raises(LightPlacementError, match="inside this closed caster"):
        ground_shadow(v, f, plane, Light("POINT", np.array([0.1, 0.0, 2.2])))
    # In the box, out of the sphere (its corner) and outside the box: both cast.
    for where in ([0.85, 0.85, 2.9], [0.5, 0.0, 4.5]):
        shadow = ground_shadow(v, f, plane, Light("POINT", np.array(where)), horizon_limit_deg=0.0,
                               ground_hull=np.array([[-20.0, -20.0], [20.0, -20.0], [20.0, 20.0], [-20.0, 20.0]]))
        assert shadow.closed and shadow.mesh.n_faces > 0


@pytest.mark.parametrize("seed", range(4))
def test_boundary_without_faces_is_the_boundary_of_the_rest(seed):
    rng = np.random.default_rng(10 + seed)
    v, f = uv_sphere_arrays(24, 12)
    side = rng.choice(np.array([-1, 0, 1], dtype=np.int8), len(f))
    ids = _blender_ids(f, rng)
    drop = (side != 0) & (rng.random(len(f)) < 0.3)
    edges, edge_ids = gk.lit_boundary(f, ids, side, return_ids=True)
    rest = np.where(drop, np.int8(0), side)
    np.testing.assert_array_equal(gk.boundary_without(edges, edge_ids, f, ids, side, drop),
                                  gk.lit_boundary(f, ids, rest))
    none = np.zeros(len(f), dtype=bool)
    np.testing.assert_array_equal(gk.boundary_without(edges, edge_ids, f, ids, side, none), edges)
