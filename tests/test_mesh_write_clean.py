"""``addon.mesh_write.clean_polygons``: faces of no area out, straight corners handled."""
import numpy as np

from addon.core.ground_shadow import PolygonMesh
from addon.mesh_write import clean_polygons


def test_a_long_outline_keeps_its_shape_without_its_lone_straight_corners():
    # A ground-shadow outline of 2,000 corners with a corner put into every tenth edge,
    # used by no other face: it stays one face, the straight corners left out (ear
    # clipping it took minutes: its cost grows with the cube of the corners).
    k = 2000
    t = np.linspace(0, 2 * np.pi, k, endpoint=False)
    pts = np.column_stack([np.cos(t), np.sin(t), np.zeros(k)])
    ring, is_mid = [], []
    for i in range(k):
        ring.append(pts[i])
        is_mid.append(False)
        if i % 10 == 0:
            ring.append((pts[i] + pts[(i + 1) % k]) / 2)
            is_mid.append(True)
    ring = np.array(ring)
    out, face, (ci, cj, ct) = clean_polygons(PolygonMesh(ring, np.arange(len(ring)), np.array([len(ring)])))
    assert out.n_faces == 1 and list(face) == [0] and out.sizes[0] == k
    kept = np.flatnonzero(~np.array(is_mid))
    np.testing.assert_array_equal(out.corners, kept)
    np.testing.assert_array_equal(ci, kept)
    np.testing.assert_array_equal(cj, kept)
    assert not ct.any()


def test_a_straight_corner_another_face_uses_is_still_cut_into_triangles():
    # A square whose bottom edge holds the corner of a triangle below it (a T-junction):
    # dropping that corner would open a crack, so the square is cut into triangles.
    v = np.array([[0, 0, 0], [2, 0, 0], [2, 2, 0], [0, 2, 0], [1, 0, 0], [1, -1, 0]], float)
    square = [0, 4, 1, 2, 3]
    below = [0, 5, 4]
    mesh = PolygonMesh(v, np.array(square + below), np.array([5, 3]))
    out, face, _ = clean_polygons(mesh)
    assert list(out.sizes) == [3, 3, 3, 3] and list(face) == [0, 0, 0, 1]
    starts = np.cumsum(out.sizes) - out.sizes
    used = set()
    for s, n in zip(starts, out.sizes):
        tri = v[out.corners[s:s + n]]
        assert np.cross(tri[1] - tri[0], tri[2] - tri[0])[2] > 0
        used |= set(out.corners[s:s + n].tolist())
    assert 4 in used
