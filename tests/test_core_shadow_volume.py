"""Shadow volumes and the +1/-1 count, against analytic shadows, without bpy."""
import numpy as np
import pytest

from addon.core.geometry import Light
from addon.core.raster import rasterize, to_clip
from addon.core.shadow_volume import count_volumes, scene_reach, shadow_volume
from addon.core.silhouette import is_closed
from tests.helpers import cube_arrays, uv_sphere_arrays
from tests.volume_helpers import look_at, sphere_hit, unproject

SIZE = 80
GROUND_V = np.array([[-8, -8, 0], [8, -8, 0], [8, 8, 0], [-8, 8, 0]], float)
GROUND_F = np.array([[0, 1, 2], [0, 2, 3]])
LIGHTS = [Light.sun((0.5, 0.2, 1.0)), Light.point((1.0, 0.5, 5.0))]


def signed_volume(vertices, faces):
    tri = vertices[faces]
    return float(np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6.0)


def _scene(extra_v, extra_f):
    return np.vstack([GROUND_V, extra_v]), np.vstack([GROUND_F, extra_f + len(GROUND_V)])


def _count(volumes, eye, vertices, faces, mode="auto", target=(0, 0, 0.5)):
    matrix = look_at(eye, target)
    raster = rasterize(to_clip(matrix, vertices), faces, SIZE, SIZE)
    count, used = count_volumes(volumes, matrix, raster.depth, SIZE, SIZE, mode)
    return raster, count, used, unproject(matrix, raster.depth, SIZE, SIZE)


@pytest.mark.parametrize("light", LIGHTS, ids=["sun", "point"])
@pytest.mark.parametrize("infinite", [False, True])
def test_volumes_are_closed_and_face_outwards(light, infinite):
    for v, f in (uv_sphere_arrays(24, 12, 1.0, (0, 0, 2)), cube_arrays(1.5, (1, 0, 2))):
        vol = shadow_volume(v, f, light, reach=30.0, infinite=infinite)
        assert vol.path == "silhouette"
        assert is_closed(vol.faces, len(vol.vertices))
        assert np.all(np.isfinite(vol.vertices))
        if not infinite:
            assert signed_volume(vol.finite_vertices(30.0), vol.faces) > 0


@pytest.mark.parametrize("light", LIGHTS, ids=["sun", "point"])
def test_ball_shadow_matches_the_analytic_one_and_the_camera_inside_needs_zfail(light):
    sv, sf = uv_sphere_arrays(64, 32, 1.0, (0, 0, 1.5))
    v, f = _scene(sv, sf)
    vol = shadow_volume(sv, sf, light, reach=scene_reach(light, v))
    for eye, expect in (((5, -6, 5), "zpass"), ((0.3, -0.2, 0.6), "zfail")):
        raster, count, used, points = _count([vol], eye, v, f)
        assert used == [expect]
        on_ground = raster.covered & (raster.face < 2)
        to_light = light.directions_to_light(points.reshape(-1, 3)).reshape(points.shape)
        truth = sphere_hit(points, to_light, np.array([0, 0, 1.5]), 1.0)
        wrong = ((count > 0) != truth) & on_ground
        assert wrong.sum() <= 0.003 * on_ground.sum()
        if expect == "zfail":
            # Under the ball, inside its volume: z-pass alone gets every pixel wrong.
            assert truth[on_ground].mean() > 0.9
            _, zpass, _, _ = _count([vol], eye, v, f, mode="zpass")
            assert (((zpass > 0) != truth) & on_ground).sum() > 0.9 * on_ground.sum()


def test_lit_side_of_a_caster_is_not_shadowed_by_its_own_near_cap():
    sv, sf = uv_sphere_arrays(32, 16, 1.0, (0, 0, 1.5))
    light = Light.sun((0.0, 0.0, 1.0))
    v, f = _scene(sv, sf)
    raster, count, _, _ = _count([shadow_volume(sv, sf, light, reach=20.0)], (0, -5, 6), v, f)
    ball = raster.covered & (raster.face >= 2)
    normals = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    lit_face = (normals @ light.vector) > 1e-3 * np.linalg.norm(normals, axis=1)
    lit_pixels = ball & lit_face[np.maximum(raster.face, 0)]
    assert lit_pixels.sum() > 100 and not np.any(count[lit_pixels] > 0)


