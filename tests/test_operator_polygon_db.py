"""``umbra.polygon_db`` inside Blender: fragments as meshes, materials, attributes, UVs, glTF."""
import json
import math

import numpy as np
import pytest

from pipeline import scene_build as sb
from tests.helpers import assert_refused_over_memory_budget


def _ground_with_uvs_and_material(bpy, scene, size=8.0):
    ground = sb.plane(scene, "Ground", size)
    layer = ground.data.uv_layers.new(name="UVMap")
    co = np.array([v.co[:] for v in ground.data.vertices])
    corner_vert = [loop.vertex_index for loop in ground.data.loops]
    layer.uv.foreach_set("vector", (co[corner_vert, :2] / size + 0.5).astype(np.float32).ravel())
    mat = bpy.data.materials.new("Grass")
    mat.diffuse_color = (0.2, 0.8, 0.1, 1.0)
    ground.data.materials.append(mat)
    return ground


def _by_source():
    """``{receiver name: (database object, (faces,) bool its faces)}``."""
    from addon.operators.polygon_db import database_objects, faces_of
    return {name: (obj, faces_of(obj, name)) for obj in database_objects() for name in obj.data["umbra_sources"]}


def _corner_mask(mesh, faces):
    """Which corners (loops) of ``mesh`` belong to the ``faces`` ``(f,) bool``."""
    sizes = np.array([len(p.vertices) for p in mesh.polygons])
    return np.repeat(faces, sizes)


def _poly_area(points):
    return 0.5 * np.linalg.norm(np.cross(points[1:-1] - points[0], points[2:] - points[0]).sum(axis=0))


def test_database_cuts_the_ground_into_lit_and_shadowed_fragments(bpy_module, scene):
    bpy = bpy_module
    ground = _ground_with_uvs_and_material(bpy, scene)
    ball = sb.uv_sphere(scene, "Ball", 24, 12, 1.0, (0, 0, 2.0))
    sb.sun(scene, "Sun", 90, 0)
    n_ground_vertices = len(ground.data.vertices)
    assert bpy.ops.umbra.polygon_db() == {'FINISHED'}
    coll = bpy.data.collections["Umbra Polygon DB"]
    # One joined object for both receivers, each face naming its receiver.
    assert [o.name for o in coll.objects] == ["Umbra Polygon DB"]
    outputs = _by_source()
    assert set(outputs) == {"Ground", "Ball"}
    assert ground.hide_render and ball.hide_render
    assert len(ground.data.vertices) == n_ground_vertices  # the source is not changed
    obj, mine = outputs["Ground"]
    db = obj.data
    lit = np.zeros(len(db.polygons), dtype=bool)
    db.attributes["umbra_lit"].data.foreach_get("value", lit)
    areas = np.array([_poly_area(np.array([db.vertices[i].co[:] for i in p.vertices])) for p in db.polygons])
    areas, lit = areas[mine], lit[mine]
    assert np.isclose(areas.sum(), 64.0, rtol=1e-5)
    # A sun straight above: the shadow is the sphere's (faceted) outline, a disc of radius ~1.
    assert areas[~lit].sum() == pytest.approx(math.pi, rel=0.03)
    # Lit fragments keep the ground's material, shadowed ones get its darkened copy.
    names = [db.materials[p.material_index].name for p, m in zip(db.polygons, mine) if m]
    assert all(n == "Grass" for n, l in zip(names, lit) if l)
    assert all(n == "Grass (Umbra shaded)" for n, l in zip(names, lit) if not l)
    shaded = bpy.data.materials["Grass (Umbra shaded)"]
    assert shaded.diffuse_color[1] == pytest.approx(0.8 * bpy.context.scene.umbra.polygon_db_shade)
    # UVs carried: the planar mapping u = x / 8 + 1/2 holds at every fragment corner.
    uv = np.empty(len(db.loops) * 2, dtype=np.float32)
    db.uv_layers["UVMap"].uv.foreach_get("vector", uv)
    co = np.array([db.vertices[l.vertex_index].co[:] for l in db.loops])
    corners = _corner_mask(db, mine)
    np.testing.assert_allclose(uv.reshape(-1, 2)[corners], co[corners, :2] / 8.0 + 0.5, atol=1e-5)
    # The ball's materials and the ground's are merged, each once, then their shaded copies.
    assert [m.name for m in db.materials] == ["Grass", "Umbra Default", "Grass (Umbra shaded)",
                                              "Umbra Default (Umbra shaded)"]


