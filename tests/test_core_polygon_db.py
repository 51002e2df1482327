"""The shadow polygon database's exact fragments (groundwork for issue 5)."""
import pytest
import numpy as np

from addon.core.angular import angular_bounds, shadow_pairs
from addon.core.geometry import Light
from addon.core.polygon_db import polygon_database, split_by_shadows
from addon.core.polygon2d import points_in_polygon, signed_area
from addon.core.terminator import occluded


def test_split_keeps_the_area_and_is_disjoint():
    square = np.array([[0, 0], [4, 0], [4, 4], [0, 4]], float)
    shadows = [np.array([[1, 1], [3, 1], [2, 3]], float), np.array([[2, 0.5], [3.5, 2], [1, 2]], float)]
    lit, shadowed = split_by_shadows(square, shadows)
    total = sum(signed_area(p) for p in lit + shadowed)
    assert np.isclose(total, 16.0)
    assert all(signed_area(p) > 0 for p in lit + shadowed)
    rng = np.random.default_rng(0)
    pts = rng.uniform(0, 4, (400, 2))
    in_shadow = np.zeros(len(pts), int)
    for p in shadowed:
        in_shadow += points_in_polygon(pts, p)
    truth = points_in_polygon(pts, shadows[0]) | points_in_polygon(pts, shadows[1])
    assert np.all(in_shadow <= 1) and np.all((in_shadow == 1) == truth)


def _square_under_a_triangle():
    """A 4 x 4 square (two triangles) under a tilted triangle, and a point light above."""
    receiver = np.array([[-2, -2, 0], [2, -2, 0], [2, 2, 0], [-2, 2, 0]], float)
    occluder = np.array([[-0.5, -0.5, 1.0], [0.8, -0.3, 1.2], [0.0, 0.9, 1.1]])
    return (np.vstack([receiver, occluder]), np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6]]),
            Light.point((0.3, 0.2, 4.0)))


def test_fragments_match_rays_to_the_light():
    v, f, light = _square_under_a_triangle()
    fr = polygon_database(v, f, light, shadow_pairs(angular_bounds(v, f, light)), receivers=np.array([0, 1]))
    rng = np.random.default_rng(1)
    for poly, lit in zip(fr.polygons, fr.lit):
        w = rng.dirichlet(np.ones(len(poly)), size=5)
        pts = w @ poly
        d = light.directions_to_light(pts)
        blocked = occluded(pts, d, np.linalg.norm(light.vector - pts, axis=1), v, f[2:])
        assert np.all(blocked != lit)
    areas = [0.5 * np.linalg.norm(np.cross(p[1:-1] - p[0], p[2:] - p[0]), axis=1).sum() for p in fr.polygons]
    assert np.isclose(sum(areas), 16.0)


def _ball_over_ground():
    """A 12 x 6 UV ball over the ground square, its owners (ground 0, ball 1), a sun and
    the candidate pairs: ``(vertices, faces, ball faces, owners, light, pairs)``."""
    from tests.helpers import on_ground, uv_sphere_arrays
    sv, sf = uv_sphere_arrays(12, 6, 1.0, (0, 0, 1.5))
    v, f = on_ground((sv, sf))
    owners = np.r_[np.zeros(2, int), np.ones(len(sf), int)]
    light = Light.sun((0.7, 0.0, 0.7))
    return v, f, sf, owners, light, shadow_pairs(angular_bounds(v, f, light))


def test_closed_casters_merge_into_an_outline_with_the_same_shadow():
    v, f, sf, owners, light, pairs = _ball_over_ground()

    def shadow_area(fr):
        return sum(0.5 * np.linalg.norm(np.cross(p[1:-1] - p[0], p[2:] - p[0]), axis=1).sum()
                   for p, lit in zip(fr.polygons, fr.lit) if not lit)

    plain = polygon_database(v, f, light, pairs, receivers=np.array([0, 1]))
    merged = polygon_database(v, f, light, pairs, receivers=np.array([0, 1]), owners=owners)
    assert np.isclose(shadow_area(plain), shadow_area(merged))
    # Merged into an outline: far fewer fragments than the sphere's shadow triangles.
    assert len(merged.polygons) < len(sf) / 2


