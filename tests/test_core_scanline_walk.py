"""The scan-line render reads its shadow pairs straight from the light-space intervals
(issue 17): no pair list and no grid over every polygon is made for a view, and the
images and counts are those of the same pairs read from lists, bit for bit, where a
ground gets its vertices projected once and where corners fall under it or behind the
camera's near plane (the polygon path)."""
import numpy as np
import pytest

from addon.core.angular import LightSpaceIndex, ShadowPairs
from addon.core.geometry import Light
from addon.core.scanline import scanline_pairs, scanline_render
from tests.helpers import cube_arrays, on_ground, uv_sphere_arrays
from tests.volume_helpers import look_at

SUN = Light.sun((0.5, 0.2, 1.0))
LAMP = Light.point((1.0, 0.5, 5.0))
LIGHTS = pytest.mark.parametrize("light", [SUN, LAMP], ids=["sun", "point"])


def _scene():
    # A ball, a cube through the ground (corners under it) and a cube over it.
    parts = [uv_sphere_arrays(40, 20, 1.0, (0, 0, 1.5)), cube_arrays(0.8, (1.6, -0.4, 0.1)),
             cube_arrays(0.5, (-1.2, 0.8, 0.7))]
    v, f = on_ground(*parts)
    owners = np.repeat(np.arange(4), [2] + [len(pf) for _, pf in parts])
    return v, f, owners


def _listed(pairs, m):
    shadower, receiver = pairs.pairs_of(np.arange(m))
    return ShadowPairs(np.searchsorted(receiver, np.arange(m + 1)).astype(np.int64), shadower)


@LIGHTS
@pytest.mark.parametrize("eye, target", [((5, -6, 5), (0, 0, 0.5)), ((-1.3, -0.6, 0.3), (1, 0.4, 0.5))],
                         ids=["outside", "near_plane_cuts"])
def test_pairs_walked_from_the_index_give_the_images_of_the_listed_pairs(light, eye, target):
    # The second camera stands low in the shadows' way: hundreds of the ground's
    # projected corners fall behind its near plane.
    v, f, owners = _scene()
    matrix = look_at(eye, target, near=0.3)
    walked = scanline_render(matrix, v, f, 80, 80, light, scanline_pairs(v, f, light, owners), owners)
    listed = scanline_render(matrix, v, f, 80, 80, light, _listed(scanline_pairs(v, f, light, owners), len(f)),
                             owners)
    assert walked.shadow.sum() > 20
    for name in ("face", "shadow", "shadow_own", "shaded"):
        np.testing.assert_array_equal(getattr(walked, name), getattr(listed, name))
    assert (walked.pairs, walked.seen, walked.shadow_triangles) == \
        (listed.pairs, listed.seen, listed.shadow_triangles)


def test_a_view_lists_no_pairs_and_makes_no_grid_over_every_polygon(monkeypatch):
    v, f, owners = _scene()
    pairs = scanline_pairs(v, f, SUN, owners)

    def refused(self, receivers):
        raise AssertionError("the view listed pairs")
    monkeypatch.setattr(LightSpaceIndex, "lists", refused)
    img = scanline_render(look_at((5, -6, 5), (0, 0, 0.5)), v, f, 64, 64, SUN, pairs, owners)
    assert img.pairs > 0 and img.shadow.any()
    assert pairs._all is None and pairs.index._grid is None