def test_fragments_render_as_their_source_was_set_to(bpy_module, scene):
    bpy = bpy_module
    sb.plane(scene, "Ground", 8.0)
    ball = sb.uv_sphere(scene, "Ball", 16, 8, 1.0, (0, 0, 2.0))
    from addon import compat
    ball.visible_diffuse = False
    compat.set_terminator_offset(ball, 0.3)
    sb.sun(scene, "Sun", 70, 0)
    assert bpy.ops.umbra.polygon_db() == {'FINISHED'}
    # The object settings differ, so the two receivers' fragments are two objects.
    outputs = {name: obj for name, (obj, _) in _by_source().items()}
    assert outputs["Ball"] != outputs["Ground"]
    assert outputs["Ball"].visible_diffuse is False and outputs["Ground"].visible_diffuse is True
    assert compat.terminator_offset(outputs["Ball"]) == pytest.approx(0.3)
    assert sorted(o.name for o in bpy.data.collections["Umbra Polygon DB"].objects) == \
        ["Umbra Polygon DB", "Umbra Polygon DB 2"]


def test_running_again_replaces_the_database_and_keeps_the_sources(bpy_module, scene):
    bpy = bpy_module
    _ground_with_uvs_and_material(bpy, scene)
    sb.uv_sphere(scene, "Ball", 12, 6, 1.0, (0, 0, 2.0))
    sb.sun(scene, "Sun", 60, 30)
    assert bpy.ops.umbra.polygon_db() == {'FINISHED'}
    first = sorted(o.name for o in bpy.data.collections["Umbra Polygon DB"].objects)
    assert bpy.ops.umbra.polygon_db() == {'FINISHED'}
    coll = bpy.data.collections["Umbra Polygon DB"]
    assert sorted(o.name for o in coll.objects) == first
    assert sorted(_by_source()) == ["Ball", "Ground"]
    assert set(bpy.data.objects) >= {bpy.data.objects["Ground"], bpy.data.objects["Ball"]}


def test_database_needs_a_light(bpy_module, scene):
    bpy = bpy_module
    sb.plane(scene, "Ground", 4.0)
    with pytest.raises(RuntimeError, match="no light"):
        bpy.ops.umbra.polygon_db()


def test_gltf_export_carries_lit_and_shaded_materials(bpy_module, scene, tmp_path):
    bpy = bpy_module
    if not hasattr(bpy.ops.export_scene, "gltf"):
        import addon_utils
        addon_utils.enable("io_scene_gltf2", default_set=True)
    _ground_with_uvs_and_material(bpy, scene)
    sb.uv_sphere(scene, "Ball", 12, 6, 1.0, (0, 0, 2.0))
    sb.sun(scene, "Sun", 70, 10)
    assert bpy.ops.umbra.polygon_db() == {'FINISHED'}
    path = tmp_path / "db.gltf"
    bpy.ops.export_scene.gltf(filepath=str(path), export_format='GLTF_SEPARATE', use_visible=True)
    doc = json.loads(path.read_text())
    names = {m["name"] for m in doc["materials"]}
    assert {"Grass", "Grass (Umbra shaded)"} <= names
    shaded = next(m for m in doc["materials"] if m["name"] == "Grass (Umbra shaded)")
    lit = next(m for m in doc["materials"] if m["name"] == "Grass")
    dark = shaded["pbrMetallicRoughness"].get("baseColorFactor", [1, 1, 1, 1])
    bright = lit["pbrMetallicRoughness"].get("baseColorFactor", [1, 1, 1, 1])
    assert sum(dark[:3]) < 0.5 * sum(bright[:3])
    # The hidden sources stay out of the export: only the database's meshes arrive.
    assert all("Polygon DB" in m["name"] for m in doc["meshes"])


