"""Two-part texture mapping: Cycles' conventions, every S with every O, and the cases where
a mapping breaks down (poles, seams, misses, degenerate normals), without bpy."""
import numpy as np
import pytest

from addon.core.texture_map import (O_MAPS, S_MAPS, Surface, corner_uvs, enclosing_surface, environment_u,
                                    o_map, s_map)
from tests.helpers import uv_sphere_arrays

UNIT = np.eye(4)


def test_sphere_equirectangular_is_cycles_sphere_projection():
    q = np.array([[0, 1, 0], [1, 0, 0], [-1, 0, 0], [0, 0, 1], [0, 0, -1], [0, -1, 0.0]])
    uv = s_map("SPHERE", q)
    # u = 0.5 - atan2(x, y) / 2 pi, v = 1 - acos(z) / pi; on the axis u = 0 as in Cycles.
    np.testing.assert_allclose(uv[:, 0], [0.5, 0.25, 0.75, 0.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(uv[:, 1], [0.5, 0.5, 0.5, 1.0, 0.0, 0.5], atol=1e-12)


def test_tube_flat_and_box_follow_cycles():
    q = np.array([[0, 1, 0.5], [1, 0, -1.0]])
    np.testing.assert_allclose(s_map("CYLINDER", q), [[0.5, 0.75], [0.25, 0.0]], atol=1e-12)
    np.testing.assert_allclose(s_map("PLANE", np.array([[-1, 1, 0.0]])), [[0.0, 1.0]])
    # Box (Cycles' node_tex_image_box): an x face shows (y, z), mirrored on -x; a +z face
    # shows (1 - y, x), a -z face (y, x).
    box = s_map("BOX", np.array([[1, 0.5, -0.5], [-1, 0.5, -0.5], [0.2, 0.4, 1.0], [0.2, 0.4, -1.0]]),
                np.array([0, 1, 4, 5]))
    np.testing.assert_allclose(box, [[0.75, 0.25], [0.25, 0.25], [0.3, 0.6], [0.7, 0.6]])


def test_mercator_clamps_its_latitude_and_keeps_u():
    lat = np.radians([0.0, 45.0, 84.0, 89.99])
    q = np.column_stack([np.zeros(4), np.cos(lat), np.sin(lat)])
    uv = s_map("SPHERE", q, projection="MERCATOR", mercator_limit_deg=85.0)
    assert uv[0, 1] == pytest.approx(0.5) and np.all(np.diff(uv[:, 1]) > 0)
    assert uv[-1, 1] == pytest.approx(1.0) and np.all(np.isfinite(uv))
    np.testing.assert_allclose(uv[:, 0], s_map("SPHERE", q)[:, 0])


def test_environment_texture_mirrors_u():
    np.testing.assert_allclose(environment_u(np.array([0.25, 0.0, 1.0])), [0.75, 0.0, 0.0])


@pytest.mark.parametrize("s", S_MAPS)
@pytest.mark.parametrize("o", O_MAPS)
@pytest.mark.parametrize("where", ["ENCLOSING", "OBJECT", "INFINITE"])
def test_every_pair_is_finite_and_lands_on_the_surface(s, o, where):
    v, f = uv_sphere_arrays(16, 8, 1.0, (0.3, 0.0, 0.2))
    normals = v - [0.3, 0.0, 0.2]
    if where == "ENCLOSING":
        surface = enclosing_surface(s, v, UNIT, 1.2)
    elif where == "OBJECT":
        m = np.diag([2.0, 3.0, 1.5, 1.0])  # non-uniformly scaled frame
        m[:3, 3] = [0.1, -0.2, 0.0]
        surface = Surface(s, m)
    else:
        surface = Surface(s, None, True)
    q, axis, missed = o_map(o, surface, v, normals, v.mean(axis=0), eye=(0.0, -6.0, 1.0))
    uv = s_map(s, q, axis)
    assert np.all(np.isfinite(q)) and np.all(np.isfinite(uv))
    if where == "INFINITE":
        np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0)
    elif s == "SPHERE":
        np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-9)
    elif s == "CYLINDER":
        np.testing.assert_allclose(np.hypot(q[:, 0], q[:, 1])[~missed], 1.0, atol=1e-9)
        assert np.all(np.abs(q[:, 2]) <= 1 + 1e-9)
    elif s == "BOX":
        assert np.allclose(np.abs(q).max(axis=1), 1.0)
    else:
        np.testing.assert_allclose(q[:, 2], 0.0, atol=1e-9)


