"""Reading Blender meshes into arrays: the fast path triangulates as Blender does."""
import numpy as np
import pytest

from pipeline import scene_build as sb


def _blender_triangles(mesh):
    mesh.calc_loop_triangles()
    tri = np.empty(len(mesh.loop_triangles) * 3, dtype=np.int32)
    mesh.loop_triangles.foreach_get("vertices", tri)
    return {tuple(sorted(t)) for t in tri.reshape(-1, 3)}


def test_quads_split_like_blender_including_folded_ones(bpy_module, scene):
    from addon.scene_read import mesh_triangles
    rng = np.random.default_rng(0)
    quads = rng.normal(size=(300, 4, 3)) * [1.0, 1.0, 0.3]
    quads[::3, 2] = quads[::3, [0, 1, 3]].mean(axis=1) * 0.5  # fold some of them
    obj = sb.mesh_object(scene, "Quads", quads.reshape(-1, 3), np.arange(1200).reshape(-1, 4))
    _, faces, edges = mesh_triangles(obj.data)
    assert {tuple(sorted(t)) for t in faces} == _blender_triangles(obj.data)
    assert edges is not None and edges.shape == faces.shape


def test_mixed_triangles_quads_and_ngons(bpy_module, scene):
    from addon.scene_read import mesh_triangles, world_mesh
    bpy = bpy_module
    bpy.ops.mesh.primitive_monkey_add()  # triangles and quads
    monkey = bpy.context.active_object
    _, faces, edges = mesh_triangles(monkey.data)
    assert {tuple(sorted(t)) for t in faces} == _blender_triangles(monkey.data)
    assert edges is not None
    bpy.ops.mesh.primitive_cylinder_add(vertices=12)  # 12-gon caps: Blender's own triangulation
    cylinder = bpy.context.active_object
    _, faces, edges = mesh_triangles(cylinder.data)
    assert {tuple(sorted(t)) for t in faces} == _blender_triangles(cylinder.data) and edges is None
    cylinder.location = (1.0, 2.0, 3.0)
    bpy.context.view_layer.update()
    world, _, _ = world_mesh(cylinder, bpy.context.evaluated_depsgraph_get())
    co = np.empty(len(cylinder.data.vertices) * 3)
    cylinder.data.vertices.foreach_get("co", co)
    np.testing.assert_allclose(world, co.reshape(-1, 3) + [1.0, 2.0, 3.0], atol=1e-6)


def test_reading_once_shares_source_reads_but_never_outputs(bpy_module, scene):
    from addon.scene_read import reading_once, world_mesh
    bpy = bpy_module
    bpy.ops.mesh.primitive_cube_add()
    cube = bpy.context.active_object
    depsgraph = bpy.context.evaluated_depsgraph_get()
    assert world_mesh(cube, depsgraph)[0] is not world_mesh(cube, depsgraph)[0]
    with reading_once():
        first = world_mesh(cube, depsgraph)
        with reading_once():  # a nested block shares the outer one's reads
            assert world_mesh(cube, depsgraph)[0] is first[0]
        assert world_mesh(cube, depsgraph)[1] is first[1]
        # Shared arrays are read-only, so no caller can change another's copy.
        with pytest.raises(ValueError):
            first[0][0, 0] = 1.0
        output = sb.mesh_object(scene, "Shadow", [[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
        output["umbra_kind"] = "ground_shadow"
        assert world_mesh(output, depsgraph)[0] is not world_mesh(output, depsgraph)[0]
    # Outside a block every read is fresh, and sees a moved object where it now is.
    cube.location = (0.0, 0.0, 5.0)
    bpy.context.view_layer.update()
    moved = world_mesh(cube, bpy.context.evaluated_depsgraph_get())[0]
    assert moved[:, 2].min() > 3.0 and moved.flags.writeable


def test_the_default_light_is_one_a_render_uses(bpy_module, scene):
    from addon.scene_read import chosen_light
    off = sb.sun(scene, "Off", 40, 0)
    off.hide_render = True
    on = sb.point_light(scene, "On", (0, 0, 5))
    assert chosen_light(scene) == on
    on.hide_render = True
    # None is rendered: the scene's first light still answers.
    assert chosen_light(scene) == [o for o in scene.objects if o.type == 'LIGHT'][0]
    scene.umbra.light = off
    assert chosen_light(scene) == off  # the setting wins