def test_open_caster_both_windings_and_border_edges():
    quad = np.array([[-1, -1, 2], [1, -1, 2], [1, 1, 2], [-1, 1, 2]], float)
    light = Light.sun((0, 0, 1))
    v, f = _scene(quad, np.array([[0, 1, 2], [0, 2, 3]]))
    for faces in ([[0, 1, 2], [0, 2, 3]], [[0, 2, 1], [0, 3, 2]]):
        vol = shadow_volume(quad, np.array(faces), light, reach=10.0)
        assert vol.path == "open" and vol.silhouette_edges == 4 and is_closed(vol.faces, len(vol.vertices))
        raster, count, _, points = _count([vol], (0.5, -5, 6), v, f)
        ground = raster.covered & (raster.face < 2)
        truth = (np.abs(points[..., 0]) < 1) & (np.abs(points[..., 1]) < 1)
        rim = (np.abs(np.abs(points[..., 0]) - 1) < 0.05) | (np.abs(np.abs(points[..., 1]) - 1) < 0.05)
        assert np.all(((count > 0) == truth)[ground & ~rim])


def test_non_manifold_edge_shared_by_three_faces():
    # Three fins on one edge: every fin blocks light; the count stays a count.
    v = np.array([[0, -1, 2], [0, 1, 2], [1, 0, 2.2], [-1, 0, 2.2], [0, 0, 3]], float)
    f = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]])
    vol = shadow_volume(v, f, Light.sun((0.1, 0.0, 1.0)), reach=10.0)
    assert vol.path == "open" and is_closed(vol.faces, len(vol.vertices))
    sv, sf = _scene(v, f)
    _, count, _, _ = _count([vol], (0.5, -6, 5), sv, sf)
    assert count.min() >= 0 and count.max() >= 1


def test_edge_on_and_zero_area_faces_and_a_caster_touching_the_ground():
    v, f = cube_arrays(1.0, (0, 0, 0.5))  # resting on the ground
    f = np.vstack([f, [[0, 0, 1]], [[1, 1, 1]]])
    light = Light.sun((0.0, 0.0, 1.0))  # the cube's four sides are edge-on
    vol = shadow_volume(v, f, light, reach=10.0)
    assert np.all(np.isfinite(vol.vertices)) and len(vol.faces) > 0
    gv, gf = _scene(v, f)
    raster, count, _, points = _count([vol], (3, -4, 5), gv, gf)
    assert count.min() >= 0
    ground = raster.covered & (raster.face < 2)
    # Straight down, the cube hides only its own footprint.
    outside = (np.abs(points[..., 0]) > 0.55) | (np.abs(points[..., 1]) > 0.55)
    assert not np.any((count > 0) & ground & outside)


def test_point_light_inside_a_casters_bounding_box():
    # A lampshade: an open cylinder around the light; light escapes only up and down.
    n = 24
    angle = np.linspace(0, 2 * np.pi, n, endpoint=False)
    ring = np.column_stack([np.cos(angle), np.sin(angle)])
    v = np.vstack([np.column_stack([ring, np.full(n, 1.5)]), np.column_stack([ring, np.full(n, 2.5)])])
    j = np.arange(n)
    f = np.vstack([np.column_stack([j, (j + 1) % n, n + (j + 1) % n]), np.column_stack([j, n + (j + 1) % n, n + j])])
    light = Light.point((0.0, 0.0, 2.0))
    vol = shadow_volume(v, f, light, reach=40.0)
    assert vol.path == "open" and np.all(np.isfinite(vol.vertices))
    gv, gf = _scene(v, f)
    raster, count, _, points = _count([vol], (0.5, -7, 6), gv, gf, target=(0, 0, 0))
    ground = raster.covered & (raster.face < 2)
    r = np.hypot(points[..., 0], points[..., 1])
    # The ground is lit inside the cone through the shade's bottom rim (radius 1 at 0.5
    # below the light, so radius 4 on the ground two below it) and shadowed outside it.
    assert np.all((count == 0)[ground & (r < 3.8)]) and np.all((count > 0)[ground & (r > 4.2)])
    assert np.count_nonzero(ground & (r > 4.2)) > 100


