"""``umbra.ground_shadow`` inside Blender: outputs, reruns, failures, poll messages."""
import math
import os

import numpy as np
import pytest

from pipeline import scene_build as sb


def _vertices(obj):
    co = np.empty(len(obj.data.vertices) * 3)
    obj.data.vertices.foreach_get("co", co)
    return co.reshape(-1, 3)


def _basic(scene, elevation=50.0):
    ground = sb.plane(scene, "Ground", 10.0)
    sphere = sb.uv_sphere(scene, "Ball", 24, 12, 1.0, (0, 0, 1.5))
    sun = sb.sun(scene, "Sun", elevation, 20.0)
    return ground, sphere, sun


def _shadows(bpy):
    coll = bpy.data.collections.get("Umbra Shadows")
    return [] if coll is None else list(coll.objects)


def _sources(obj):
    """The caster name of each face of the joined shadow mesh ``obj``."""
    data = obj.data
    index = np.empty(len(data.polygons), dtype=np.int32)
    data.attributes["umbra_source"].data.foreach_get("value", index)
    names = list(data["umbra_sources"])
    return [names[i] for i in index]


def test_one_joined_mesh_holds_every_casters_outline_faces_tagged_with_their_caster(bpy_module, scene):
    bpy = bpy_module
    ground, sphere, _ = _basic(scene)
    cube_v, cube_f = __import__("tests.helpers", fromlist=["cube_arrays"]).cube_arrays(1.0, (3, 0, 1))
    sb.mesh_object(scene, "Box", cube_v, cube_f)
    assert bpy.ops.umbra.ground_shadow() == {'FINISHED'}
    shadows = _shadows(bpy)
    assert [o.name for o in shadows] == ["Umbra Shadows"]
    obj = shadows[0]
    # One outline polygon per caster, not one polygon per caster face.
    assert sorted(_sources(obj)) == ["Ball", "Box"]
    assert sorted(obj.data["umbra_sources"]) == ["Ball", "Box"]
    z = _vertices(obj)[:, 2]
    np.testing.assert_allclose(z, scene.umbra.shadow_offset, atol=1e-6)
    assert obj.data.materials[0].name == "Umbra Shadow"
    assert obj.visible_shadow is False
    assert obj["umbra_kind"] == "ground_shadow"
    # Each caster's face lies under its caster: the box's to the +x side.
    centres = {name: np.mean([obj.data.vertices[i].co.x for i in obj.data.polygons[f].vertices])
               for f, name in enumerate(_sources(obj))}
    assert centres["Box"] > 1.5 > centres["Ball"]


def test_a_scene_modelled_small_keeps_its_shadows_on_the_ground(bpy_module, scene):
    bpy = bpy_module
    # A ball of radius 1 mm over a 10 mm ground: the 2 mm default offset would lift its
    # shadow above the ball itself.
    sb.plane(scene, "Ground", 0.01)
    sb.uv_sphere(scene, "Ball", 24, 12, 0.001, (0, 0, 0.0015))
    sb.sun(scene, "Sun", 50.0, 20.0)
    assert bpy.ops.umbra.ground_shadow() == {'FINISHED'}
    z = _vertices(_shadows(bpy)[0])[:, 2]
    assert 0.0 < z.max() <= 1e-3 * 0.0145  # a thousandth of the scene's extent at most
    np.testing.assert_allclose(z, z[0])
    # A scene of ordinary size keeps the offset it asked for.
    scene.umbra.shadow_offset = 0.002
    for obj in list(scene.objects):
        obj.scale = (1000.0, 1000.0, 1000.0)
        obj.location = obj.location * 1000.0
    bpy.context.view_layer.update()
    assert bpy.ops.umbra.ground_shadow() == {'FINISHED'}
    np.testing.assert_allclose(_vertices(_shadows(bpy)[0])[:, 2], 0.002, atol=1e-6)


