"""The scan-line renderer: its visibility against the z-buffer, its shadows against
analytic ones and against shadow volumes, and the cases that trouble scan conversion."""
import numpy as np
import pytest

from addon.core.angular import angular_bounds, shadow_pairs
from addon.core.geometry import Light
from addon.core.raster import rasterize, to_clip
from addon.core.scanline import scanline_render
from addon.core.shadow_volume import count_volumes, scene_reach, shadow_volume
from tests.helpers import GROUND_F, GROUND_V, cube_arrays, on_ground, uv_sphere_arrays
from tests.volume_helpers import look_at, sphere_hit, unproject

SIZE = 80


def _render(v, f, light, eye=(5, -6, 5), target=(0, 0, 0.5), size=SIZE):
    matrix = look_at(eye, target)
    return matrix, scanline_render(matrix, v, f, size, size, light, shadow_pairs(angular_bounds(v, f, light)))


@pytest.mark.parametrize("light", [Light.sun((0.5, 0.2, 1.0)), Light.point((1.0, 0.5, 5.0))], ids=["sun", "point"])
def test_visibility_is_the_z_buffers_and_shadows_the_analytic_ones(light):
    v, f = on_ground(uv_sphere_arrays(48, 24, 1.0, (0, 0, 1.5)))
    matrix, img = _render(v, f, light)
    raster = rasterize(to_clip(matrix, v), f, SIZE, SIZE)
    np.testing.assert_array_equal(img.face, raster.face)
    points = unproject(matrix, raster.depth, SIZE, SIZE)
    to_light = light.directions_to_light(points.reshape(-1, 3)).reshape(points.shape)
    truth = sphere_hit(points, to_light, np.array([0, 0, 1.5]), 1.0)
    ground = raster.covered & (raster.face < 2)
    assert truth[ground].sum() > 100
    assert ((img.shadow != truth) & ground).sum() <= 0.02 * truth[ground].sum()
    assert np.all(np.isfinite(img.shaded)) and img.shaded.max() <= 1.0
    # Lesson fig. 4 along a row: lit ground, shadow, lit ground again.
    row = ground & truth
    r = int(np.argmax(row.sum(axis=1)))
    runs = np.flatnonzero(np.diff(img.shadow[r][ground[r]].astype(int)))
    assert len(runs) >= 2


def test_same_mask_as_shadow_volumes():
    light = Light.point((0.5, -0.5, 6.0))
    v, f = on_ground(cube_arrays(1.0, (0.5, 0.2, 1.2)), uv_sphere_arrays(24, 12, 0.6, (-1.0, 0.5, 1.0)))
    matrix, img = _render(v, f, light)
    raster = rasterize(to_clip(matrix, v), f, SIZE, SIZE)
    volumes = [shadow_volume(pv, pf, light, reach=scene_reach(light, v))
               for pv, pf in (cube_arrays(1.0, (0.5, 0.2, 1.2)), uv_sphere_arrays(24, 12, 0.6, (-1.0, 0.5, 1.0)))]
    count, _ = count_volumes(volumes, matrix, raster.depth, SIZE, SIZE)
    ground = raster.covered & (raster.face < 2)
    assert ((img.shadow != (count > 0)) & ground).sum() <= 3


def test_edge_on_polygon_horizontal_edges_and_edges_on_pixel_centres():
    # A quad seen exactly edge-on (zero-height spans), and an axis-aligned square whose
    # edges run along pixel centres in an orthographic view.
    edge_on = (np.array([[-1, 0, 1], [1, 0, 1], [1, 0, 2], [-1, 0, 2]], float), np.array([[0, 1, 2], [0, 2, 3]]))
    v, f = on_ground(edge_on)
    light = Light.sun((0.0, 0.0, 1.0))
    ortho = np.eye(4)
    ortho[0, 0] = ortho[1, 1] = 1 / 4.0
    ortho[2, 2] = -0.1
    img = scanline_render(ortho, v, f, 32, 32, light, shadow_pairs(angular_bounds(v, f, light)))
    assert np.all(np.isfinite(img.shaded)) and (img.face >= 0).any()
    # The edge-on quad shows no pixel; its shadow under an overhead sun is a line: none.
    assert not np.isin(img.face, [2, 3]).any()


def test_polygon_exactly_behind_the_light_and_interpenetrating_polygons():
    # A point light with a triangle right behind it (away from everything), and two
    # triangles that cut through each other (a T-intersection on screen).
    behind = (np.array([[0.0, -0.2, 7.0], [0.2, 0.2, 7.0], [-0.2, 0.2, 7.0]]), np.array([[0, 1, 2]]))
    a = (np.array([[-1, -1, 1.0], [1, -1, 1.0], [0, 1, 2.0]]), np.array([[0, 1, 2]]))
    b = (np.array([[-1, -1, 2.0], [1, -1, 2.0], [0, 1, 1.0]]), np.array([[0, 1, 2]]))
    v, f = on_ground(behind, a, b)
    light = Light.point((0.0, 0.0, 5.0))
    matrix, img = _render(v, f, light)
    raster = rasterize(to_clip(matrix, v), f, SIZE, SIZE)
    np.testing.assert_array_equal(img.face, raster.face)  # the crossing resolved per pixel
    assert np.all(np.isfinite(img.shaded))
    assert img.shadow[raster.face < 2].any()  # the crossing pair shadows the ground


def test_nothing_to_render():
    light = Light.sun((0, 0, 1))
    img = scanline_render(look_at((0, -5, 5), (0, 0, 0)), np.zeros((0, 3)), np.zeros((0, 3), int), 16, 16, light,
                          shadow_pairs(angular_bounds(np.zeros((0, 3)), np.zeros((0, 3), int), light)))
    assert not img.shadow.any() and (img.face == -1).all()


def test_edges_exactly_on_pixel_centres_are_covered_once():
    # An orthographic view of 16 x 16 pixels over [-1, 1]^2: pixel centres sit at
    # x = -1 + (i + 0.5) / 8.  A square from -0.5625 to 0.4375 has its edges exactly on
    # pixel centres, horizontal and vertical, and a diagonal through centres too.
    c = -0.5625, 0.4375
    sq = np.array([[c[0], c[0], 0.5], [c[1], c[0], 0.5], [c[1], c[1], 0.5], [c[0], c[1], 0.5]])
    v = np.vstack([GROUND_V * 0.1, sq])
    f = np.vstack([GROUND_F, np.array([[4, 5, 6], [4, 6, 7]])])
    ortho = np.diag([1.0, 1.0, -0.1, 1.0])
    light = Light.sun((0.2, 0.1, 1.0))
    img = scanline_render(ortho, v, f, 16, 16, light, shadow_pairs(angular_bounds(v, f, light)))
    raster = rasterize(to_clip(ortho, v), f, 16, 16)
    np.testing.assert_array_equal(img.face, raster.face)
    square = np.isin(img.face, [2, 3])
    # Half-open edges: the square covers exactly 8 x 8 pixel centres.
    assert square.sum() == 64
