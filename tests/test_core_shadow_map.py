"""Shadow maps where they work and where they fail, against analytic shadows, without bpy."""
import numpy as np
import pytest

from addon.core.geometry import Light
from addon.core.raster import rasterize, to_clip
from addon.core.shadow_map import cube_views, lookup, render_map, spot_view, sun_view
from tests.helpers import GROUND_V, cube_arrays, on_ground, uv_sphere_arrays
from tests.volume_helpers import look_at, sphere_hit, unproject

SIZE = 96
SUN = Light.sun((0.5, 0.2, 1.0))
LAMP = Light.point((1.0, 0.5, 5.0))


def _shadow(views, v, f, light, eye=(5, -6, 5), target=(0, 0, 0.5), **params):
    """The map's shadow mask from a camera, with the points and face ids it saw."""
    matrix = look_at(eye, target)
    cam = rasterize(to_clip(matrix, v), f, SIZE, SIZE)
    points = unproject(matrix, cam.depth, SIZE, SIZE)
    covered = cam.covered.reshape(-1)
    faces = f[cam.face.reshape(-1)[covered]]
    normals = np.cross(v[faces[:, 1]] - v[faces[:, 0]], v[faces[:, 2]] - v[faces[:, 0]])
    lit = lookup(render_map(views, v, f), points.reshape(-1, 3)[covered], normals, light, **params)
    shadow = np.zeros(SIZE * SIZE, bool)
    shadow[covered] = lit < 0.5
    return shadow.reshape(SIZE, SIZE), cam, points


def _ball_truth(points, light, centre=(0, 0, 1.5), radius=1.0):
    d = light.directions_to_light(points.reshape(-1, 3)).reshape(points.shape)
    return sphere_hit(points, d, np.array(centre, float), radius)


BALL = uv_sphere_arrays(64, 32, 1.0, (0, 0, 1.5))


@pytest.mark.parametrize("light", [SUN, LAMP], ids=["sun", "point"])
def test_default_parameters_match_the_analytic_shadow(light):
    v, f = on_ground(BALL)
    views = [sun_view(light, v, 1024)] if light.kind == "SUN" else cube_views(light, v, 1024)
    shadow, cam, points = _shadow(views, v, f, light)
    ground = cam.covered & (cam.face < 2)
    truth = _ball_truth(points, light)
    assert truth[ground].sum() > 100
    assert ((shadow != truth) & ground).sum() <= 0.03 * truth[ground].sum()


def test_no_bias_gives_acne_and_the_default_bias_removes_it():
    v, f = on_ground(BALL)
    views = [sun_view(SUN, v, 1024)]
    shadow, cam, points = _shadow(views, v, f, SUN, bias=0.0, slope=0.0)
    lit_ground = cam.covered & (cam.face < 2) & ~_ball_truth(points, SUN)
    assert shadow[lit_ground].mean() > 0.2  # speckled self-shadowing on the lit ground
    shadow, _, _ = _shadow(views, v, f, SUN)
    assert shadow[lit_ground].mean() < 0.002


def test_too_much_bias_detaches_the_shadow_from_its_caster():
    # A box on the ground, the sun low: the shadow starts at the box's foot.
    box = cube_arrays(1.0, (0, 0, 0.5))
    light = Light.sun((1.0, 0.0, 0.6))
    v, f = on_ground(box)
    views = [sun_view(light, v, 512)]
    eye, target = (-4, -4, 4), (-0.8, 0, 0)
    good, cam, points = _shadow(views, v, f, light, eye, target)
    panned, _, _ = _shadow(views, v, f, light, eye, target, bias=60.0, slope=0.0)
    ground = cam.covered & (cam.face < 2)
    x, y = points[..., 0], points[..., 1]
    # Ground just behind the box's shadowed side, within a short distance of its foot.
    foot = ground & (x < -0.55) & (x > -0.9) & (np.abs(y) < 0.4)
    assert foot.sum() > 5
    assert good[foot].mean() > 0.95 and panned[foot].mean() < 0.5