def test_compare_method_masks_shadow_and_gives_the_scene_back(bpy_module, scene):
    bpy = bpy_module
    from pipeline.methods import polygon_db
    ground = _ground_with_uvs_and_material(bpy, scene)
    sb.uv_sphere(scene, "Ball", 16, 8, 1.0, (0, 0, 2.0))
    sb.sun(scene, "Sun", 90, 0)
    sb.camera(scene, (0, -9, 4), (0, 0, 0), size=(40, 40))
    run = polygon_db(bpy.context, (40, 40))
    assert run.status == "ok" and run.seconds_build > 0
    # The camera looks under the ball at its shadow: the disc of radius 1 round the origin.
    assert 0 < run.shadow.sum() < run.shadow.size / 4
    assert not run.shadow[:, :5].any() and not run.shadow[:5].any()
    assert not ground.hide_render
    assert not bpy.data.collections["Umbra Polygon DB"].objects


def _corner_points(mesh):
    return np.array([mesh.vertices[l.vertex_index].co[:] for l in mesh.loops])


def test_fragments_carry_smooth_normals_and_colour_attributes(bpy_module, scene):
    bpy = bpy_module
    from addon.core.fragment_mesh import barycentric
    ground = sb.plane(scene, "Ground", 8.0)
    colour = ground.data.attributes.new("Col", 'FLOAT_COLOR', 'POINT')
    co = np.array([v.co[:] for v in ground.data.vertices])
    colour.data.foreach_set("color", np.c_[co[:, 0] / 8 + 0.5, co[:, 1] / 8 + 0.5,
                                           np.zeros(len(co)), np.ones(len(co))].astype(np.float32).ravel())
    ball = sb.uv_sphere(scene, "Ball", 16, 8, 1.0, (0, 0, 2.0))
    ball.data.shade_smooth()
    sb.sun(scene, "Sun", 50, 20)
    assert bpy.ops.umbra.polygon_db() == {'FINISHED'}
    outputs = _by_source()
    # A point colour blends linearly over the ground, so it must match at every fragment corner.
    obj, mine = outputs["Ground"]
    db = obj.data
    got = np.empty(len(db.loops) * 4, dtype=np.float32)
    db.attributes["Col"].data.foreach_get("color", got)
    pts = _corner_points(db)
    corners = _corner_mask(db, mine)
    np.testing.assert_allclose(got.reshape(-1, 4)[corners, :2], pts[corners, :2] / 8 + 0.5, atol=1e-5)
    # The ball has no such attribute: its corners hold zeros, not the ground's values.
    assert not got.reshape(-1, 4)[~corners].any()
    # The ball's fragments shade with its own smooth normals, blended within each source
    # facet, not with normals Blender would average over the (flat) fragments.
    obj, mine = outputs["Ball"]
    db = obj.data
    assert db.has_custom_normals
    normals = np.empty(len(db.loops) * 3, dtype=np.float32)
    db.corner_normals.foreach_get("vector", normals)
    corners = _corner_mask(db, mine)
    normals = normals.reshape(-1, 3)[corners]
    src = ball.data
    src.calc_loop_triangles()
    tris = np.array([t.vertices[:] for t in src.loop_triangles])
    tri_loops = np.array([t.loops[:] for t in src.loop_triangles])
    src_co = np.array([v.co[:] for v in src.vertices])
    src_n = np.array([c.vector[:] for c in src.corner_normals])
    pts = _corner_points(db)[corners]
    checked = 0
    for p, n in zip(pts, normals):
        w = barycentric(np.repeat(p[None], len(tris), 0), src_co[tris])
        plane_d = np.abs(np.einsum("ij,ij->i", np.cross(src_co[tris[:, 1]] - src_co[tris[:, 0]],
                                                        src_co[tris[:, 2]] - src_co[tris[:, 0]]),
                                   p - src_co[tris[:, 0]]))
        inside = np.flatnonzero((w.min(axis=1) > -1e-6) & (plane_d < 1e-6))
        if not len(inside) or w[inside].min(axis=1).max() > 1e-6:
            continue  # only corners the cuts made on source edges, where blends and averages differ
        k = inside[0]  # smooth normals are shared, so either facet's blend on an edge will do
        expected = w[k] @ src_n[tri_loops[k]]
        expected /= np.linalg.norm(expected)
        assert np.dot(n, expected) > 0.9999
        checked += 1
    assert checked > 20


