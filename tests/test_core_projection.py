"""The shadow matrix (lesson eq. 1-6) and the ground-shadow geometry, without bpy."""
import numpy as np
import pytest

from addon.core.errors import DegenerateInputError, LightPlacementError
from addon.core.geometry import Light, Plane
from addon.core.ground_shadow import ground_shadow
from addon.core.projection import apply_homogeneous, shadow_matrix
from tests.helpers import cube_arrays, uv_sphere_arrays

GROUND = Plane.from_point_normal((0, 0, 0), (0, 0, 1))


def project(matrix, points):
    h = apply_homogeneous(matrix, points)
    return h[:, :3] / h[:, 3:]


def test_matrix_is_lesson_eq6_for_z0_and_a_sun():
    xl, yl, zl = 0.3, -0.4, 0.8
    lesson_rows = np.array([[1, 0, 0, 0], [0, 1, 0, 0], [-xl / zl, -yl / zl, 0, 0], [0, 0, 0, 1]])
    m = shadow_matrix(GROUND, Light("SUN", np.array([xl, yl, zl])))
    # The lesson multiplies row vectors: [x y z 1] M_lesson; ours takes column vectors.
    np.testing.assert_allclose(m.T, lesson_rows, atol=1e-15)


def test_sun_projection_follows_eq1_on_a_general_plane():
    plane = Plane.from_point_normal((1.0, 2.0, -0.5), (0.2, -0.3, 0.9))
    light = Light.sun((0.5, 0.1, 0.7))
    rng = np.random.default_rng(1)
    p = rng.normal(size=(50, 3)) * 3 + plane.normal * 5
    s = project(shadow_matrix(plane, light), p)
    np.testing.assert_allclose(plane.heights(s), 0, atol=1e-12)
    # S = P - alpha L: the offset from P to S is parallel to L.
    np.testing.assert_allclose(np.cross(p - s, light.vector), 0, atol=1e-12)


def test_point_light_projects_along_rays_from_the_light():
    plane = Plane.from_point_normal((0, 0, 1.0), (0.1, 0.0, 1.0))
    light = Light.point((0.5, -1.0, 8.0))
    p = np.array([[0.0, 0.0, 3.0], [2.0, 1.0, 2.0], [-1.0, 3.0, 5.0]])
    s = project(shadow_matrix(plane, light), p)
    np.testing.assert_allclose(plane.heights(s), 0, atol=1e-12)
    # Light, point and shadow are collinear, with the point between the other two.
    np.testing.assert_allclose(np.cross(p - light.vector, s - light.vector), 0, atol=1e-10)
    assert np.all(np.einsum("ij,ij->i", p - light.vector, s - p) > 0)


def test_sphere_shadow_is_the_analytic_ellipse():
    radius, height, elev = 1.0, 2.0, np.radians(35.0)
    v, f = uv_sphere_arrays(128, 64, radius, (0.0, 0.0, height))
    light = Light.sun((np.cos(elev), 0.0, np.sin(elev)))
    result = ground_shadow(v, f, GROUND, light)
    assert result.mode == "outline" and result.mesh.n_faces == 1
    pts = result.mesh.vertices
    centre_x = -height / np.tan(elev)
    # Semi-axes: r / sin(elevation) along the light's azimuth, r across it.
    a, b = radius / np.sin(elev), radius
    e = ((pts[:, 0] - centre_x) / a) ** 2 + (pts[:, 1] / b) ** 2
    # The outline of a faceted sphere lies between the inscribed and the true ellipse.
    assert np.all(e <= 1.0 + 1e-9) and np.all(e >= np.cos(np.pi / 64) ** 2 - 1e-3)
    np.testing.assert_allclose(pts[:, 2], 0.0, atol=1e-12)


def test_outline_has_far_fewer_polygons_than_the_caster():
    v, f = uv_sphere_arrays(64, 32, 1.0, (0, 0, 3))
    result = ground_shadow(v, f, GROUND, Light.point((1.0, 0.5, 9.0)))
    assert result.mode == "outline"
    assert result.mesh.n_faces == 1 and result.caster_faces == len(f)


def test_cube_under_an_overhead_sun_is_a_square():
    v, f = cube_arrays(2.0, (0, 0, 2))
    result = ground_shadow(v, f, GROUND, Light.sun((0, 0, 1)))
    assert result.mode == "outline" and result.mesh.n_faces == 1
    pts = result.mesh.vertices
    assert len(pts) == 4
    np.testing.assert_allclose(np.sort(np.abs(pts[:, :2]).ravel()), np.ones(8))


def test_lift_raises_the_shadow_off_the_plane():
    v, f = cube_arrays(1.0, (0, 0, 2))
    result = ground_shadow(v, f, GROUND, Light.sun((0.2, 0, 1)), lift=0.01)
    np.testing.assert_allclose(result.mesh.vertices[:, 2], 0.01)


@pytest.mark.parametrize("direction", [(1, 0, 0), (1, 0, -0.2)])
def test_sun_on_or_below_horizon_is_refused(direction):
    v, f = cube_arrays(1.0, (0, 0, 2))
    with pytest.raises(LightPlacementError, match="horizon"):
        ground_shadow(v, f, GROUND, Light.sun(direction))