def test_an_open_casters_folded_shadow_merges_as_a_closed_ones_does():
    """Open, both sides of every face shadow: the front and back layers' shadows fold over
    each other at the outline, which an ear clipper of simple loops could not merge (it
    left them as 150 triangles, 195 fragments); the union of the 2-chain merges them."""
    v, f, sf, owners, light, pairs = _ball_over_ground()
    plain = polygon_database(v, f, light, pairs, receivers=np.array([0, 1]))
    closed = polygon_database(v, f, light, pairs, receivers=np.array([0, 1]), owners=owners)
    assert len(plain.polygons) <= 1.2 * len(closed.polygons)
    # And the same shadow: the fragments cover the ground once, the shadowed ones where
    # a ray to the sun meets the sphere.
    rng = np.random.default_rng(3)
    pts = np.column_stack([rng.uniform(-6, 6, 3000), rng.uniform(-6, 6, 3000)])
    count = np.zeros(len(pts), int)
    dark = np.zeros(len(pts), bool)
    for p, lit in zip(plain.polygons, plain.lit):
        inside = points_in_polygon(pts, p[:, :2])
        count += inside
        dark |= inside & ~lit
    on = np.column_stack([pts, np.zeros(len(pts))])
    d = light.directions_to_light(on)
    blocked = occluded(on, d, np.full(len(pts), 1e9), v, f[2:])
    assert np.all(count == 1)
    assert np.mean(dark != blocked) < 2e-3


def test_fragment_mesh_welds_cut_corners_and_weights_rebuild_the_points():
    from addon.core.fragment_mesh import fragment_mesh
    vertices, faces, light = _square_under_a_triangle()
    frags = polygon_database(vertices, faces, light, shadow_pairs(angular_bounds(vertices, faces, light)),
                             receivers=np.array([0, 1]))
    mesh = fragment_mesh(frags, vertices, faces)
    assert mesh.n_faces == len(frags.polygons)
    assert len(mesh.vertices) < mesh.sizes.sum()  # fragments share corners
    points = mesh.vertices[mesh.corners]
    rebuilt = np.einsum("cj,cjk->ck", mesh.weights, vertices[faces[np.repeat(mesh.face, mesh.sizes)]])
    np.testing.assert_allclose(rebuilt, points, atol=1e-9)
    assert np.all(mesh.weights > -1e-9) and np.all(np.isfinite(mesh.weights))


def test_smooth_terminator_lights_what_the_shading_normals_turn_to_the_light():
    from pipeline.scene_build import uv_sphere_arrays
    v, f = uv_sphere_arrays(16, 8, 1.0)
    light = Light.sun((1.0, 0.0, 0.0))
    pairs = shadow_pairs(angular_bounds(v, f, light))
    owners = np.zeros(len(f), dtype=np.int64)
    smooth = v[f] / np.linalg.norm(v[f], axis=2, keepdims=True)
    flat = polygon_database(v, f, light, pairs, owners=owners)
    soft = polygon_database(v, f, light, pairs, owners=owners, corner_normals=smooth)

    def lit_area(fr):
        return sum(0.5 * np.linalg.norm(np.cross(p[1:-1] - p[0], p[2:] - p[0]).sum(axis=0))
                   for p, lit in zip(fr.polygons, fr.lit) if lit)
    # Lit exactly where the interpolated shading normal faces the light: x > 0 on the
    # facets' corners, so half the faceted area, to within the facets' terminator zigzag.
    total = sum(0.5 * np.linalg.norm(np.cross(t[1] - t[0], t[2] - t[0])) for t in v[f])
    assert lit_area(soft) == pytest.approx(total / 2, rel=0.02)
    for poly, lit in zip(soft.polygons, soft.lit):
        if lit:
            assert poly.mean(axis=0)[0] > -1e-9
    # Without shading normals the facets shadow each other: no more lit area than that.
    assert lit_area(flat) <= lit_area(soft) + 1e-9


def test_split_by_linear_keeps_the_area():
    from addon.core.polygon2d import split_by_linear
    square = np.array([[0, 0], [2, 0], [2, 2], [0, 2]], float)
    pos, neg = split_by_linear(square, square[:, 0] - 0.5)
    assert signed_area(pos) == pytest.approx(3.0) and signed_area(neg) == pytest.approx(1.0)
    pos, neg = split_by_linear(square, np.ones(4))
    assert len(neg) == 0 and signed_area(pos) == pytest.approx(4.0)


