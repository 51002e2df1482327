"""Scenes unlike the built-in ones: curves and text as casters, an area light, an
orthographic camera with shift and pixel aspect.  Every method against Cycles."""
import numpy as np
import pytest

from pipeline import scene_build as sb


def _save(bpy, scene, tmp_path, name):
    for obj in scene.objects:
        obj.select_set(False)
    path = str(tmp_path / f"{name}.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    return path


def _all_match_cycles(bpy, scene, tmp_path, name, methods, at_least=0.99):
    """Save the scene, compare ``methods`` against Cycles, and check each is ok and within
    ``at_least`` IoU; returns the rows by method."""
    from pipeline.compare import compare
    results = compare(_save(bpy, scene, tmp_path, name), str(tmp_path / "out"), list(methods), log=lambda *_: None)
    rows = {r["method"]: r for r in results["methods"]}
    assert all(rows[m]["status"] == "ok" and rows[m]["iou"] >= at_least for m in methods), rows
    return rows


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


def _rocks(bpy, scene, hide_source_collection):
    """Two instances of a collection holding one ball, over a ground.  The source
    collection is excluded from the view layer (the usual way), or disabled in renders
    (which hides its instances from a render too)."""
    src = bpy.data.collections.new("Rocks")
    scene.collection.children.link(src)
    ball = sb.uv_sphere(scene, "Rock", 24, 12, 0.7, (0, 0, 0))
    for c in list(ball.users_collection):
        c.objects.unlink(ball)
    src.objects.link(ball)
    if hide_source_collection:
        src.hide_render = True
    else:
        bpy.context.view_layer.layer_collection.children["Rocks"].exclude = True
    for i, loc in enumerate([(-1.5, 0, 1.2), (1.5, 0.5, 1.6)]):
        empty = bpy.data.objects.new(f"Rocks {i}", None)
        empty.instance_type, empty.instance_collection = 'COLLECTION', src
        empty.location = loc
        scene.collection.objects.link(empty)
    bpy.context.view_layer.update()


@pytest.mark.parametrize("hidden", [False, True], ids=["excluded_source", "source_disabled_in_renders"])
def test_collection_instances_cast_shadows_as_a_render_shows_them(bpy_module, scene, tmp_path, hidden):
    bpy = bpy_module
    from addon import scene_read
    sb.plane(scene, "Ground", 12.0)
    _rocks(bpy, scene, hidden)
    sb.sun(scene, "Sun", 50, -20)
    sb.camera(scene, (0, -8, 5), (0, 0, 0.7), size=(64, 64))
    depsgraph = bpy.context.evaluated_depsgraph_get()
    names = [o.name for o in scene_read.render_meshes(scene)]
    # The source ball is never drawn where it stands; the instancers place it, unless its
    # collection is disabled in renders, when they place nothing.
    assert "Rock" not in names and "Rocks 0" in names
    if hidden:
        assert len(scene_read.world_mesh(bpy.data.objects["Rocks 0"], depsgraph)[1]) == 0
    else:
        vertices, faces, _ = scene_read.world_mesh(bpy.data.objects["Rocks 0"], depsgraph)
        assert len(faces) == len(scene_read.world_mesh(bpy.data.objects["Rock"], depsgraph)[1])
        assert abs(vertices[:, 2].mean() - 1.2) < 0.05  # placed by the empty
        normals = scene_read.world_corner_normals(bpy.data.objects["Rocks 0"], depsgraph, [0, len(faces) - 1])
        assert normals.shape == (2, 3, 3) and np.allclose(np.linalg.norm(normals, axis=2), 1.0)
    _all_match_cycles(bpy, scene, tmp_path, "rocks", ["shadow_volume", "polygon_db", "auto"])


def test_vertex_instancing_places_a_child_at_each_vertex(bpy_module, scene, tmp_path):
    bpy = bpy_module
    from addon import scene_read
    from tests.helpers import cube_arrays
    sb.plane(scene, "Ground", 12.0)
    parent = sb.mesh_object(scene, "Dots", np.array([[0, 0, 1.0], [2, 0, 1.5], [0, 2, 1.2]]), [[0, 1, 2]])
    v, f = cube_arrays(0.6)
    child = sb.mesh_object(scene, "Block", v + [-2.5, -1.5, 1.0], f)
    child.parent = parent
    parent.instance_type = 'VERTS'
    parent.show_instancer_for_render = False
    sb.sun(scene, "Sun", 50, -20)
    sb.camera(scene, (0, -8, 6), (0, 0, 0.7), size=(64, 64))
    bpy.context.view_layer.update()
    depsgraph = bpy.context.evaluated_depsgraph_get()
    assert scene_read.instancer(parent) and not scene_read.instancer(child)
    # The child is drawn only where the parent places it: three blocks, and not the
    # parent's own triangle, which a render shows only when asked to.
    assert "Block" not in [o.name for o in scene_read.render_meshes(scene)]
    assert len(scene_read.world_mesh(parent, depsgraph)[1]) == 3 * len(f)
    parent.show_instancer_for_render = True
    bpy.context.view_layer.update()
    assert len(scene_read.world_mesh(parent, bpy.context.evaluated_depsgraph_get())[1]) == 3 * len(f) + 1
    parent.show_instancer_for_render = False
    _all_match_cycles(bpy, scene, tmp_path, "dots", ["shadow_volume", "scanline"])


def test_geometry_nodes_instances_on_points(bpy_module, scene, tmp_path):
    bpy = bpy_module
    from addon import scene_read
    sb.plane(scene, "Ground", 12.0)
    host = sb.mesh_object(scene, "Host", np.array([[-1.5, 0, 1.2], [1.5, 0.5, 1.6], [0, 1.5, 1.0]]), [[0, 1, 2]])
    tree = bpy.data.node_groups.new("Scatter", 'GeometryNodeTree')
    tree.interface.new_socket("Geometry", in_out='INPUT', socket_type='NodeSocketGeometry')
    tree.interface.new_socket("Geometry", in_out='OUTPUT', socket_type='NodeSocketGeometry')
    nodes, links = tree.nodes, tree.links
    given, result = nodes.new('NodeGroupInput'), nodes.new('NodeGroupOutput')
    points, ball = nodes.new('GeometryNodeMeshToPoints'), nodes.new('GeometryNodeMeshIcoSphere')
    ball.inputs['Radius'].default_value = 0.5
    place = nodes.new('GeometryNodeInstanceOnPoints')
    links.new(given.outputs[0], points.inputs['Mesh'])
    links.new(points.outputs['Points'], place.inputs['Points'])
    links.new(ball.outputs['Mesh'], place.inputs['Instance'])
    links.new(place.outputs['Instances'], result.inputs[0])
    host.modifiers.new("Scatter", 'NODES').node_group = tree
    sb.sun(scene, "Sun", 50, -20)
    sb.camera(scene, (0, -8, 6), (0, 0, 0.7), size=(64, 64))
    bpy.context.view_layer.update()
    depsgraph = bpy.context.evaluated_depsgraph_get()
    # Only instances come out of the modifier: three balls, nothing of the triangle.
    faces = scene_read.world_mesh(host, depsgraph)[1]
    assert len(faces) % 3 == 0 and len(faces) >= 3 * 20 and scene_read.places_instances(host, depsgraph)
    _all_match_cycles(bpy, scene, tmp_path, "scatter", ["shadow_volume", "polygon_db"])


def test_meshes_without_faces_and_zero_area_faces_break_no_method(bpy_module, scene, tmp_path):
    bpy = bpy_module
    sb.plane(scene, "Ground", 10.0)
    sb.uv_sphere(scene, "Ball", 16, 8, 0.8, (0, 0, 1.2))
    for name, verts, edges, faces in [("Nothing", [], [], []),
                                      ("Wire", [(0, 0, 2), (1, 0, 2), (1, 1, 2)], [(0, 1), (1, 2)], []),
                                      ("Points", [(0, 0, 3), (1, 0, 3)], [], []),
                                      ("Sliver", [(2, 0, 1), (2, 0, 1), (3, 0, 1)], [], [(0, 1, 2)])]:
        mesh = bpy.data.meshes.new(name)
        mesh.from_pydata(verts, edges, faces)
        scene.collection.objects.link(bpy.data.objects.new(name, mesh))
    sb.sun(scene, "Sun", 50, -20)
    sb.camera(scene, (0, -8, 6), (0, 0, 0.7), size=(48, 48))
    _all_match_cycles(bpy, scene, tmp_path, "odd",
                      ["ground_plane", "shadow_volume", "shadow_map", "scanline", "polygon_db", "auto"])
    # The database left no source hidden behind it.
    sources = ("Ground", "Ball", "Nothing", "Wire", "Points", "Sliver")
    assert not any(bpy.data.objects[n].hide_render for n in sources)


def test_ray_visibility_an_unseen_caster_and_a_ball_that_casts_nothing(bpy_module, scene, tmp_path):
    bpy = bpy_module
    sb.plane(scene, "Ground", 10.0)
    ghost = sb.uv_sphere(scene, "Ghost", 16, 8, 0.8, (-1.2, 0, 1.3))
    ghost.visible_camera = False  # unseen, still shadows the ground
    clear = sb.uv_sphere(scene, "Clear", 16, 8, 0.8, (1.4, 0.3, 1.1))
    clear.visible_shadow = False  # seen, shadows nothing (not even itself)
    sb.sun(scene, "Sun", 55, -20)
    sb.camera(scene, (0, -8, 6), (0, 0, 0.7), size=(64, 64))
    rows = _all_match_cycles(bpy, scene, tmp_path, "rays",
                             ["ground_plane", "shadow_volume", "shadow_map", "scanline", "polygon_db", "auto"], 0.98)
    assert rows["shadow_volume"]["iou"] >= 0.99


def test_modifiers_are_read_at_their_render_settings_and_given_back(bpy_module, scene, tmp_path):
    bpy = bpy_module
    sb.plane(scene, "Ground", 10.0)
    bpy.ops.mesh.primitive_cube_add(size=1.4, location=(0, 0, 1.2))
    cube = bpy.context.active_object
    smooth = cube.modifiers.new("Smooth", 'SUBSURF')  # viewport level 1, render level 2
    bpy.ops.object.shade_smooth()
    bpy.ops.mesh.primitive_cube_add(size=0.8, location=(2.2, 0.5, 1.0))
    bevelled = bpy.context.active_object
    bevel = bevelled.modifiers.new("Round", 'BEVEL')
    bevel.width, bevel.segments, bevel.show_viewport = 0.3, 4, False  # rendered only
    for obj in scene.objects:
        obj.select_set(False)
    sb.sun(scene, "Sun", 50, -20)
    sb.camera(scene, (0, -8, 6), (0, 0, 0.7), size=(64, 64))
    assert smooth.levels != smooth.render_levels
    _all_match_cycles(bpy, scene, tmp_path, "modifiers", ["shadow_volume", "scanline", "polygon_db", "auto"])
    # The file compare loaded has its viewport settings as they were saved.
    loaded = bpy.data.objects["Cube"].modifiers["Smooth"]
    assert loaded.levels == 1 and bpy.data.objects["Cube.001"].modifiers["Round"].show_viewport is False
    # The operators read at render settings too, and give the viewport's back.
    assert bpy.ops.umbra.shadow_volume() == {'FINISHED'}
    assert loaded.levels == 1
    from addon.masks import read_volumes
    volumes = dict(read_volumes(bpy.data.objects["Umbra Volumes"], bpy.context.evaluated_depsgraph_get()))
    assert len(volumes["Cube"].faces) > 200  # the level-2 surface's silhouette, not level 1's