def test_low_resolution_aliases_and_resolution_fixes_it():
    v, f = on_ground(BALL)
    errors = []
    for res in (64, 256, 1024):
        shadow, cam, points = _shadow([sun_view(SUN, v, res)], v, f, SUN)
        ground = cam.covered & (cam.face < 2)
        errors.append(((shadow != _ball_truth(points, SUN)) & ground).sum())
    assert errors[0] > errors[1] > errors[2]


def test_grazing_receiver_needs_the_slope_bias():
    v, f = on_ground(BALL)
    light = Light.sun((1.0, 0.0, 0.12))  # about 7 degrees above the ground
    views = [sun_view(light, v, 1024)]
    flat, cam, points = _shadow(views, v, f, light, bias=1.0, slope=0.0)
    sloped, _, _ = _shadow(views, v, f, light)
    lit_ground = cam.covered & (cam.face < 2) & ~_ball_truth(points, light)
    assert flat[lit_ground].mean() > 0.05 and sloped[lit_ground].mean() < 0.01


def test_caster_outside_the_fitted_frustum_casts_nothing():
    v, f = on_ground(BALL)
    overhead = Light.sun((0.0, 0.0, 1.0))
    # Fitted to the ground alone, the map's depth range starts just above the ground: the
    # ball is clipped out of pass 1 and its shadow is lost.
    receiver_only = sun_view(overhead, GROUND_V, 1024)
    missing, cam, points = _shadow([receiver_only], v, f, overhead, eye=(4, -5, 7), target=(0, 0, 0))
    truth = _ball_truth(points, overhead) & cam.covered & (cam.face < 2)
    assert truth.sum() > 30
    assert missing[truth].mean() < 0.1
    fitted, _, _ = _shadow([sun_view(overhead, v, 1024)], v, f, overhead, eye=(4, -5, 7), target=(0, 0, 0))
    assert fitted[truth].mean() > 0.97


def test_near_plane_cutting_a_caster_loses_its_shadow():
    v, f = on_ground(BALL)
    lamp = Light.point((0.0, 0.0, 3.2))  # 0.7 above the ball's top
    # The ball lies 0.7 to 2.7 from the lamp, the ground 3.2 below it: a near plane at 2.8
    # cuts the whole ball out of the map but keeps the ground.
    clipped, cam, points = _shadow(cube_views(lamp, v, 512, near=2.8), v, f, lamp)
    good, _, _ = _shadow(cube_views(lamp, v, 512), v, f, lamp)
    truth = _ball_truth(points, lamp) & cam.covered & (cam.face < 2)
    assert truth.sum() > 100
    assert good[truth].mean() > 0.98 and clipped[truth].mean() < 0.1


def test_point_light_between_two_casters_uses_two_cube_faces():
    left = uv_sphere_arrays(32, 16, 0.6, (-2.0, 0, 1.5))
    right = uv_sphere_arrays(32, 16, 0.6, (2.0, 0, 1.5))
    lamp = Light.point((0.0, 0.0, 1.8))
    v, f = on_ground(left, right)
    shadow, cam, points = _shadow(cube_views(lamp, v, 512), v, f, lamp, eye=(0, -9, 7), target=(0, 0, 0))
    ground = cam.covered & (cam.face < 2)
    truth = (_ball_truth(points, lamp, (-2.0, 0, 1.5), 0.6) | _ball_truth(points, lamp, (2.0, 0, 1.5), 0.6))
    both = [(truth & ground & (points[..., 0] < 0)).sum(), (truth & ground & (points[..., 0] > 0)).sum()]
    assert min(both) > 30
    assert ((shadow != truth) & ground).sum() <= 0.03 * truth[ground].sum()


def test_spot_view_covers_its_cone():
    v, f = on_ground(BALL)
    spot = Light.point((0.5, -0.5, 6.0))
    view = spot_view(spot, (-0.05, 0.05, -1.0), np.radians(40), v, 1024)
    shadow, cam, points = _shadow([view], v, f, spot)
    ground = cam.covered & (cam.face < 2) & (np.hypot(points[..., 0], points[..., 1]) < 3.0)
    truth = _ball_truth(points, spot)
    assert ((shadow != truth) & ground).sum() <= 0.02 * truth[ground].sum()