def _area(poly):
    return 0.5 * np.linalg.norm(np.cross(poly[1:-1] - poly[0], poly[2:] - poly[0]).sum(axis=0))


def test_coplanar_overlapping_polygons_do_not_shadow_each_other():
    v = np.array([[0, 0, 0], [2, 0, 0], [0, 2, 0], [0.5, 0.5, 0], [2.5, 0.5, 0], [0.5, 2.5, 0]], float)
    f = np.array([[0, 1, 2], [3, 4, 5]])
    for light in (Light.sun((0.2, 0.1, 1.0)), Light.point((0.7, 0.6, 3.0))):
        fr = polygon_database(v, f, light, shadow_pairs(angular_bounds(v, f, light)))
        assert fr.lit.all()
        assert sum(_area(p) for p in fr.polygons) == pytest.approx(4.0)


def test_a_receiver_edge_on_to_the_light_gives_finite_fragments_of_its_area():
    # A wall in the plane y = 0 with the sun along +x: edge-on; and a caster in front.
    v = np.array([[-1, 0, 0], [1, 0, 0], [1, 0, 2], [-1, 0, 2],
                  [2, -0.5, 0.5], [2, 0.5, 0.5], [2, 0, 1.5]], float)
    f = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6]])
    light = Light.sun((1.0, 0.0, 0.0))
    fr = polygon_database(v, f, light, shadow_pairs(angular_bounds(v, f, light)), receivers=np.array([0, 1]))
    assert all(np.isfinite(p).all() for p in fr.polygons)
    assert sum(_area(p) for p in fr.polygons) == pytest.approx(4.0)


def _open_edges(mesh):
    """Edges ``(e, 2)`` that only one fragment uses (each fragment edge as a vertex pair)."""
    starts = np.repeat(np.cumsum(mesh.sizes) - mesh.sizes, mesh.sizes)
    nxt = starts + (np.arange(len(mesh.corners)) - starts + 1) % np.repeat(mesh.sizes, mesh.sizes)
    edges = np.sort(np.stack([mesh.corners, mesh.corners[nxt]], axis=1), axis=1)
    keys, counts = np.unique(edges, axis=0, return_counts=True)
    return keys[counts == 1]


def test_fragment_mesh_has_no_cracks_inside_the_receiver():
    from addon.core.fragment_mesh import fragment_mesh
    # Several overlapping shadows on the square make fragments with T-junctions.
    vertices, faces, light = _square_under_a_triangle()
    extra = np.array([[0.3, 0.2, 0.6], [1.4, 0.5, 0.7], [0.6, 1.5, 0.65],
                      [-1.2, 0.1, 0.5], [-0.2, 0.4, 0.55], [-0.9, 1.3, 0.6]])
    vertices = np.vstack([vertices, extra])
    faces = np.vstack([faces, [[7, 8, 9], [10, 11, 12]]])
    frags = polygon_database(vertices, faces, light, shadow_pairs(angular_bounds(vertices, faces, light)),
                             receivers=np.array([0, 1]))
    for repair in (False, True):
        mesh = fragment_mesh(frags, vertices, faces, repair=repair)
        open_edges = mesh.vertices[_open_edges(mesh)]
        on_border = np.all(np.isclose(np.abs(open_edges[:, :, 0]), 2.0), axis=1) \
            | np.all(np.isclose(np.abs(open_edges[:, :, 1]), 2.0), axis=1)
        if not repair:
            assert not on_border.all()  # the cut fragments do meet at T-junctions
        else:
            assert on_border.all()
    # The repair keeps every corner on its fragment's plane and rebuildable from weights.
    rebuilt = np.einsum("cj,cjk->ck", mesh.weights, vertices[faces[np.repeat(mesh.face, mesh.sizes)]])
    np.testing.assert_allclose(rebuilt, mesh.vertices[mesh.corners], atol=1e-9)
    area = sum(_area(mesh.vertices[mesh.corners[s:s + k]])
               for s, k in zip(np.cumsum(mesh.sizes) - mesh.sizes, mesh.sizes))
    assert area == pytest.approx(16.0)