def test_the_database_view_draws_the_same_mask_as_every_fragment(bpy_module, scene):
    bpy = bpy_module
    from addon.camera_view import camera_raster
    from addon.database_view import PolygonDbView, face_lit, polygon_db_mask
    sb.grid(scene, "Ground", 8.0, 12)
    sb.uv_sphere(scene, "Ball", 16, 8, 1.0, (0, 0, 2.0))
    sb.sun(scene, "Sun", 55, 20)
    sb.camera(scene, (2, -9, 5), (0, 0, 0.5), size=(96, 96))
    assert bpy.ops.umbra.polygon_db() == {'FINISHED'}
    depsgraph = bpy.context.evaluated_depsgraph_get()
    objects = list(bpy.data.collections["Umbra Polygon DB"].objects)
    raster, _ = camera_raster(scene, depsgraph, objects, (96, 96))
    lit = np.concatenate([face_lit(o, depsgraph) for o in objects])
    plain = raster.covered & ~lit[np.maximum(raster.face, 0)]
    view = PolygonDbView(scene, depsgraph)
    assert len(view.faces) < len(lit)  # the ground's lit fragments are one cover
    shadow, _ = polygon_db_mask(scene, depsgraph, (96, 96), view)
    assert plain.sum() > 50
    assert np.sum(shadow != plain) <= 2  # ties along fragment edges may fall either way


def test_other_methods_still_see_the_sources_a_database_hides(bpy_module, scene):
    bpy = bpy_module
    from addon import scene_read
    from tests.helpers import cube_arrays
    sb.plane(scene, "Ground", 8.0)
    sb.uv_sphere(scene, "Ball", 16, 8, 0.8, (-1.0, 0, 1.5))
    # Vertex instancing: an instancer whose instances live in the viewport's depsgraph.
    dots = sb.mesh_object(scene, "Dots", np.array([[1.5, 0, 1.2], [2.5, 0.5, 1.0], [1.5, 1.5, 1.4]]), [[0, 1, 2]])
    v, f = cube_arrays(0.5)
    sb.mesh_object(scene, "Block", v, f).parent = dots
    dots.instance_type, dots.show_instancer_for_render = 'VERTS', False
    sb.sun(scene, "Sun", 60, 10)
    sb.camera(scene, (0, -8, 6), (0, 0, 0.7), size=(48, 48))

    def masks():
        out = {}
        for method in ('SHADOW_VOLUME', 'SHADOW_MAP', 'GROUND_PLANE'):
            assert bpy.ops.umbra.render_mask(method=method) == {'FINISHED'}
            px = np.empty(len(bpy.data.images["Umbra Mask"].pixels), dtype=np.float32)
            bpy.data.images["Umbra Mask"].pixels.foreach_get(px)
            out[method] = px.reshape(-1, 4)[:, 0] < 0.5
        return out
    before = masks()
    assert bpy.ops.umbra.polygon_db() == {'FINISHED'}
    assert bpy.data.objects["Ball"].hide_render and bpy.data.objects["Dots"].hide_render
    names = [o.name for o in scene_read.render_meshes(scene)]
    assert "Ball" in names and "Dots" in names  # the fragments stand in for them in renders only
    after = masks()
    for method in before:
        assert before[method].sum() > 20 and np.array_equal(before[method], after[method]), method


