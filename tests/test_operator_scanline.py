"""``umbra.scanline_render`` and the SCANLINE mask inside Blender."""
import numpy as np
import pytest

from pipeline import scene_build as sb


def _grey(image):
    w, h = image.size
    px = np.empty(w * h * 4, dtype=np.float32)
    image.pixels.foreach_get(px)
    return px.reshape(h, w, 4)[::-1, :, 0]


def test_scanline_render_writes_a_shaded_image(bpy_module, scene):
    bpy = bpy_module
    sb.plane(scene, "Ground", 10.0)
    sb.uv_sphere(scene, "Ball", 16, 8, 1.0, (0, 0, 1.5))
    sb.sun(scene, "Sun", 55, 20)
    sb.camera(scene, (0, -6, 6), (0, 0, 0), size=(48, 36))
    assert bpy.ops.umbra.scanline_render() == {'FINISHED'}
    grey = _grey(bpy.data.images["Umbra Scanline"])
    assert grey.shape == (36, 48)
    # Background 0, shadow at the ambient level 0.2, lit ground brighter.
    assert grey.min() == 0.0 and np.isclose(grey, 0.2).sum() > 10 and grey.max() > 0.5
    assert bpy.ops.umbra.render_mask(method='SCANLINE') == {'FINISHED'}
    mask = _grey(bpy.data.images["Umbra Mask"])
    assert 0 < (mask == 0).sum() < mask.size / 2


def test_scanline_needs_a_light_and_a_camera(bpy_module, scene):
    bpy = bpy_module
    sb.plane(scene, "Ground", 10.0)
    with pytest.raises(RuntimeError, match="camera"):
        bpy.ops.umbra.scanline_render()
    sb.camera(scene, (0, -6, 6), (0, 0, 0), size=(16, 16))
    with pytest.raises(RuntimeError, match="no light"):
        bpy.ops.umbra.scanline_render()
