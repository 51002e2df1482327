"""``addon.core.ear_clip``: many small polygons clipped in one compiled call, and the mesh
writer's clean-up that uses it on faces float32 makes straight (issue 14)."""
import numpy as np

from addon.core.ear_clip import ear_clip_rings
from addon.core.ground_shadow import PolygonMesh
from addon.core.tolerance import TOL
from addon.mesh_write import clean_polygons

FLOOR = 8.0 * float(np.finfo(np.float32).eps)


def _area_vector(p):
    return 0.5 * np.cross(p[1] - p[0], p[2] - p[0])


def _polygon_area_vector(p):
    return 0.5 * np.cross(p, np.roll(p, -1, axis=0)).sum(axis=0)


def _star(k, rng, plane):
    """A star-shaped (so simple, often concave) polygon of ``k`` corners in ``plane``."""
    angle = np.sort(rng.uniform(0, 2 * np.pi, k))
    radius = rng.uniform(0.3, 1.0, k)
    flat = np.column_stack([radius * np.cos(angle), radius * np.sin(angle), np.zeros(k)])
    return flat @ plane.T


def test_each_ring_is_covered_by_its_own_triangles_wound_as_it_is():
    rng = np.random.default_rng(7)
    rings, sizes = [], []
    for r in range(60):
        k = int(rng.integers(3, 12))
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        ring = _star(k, rng, q)
        rings.append(ring[::-1] if r % 2 else ring)  # both windings
        sizes.append(k)
    tri, ring_of = ear_clip_rings(np.concatenate(rings), np.array(sizes), TOL.straight, FLOOR)
    points = np.concatenate(rings)
    starts = np.cumsum(sizes) - sizes
    assert np.all(np.diff(ring_of) >= 0)
    for r, (s, k) in enumerate(zip(starts, sizes)):
        mine = tri[ring_of == r]
        assert len(mine) == k - 2
        assert np.all((mine >= s) & (mine < s + k))  # no corner of another ring
        target = _polygon_area_vector(rings[r])
        got = [_area_vector(points[t]) for t in mine]
        # Same surface, same side: every triangle wound as the ring, areas adding up.
        assert all(np.dot(g, target) > 0 for g in got)
        np.testing.assert_allclose(np.sum(got, axis=0), target, atol=1e-12)


def test_straight_corners_stay_corners_of_positive_triangles():
    # A triangle whose long edge holds 40 vertices (T-junctions of faces below it):
    # every one of them must be a triangle corner (else a crack opens beside it), and no
    # triangle may be of no area.
    a, b, c = np.array([0.0, 0, 0]), np.array([4.0, 0, 0]), np.array([2.0, 1e-3, 0])
    on_edge = a + np.linspace(0, 1, 42)[1:-1, None] * (b - a)
    ring = np.concatenate([[a], on_edge, [b], [c]])
    ring = ring.astype(np.float32).astype(np.float64)
    tri, _ = ear_clip_rings(ring, np.array([len(ring)]), TOL.straight, FLOOR * 4.0)
    assert len(tri) == len(ring) - 2
    assert set(tri.ravel().tolist()) == set(range(len(ring)))
    z = np.array([_area_vector(ring[t])[2] for t in tri])
    assert np.all(z > 0)
    np.testing.assert_allclose(z.sum(), _polygon_area_vector(ring)[2], rtol=1e-12)


def test_a_polygon_of_straight_corners_only_gives_nothing():
    line = np.column_stack([np.linspace(0, 1, 6), np.zeros(6), np.zeros(6)])
    tri, ring = ear_clip_rings(line, np.array([6]), TOL.straight, FLOOR)
    assert len(tri) == 0 and len(ring) == 0


def _strip(k):
    """A long thin triangle over a row of ``k`` small triangles whose tops lie on its
    bottom edge (T-junctions), written where float32 makes those corners straight: the
    scan's case, a fragment's edge holding its neighbours' corners."""
    xs = np.linspace(0.0, 1.0, k + 1)
    # The T-junctions a few 1e-8 off the line: straight once written (float32).
    wobble = np.where(np.arange(k + 1) % 2, 1e-8, -1e-8) * (np.arange(k + 1) % k != 0)
    bottom = np.column_stack([xs, wobble, np.zeros(k + 1)])
    top = np.array([[0.5, 0.01, 0.0]])
    below = np.column_stack([0.5 * (xs[:-1] + xs[1:]), np.full(k, -0.01), np.zeros(k)])
    v = np.concatenate([bottom, top, below])
    apex = k + 1
    big = [0] + list(range(1, k + 1)) + [apex]  # one face, its bottom edge through every T-junction
    small = [[i + 1, i, apex + 1 + i] for i in range(k)]
    corners = np.array(big + [x for t in small for x in t])
    sizes = np.array([len(big)] + [3] * k)
    return v, corners, sizes


def test_clean_polygons_cuts_a_long_straight_cornered_face_without_cracks():
    v, corners, sizes = _strip(300)
    out, face, _ = clean_polygons(PolygonMesh(v, corners, sizes))
    assert set(out.sizes.tolist()) == {3}
    starts = np.cumsum(out.sizes) - out.sizes
    written = v.astype(np.float32).astype(np.float64)
    tris = out.corners.reshape(-1, 3)
    z = np.array([_area_vector(written[t])[2] for t in tris])
    assert np.all(z < 0) or np.all(z > 0)
    # The long face became triangles over the same area, the small ones stayed.
    area_in = abs(_polygon_area_vector(written[corners[:sizes[0]]])[2])
    assert abs(abs(z[face == 0]).sum() - area_in) <= 1e-9 * area_in
    assert np.sum(face != 0) == 300 and len(starts) == len(face)
    # No T-junction: every interior edge is run once each way, so the only edges run
    # once are the strip's outline.
    directed = np.stack([tris.ravel(), np.roll(tris, -1, axis=1).ravel()], axis=1)
    keys = {tuple(e) for e in directed.tolist()}
    lone = [e for e in keys if (e[1], e[0]) not in keys]
    k = 300
    outline = {(k, k + 1), (k + 1, 0)} | {(i, k + 2 + i) for i in range(k)} | {(k + 2 + i, i + 1) for i in range(k)}
    assert set(lone) == outline or set(lone) == {(b, a) for a, b in outline}