def test_concave_caster_shadows_itself():
    # An L-shaped block: the tall part shadows the top of the low part.
    low, _ = cube_arrays(1.0, (0, 0, 0.5))
    v1, f1 = cube_arrays(1.0, (0, 0, 0.5))
    v2, f2 = cube_arrays(1.0, (-1.0, 0, 1.0))
    v2[:, 2] = np.where(v2[:, 2] > 1.0, 2.0, 0.0)
    v, f = np.vstack([v1, v2]), np.vstack([f1, f2 + 8])
    light = Light.sun((-1.0, 0.0, 1.0))  # from the tall side
    vol = shadow_volume(v, f, light, reach=20.0)
    gv, gf = _scene(v, f)
    raster, count, _, points = _count([vol], (2.5, -3.0, 4.0), gv, gf, target=(0, 0, 0.8))
    top_of_low = raster.covered & (np.abs(points[..., 2] - 1.0) < 1e-6) & (points[..., 0] > -0.45) & (points[..., 0] < 0.45)
    assert top_of_low.sum() > 20
    # The tall part's top edge is at x = -0.5, z = 2: its shadow on z = 1 reaches x = 0.5.
    assert np.all(count[top_of_low] > 0)


def test_degenerate_reach_is_a_clear_error():
    from addon.core.errors import DegenerateInputError
    v, f = cube_arrays()
    with pytest.raises(DegenerateInputError, match="reach"):
        shadow_volume(v, f, LIGHTS[0], reach=0.0)


def test_a_suns_reach_per_caster_is_just_past_the_scene():
    import numpy as np

    from addon.core.geometry import Light
    from addon.core.shadow_volume import scene_reach
    light = Light.sun((0.0, 0.0, 1.0))
    scene = np.array([[-5, -5, 0], [5, 5, 0], [-5, 5, 3], [5, -5, 3]], float)
    caster = np.array([[0, 0, 2.0], [0.5, 0, 2.5]])
    reach = scene_reach(light, scene, caster)
    # Its highest point (the one nearest the light) must reach the ground, and a hair more.
    assert 2.5 < reach < 2.5 + 0.2
    assert scene_reach(light, scene) > reach  # the whole scene's width without the caster


