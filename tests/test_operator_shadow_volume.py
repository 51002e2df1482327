"""``umbra.shadow_volume`` and ``umbra.render_mask`` inside Blender, and the volume method
against Cycles on meshes that break simpler volume builders."""
import numpy as np
import pytest

from pipeline import scene_build as sb


def _volumes(bpy):
    coll = bpy.data.collections.get("Umbra Volumes")
    return [] if coll is None else list(coll.objects)


def _sources(obj):
    """The caster each face of the joined volume mesh comes from."""
    names = list(obj.data["umbra_sources"])
    index = np.empty(len(obj.data.polygons), dtype=np.int32)
    obj.data.attributes["umbra_source"].data.foreach_get("value", index)
    return [names[i] for i in index]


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
    # One mesh for every volume; the ground is flat with everything on its lit side: it
    # would shadow nothing, so every face is the ball's.
    assert [o.name for o in vols] == ["Umbra Volumes"]
    for obj in vols:
        assert obj.display_type == 'WIRE' and obj.hide_render and obj["umbra_kind"] == "shadow_volume"
        assert np.all(np.isfinite(_vertices(obj)))
    assert set(_sources(vols[0])) == {"Ball"}
    assert list(vols[0].data["umbra_path"]) in (["silhouette"], ["open"])
    np.testing.assert_array_equal(_vertices(ball), before)
    assert len([m for m in bpy.data.meshes if m.name.startswith("Umbra Volumes")]) == 1


def test_a_rerun_fills_the_same_volume_object_again(bpy_module, scene):
    # A new object (or mesh) costs a rebuild of the whole scene's dependency graph: a
    # rerun writes the new volumes into the object and mesh it made before, and leaves
    # nothing of the old build behind (no attribute of an infinite build in a finite one).
    bpy = bpy_module
    sb.plane(scene, "Ground", 10.0)
    ball = sb.uv_sphere(scene, "Ball", 16, 8, 1.0, (0, 0, 2))
    sb.sun(scene, "Sun", 50, 30)
    scene.umbra.volume_infinite = True
    bpy.ops.umbra.shadow_volume()
    first = _volumes(bpy)[0]
    pointers = first.as_pointer(), first.data.as_pointer()
    assert "umbra_w" in first.data.attributes
    counts = len(bpy.data.objects), len(bpy.data.meshes)
    scene.umbra.volume_infinite = False
    ball.location.x += 1.5
    bpy.ops.umbra.shadow_volume()
    again = _volumes(bpy)
    assert len(again) == 1 and (again[0].as_pointer(), again[0].data.as_pointer()) == pointers
    assert (len(bpy.data.objects), len(bpy.data.meshes)) == counts
    assert "umbra_w" not in again[0].data.attributes and "umbra_xyz" not in again[0].data.attributes
    # The volume follows the moved ball, and is a valid mesh Blender need not mend.
    assert _vertices(again[0])[:, 0].max() > 1.5 + 0.9
    assert again[0].data.validate(verbose=False) is False


@pytest.mark.parametrize("kind", ["SUN", "POINT"])
def test_volume_edges_from_the_build_are_the_edges_blender_would_make(bpy_module, scene, kind):
    # The build writes its volumes' edges itself (no search): a closed ball, an open bowl
    # (every face a cap, its rim met twice) and a shelf; the mesh must have Blender's own
    # edges, each once, in each face's corner order.  (Validation is no judge here: it
    # would remove the repeated sides the count needs.)
    bpy = bpy_module
    sb.plane(scene, "Ground", 10.0)
    sb.uv_sphere(scene, "Ball", 16, 8, 1.0, (0, 0, 2))
    v, f = sb.uv_sphere_arrays(12, 8, 0.8)
    bowl = f[np.all(v[f][:, :, 2] < 0.3, axis=1)]
    sb.mesh_object(scene, "Bowl", v + [2.5, 0, 2], bowl)
    sb.plane(scene, "Shelf", 1.0, (-2.5, 0, 2.5))
    sb.sun(scene, "Sun", 60, 30) if kind == "SUN" else sb.point_light(scene, "Lamp", (0.5, -0.5, 6.0))
    assert bpy.ops.umbra.shadow_volume() == {'FINISHED'}
    data = _volumes(bpy)[0].data
    assert {"Ball", "Bowl", "Shelf"} <= set(_sources(_volumes(bpy)[0]))
    reference = bpy.data.meshes.new("calculated")
    reference.from_pydata(_vertices(_volumes(bpy)[0]).tolist(), [], [list(p.vertices) for p in data.polygons])
    reference.update(calc_edges=True)
    try:
        assert sorted(tuple(sorted(e.vertices)) for e in data.edges) == \
            sorted(tuple(sorted(e.vertices)) for e in reference.edges)
        assert [tuple(p.edge_keys) for p in data.polygons] == [tuple(p.edge_keys) for p in reference.polygons]
        assert len({tuple(sorted(e.vertices)) for e in data.edges}) == len(data.edges)
    finally:
        bpy.data.meshes.remove(reference)


def test_flat_caster_with_something_behind_it_gets_a_volume(bpy_module, scene):
    bpy = bpy_module
    sb.plane(scene, "Ground", 10.0)
    sb.plane(scene, "Shelf", 2.0, (0, 0, 3))
    sb.uv_sphere(scene, "Ball", 8, 4, 0.5, (0, 0, 1))
    sb.sun(scene, "Sun", 80, 0)
    bpy.ops.umbra.shadow_volume()
    assert sorted(set(_sources(_volumes(bpy)[0]))) == ["Ball", "Shelf"]


