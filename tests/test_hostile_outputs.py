"""Issue 16, items 11-14: Umbra's outputs keep their bookkeeping on the objects, so a
user who deletes or moves their collections, or hides a source, loses nothing, gets back
exactly what was changed, and never sees an output twice."""
import numpy as np
import pytest

from pipeline import scene_build as sb


def _ball_scene(scene, size=(64, 64)):
    sb.plane(scene, "Ground", 8.0)
    sb.uv_sphere(scene, "Ball", 16, 8, 1.0, (0, 0, 2.0))
    sb.sun(scene, "Sun", 60, 20)
    sb.camera(scene, (2, -9, 5), (0, 0, 0.5), size=size)


def _of_kind(bpy, kind):
    return [o for o in bpy.data.objects if o.get("umbra_kind") == kind]


def test_deleting_the_database_collection_loses_no_source(bpy_module, scene):
    """16.12: the hidden list lived only on the collection."""
    bpy = bpy_module
    from addon import scene_read
    from addon.operators.polygon_db import remove_database
    _ball_scene(scene)
    assert bpy.ops.umbra.polygon_db() == {'FINISHED'}
    bpy.data.collections.remove(bpy.data.collections["Umbra Polygon DB"])
    # Every operator still reads the hidden sources as the scene...
    assert {o.name for o in scene_read.render_meshes(scene)} == {"Ground", "Ball"}
    # ...a rebuild replaces the orphaned fragments...
    assert bpy.ops.umbra.polygon_db() == {'FINISHED'}
    assert sorted(n for o in _of_kind(bpy, "POLYGON_DB") for n in o.data["umbra_sources"]) == ["Ball", "Ground"]
    bpy.data.collections.remove(bpy.data.collections["Umbra Polygon DB"])
    # ...and removing the database shows the sources again.
    remove_database(scene)
    assert not bpy.data.objects["Ground"].hide_render and not bpy.data.objects["Ball"].hide_render
    assert bpy.data.objects["Ground"].visible_get()
    assert not _of_kind(bpy, "POLYGON_DB")


def test_removing_the_database_keeps_what_the_user_hid(bpy_module, scene):
    """16.13: the database un-hid every source in the viewport."""
    bpy = bpy_module
    from addon.operators.polygon_db import remove_database
    _ball_scene(scene)
    ball = bpy.data.objects["Ball"]
    ball.hide_set(True)
    assert bpy.ops.umbra.polygon_db() == {'FINISHED'}
    assert ball.hide_render and bpy.data.objects["Ground"].hide_render
    remove_database(scene)
    assert ball.hide_get() and not ball.hide_render  # hidden by the user: still hidden in the viewport
    assert not bpy.data.objects["Ground"].hide_get()
    assert "umbra_stood_in" not in ball.keys()
    assert "glTF_not_exported" not in bpy.data.collections  # nothing of the database's is left


def test_ground_shadows_moved_out_of_their_collection_are_replaced(bpy_module, scene):
    """16.14: the Outliner's delete moves a collection's objects up; a re-run did not find them."""
    bpy = bpy_module
    from addon.masks import ground_plane_mask
    _ball_scene(scene)
    assert bpy.ops.umbra.ground_shadow() == {'FINISHED'}
    depsgraph = bpy.context.evaluated_depsgraph_get()
    first = ground_plane_mask(scene, depsgraph, (64, 64))
    coll = bpy.data.collections["Umbra Shadows"]
    for obj in list(coll.objects):
        scene.collection.objects.link(obj)
    bpy.data.collections.remove(coll)
    assert bpy.ops.umbra.ground_shadow() == {'FINISHED'}
    shadows = _of_kind(bpy, "ground_shadow")
    assert [o.name for o in shadows] == ["Umbra Shadows"]
    again = ground_plane_mask(scene, bpy.context.evaluated_depsgraph_get(), (64, 64))
    first, again = (m[0] if isinstance(m, tuple) else m for m in (first, again))
    assert np.array_equal(first, again) and first.any()


def test_database_fragments_moved_elsewhere_are_replaced_with_their_meshes(bpy_module, scene):
    bpy = bpy_module
    _ball_scene(scene)
    assert bpy.ops.umbra.polygon_db() == {'FINISHED'}
    mine = bpy.data.collections.new("Mine")
    scene.collection.children.link(mine)
    for obj in list(bpy.data.collections["Umbra Polygon DB"].objects):
        mine.objects.link(obj)
        bpy.data.collections["Umbra Polygon DB"].objects.unlink(obj)
    meshes = len(bpy.data.meshes)
    assert bpy.ops.umbra.polygon_db() == {'FINISHED'}
    assert sorted(n for o in _of_kind(bpy, "POLYGON_DB") for n in o.data["umbra_sources"]) == ["Ball", "Ground"]
    assert not mine.objects
    assert len(bpy.data.meshes) == meshes  # the old fragments' meshes went with them


def test_compare_on_a_blend_saved_after_the_database_renders_its_sources(bpy_module, scene, tmp_path):
    """16.11: the reference hid the database and its hidden sources with it: an empty image."""
    bpy = bpy_module
    from addon import scene_read
    from addon.core.metrics import compare_masks
    from pipeline import scenes
    from pipeline.reference import render_visibility
    _ball_scene(scene)
    light = scene_read.chosen_light(scene)
    before = render_visibility(scene, light, (64, 64))
    assert bpy.ops.umbra.polygon_db() == {'FINISHED'}
    path = str(tmp_path / "saved.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path, check_existing=False)
    scenes.load(path)
    scene = bpy.context.scene
    outputs = [o for o in scene.objects if scene_read.is_umbra_output(o)]
    assert outputs
    after = render_visibility(scene, scene_read.chosen_light(scene), (64, 64), hidden=outputs)
    assert after.domain.sum() == pytest.approx(before.domain.sum(), abs=2)
    assert compare_masks(after.shadow, before.shadow, before.domain)["iou"] >= 0.99
    # The render put everything back: the sources are hidden again, the fragments shown.
    assert bpy.data.objects["Ground"].hide_render and not outputs[0].hide_render
