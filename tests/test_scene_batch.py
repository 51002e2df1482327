"""The batched reader of many objects (addon.scene_batch, issue 17) gives the per-object
reader's arrays bit for bit: modifiers, instances, shared meshes, parents, mirrors."""
import numpy as np
import pytest

from tests.batch_helpers import mixed_objects as _mixed_scene


def test_many_objects_read_at_once_are_each_objects_own_arrays(bpy_module, scene):
    from addon import scene_batch, scene_read
    bpy = bpy_module
    objects = _mixed_scene(bpy, scene)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    batch, taken, rest = scene_batch.read(objects)
    names = {objects[i].name for i in rest}
    # The modified, shape-keyed, n-gon and instancing objects are left to world_mesh.
    assert {"Icosphere", "Sphere", "Cylinder", "Instancer"} <= names and len(taken) >= 17
    assert batch.mirrored.sum() == 3  # the cube, Twin.1, Twin.2 under the cube
    for obj, got in zip(objects, scene_batch.world_meshes(objects, depsgraph)):
        want = scene_read.world_mesh(obj, depsgraph)
        for a, b in zip(got, want):
            assert (a is None) == (b is None), obj.name
            if a is not None:
                assert a.dtype == b.dtype and a.shape == b.shape, obj.name
                np.testing.assert_array_equal(a, b, err_msg=obj.name)
    for k, obj in enumerate(batch.objects):
        evaluated = obj.evaluated_get(depsgraph)
        np.testing.assert_array_equal(batch.matrices[k], np.array(evaluated.matrix_world), err_msg=obj.name)
        np.testing.assert_array_equal(batch.boxes[k], scene_read.object_box(obj, depsgraph), err_msg=obj.name)
    # The merged arrays, as the per-object merge made them.
    vertices, faces, owner = scene_read.merged_triangles(objects, depsgraph)
    parts = [scene_read.world_mesh(o, depsgraph) for o in objects]
    offsets = np.cumsum([0] + [len(p[0]) for p in parts])
    np.testing.assert_array_equal(vertices, np.concatenate([p[0] for p in parts]))
    np.testing.assert_array_equal(faces, np.concatenate([p[1] + o for p, o in zip(parts, offsets)]))
    np.testing.assert_array_equal(owner, np.concatenate([np.full(len(p[1]), i) for i, p in enumerate(parts)]))
    boxes = scene_read.scene_boxes(scene, depsgraph)
    assert list(boxes) == [o.name for o in objects]
    for obj in objects:
        np.testing.assert_array_equal(boxes[obj.name], scene_read.object_box(obj, depsgraph), err_msg=obj.name)


def test_batched_reads_are_kept_for_the_block_and_refuse_bad_input(bpy_module, scene):
    from addon import scene_batch, scene_read
    from addon.core.errors import NonFiniteError, SingularTransformError
    bpy = bpy_module
    objects = _mixed_scene(bpy, scene)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    with scene_read.reading_once():
        first = scene_batch.world_meshes(objects, depsgraph)
        assert scene_read.world_mesh(objects[0], depsgraph)[0] is first[0][0]
        with pytest.raises(ValueError):
            first[0][0][0, 0] = 1.0
    objects[3].scale = (1.0, 0.0, 1.0)
    bpy.context.view_layer.update()
    with pytest.raises(SingularTransformError, match="Tri.3"):
        scene_batch.world_meshes(objects, bpy.context.evaluated_depsgraph_get())
    objects[3].scale = (1.0, 1.0, 1.0)
    objects[5].data.vertices[2].co = (np.nan, 0.0, 0.0)
    bpy.context.view_layer.update()
    with pytest.raises(NonFiniteError, match="Tri.5"):
        scene_batch.world_meshes(objects, bpy.context.evaluated_depsgraph_get())


def test_corner_normals_of_many_objects_are_each_objects_own(bpy_module, scene):
    from addon import scene_batch, scene_read
    bpy = bpy_module
    objects = _mixed_scene(bpy, scene)
    objects[1].data.polygons[0].use_smooth = False  # the Point domain's sharp face
    objects[2].data.attributes.new("sharp_edge", 'BOOLEAN', 'EDGE').data[0].value = True  # Corner domain
    bpy.context.view_layer.update()
    depsgraph = bpy.context.evaluated_depsgraph_get()
    rng = np.random.default_rng(2)
    parts = [scene_read.world_mesh(o, depsgraph) for o in objects]
    owner = np.concatenate([np.full(3, i) for i in range(len(objects))])
    triangles = np.concatenate([rng.integers(0, len(p[1]), 3) for p in parts])
    got = scene_batch.corner_normals(objects, depsgraph, owner, triangles)
    for i, obj in enumerate(objects):
        want = scene_read.world_corner_normals(obj, depsgraph, triangles[owner == i])
        np.testing.assert_array_equal(got[owner == i], want, err_msg=obj.name)