@pytest.mark.parametrize("light", LIGHTS + [Light.sun((0.9, 0.1, 0.35))], ids=["sun", "point", "low_sun"])
def test_a_volume_cut_off_at_the_ground_counts_as_the_full_one(light):
    from addon.core.shadow_volume import far_cap_hidden, far_plane
    # A torus-like ring of boxes and a ball over a ground, with a wall the shadows reach.
    wall_v = np.array([[-8, 6, 0], [8, 6, 0], [8, 6, 6], [-8, 6, 6]], float)
    sv, sf = uv_sphere_arrays(24, 12, 1.0, (0.5, 0.3, 1.6))
    cv, cf = cube_arrays(1.2, (-1.5, 1.0, 2.4))
    v = np.vstack([GROUND_V, wall_v, sv, cv])
    f = np.vstack([GROUND_F, GROUND_F + 4, sf + 8, cf + 8 + len(sv)])
    scene_points = np.vstack([GROUND_V, wall_v, sv, cv])
    plain, cut = [], []
    for cv_, cf_ in ((sv, sf), (cv, cf)):
        reach = scene_reach(light, scene_points, cv_)
        plane = far_plane(light, scene_points, cv_, reach=reach)
        assert plane is not None
        # The whole scene is on the plane's light side, and the cut volume is shorter.
        assert np.all(plane.heights(scene_points) > 0)
        plain.append(shadow_volume(cv_, cf_, light, reach=reach))
        cut.append(shadow_volume(cv_, cf_, light, reach=reach, far=plane))
        assert cut[-1].far_plane is plane and is_closed(cut[-1].faces, len(cut[-1].vertices))
        assert np.allclose(plane.heights(cut[-1].vertices[len(cut[-1].vertices) // 2:, :3]), 0.0, atol=1e-9)
    for eye in ((5, -9, 6), (-7, -3, 2.5)):
        matrix = look_at(eye, (0, 1, 0.8))
        assert all(far_cap_hidden(vol, matrix) for vol in cut)
        raster = rasterize(to_clip(matrix, v), f, SIZE, SIZE)
        full, _ = count_volumes(plain, matrix, raster.depth, SIZE, SIZE)
        short, _ = count_volumes(cut, matrix, raster.depth, SIZE, SIZE)
        assert (full > 0).sum() > 50
        assert np.array_equal(full > 0, short > 0)


def test_the_far_cap_is_counted_where_the_camera_is_beyond_the_cut():
    from addon.core.geometry import Plane
    from addon.core.shadow_volume import far_cap_hidden, far_plane
    light = LIGHTS[0]
    cv, cf = cube_arrays(1.0, (0, 0, 2))
    plane = far_plane(light, np.vstack([GROUND_V, cv]), cv)
    vol = shadow_volume(cv, cf, light, reach=10.0, far=plane)
    assert not far_cap_hidden(vol, look_at((1, -2, -3), (0, 0, 2)))  # a camera under the ground
    assert far_cap_hidden(vol, look_at((1, -6, 3), (0, 0, 1)))
    # A point light among the casters' vertices, every way: no plane is met by every ray.
    around = Light.point((0.0, 0.0, 2.0))
    assert far_plane(around, np.vstack([GROUND_V, cv]), cv) is None
    # Given a plane, every far point lies on it.
    flat = Plane(np.array([0.0, 0.0, 1.0]), -0.5)
    vol = shadow_volume(cv, cf, Light.point((0.3, 0.2, 6.0)), reach=10.0, far=flat)
    far = vol.vertices[len(vol.vertices) // 2:]
    assert np.allclose(flat.heights(far[:, :3] / far[:, 3:]), 0.0)


@pytest.mark.parametrize("light", LIGHTS + [Light.sun((0.9, 0.1, 0.35))], ids=["sun", "point", "low_sun"])
def test_the_scene_worked_out_once_gives_each_casters_reach_and_far_plane_bit_for_bit(light):
    """Issue 17: one VolumeScene per run instead of the scene's boxes once per caster."""
    from addon.core.shadow_volume import VolumeScene, far_plane
    rng = np.random.default_rng(3)
    points = np.vstack([GROUND_V, rng.uniform(-4, 4, (40, 3)) + [0, 0, 4]])
    normals = np.array([[0.0, 0.2, 1.0]])
    once = VolumeScene(light, points, normals)
    for k in range(6):
        caster = rng.uniform(-1, 1, (30, 3)) + [k - 2.5, 0.5, 2.0]
        reach = scene_reach(light, points, caster)
        assert once.reach(caster) == reach and once.reach() == scene_reach(light, points)
        plane, again = far_plane(light, points, caster, normals, reach), once.far_plane(caster, reach)
        assert (plane is None) == (again is None)
        if plane is not None:
            np.testing.assert_array_equal(plane.normal, again.normal)
            assert plane.offset == again.offset


def test_flat_boxes_judge_as_box_normals_does():
    from addon.core.shadow_volume import box_normals, flat_boxes
    cube = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    card = cube * [2.0, 3.0, 0.0]
    boxes = np.stack([cube, card, card + 5, cube * np.nan])
    assert flat_boxes(boxes).tolist() == [False, True, True, False]
    assert len(box_normals(boxes)) == 2


def test_unique_rows_is_numpys_row_unique():
    from addon.core.shadow_volume import _unique_rows
    rng = np.random.default_rng(5)
    faces = rng.integers(0, 4000, (3000, 3))
    faces = np.vstack([faces, faces[:700], faces[:50]])
    for f in (faces, faces + (1 << 21)):  # packed keys, then the row sort they stand in for
        rows, counts = _unique_rows(f)
        want_rows, want_counts = np.unique(f, axis=0, return_counts=True)
        np.testing.assert_array_equal(rows, want_rows)
        np.testing.assert_array_equal(counts, want_counts)


@pytest.mark.parametrize("light", LIGHTS + [Light.point((0.5, 0.3, 1.6))], ids=["sun", "point", "point_inside"])
@pytest.mark.parametrize("infinite", [False, True])
def test_many_casters_in_one_pass_are_each_casters_own_volume(light, infinite):
    """Issue 17: shadow_volumes builds every caster at once; each volume is the one
    shadow_volume builds for that caster alone, bit for bit (closed, open, with and
    without Blender's edge ids, a point light inside a closed caster, far planes)."""
    from addon.core.shadow_volume import far_plane, shadow_volumes
    sv, sf = uv_sphere_arrays(24, 12, 1.0, (0.5, 0.3, 1.6))
    cv, cf = cube_arrays(1.2, (-1.5, 1.0, 2.4))
    card_v = np.array([[-1, -1, 3], [1, -1, 3.2], [1, 1, 3.1], [-1, 1, 3.0]], float)
    card_f = np.array([[0, 1, 2], [0, 2, 3]])

    def edge_ids(f):
        start, end = f.reshape(-1), np.roll(f, -1, axis=1).reshape(-1)
        key = np.minimum(start, end) * 100000 + np.maximum(start, end)
        return np.unique(key, return_inverse=True)[1].reshape(-1, 3)
    casters = [(sv, sf, None), (cv, cf, edge_ids(cf)), (card_v, card_f, None), (sv, sf[: len(sf) // 2], edge_ids(sf[: len(sf) // 2]))]
    points = np.vstack([GROUND_V, sv, cv, card_v])
    reach = [scene_reach(light, points, v) for v, _, _ in casters]
    far = [None if infinite else far_plane(light, points, v, reach=r) for (v, _, _), r in zip(casters, reach)]
    together = shadow_volumes(casters, light, reach=reach, infinite=infinite, far=far)
    for (v, f, e), r, p, got in zip(casters, reach, far, together):
        alone = shadow_volume(v, f, light, reach=r, infinite=infinite, face_edges=e, far=p)
        np.testing.assert_array_equal(got.vertices, alone.vertices)
        np.testing.assert_array_equal(got.faces, alone.faces)
        assert (got.n_cap, got.path, got.silhouette_edges) == (alone.n_cap, alone.path, alone.silhouette_edges)
        assert got.far_plane is alone.far_plane
    assert {v.path for v in together} == {"silhouette", "open"}


def test_far_planes_of_many_casters_at_once_are_each_casters_own():
    # One pass over every caster's vertices gives, caster by caster, what the one-caster
    # call gives: sun and point light, a caster with no vertices, a caster whose plain
    # extrusion is shorter than any plane's (None).
    from addon.core.geometry import Light
    from addon.core.shadow_volume import VolumeScene
    rng = np.random.default_rng(11)
    ground = np.array([[x, y, 0.0] for x in (-5, 5) for y in (-5, 5)])
    casters = [rng.normal(size=(40, 3)) * 0.3 + [rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(1, 3)]
               for _ in range(6)] + [np.zeros((0, 3))]
    points = np.vstack([ground] + casters[:-1])
    for light in (Light.sun(np.array([0.3, -0.2, 0.93])), Light("POINT", np.array([0.5, 0.4, 8.0]))):
        scene = VolumeScene(light, points)
        reaches = [scene.reach(c) for c in casters]
        reaches[2] = 1e-6  # nothing beats an extrusion this short
        batch = scene.far_planes(casters, reaches)
        single = [scene.far_plane(c, r) for c, r in zip(casters, reaches)]
        assert batch[-1] is None and batch[2] is None
        assert sum(p is not None for p in batch) >= 4
        for got, want in zip(batch, single):
            assert (got is None) == (want is None)
            if got is not None:
                np.testing.assert_array_equal(got.normal, want.normal)
                assert got.offset == want.offset