def test_a_scene_over_the_memory_budget_is_refused_before_any_cut(bpy_module, scene):
    bpy = bpy_module
    ground = sb.plane(scene, "Ground", 8.0)
    ball = sb.uv_sphere(scene, "Ball", 24, 12, 1.0, (0, 0, 2.0))
    sb.sun(scene, "Sun", 60.0, 10.0)
    scene.umbra.polygon_db_memory_gb = 0.1
    # A budget a tenth of a gigabyte is still enough here; a hundred-thousandth is not.
    assert bpy.ops.umbra.polygon_db() == {'FINISHED'}
    bpy.ops.object.select_all(action='DESELECT')
    scene.umbra.polygon_db_memory_gb = 0.1
    assert_refused_over_memory_budget(bpy)
    # Refused before anything changed: the first database still stands in for its
    # sources (see test_hostile_database for the whole state).
    assert ball.hide_render and ground.hide_render
    assert sorted(_by_source()) == ["Ball", "Ground"]


def test_fragment_meshes_hold_no_zero_area_triangles(bpy_module, scene):
    # Overlapping shadows put T-junction corners in the middle of fragments' edges: an
    # n-gon fanned through them (as Blender and the glTF exporter triangulate) made
    # triangles of no area (issue 15 defect 4).
    bpy = bpy_module
    sb.plane(scene, "Ground", 4.0)
    sb.mesh_object(scene, "Leaves", [[-0.5, -0.5, 1.0], [0.8, -0.3, 1.2], [0.0, 0.9, 1.1],
                                     [0.3, 0.2, 0.6], [1.4, 0.5, 0.7], [0.6, 1.5, 0.65],
                                     [-1.2, 0.1, 0.5], [-0.2, 0.4, 0.55], [-0.9, 1.3, 0.6]],
                   [[0, 1, 2], [3, 4, 5], [6, 7, 8]])
    sb.point_light(scene, "Lamp", (0.3, 0.2, 4.0))
    assert bpy.ops.umbra.polygon_db() == {'FINISHED'}
    total = 0.0
    for obj in bpy.data.collections["Umbra Polygon DB"].objects:
        mesh = obj.data
        mesh.calc_loop_triangles()
        co = np.array([v.co[:] for v in mesh.vertices])
        tris = np.array([t.vertices[:] for t in mesh.loop_triangles])
        p = co[tris]
        areas = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
        assert areas.min() > 1e-9, (obj.name, int(np.sum(areas <= 1e-9)))
        ground = _by_source()["Ground"][1][[t.polygon_index for t in mesh.loop_triangles]]
        total += areas[ground].sum()
    assert total == pytest.approx(16.0, rel=1e-6)


def test_a_rebuild_fills_the_same_mesh_and_shows_again_what_it_no_longer_cuts(bpy_module, scene):
    # Issue 17: a rebuild reuses the joined object and its mesh (adding and removing ID
    # blocks re-evaluates the whole scene), and keeps hidden only the sources it cuts
    # again: the ground, left out of the second build, is shown again as it was.
    bpy = bpy_module
    from addon.operators.polygon_db import STOOD_IN, database_objects
    ground = _ground_with_uvs_and_material(bpy, scene)
    ball = sb.uv_sphere(scene, "Ball", 12, 6, 1.0, (0, 0, 2.0))
    sb.sun(scene, "Sun", 60, 30)
    assert bpy.ops.umbra.polygon_db() == {'FINISHED'}
    (first,) = database_objects()
    mesh, meshes = first.data, len(bpy.data.meshes)
    bpy.ops.object.select_all(action='DESELECT')
    ball.hide_set(False)  # a hidden object cannot be selected: the user shows it first
    ball.select_set(True)
    assert bpy.ops.umbra.polygon_db() == {'FINISHED'}
    (again,) = database_objects()
    assert again == first and again.data == mesh and len(bpy.data.meshes) == meshes
    assert list(again.data["umbra_sources"]) == ["Ball"]
    assert [m.name for m in again.data.materials] == ["Umbra Default", "Umbra Default (Umbra shaded)"]
    assert ball.hide_render and STOOD_IN in ball.keys()
    assert not ground.hide_render and ground.visible_get() and STOOD_IN not in ground.keys()
    assert ground.name not in bpy.data.collections["glTF_not_exported"].objects