def test_rerun_replaces_and_never_changes_the_casters(bpy_module, scene):
    bpy = bpy_module
    _, sphere, sun = _basic(scene)
    before = _vertices(sphere).copy()
    n_faces, n_objects = len(sphere.data.polygons), len(bpy.data.objects)
    n_meshes = len(bpy.data.meshes)
    bpy.ops.umbra.ground_shadow()
    first = _vertices(_shadows(bpy)[0]).copy()
    sun.rotation_mode = 'XYZ'
    sun.rotation_euler = (0.3, 0.2, 0.0)
    bpy.ops.umbra.ground_shadow()
    bpy.ops.umbra.ground_shadow()
    assert len(_shadows(bpy)) == 1 and len(bpy.data.objects) == n_objects + 1
    assert len(bpy.data.meshes) == n_meshes + 1  # the earlier runs' meshes went with their objects
    assert not np.allclose(_vertices(_shadows(bpy)[0]).mean(axis=0), first.mean(axis=0))
    np.testing.assert_array_equal(_vertices(sphere), before)
    assert len(sphere.data.polygons) == n_faces and sphere.name == "Ball"


def test_a_rerun_fills_the_same_shadow_object_again(bpy_module, scene):
    # A new object (or mesh) costs a rebuild of the whole scene's dependency graph: a
    # rerun writes the new shadows into the object and mesh it made before, with its one
    # material, and they follow the light.
    bpy = bpy_module
    _, _, sun = _basic(scene)
    bpy.ops.umbra.ground_shadow()
    first = _shadows(bpy)[0]
    pointers, centre = (first.as_pointer(), first.data.as_pointer()), _vertices(first).mean(axis=0)
    sun.rotation_mode = 'XYZ'
    sun.rotation_euler = (0.3, 0.2, 0.0)
    bpy.ops.umbra.ground_shadow()
    again = _shadows(bpy)
    assert len(again) == 1 and (again[0].as_pointer(), again[0].data.as_pointer()) == pointers
    assert [m.name for m in again[0].data.materials] == ["Umbra Shadow"]
    assert set(_sources(again[0])) == {"Ball"}
    assert not np.allclose(_vertices(again[0]).mean(axis=0), centre)
    assert again[0].data.validate(verbose=False) is False


def test_a_rerun_replaces_the_per_caster_shadows_of_an_older_file(bpy_module, scene):
    """Files written before the joined layout hold one object per caster ("Ball Shadow"):
    a run takes them away with the rest."""
    bpy = bpy_module
    from addon import mesh_write
    _basic(scene)
    coll = mesh_write.output_collection(scene, "Umbra Shadows")
    old = sb.mesh_object(scene, "Ball Shadow", [[0, 0, 0.002], [1, 0, 0.002], [0, 1, 0.002]], [[0, 1, 2]])
    scene.collection.objects.unlink(old)
    coll.objects.link(old)
    old["umbra_kind"], old["umbra_source"] = "ground_shadow", "Ball"
    assert bpy.ops.umbra.ground_shadow() == {'FINISHED'}
    assert [o.name for o in _shadows(bpy)] == ["Umbra Shadows"] and "Ball Shadow" not in bpy.data.objects
    assert "Ball Shadow" not in bpy.data.meshes


def test_selected_casters_only(bpy_module, scene):
    bpy = bpy_module
    _, sphere, _ = _basic(scene)
    other = sb.uv_sphere(scene, "Other", 12, 6, 0.5, (3, 3, 1))
    other.select_set(True)
    bpy.ops.umbra.ground_shadow()
    assert [_sources(o) for o in _shadows(bpy)] == [["Other"]]
    assert list(_shadows(bpy)[0].data["umbra_sources"]) == ["Other"]