def test_a_shadow_sliver_is_merged_not_left_as_a_hole():
    square = np.array([[0, 0], [4, 0], [4, 4], [0, 4]], float)
    # A shadow that overhangs the square's right edge by 1e-9: the lit strip beyond
    # its edge would be a sliver.
    shadows = [np.array([[1, -1], [4 - 1e-9, -1], [4 - 1e-9, 5]], float)]
    lit, shadowed = split_by_shadows(square, shadows)
    assert all(abs(signed_area(p)) > 1e-6 for p in lit + shadowed)
    assert sum(signed_area(p) for p in lit + shadowed) == pytest.approx(16.0, abs=1e-12)


def test_fragment_faces_never_touch_a_vertex_twice():
    from addon.core.fragment_mesh import fragment_mesh
    from pipeline.scene_build import uv_sphere_arrays
    # A sun straight above a sphere: its silhouette runs through the ground's corners'
    # lines, so clips pass exactly through corners.
    sv, sf = uv_sphere_arrays(24, 12, 1.0, (0, 0, 2))
    gv = np.array([[-4, -4, 0], [4, -4, 0], [4, 4, 0], [-4, 4, 0]], float)
    v, f = np.vstack([gv, sv]), np.vstack([[[0, 1, 2], [0, 2, 3]], sf + 4])
    owners = np.r_[0, 0, np.ones(len(sf), int)]
    light = Light.sun((0, 0, 1.0))
    fr = polygon_database(v, f, light, shadow_pairs(angular_bounds(v, f, light)), receivers=np.array([0, 1]),
                          owners=owners)
    for repair in (False, True):
        mesh = fragment_mesh(fr, v, f, repair=repair)
        starts = np.cumsum(mesh.sizes) - mesh.sizes
        assert all(len(set(mesh.corners[s:s + k])) == k for s, k in zip(starts, mesh.sizes))
        area = sum(_area(mesh.vertices[mesh.corners[s:s + k]]) for s, k in zip(starts, mesh.sizes))
        assert area == pytest.approx(64.0)


def test_fragments_keep_their_source_faces_winding():
    from pipeline.scene_build import uv_sphere_arrays
    sv, sf = uv_sphere_arrays(12, 6, 1.0, (0, 0, 1.5))
    gv = np.array([[-4, -4, 0], [4, -4, 0], [4, 4, 0], [-4, 4, 0]], float)
    v, f = np.vstack([gv, sv]), np.vstack([[[0, 1, 2], [0, 2, 3]], sf + 4])
    owners = np.r_[0, 0, np.ones(len(sf), int)]
    source = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    # From above, and from below: the open ground is then cut on its back.
    for light in (Light.sun((0.6, 0.2, 0.8)), Light.sun((0.6, 0.2, -0.8))):
        fr = polygon_database(v, f, light, shadow_pairs(angular_bounds(v, f, light)), owners=owners)
        for poly, face in zip(fr.polygons, fr.face):
            normal = np.cross(poly[1:-1] - poly[0], poly[2:] - poly[0]).sum(axis=0)
            assert normal @ source[face] > 0
        assert (~fr.lit).any()


@pytest.mark.parametrize("light", [Light.sun((0.3, 0.2, 1.0)), Light.point((0.4, -0.3, 3.0))])
def test_pruned_ray_test_agrees_with_every_pair(light):
    from addon.core import terminator
    from pipeline.scene_build import uv_sphere_arrays
    v, f = uv_sphere_arrays(16, 8, 1.0, (0, 0, 1.2))
    rng = np.random.default_rng(3)
    pts = np.c_[rng.uniform(-2, 2, (600, 2)), rng.uniform(-0.5, 0.4, 600)]
    d = light.directions_to_light(pts)
    dist = np.linalg.norm(light.vector - pts, axis=1) if light.kind == "POINT" else np.full(len(pts), np.inf)
    pruned = terminator.occluded(pts, d, dist, v, f)
    every = np.zeros(len(pts), dtype=bool)
    for k in range(len(pts)):  # one point at a time stays below the pruning threshold
        every[k] = terminator.occluded(pts[k:k + 1], d[k:k + 1], dist[k:k + 1], v, f[:64]).any() \
            | terminator.occluded(pts[k:k + 1], d[k:k + 1], dist[k:k + 1], v, f[64:128]).any() \
            | terminator.occluded(pts[k:k + 1], d[k:k + 1], dist[k:k + 1], v, f[128:]).any()
    assert pruned.any() and (~pruned).any()
    np.testing.assert_array_equal(pruned, every)


