"""Shadow volumes of many objects (issue 17): the batched build and count give, bit for
bit, what the per-caster path gives (each caster read alone, its reach and far plane
worked out alone, its volume built alone; each volume counted alone)."""
import numpy as np
import pytest

from pipeline import scene_build as sb
from tests.batch_helpers import mixed_objects


def _scene(bpy, scene, light):
    mixed_objects(bpy, scene)
    sb.plane(scene, "Ground", 14.0)
    card = sb.mesh_object(scene, "Card", [[-1, -1, 2.5], [1, -1, 2.6], [1, 1, 2.4], [-1, 1, 2.5]], [[0, 1, 2, 3]])
    card.location = (0.5, 0.5, 0.0)
    if light == "sun":
        sb.sun(scene, "Sun", 55.0, 20.0)
    else:
        sb.point_light(scene, "Lamp", (0.5, -1.0, 7.0))
    sb.camera(scene, (2.0, -11.0, 8.0), (0.0, 0.0, 0.8), lens=30, size=(96, 80))
    for obj in scene.objects:
        obj.select_set(False)  # every caster, not the last one added
    bpy.context.view_layer.update()


@pytest.mark.parametrize("light", ["sun", "point"])
def test_the_batched_build_and_count_are_the_per_caster_paths_bit_for_bit(bpy_module, scene, light):
    from addon import scene_read
    from addon.core.raster import rasterize, to_clip
    from addon.core.shadow_volume import VolumeScene, box_normals, count_volumes, flat_boxes, shadow_volume
    from addon.operators import shadow_volume as op
    bpy = bpy_module
    _scene(bpy, scene, light)
    assert bpy.ops.umbra.shadow_volume() == {'FINISHED'}
    built = list(op._LAST["volumes"])
    depsgraph = bpy.context.evaluated_depsgraph_get()
    lamp = scene_read.light_of(scene_read.chosen_light(scene), depsgraph)
    objects = scene_read.render_meshes(scene)
    stack = np.stack([scene_read.object_box(o, depsgraph) for o in objects])
    flat = flat_boxes(stack)
    alone_scene = VolumeScene(lamp, stack.reshape(-1, 3), box_normals(stack[flat]))
    assert len(built) >= 20 and {v.path for _, v in built} == {"silhouette", "open"}
    for source, got in built:
        vertices, faces, edges = scene_read.world_mesh(scene.objects[source], depsgraph)
        reach = alone_scene.reach(vertices)
        want = shadow_volume(vertices, faces, lamp, reach=reach, face_edges=edges,
                             far=alone_scene.far_plane(vertices, reach))
        np.testing.assert_array_equal(got.vertices, want.vertices, err_msg=source)
        np.testing.assert_array_equal(got.faces, want.faces, err_msg=source)
        assert (got.n_cap, got.path, got.silhouette_edges) == (want.n_cap, want.path, want.silhouette_edges)
        assert (got.far_plane is None) == (want.far_plane is None), source
        if want.far_plane is not None:
            np.testing.assert_array_equal(got.far_plane.normal, want.far_plane.normal)
            assert got.far_plane.offset == want.far_plane.offset
        for a, b in zip(got.edges, want.edges):
            np.testing.assert_array_equal(a, b, err_msg=source)
    # The count of every volume at once is the sum of each volume's own count, with the
    # pixels where a volume is skipped skipped in its own count alone.
    volumes = [v for _, v in built] + [shadow_volume(np.zeros((0, 3)), np.zeros((0, 3), np.int64), lamp, reach=1.0)]
    matrix = scene_read.camera_matrix(scene, depsgraph, (96, 80))
    vertices, faces, _ = scene_read.merged_triangles(objects, depsgraph)
    depth = rasterize(to_clip(matrix, vertices), faces, 96, 80).depth
    skip = np.random.default_rng(1).integers(-1, len(volumes), (80, 96))
    for mode in ("auto", "zfail"):
        together, used = count_volumes(volumes, matrix, depth, 96, 80, mode, skip)
        alone = [count_volumes([v], matrix, depth, 96, 80, mode, np.where(skip == k, 0, -1))
                 for k, v in enumerate(volumes)]
        np.testing.assert_array_equal(together, sum(c for c, _ in alone))
        assert used == [u[0] for _, u in alone] and used[-1] == "none"
        assert together.max() > 0
