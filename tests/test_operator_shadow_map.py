"""``umbra.shadow_map`` and the SHADOW_MAP mask inside Blender."""
import numpy as np
import pytest

from pipeline import scene_build as sb


def _pixels(image):
    w, h = image.size
    px = np.empty(w * h * 4, dtype=np.float32)
    image.pixels.foreach_get(px)
    return px.reshape(h, w, 4)[::-1, :, 0]


@pytest.mark.parametrize("kind, shape", [("SUN", (512, 512)), ("POINT", (3 * 256, 4 * 256)),
                                         ("SPOT", (512, 512))])  # cube faces: half the resolution
def test_map_image_is_named_after_the_light(bpy_module, scene, kind, shape):
    bpy = bpy_module
    sb.plane(scene, "Ground", 10.0)
    sb.uv_sphere(scene, "Ball", 16, 8, 1.0, (0, 0, 2))
    if kind == "SUN":
        sb.sun(scene, "Key", 50, 20)
    else:
        lamp = sb.point_light(scene, "Key", (0.5, 0.3, 6.0))
        if kind == "SPOT":
            lamp.data.type = 'SPOT'
            lamp.data.spot_size = 1.2
            lamp.rotation_euler = (0.05, 0.0, 0.0)
    scene.umbra.map_resolution = 512
    assert bpy.ops.umbra.shadow_map() == {'FINISHED'}
    image = bpy.data.images["Umbra Shadow Map: Key"]
    grey = _pixels(image)
    assert grey.shape == shape
    assert 0.0 <= grey.min() < 0.5 and grey.max() == 1.0 and np.all(np.isfinite(grey))


def test_render_mask_with_the_shadow_map(bpy_module, scene):
    bpy = bpy_module
    sb.plane(scene, "Ground", 10.0)
    sb.uv_sphere(scene, "Ball", 16, 8, 1.0, (0, 0, 1.5))
    sb.point_light(scene, "Lamp", (1.0, 0.0, 6.0))
    sb.camera(scene, (0, -6, 6), (0, 0, 0), size=(40, 30))
    assert bpy.ops.umbra.render_mask(method='SHADOW_MAP') == {'FINISHED'}
    grey = _pixels(bpy.data.images["Umbra Mask"])
    assert grey.shape == (30, 40) and 0 < (grey == 0).sum() < grey.size / 2