def test_sun_near_horizon_names_the_angle_and_the_limit():
    v, f = cube_arrays(1.0, (0, 0, 2))
    elev = np.radians(1.0)
    with pytest.raises(LightPlacementError, match=r"1\.00° .*2° limit"):
        ground_shadow(v, f, GROUND, Light.sun((np.cos(elev), 0, np.sin(elev))), horizon_limit_deg=2.0)
    # A lower limit accepts the same light, and the shadow stays finite.
    result = ground_shadow(v, f, GROUND, Light.sun((np.cos(elev), 0, np.sin(elev))), horizon_limit_deg=0.5)
    assert np.all(np.isfinite(result.mesh.vertices))


@pytest.mark.parametrize("z", [0.0, -1.0])
def test_point_light_at_or_below_the_plane_is_refused(z):
    v, f = cube_arrays(1.0, (0, 0, 2))
    with pytest.raises(LightPlacementError, match="ground plane"):
        ground_shadow(v, f, GROUND, Light.point((0, 0, z)))


def test_parts_below_the_plane_cast_no_anti_shadow():
    # A cube half sunk into the ground under an overhead sun: only the part above casts.
    v, f = cube_arrays(2.0, (0, 0, 0))
    result = ground_shadow(v, f, GROUND, Light.sun((0.3, 0.0, 1.0)))
    assert result.clipped_faces > 0
    pts = result.mesh.vertices
    # Without clipping, the bottom would project to x = -1 - (-1)(0.3) = -0.7 .. 1.3; the
    # top half (z in [0, 1]) projects to x in [-1 - 0.3, 1]: the shadow reaches no further.
    assert pts[:, 0].min() == pytest.approx(-1.3) and pts[:, 0].max() == pytest.approx(1.0)


def test_caster_entirely_below_the_plane_casts_nothing():
    v, f = cube_arrays(1.0, (0, 0, -2))
    result = ground_shadow(v, f, GROUND, Light.sun((0.0, 0.0, 1.0)))
    assert result.mode == "empty" and result.mesh.n_faces == 0


def test_caster_above_a_point_light_is_clipped_away():
    v, f = cube_arrays(1.0, (0, 0, 6))
    result = ground_shadow(v, f, GROUND, Light.point((0, 0, 4)))
    assert result.mode == "empty"


def test_caster_straddling_a_point_lights_height_is_a_clear_error():
    v, f = cube_arrays(2.0, (3, 0, 4))
    with pytest.raises(LightPlacementError, match="below the light's horizon"):
        ground_shadow(v, f, GROUND, Light.point((0, 0, 4)))


def test_open_single_quad_caster():
    v = np.array([[-1, -1, 2], [1, -1, 2], [1, 1, 2], [-1, 1, 2]], dtype=float)
    for faces in ([[0, 1, 2], [0, 2, 3]], [[0, 2, 1], [0, 3, 2]]):  # both windings cast
        result = ground_shadow(v, np.array(faces), GROUND, Light.sun((0, 0, 1)))
        assert result.mode == "outline" and result.mesh.n_faces == 1
        assert len(result.mesh.vertices) == 4


def test_torus_like_hole_falls_back_to_faces_and_keeps_the_hole():
    # A square ring (annulus) facing up: its outline has a clockwise inner loop.
    outer = np.array([[-2, -2], [2, -2], [2, 2], [-2, 2]], float)
    inner = outer / 2
    v = np.column_stack([np.vstack([outer, inner]), np.full(8, 1.0)])
    f = []
    for i in range(4):
        j = (i + 1) % 4
        f += [[i, j, 4 + j], [i, 4 + j, 4 + i]]
    result = ground_shadow(v, np.array(f), GROUND, Light.sun((0, 0, 1)))
    assert result.mode == "faces" and "hole" in result.reason
    from addon.core.polygon2d import points_in_polygon
    tris = result.mesh.vertices[result.mesh.corners.reshape(-1, 3)][:, :, :2]
    centre_covered = any(points_in_polygon(np.zeros((1, 2)), t)[0] for t in tris)
    assert not centre_covered


def test_shadow_is_cut_to_the_ground_hull():
    v, f = cube_arrays(2.0, (0, 0, 2))
    hull = GROUND.to_2d(np.array([[-1.5, -0.5, 0], [1.5, -0.5, 0], [1.5, 0.5, 0], [-1.5, 0.5, 0]]))
    result = ground_shadow(v, f, GROUND, Light.sun((0, 0, 1)), ground_hull=hull)
    pts = result.mesh.vertices
    assert pts[:, 1].max() == pytest.approx(0.5) and pts[:, 1].min() == pytest.approx(-0.5)
    outside = ground_shadow(v, f, GROUND, Light.sun((0, 0, 1)), ground_hull=hull + 10.0)
    assert outside.mode == "empty"


def test_degenerate_triangles_and_edge_on_faces_are_harmless():
    v, f = cube_arrays(1.0, (0, 0, 2))
    f = np.vstack([f, [[0, 0, 1], [2, 2, 2]]])
    result = ground_shadow(v, f, GROUND, Light.sun((0, 0, 1)))  # four faces edge-on
    assert result.mode == "outline" and np.all(np.isfinite(result.mesh.vertices))


def test_nan_vertices_are_a_clear_error():
    v, f = cube_arrays(1.0, (0, 0, 2))
    v[0, 0] = np.nan
    with pytest.raises(DegenerateInputError, match="not finite"):
        ground_shadow(v, f, GROUND, Light.sun((0, 0, 1)))