def test_enclosing_sphere_with_intermediate_is_centroid_for_a_centred_ball():
    v, _ = uv_sphere_arrays(16, 8)
    s = enclosing_surface("SPHERE", v, UNIT, 1.5)
    a, _, _ = o_map("INTERMEDIATE", s, v, v, np.zeros(3))
    b, _, _ = o_map("CENTROID", s, v, v, np.zeros(3))
    c, _, _ = o_map("NORMAL", s, v, v, np.zeros(3))
    np.testing.assert_allclose(a, b, atol=1e-12)
    np.testing.assert_allclose(a, c, atol=1e-12)  # radial normals too


def test_reflection_with_an_infinite_surface_is_the_mirrored_view():
    p = np.array([[0.0, 0.0, 0.0]])
    n = np.array([[0.0, -1.0, 1.0]])
    q, _, _ = o_map("REFLECTION", Surface("SPHERE", None, True), p, n, np.zeros(3), eye=(0, -5, 0))
    # Looking along +y at a 45-degree mirror: the ray goes straight up (along an axis).
    np.testing.assert_allclose(q, [[0.0, 0.0, 1.0]], atol=1e-12)
    assert np.all(np.isfinite(s_map("SPHERE", q)))


def test_degenerate_cases_are_flagged_not_nan():
    s = enclosing_surface("CYLINDER", np.array([[-1, -1, -1], [1, 1, 1.0]]), UNIT)
    p = np.array([[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [0.2, 0.1, 0.3]])
    n = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    # A zero normal, and a normal along the cylinder's axis (never meets the tube).
    q, _, missed = o_map("NORMAL", s, p, n, np.zeros(3))
    assert missed.tolist() == [True, True, False] and np.all(np.isfinite(q))
    # A point at the centroid has no centroid line.
    q, _, missed = o_map("CENTROID", s, p, n, np.zeros(3))
    assert missed[0] and np.all(np.isfinite(q))
    # A ray away from a finite plane misses it: the point's orthogonal projection instead.
    plane = Surface("PLANE", UNIT)
    q, _, missed = o_map("NORMAL", plane, np.array([[0.2, 0.3, 1.0]]), np.array([[0, 0, 1.0]]), np.zeros(3))
    assert missed[0] and np.allclose(q, [[0.2, 0.3, 0.0]])


def test_seams_get_continuous_u_and_poles_take_their_neighbours_u():
    # One face straddling u = 0 / 1 (-y, behind the sphere) and one fan face at the pole.
    q = np.array([[-0.1, -1.0, 0.0], [0.1, -1.0, 0.0], [0.0, -1.0, 0.1],
                  [0.0, 0.0, 1.0], [0.5, 0.5, 0.7], [-0.5, 0.5, 0.7]])
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    uv = corner_uvs("SPHERE", q, np.zeros(6, int), np.array([0, 3]))
    assert np.ptp(uv[:3, 0]) < 0.1  # not smeared across the texture
    plain = s_map("SPHERE", q)
    assert uv[3, 0] == pytest.approx(plain[4:, 0].mean())


def test_terminator_offset_follows_cycles():
    from addon.core.terminator import occluded, terminator_offset
    # A flat triangle: corner normals equal the face normal, so nothing is lifted.
    tri = np.array([[[0, 0, 0], [1, 0, 0], [0, 1, 0]]], float)
    flat_n = np.tile([0.0, 0.0, 1.0], (1, 3, 1))
    p = np.array([[0.25, 0.25, 0.0]])
    lifted, amount = terminator_offset(p, tri, flat_n, np.array([[1.0, 0.0, 0.05]]) / np.hypot(1, 0.05))
    np.testing.assert_allclose(lifted, p)
    # Smooth normals splayed outwards and a grazing light: lifted off the face, outwards.
    splay = np.array([[[-0.5, -0.5, 1.0], [0.5, 0.0, 1.0], [0.0, 0.5, 1.0]]])
    splay /= np.linalg.norm(splay, axis=2, keepdims=True)
    lifted, amount = terminator_offset(p, tri, splay, np.array([[-1.0, 0.0, 0.02]]) / np.hypot(1, 0.02))
    assert amount[0] > 0.5 and lifted[0, 2] > 0
    # A light well above the face leaves it alone.
    _, amount = terminator_offset(p, tri, splay, np.array([[0.0, 0.0, 1.0]]))
    assert amount[0] == 0.0
    # Segments towards the light, blocked by a square roof or not.
    roof_v = np.array([[-1, -1, 2], [1, -1, 2], [1, 1, 2], [-1, 1, 2]], float)
    roof_f = np.array([[0, 1, 2], [0, 2, 3]])
    origins = np.array([[0, 0, 0.0], [3, 0, 0.0], [0, 0, 3.0]])
    up = np.tile([0.0, 0.0, 1.0], (3, 1))
    assert occluded(origins, up, np.full(3, np.inf), roof_v, roof_f).tolist() == [True, False, False]
    assert not occluded(origins[:1], up[:1], np.array([1.5]), roof_v, roof_f)[0]  # light below the roof