def test_volume_without_light_has_a_poll_message(bpy_module, scene):
    bpy = bpy_module
    sb.plane(scene, "Ground", 10.0)
    with pytest.raises(RuntimeError, match="no light"):
        bpy.ops.umbra.shadow_volume()


def test_infinite_volumes_keep_points_at_infinity(bpy_module, scene):
    bpy = bpy_module
    from addon.masks import read_volumes
    sb.uv_sphere(scene, "Ball", 12, 6, 1.0, (0, 0, 2))
    sb.point_light(scene, "Lamp", (0.5, 0.0, 6.0))
    scene.umbra.volume_infinite = True
    bpy.ops.umbra.shadow_volume()
    [(source, vol)] = read_volumes(_volumes(bpy)[0], bpy.context.evaluated_depsgraph_get())
    w = vol.vertices[:, 3]
    assert source == "Ball" and set(np.unique(w)) == {0.0, 1.0} and vol.n_cap > 0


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


def _mixed_scene(bpy, scene, light):
    """A closed ball, a cube, an open tilted card and a smooth noise stone over a ground."""
    from pipeline import scan_meshes
    sb.plane(scene, "Ground", 12.0)
    sb.uv_sphere(scene, "Ball", 24, 12, 0.8, (-1.2, 0.3, 1.4))
    sb.mesh_object(scene, "Card", [[0.5, -1.0, 1.6], [1.8, -1.0, 2.0], [1.8, 0.2, 2.1], [0.5, 0.2, 1.7]],
                   [[0, 1, 2, 3]])
    bpy.ops.mesh.primitive_cube_add(size=0.9, location=(1.4, 1.2, 0.45))
    v, f = scan_meshes.noise_sphere_arrays(3)
    stone = sb.mesh_object(scene, "Stone", v * 0.6 + np.array([0.0, -1.8, 0.7]), f)
    for poly in stone.data.polygons:
        poly.use_smooth = True
    for obj in scene.objects:
        obj.select_set(False)
    if light == "sun":
        sb.sun(scene, "Sun", 40, 25)
    else:
        sb.point_light(scene, "Lamp", (1.5, -2.5, 5.5))
    sb.camera(scene, (0.5, -7.5, 5.0), (0.0, 0.0, 0.8), lens=35, size=(96, 80))


@pytest.mark.parametrize("light", ["sun", "point"])
def test_the_mask_counts_the_builds_arrays_the_same_as_the_mesh_read_back(bpy_module, scene, monkeypatch, light):
    """Issue 17 item 5: the mask takes the volumes straight from the build, not from the
    mesh written and read back; both give the same mask, bit for bit."""
    bpy = bpy_module
    from addon import masks
    from addon.operators import shadow_volume as op
    _mixed_scene(bpy, scene, light)
    assert bpy.ops.umbra.shadow_volume() == {'FINISHED'}
    depsgraph = bpy.context.evaluated_depsgraph_get()
    reread = masks.read_volumes

    def no_read(*_):
        raise AssertionError("the mask read the volumes back from the mesh")
    monkeypatch.setattr(masks, "read_volumes", no_read)
    from_arrays, info = masks.shadow_volume_mask(scene, depsgraph, (96, 80))
    assert info["terminator_points"] > 0 and 0 < from_arrays.sum() < from_arrays.size / 2
    # Forget the build's arrays (as after opening the file again): the mesh is read back.
    monkeypatch.setattr(masks, "read_volumes", reread)
    monkeypatch.setitem(op._LAST, "token", None)
    from_mesh, _ = masks.shadow_volume_mask(scene, depsgraph, (96, 80))
    np.testing.assert_array_equal(from_arrays, from_mesh)
    # The stone dips into the ground, so the ground gets a volume too.
    assert [s for s, _ in reread(_volumes(bpy)[0], depsgraph)] == ["Ground", "Ball", "Card", "Cube", "Stone"]


def test_rebuilding_replaces_the_outputs_without_growth(bpy_module, scene):
    bpy = bpy_module
    _mixed_scene(bpy, scene, "sun")
    counts = []
    for _ in range(3):
        assert bpy.ops.umbra.shadow_volume() == {'FINISHED'}
        counts.append((len(bpy.data.objects), len(bpy.data.meshes), len(_volumes(bpy))))
    assert counts[0] == counts[1] == counts[2] and counts[0][2] == 1
    # A build from a selection replaces the last build whole: the selected casters only.
    scene.objects["Ball"].select_set(True)
    bpy.ops.umbra.shadow_volume()
    assert set(_sources(_volumes(bpy)[0])) == {"Ball"}
    assert (len(bpy.data.objects), len(bpy.data.meshes)) == counts[0][:2]


def test_a_moved_volume_mesh_is_counted_where_it_now_is(bpy_module, scene):
    bpy = bpy_module
    from addon import masks
    from addon.operators import shadow_volume as op
    _mixed_scene(bpy, scene, "sun")
    bpy.ops.umbra.shadow_volume()
    depsgraph = bpy.context.evaluated_depsgraph_get()
    before, _ = masks.shadow_volume_mask(scene, depsgraph, (96, 80))
    _volumes(bpy)[0].location = (0.4, 0.0, 0.0)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    moved, _ = masks.shadow_volume_mask(scene, depsgraph, (96, 80))
    op._LAST["token"] = None
    reread, _ = masks.shadow_volume_mask(scene, depsgraph, (96, 80))
    assert np.count_nonzero(moved != before) > 20
    np.testing.assert_array_equal(moved, reread)