def _cycles_image(bpy, scene, size):
    """A Cycles render of the scene as it is (its own materials), linear grey ``(h, w)``."""
    import os
    import tempfile

    from pipeline.reference import cycles_settings, temporarily
    from addon import compat
    world = bpy.data.worlds.new("Umbra Test Black")
    world.color = (0.0, 0.0, 0.0)
    background = compat.node_tree(world).nodes.get("Background")
    if background is not None:
        background.inputs["Color"].default_value = (0.0, 0.0, 0.0, 1.0)
    render = scene.render
    settings = cycles_settings(scene, 4) + [
        (render, "resolution_x", size[0]), (render, "resolution_y", size[1]), (render, "resolution_percentage", 100),
        (scene, "world", world), (scene.view_settings, "view_transform", 'Standard'),
        (scene.view_settings, "look", 'None'), (render.image_settings, "file_format", 'OPEN_EXR'),
        (render.image_settings, "color_depth", '32'), (scene.cycles, "pixel_filter_type", 'BOX'),
        (scene.cycles, "filter_width", 0.01)]
    with tempfile.TemporaryDirectory(prefix="umbra_db_render_") as tmp:
        path = os.path.join(tmp, "db.exr")
        with temporarily(settings + [(render, "filepath", path)]):
            bpy.ops.render.render(write_still=True)
        image = bpy.data.images.load(path)
        pixels = np.empty(size[0] * size[1] * 4, dtype=np.float32)
        image.pixels.foreach_get(pixels)
        bpy.data.images.remove(image)
    return pixels.reshape(size[1], size[0], 4)[::-1, :, :3].mean(axis=2).astype(np.float64)


def test_cycles_renders_the_joined_database_with_its_shadows_and_the_lit_look(bpy_module, scene):
    # The joined mesh through a real client: Cycles, with the light's own shadows off,
    # shows the database's shadows (the shaded copies) where Cycles with shadows on shows
    # the sources' shadows, and the lit fragments as bright as the lit sources.
    bpy = bpy_module
    _ground_with_uvs_and_material(bpy, scene)
    for k, x in enumerate((-1.6, 1.4)):
        sb.uv_sphere(scene, f"Ball {k}", 16, 8, 0.7, (x, 0.3 * k, 1.6))
    sun = sb.sun(scene, "Sun", 60, 20)
    sb.camera(scene, (0, -8, 6), (0, 0, 0.5), size=(64, 48))
    size = (64, 48)
    sources = _cycles_image(bpy, scene, size)
    assert bpy.ops.umbra.polygon_db() == {'FINISHED'}
    assert len(_by_source()) == 3 and len(bpy.data.collections["Umbra Polygon DB"].objects) == 1
    sun.data.use_shadow = False
    database = _cycles_image(bpy, scene, size)
    sun.data.use_shadow = True
    bright = np.percentile(sources, 95)
    lit = sources > 0.3 * bright
    dark = (sources < 0.02 * bright) & (database > 0)  # shadowed, not the background
    assert lit.sum() > 300 and dark.sum() > 60
    # Lit pixels: the same surfaces with the same materials and normals, so the same light.
    assert np.median(np.abs(database[lit] - sources[lit]) / sources[lit]) < 0.02
    # Shadowed pixels: the shaded copies, as dark as the Shade setting makes them.
    shade = scene.umbra.polygon_db_shade
    assert np.mean(database[dark] < (shade + 0.5 * (1 - shade)) * bright) > 0.95
