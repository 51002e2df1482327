"""``umbra.shadow_volume`` and ``umbra.render_mask`` inside Blender, and the volume method
against Cycles on meshes that break simpler volume builders."""
import numpy as np
import pytest

from pipeline import scene_build as sb


def _volumes(bpy):
    coll = bpy.data.collections.get("Umbra Volumes")
    return [] if coll is None else list(coll.objects)


def _vertices(obj):
    co = np.empty(len(obj.data.vertices) * 3)
    obj.data.vertices.foreach_get("co", co)
    return co.reshape(-1, 3)


def test_volumes_are_wire_unrendered_replaced_and_casters_untouched(bpy_module, scene):
    bpy = bpy_module
    sb.plane(scene, "Ground", 10.0)
    ball = sb.uv_sphere(scene, "Ball", 16, 8, 1.0, (0, 0, 2))
    sb.sun(scene, "Sun", 50, 30)
    before = _vertices(ball).copy()
    assert bpy.ops.umbra.shadow_volume() == {'FINISHED'}
    bpy.ops.umbra.shadow_volume()
    vols = _volumes(bpy)
    # The ground is flat with everything on its lit side: it would shadow nothing.
    assert sorted(o.name for o in vols) == ["Ball Volume"]
    for obj in vols:
        assert obj.display_type == 'WIRE' and obj.hide_render and obj["umbra_kind"] == "shadow_volume"
        assert np.all(np.isfinite(_vertices(obj)))
    assert _volumes(bpy)[0].data.get("umbra_path") in ("silhouette", "open")
    np.testing.assert_array_equal(_vertices(ball), before)
    assert len([m for m in bpy.data.meshes if m.name.startswith("Ball Volume")]) == 1


def test_flat_caster_with_something_behind_it_gets_a_volume(bpy_module, scene):
    bpy = bpy_module
    sb.plane(scene, "Ground", 10.0)
    sb.plane(scene, "Shelf", 2.0, (0, 0, 3))
    sb.uv_sphere(scene, "Ball", 8, 4, 0.5, (0, 0, 1))
    sb.sun(scene, "Sun", 80, 0)
    bpy.ops.umbra.shadow_volume()
    assert sorted(o.name for o in _volumes(bpy)) == ["Ball Volume", "Shelf Volume"]


def test_volume_without_light_has_a_poll_message(bpy_module, scene):
    bpy = bpy_module
    sb.plane(scene, "Ground", 10.0)
    with pytest.raises(RuntimeError, match="no light"):
        bpy.ops.umbra.shadow_volume()


def test_infinite_volumes_keep_points_at_infinity(bpy_module, scene):
    bpy = bpy_module
    from addon.masks import read_volume
    sb.uv_sphere(scene, "Ball", 12, 6, 1.0, (0, 0, 2))
    sb.point_light(scene, "Lamp", (0.5, 0.0, 6.0))
    scene.umbra.volume_infinite = True
    bpy.ops.umbra.shadow_volume()
    vol = read_volume(_volumes(bpy)[0], bpy.context.evaluated_depsgraph_get())
    w = vol.vertices[:, 3]
    assert set(np.unique(w)) == {0.0, 1.0} and vol.n_cap > 0


def test_render_mask_writes_the_image(bpy_module, scene):
    bpy = bpy_module
    sb.plane(scene, "Ground", 10.0)
    sb.uv_sphere(scene, "Ball", 16, 8, 1.0, (0, 0, 1.5))
    sb.sun(scene, "Sun", 60, 0)
    sb.camera(scene, (0, -6, 6), (0, 0, 0), size=(40, 30))
    for method in ('SHADOW_VOLUME', 'GROUND_PLANE'):
        assert bpy.ops.umbra.render_mask(method=method) == {'FINISHED'}
        image = bpy.data.images["Umbra Mask"]
        assert tuple(image.size) == (40, 30)
        px = np.empty(40 * 30 * 4, dtype=np.float32)
        image.pixels.foreach_get(px)
        grey = px.reshape(30, 40, 4)[..., 0]
        assert set(np.unique(grey)) == {0.0, 1.0} and 0 < (grey == 0).sum() < grey.size / 2


def test_render_mask_needs_a_camera(bpy_module, scene):
    bpy = bpy_module
    sb.plane(scene, "Ground", 10.0)
    sb.sun(scene, "Sun", 60, 0)
    with pytest.raises(RuntimeError, match="no camera"):
        bpy.ops.umbra.render_mask(method='SHADOW_VOLUME')


def _agreement(bpy, scene, size):
    from addon.core.metrics import compare_masks
    from pipeline.methods import shadow_volume
    from pipeline.reference import render_visibility
    light = [o for o in scene.objects if o.type == 'LIGHT'][0]
    reference = render_visibility(scene, light, size)
    run = shadow_volume(bpy.context, size)
    assert run.status == "ok", run.reason
    assert np.count_nonzero(reference.shadow) > 20
    return compare_masks(run.shadow, reference.shadow, reference.domain), run.params


def test_suzanne_quad_and_touching_caster_against_cycles(bpy_module, scene):
    """Open, non-manifold and ground-touching casters, with shadows on the casters too."""
    bpy = bpy_module
    sb.plane(scene, "Ground", 14.0)
    bpy.ops.mesh.primitive_monkey_add(size=1.6, location=(0.0, 0.0, 1.6), rotation=(0.3, 0.2, 0.8))
    bpy.ops.mesh.primitive_plane_add(size=1.4, location=(-2.2, -1.0, 1.3), rotation=(0.5, 0.0, 0.2))
    bpy.ops.mesh.primitive_cube_add(size=1.0, location=(2.2, 0.5, 0.5))  # resting on the ground
    for obj in scene.objects:
        obj.select_set(False)
    sb.point_light(scene, "Lamp", (0.8, -1.5, 6.0))
    sb.camera(scene, (0.0, -8.0, 7.0), (0.0, 0.0, 0.6), lens=35, size=(120, 100))
    scores, params = _agreement(bpy, scene, (120, 100))
    assert scores["iou"] >= 0.97, scores
    assert params["count"] in ("zpass", "zfail", "zfail+zpass")


def test_camera_inside_a_volume_against_cycles(bpy_module, scene):
    bpy = bpy_module
    sb.plane(scene, "Ground", 14.0)
    sb.mesh_object(scene, "Roof", [[-3, -3, 3], [3, -3, 3], [3, 3, 3], [-3, 3, 3]], [[0, 1, 2, 3]])
    sb.uv_sphere(scene, "Ball", 24, 12, 0.5, (0.5, 1.0, 0.5))
    sb.sun(scene, "Sun", 70, 20)
    # The camera stands under the roof, inside the roof's shadow volume, looking out.
    sb.camera(scene, (0.0, -1.0, 1.5), (0.0, 6.0, 0.0), lens=24, size=(96, 72))
    scores, params = _agreement(bpy, scene, (96, 72))
    assert "zfail" in params["count"]
    assert scores["iou"] >= 0.98, scores