def test_planar_regions_cover_a_flat_region_with_its_outline():
    from addon.core.fragment_mesh import planar_regions
    # A 3 x 3 grid of squares on z = 0, two triangles each, and one square lifted to z = 1.
    xs = np.arange(4.0)
    gx, gy = np.meshgrid(xs, xs)
    v = np.stack([gx.ravel(), gy.ravel(), np.zeros(16)], axis=1)
    i = np.arange(16).reshape(4, 4)
    q = np.stack([i[:-1, :-1], i[:-1, 1:], i[1:, 1:], i[1:, :-1]], -1).reshape(-1, 4)
    f = np.concatenate([q[:, [0, 1, 2]], q[:, [0, 2, 3]]])
    lifted = np.array([[0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], float) + [5, 5, 0]
    v = np.vstack([v, lifted])
    f = np.vstack([f, [[16, 17, 18], [16, 18, 19]]])
    groups = np.zeros(len(f), np.int64)
    cover, cover_group, covered = planar_regions(v, f, groups, min_faces=3)
    # The grid is one region, covered by its outline; the lone square is left as it is.
    assert covered[:18].all() and not covered[18:].any()
    area = sum(0.5 * np.linalg.norm(np.cross(v[b] - v[a], v[c] - v[a])) for a, b, c in cover)
    assert area == pytest.approx(9.0)
    assert len(cover) < 18
    # A region with a hole has two outline loops: it keeps its faces.
    holed = np.delete(f, [4, 13], axis=0)  # the middle square's two triangles
    _, _, covered = planar_regions(v, holed, np.zeros(len(holed), np.int64), min_faces=3)
    assert not covered.any()


def test_a_fragment_whose_corner_gets_a_near_twin_in_both_edges_is_kept_not_dropped():
    # Issue 14 (the bunny_sun IoU gap): the T-junction repair put a neighbour's corner a
    # hair (1e-8) from a fragment's sharp corner into both of that corner's edges; the
    # fragment then met that vertex twice and was dropped whole, a hole in the mesh (a
    # pixel that showed the shadowed surface behind).  It is cut into its loops instead.
    from addon.core.fragment_mesh import fragment_mesh
    from addon.core.polygon_db import Fragments
    c, p, q = np.array([0.0, 0, 0]), np.array([1.0, 0, 0]), np.array([1.0, 0.2, 0])
    half = 0.5 * np.arctan2(0.2, 1.0)
    x = 1e-8 * np.array([np.cos(half), np.sin(half), 0.0])  # inside both edges' reach
    v, f = np.array([c, p, q]), np.array([[0, 1, 2]])
    fr = Fragments(np.array([c, p, q, x, p, q]), np.array([3, 3]), np.array([0, 0]), np.array([True, False]))
    mesh = fragment_mesh(fr, v, f)
    starts = np.cumsum(mesh.sizes) - mesh.sizes
    assert list(mesh.lit) == [True, False]
    for s, k in zip(starts, mesh.sizes):
        assert len(set(mesh.corners[s:s + k])) == k
        assert _area(mesh.vertices[mesh.corners[s:s + k]]) == pytest.approx(0.1, rel=1e-6)


def test_the_memory_estimate_lets_a_200k_scene_build_within_the_default_budget():
    # Issue 14: the 200k-triangle sphere over a plane (5.4 M candidate pairs) peaks at
    # 0.96 GB over the process's start, but was estimated at 7.7 GB and refused at the
    # default 4 GB.  The estimate must stay above what was measured on the bunny (1.07 GB
    # for 69k triangles and 1.76 M pairs), where the build holds the most per pair.
    from addon.core.polygon_db import estimated_bytes
    assert estimated_bytes(199_810, 5_405_373) < 4e9
    assert estimated_bytes(69_453, 1_763_461) > 1.07e9
    assert estimated_bytes(199_810, 5_405_373) > 0.96e9
