"""Scenes unlike the built-in ones: curves and text as casters, an area light, an
orthographic camera with shift and pixel aspect.  Every method against Cycles."""
import pytest

from pipeline import scene_build as sb


def _save(bpy, scene, tmp_path, name):
    for obj in scene.objects:
        obj.select_set(False)
    path = str(tmp_path / f"{name}.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    return path


def test_curves_text_and_an_area_light(bpy_module, scene, tmp_path):
    bpy = bpy_module
    from pipeline.compare import compare
    sb.plane(scene, "Ground", 10.0)
    sb.uv_sphere(scene, "Ball", 24, 12, 1.0, (0, 0, 1.5))
    bpy.ops.curve.primitive_bezier_circle_add(radius=0.8, location=(2.5, 0, 1.2))
    bpy.context.active_object.data.bevel_depth = 0.15
    bpy.ops.object.text_add(location=(-3, -1, 1.0), rotation=(1.2, 0, 0))
    bpy.context.active_object.data.extrude = 0.1
    data = bpy.data.lights.new("Area", 'AREA')
    data.size, data.energy = 0.5, 2000.0
    lamp = bpy.data.objects.new("Area", data)
    lamp.location = (0.5, -0.5, 6.0)
    scene.collection.objects.link(lamp)
    sb.camera(scene, (0, -8, 7), (0, 0, 0.5), size=(96, 72))
    results = compare(_save(bpy, scene, tmp_path, "curves"), str(tmp_path / "out"),
                      ["ground_plane", "shadow_volume", "shadow_map"], log=lambda *_: None)
    rows = {r["method"]: r for r in results["methods"]}
    assert all(r["status"] == "ok" for r in rows.values())
    assert rows["shadow_volume"]["iou"] >= 0.99 and rows["shadow_map"]["iou"] >= 0.97
    # The ground-plane method leaves out the casters' shadows on each other, nothing more.
    assert rows["ground_plane"]["iou"] >= 0.95


@pytest.mark.parametrize("light", ["SUN", "POINT"])
def test_orthographic_camera_with_shift_and_pixel_aspect(bpy_module, scene, tmp_path, light):
    bpy = bpy_module
    from pipeline.compare import compare
    sb.plane(scene, "Ground", 10.0)
    sb.uv_sphere(scene, "Ball", 24, 12, 1.0, (0, 0, 1.5))
    if light == "SUN":
        sb.sun(scene, "Sun", 40, 70)
    else:
        sb.point_light(scene, "Lamp", (1.0, -1.0, 5.0))
    cam = sb.camera(scene, (5, -6, 6), (0, 0, 0.5), size=(120, 90))
    cam.data.type, cam.data.ortho_scale, cam.data.shift_x = 'ORTHO', 9.0, 0.1
    scene.render.pixel_aspect_x = 1.5
    results = compare(_save(bpy, scene, tmp_path, "ortho"), str(tmp_path / "out"),
                      ["ground_plane", "shadow_volume", "shadow_map"], log=lambda *_: None)
    for row in results["methods"]:
        assert row["status"] == "ok" and row["iou"] >= 0.98, row


def test_panoramic_camera_is_a_clear_error(bpy_module, scene, tmp_path):
    bpy = bpy_module
    from addon.core.errors import UmbraError
    from pipeline.compare import compare
    sb.plane(scene, "Ground", 10.0)
    sb.sun(scene, "Sun", 40, 70)
    cam = sb.camera(scene, (5, -6, 6), (0, 0, 0.5), size=(32, 32))
    cam.data.type = 'PANO'
    with pytest.raises(UmbraError, match="panoramic"):
        compare(_save(bpy, scene, tmp_path, "pano"), str(tmp_path / "out"), ["shadow_volume"], log=lambda *_: None)