def test_undo_safe_after_the_file_is_restored(bpy_module, scene, tmp_path):
    """Undo restores the file's datablocks as they were before the run (headless bpy
    refuses ``ed.undo``'s poll, so the state undo goes back to is saved and opened):
    the output is gone and a run again makes the same one; the operator keeps no
    references across runs."""
    bpy = bpy_module
    assert {'REGISTER', 'UNDO'} <= set(bpy.types.UMBRA_OT_ground_shadow.bl_options)
    _basic(scene)
    before = str(tmp_path / "before.blend")
    bpy.ops.wm.save_as_mainfile(filepath=before)
    bpy.ops.umbra.ground_shadow()
    first = _vertices(_shadows(bpy)[0]).copy()
    bpy.ops.wm.open_mainfile(filepath=before)  # what undo restores
    assert not _shadows(bpy) and not [o for o in bpy.data.objects if o.get("umbra_kind")]
    assert bpy.ops.umbra.ground_shadow() == {'FINISHED'}
    np.testing.assert_array_equal(_vertices(_shadows(bpy)[0]), first)
    path = str(tmp_path / "restored.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path)
    bpy.ops.umbra.ground_shadow()
    assert len(_shadows(bpy)) == 1
    # Deleting the output by hand (or undoing its creation) leaves a rerun working.
    bpy.data.objects.remove(_shadows(bpy)[0])
    assert bpy.ops.umbra.ground_shadow() == {'FINISHED'} and len(_shadows(bpy)) == 1


def test_general_ground_plane_a_tilted_wall(bpy_module, scene):
    bpy = bpy_module
    wall = sb.mesh_object(scene, "Wall", [[5, -4, -1], [5, 4, -1], [5, 4, 5], [5, -4, 5]], [[0, 3, 2, 1]])
    wall.rotation_euler = (0.0, math.radians(-10), 0.0)
    sb.uv_sphere(scene, "Ball", 16, 8, 1.0, (2, 0, 2))
    sb.point_light(scene, "Lamp", (-2.0, 0.5, 2.5))
    scene.umbra.ground = wall
    assert bpy.ops.umbra.ground_shadow() == {'FINISHED'}
    pts = _vertices(_shadows(bpy)[0])
    matrix = np.array(wall.matrix_world)
    normal = matrix[:3, :3] @ np.array([-1.0, 0.0, 0.0])
    normal /= np.linalg.norm(normal)
    heights = (pts - matrix[:3, 3]) @ normal - (np.array([5, 0, 0]) @ np.array([-1.0, 0, 0]))
    np.testing.assert_allclose(heights, scene.umbra.shadow_offset, atol=1e-5)


def test_default_ground_is_the_lowest_flat_upward_mesh(bpy_module, scene):
    from addon.scene_read import default_ground
    sb.plane(scene, "High", 4.0, (0, 0, 2))
    low = sb.plane(scene, "Low", 4.0, (0, 0, -1))
    sb.uv_sphere(scene, "Ball", 8, 4, 0.5, (0, 0, 4))
    down = sb.mesh_object(scene, "Ceiling", [[-1, -1, -3], [-1, 1, -3], [1, 1, -3], [1, -1, -3]], [[0, 1, 2, 3]])
    assert down.data.polygons[0].normal.z < 0
    assert default_ground(scene, bpy_module.context.evaluated_depsgraph_get()) == low


@pytest.mark.parametrize("what, message", [
    ("light", "no light"), ("ground", "No ground"), ("caster", "No caster"),
])
def test_missing_inputs_give_a_poll_message(bpy_module, scene, what, message):
    bpy = bpy_module
    if what != "ground":
        sb.plane(scene, "Ground", 10.0)
    if what != "light":
        sb.sun(scene, "Sun", 45, 0)
    if what != "caster":
        sb.uv_sphere(scene, "Ball", 8, 4, 1.0, (0, 0, 2))
    if what == "ground":
        sb.uv_sphere(scene, "Ball 2", 8, 4, 1.0, (3, 0, 2))
    assert not bpy.ops.umbra.ground_shadow.poll()
    with pytest.raises(RuntimeError, match=message):
        bpy.ops.umbra.ground_shadow()


@pytest.mark.parametrize("elevation, message", [(-10.0, "below the ground's horizon"),
                                                (1.0, r"1\.00° above .*2° limit")])
def test_sun_at_or_near_the_horizon_is_an_error_and_creates_nothing(bpy_module, scene, elevation, message):
    bpy = bpy_module
    _basic(scene, elevation)
    n = len(bpy.data.objects)
    with pytest.raises(RuntimeError, match=message):
        bpy.ops.umbra.ground_shadow()
    assert len(bpy.data.objects) == n and not _shadows(bpy)


def test_horizon_limit_is_configurable(bpy_module, scene):
    bpy = bpy_module
    _basic(scene, 1.0)
    scene.umbra.horizon_limit = math.radians(0.5)
    assert bpy.ops.umbra.ground_shadow() == {'FINISHED'}
    assert not _shadows(bpy)  # the long shadow falls beyond the 10 m ground: cut away
    scene.umbra.clip_to_ground = False
    assert bpy.ops.umbra.ground_shadow() == {'FINISHED'}
    pts = _vertices(_shadows(bpy)[0])
    assert np.all(np.isfinite(pts)) and np.ptp(pts[:, 0]) > 50.0


def test_point_light_under_the_ground_is_an_error(bpy_module, scene):
    bpy = bpy_module
    sb.plane(scene, "Ground", 10.0)
    sb.uv_sphere(scene, "Ball", 8, 4, 1.0, (0, 0, 2))
    sb.point_light(scene, "Lamp", (0, 0, -1))
    with pytest.raises(RuntimeError, match="below the ground plane"):
        bpy.ops.umbra.ground_shadow()
    assert not _shadows(bpy)


def test_not_flat_ground_is_a_clear_error(bpy_module, scene):
    bpy = bpy_module
    bumpy = sb.mesh_object(scene, "Bumpy", [[-2, -2, 0], [2, -2, 0.5], [2, 2, 0], [-2, 2, 0.3]], [[0, 1, 2], [0, 2, 3]])
    sb.uv_sphere(scene, "Ball", 8, 4, 1.0, (0, 0, 2))
    sb.sun(scene, "Sun", 45, 0)
    scene.umbra.ground = bumpy
    with pytest.raises(RuntimeError, match="not flat"):
        bpy.ops.umbra.ground_shadow()


def test_unregister_leaves_nothing_behind():
    import subprocess
    import sys
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    code = ("import bpy, addon; addon.register(); addon.unregister(); "
            "assert not hasattr(bpy.types.Scene, 'umbra'); "
            "assert not any(n.startswith(('UMBRA_', 'UmbraSettings')) for n in dir(bpy.types)); "
            "addon.register(); addon.unregister(); print('clean')")
    out = subprocess.run([sys.executable, "-c", code], cwd=root, capture_output=True, text=True, check=True)
    assert "clean" in out.stdout


def test_mask_drawing_only_the_faces_near_the_shadow_is_the_whole_scenes_mask(bpy_module, scene):
    """The ground mask draws only the faces that reach the shadows' screen box; the
    pixels are those of the whole scene drawn (camera_raster), faces in front of the
    shadow, beside it and across the near plane included."""
    bpy = bpy_module
    from addon import scene_read
    from addon.camera_view import camera_raster
    from addon.core.ground_kernels import faces_reaching_window
    from addon.core.raster import to_clip
    from addon.core.tolerance import TOL
    from addon.masks import _outputs, ground_plane_mask
    from tests.helpers import cube_arrays
    _basic(scene)
    sb.uv_sphere(scene, "Far", 24, 12, 0.7, (4.0, -3.5, 0.8))  # beside the shadow on screen
    sb.mesh_object(scene, "Post", *cube_arrays(0.4, (1.2, -2.2, 0.4)))  # in front of the shadow
    eye, target = np.array([6.3, -7.9, 3.2]), np.array([-0.5, 0.4, 0.6])
    forward = (target - eye) / np.linalg.norm(target - eye)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    # A wall at the right of the view, from behind the near plane (0.1) to a metre on.
    wall = [eye + a * forward + 0.3 * right + c * np.array([0.0, 0.0, 1.0]) for a in (0.02, 1.0) for c in (-0.3, 0.3)]
    sb.mesh_object(scene, "Near", np.array(wall), np.array([[0, 2, 3], [0, 3, 1]]))
    sb.camera(scene, tuple(eye), tuple(target), lens=35.0, size=(160, 120))
    assert bpy.ops.umbra.ground_shadow() == {'FINISHED'}
    dg = bpy.context.evaluated_depsgraph_get()
    mask, _ = ground_plane_mask(scene, dg, (160, 120))
    shadows = [o for o in _outputs("ground_shadow")]
    objects = scene_read.camera_meshes(scene) + shadows
    _, owner = camera_raster(scene, dg, objects, (160, 120))
    whole = owner >= len(objects) - len(shadows)
    assert whole.sum() > 100 and (whole != mask).sum() == 0
    # ... and some faces were left out: the test exercises the window.
    v, f, own = scene_read.merged_triangles(objects, dg)
    clip = to_clip(scene_read.camera_matrix(scene, dg, (160, 120)), v)
    reaching = faces_reaching_window(clip, f, own >= len(objects) - len(shadows), 160, 120, TOL.zero)
    assert reaching is not None and 0 < reaching.sum() < len(f)
    assert (clip[:, 2] + clip[:, 3] < 0).any()  # the wall does reach behind the near plane
