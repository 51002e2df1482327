"""The shadow map's default (issue 13 deliverable 4): its resolution from what the camera
sees, and resolutions past 4096 honoured or refused with the memory they would take."""
import numpy as np
import pytest

from addon.core.geometry import Light
from addon.core.shadow_map import (MAP_SIZES, MapTooLargeError, check_memory, map_bytes, map_resolution,
                                   needed_texels, receiver_pixels, render_map, sun_view)


def test_auto_and_the_map_share_one_resolution_rule():
    from addon.core import auto
    for pixels in (10, 100, 256, 700, 1000, 3000, 1e6):
        for target in (0.9, 0.97, 0.99):
            assert auto.map_resolution(pixels, target) == map_resolution(pixels, target, auto.MAP_SIZES)
    # The map's own sizes go past 4096; past its largest it says how far.
    assert map_resolution(3000) == 8192 and needed_texels(3000) == 6000
    assert map_resolution(1e6) == MAP_SIZES[-1] and needed_texels(1e6) > MAP_SIZES[-1]


def test_receiver_pixels_is_the_map_width_in_camera_pixels():
    light = Light.sun((0.0, 0.0, 1.0))
    pts = np.array([[x, y, 0.0] for x in (-5, 5) for y in (-5, 5)], dtype=np.float64)
    view = sun_view(light, pts, 512)
    width = view.texel * view.resolution
    inside = np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 0.0]])
    # Pixels of 1/400 and 1/200 of the map's width: 400 and 200 across, 300 on average.
    got = receiver_pixels(view, inside, np.array([width / 400, width / 200]))
    assert got == pytest.approx(300.0)
    assert receiver_pixels(view, np.array([[50.0, 0.0, 0.0]]), np.array([0.01])) is None


def test_memory_estimate_honours_8192_and_refuses_16384_with_the_bytes():
    assert map_bytes(8192) == 32 * 8192 ** 2
    check_memory(8192)
    with pytest.raises(MapTooLargeError, match=r"16384\^2 shadow map needs about 8\.6 GB.*ask for 8192 or less"):
        check_memory(16384)
    # render_map refuses before any work.
    light = Light.sun((0.3, 0.2, 1.0))
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], dtype=np.float64)
    with pytest.raises(MapTooLargeError):
        render_map([sun_view(light, v, 16384)], v, np.array([[0, 1, 2]]))


def test_a_resolution_past_4096_is_kept_or_refused_never_capped(bpy_module, scene):
    bpy = bpy_module
    from pipeline import scene_build as sb
    sb.plane(scene, "Ground", 10.0)
    sb.uv_sphere(scene, "Ball", 16, 8, 1.0, (0, 0, 2))
    sb.sun(scene, "Key", 50, 20)
    # Blender used to clamp the setting to 4096 without a word.
    scene.umbra.map_resolution = 8192
    assert scene.umbra.map_resolution == 8192
    scene.umbra.map_resolution = 16384
    assert scene.umbra.map_resolution == 16384
    with pytest.raises(RuntimeError, match=r"needs about 8\.6 GB"):
        bpy.ops.umbra.shadow_map()
    assert "Umbra Shadow Map: Key" not in bpy.data.images


def test_the_default_is_sized_from_the_view(bpy_module, scene):
    bpy = bpy_module
    from addon import masks
    from pipeline import scene_build as sb
    sb.plane(scene, "Ground", 10.0)
    sb.uv_sphere(scene, "Ball", 16, 8, 1.0, (0, 0, 2))
    sb.sun(scene, "Key", 50, 20)
    assert scene.umbra.map_resolution == 0
    # No camera: the old fixed default, said so.
    _, shadow_map = masks.shadow_map_pass1(scene, bpy.context.evaluated_depsgraph_get())
    assert shadow_map.views[0].resolution == 2048 and "no camera" in shadow_map.note
    # A small render keeps the old 2048, a large one asks for a larger map.
    sizes = []
    for px in (64, 1024):
        sb.camera(scene, (0, -9, 6), (0, 0, 0.5), size=(px, px))
        _, shadow_map = masks.shadow_map_pass1(scene, bpy.context.evaluated_depsgraph_get())
        assert "from the view" in shadow_map.note
        sizes.append(shadow_map.views[0].resolution)
    assert sizes[0] == 2048 < sizes[1]


def test_the_default_reaches_099_on_an_interior_with_thin_mouldings(bpy_module):
    # Issue 13: a high sun over a 32 m arcaded court with cornices, string courses and
    # dentils a few centimetres across.  The fixed 2048 of before scored 0.984 here; the
    # view asks for 4096.
    bpy = bpy_module
    from addon import masks, scene_read
    from addon.core.metrics import compare_masks
    from pipeline.interior import atrium
    from pipeline.reference import render_visibility
    size = (384, 384)
    scene = atrium(size, court=32.0, bays=12, close=True)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    light, shadow_map = masks.shadow_map_pass1(scene, depsgraph)
    shadow, info = masks.shadow_map_mask(scene, depsgraph, light, shadow_map, size)
    ref = render_visibility(scene, scene_read.chosen_light(scene), size)
    assert ref.shadow.sum() > 10_000
    assert info["resolution"] == 4096 and "from the view" in info["resolution_from"]
    assert compare_masks(shadow, ref.shadow, ref.domain)["iou"] >= 0.99
