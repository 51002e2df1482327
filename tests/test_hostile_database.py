"""Hostile scenes for the shadow polygon database (issue 16 items 4, 5 and 6), each scored
against the Cycles reference."""
import numpy as np

from pipeline import scene_build as sb
from tests.helpers import assert_refused_over_memory_budget


def _ious(bpy, scene, tmp_path, name, methods):
    from pipeline.compare import compare
    for obj in scene.objects:
        obj.select_set(False)
    path = str(tmp_path / f"{name}.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    results = compare(path, str(tmp_path / "out"), list(methods), log=lambda *_: None)
    rows = {r["method"]: r for r in results["methods"]}
    assert all(rows[m]["status"] == "ok" for m in methods), rows
    return {m: rows[m]["iou"] for m in methods}


def _database_iou(bpy, scene, tmp_path, name):
    return _ious(bpy, scene, tmp_path, name, ["polygon_db"])["polygon_db"]


def test_a_point_light_inside_a_closed_caster_shadows_everything_outside(bpy_module, scene, tmp_path):
    # Was 0.0: a closed caster shadowed with its light-facing faces only, and from
    # inside it there are none.
    sb.plane(scene, "Ground", 10.0)
    sb.uv_sphere(scene, "Shade", 24, 12, 1.2, (0, 0, 2.0))
    sb.point_light(scene, "Lamp", (0.2, 0.1, 2.1))
    sb.camera(scene, (0, -8, 6), (0, 0, 0.5), size=(64, 48))
    assert _database_iou(bpy_module, scene, tmp_path, "inside") >= 0.99


def test_a_point_light_on_a_casters_vertex_is_refused_by_the_database_as_by_the_others(bpy_module, scene,
                                                                                       tmp_path):
    # Was 0.0007, silently.  Cycles' shadow rays that end on the surface at the light
    # shadow (or speckle) the scene, which no method reproduces: the database refuses
    # before any cut, naming the light and the caster, as every other method does.
    sb.plane(scene, "Ground", 12.0)
    ball = sb.uv_sphere(scene, "Ball", 24, 12, 1.0, (0, 0, 1.5))
    co = np.array([p.co[:] for p in ball.data.vertices])
    on_equator = int(np.argmin(np.abs(co[:, 2] - 1.5) + np.abs(co[:, 1]) - co[:, 0]))
    sb.point_light(scene, "Lamp", tuple(co[on_equator]))
    sb.camera(scene, (4, -7, 6), (-1, 1, 0.5), size=(64, 48))
    from pipeline.compare import compare
    for obj in scene.objects:
        obj.select_set(False)
    path = str(tmp_path / "vertex.blend")
    bpy_module.ops.wm.save_as_mainfile(filepath=path)
    results = compare(path, str(tmp_path / "out"), ["polygon_db", "shadow_volume"], log=lambda *_: None)
    rows = {r["method"]: r for r in results["methods"]}
    for method in ("polygon_db", "shadow_volume"):
        assert rows[method]["status"] == "failed", rows[method]
        assert "'Lamp'" in rows[method]["reason"] and "'Ball'" in rows[method]["reason"]
    assert not any(o.name.endswith("Polygon DB") for o in bpy_module.data.objects)


def test_flipped_normals_shade_by_the_light_not_by_the_winding(bpy_module, scene, tmp_path):
    # Was 0.555: the sphere's lit half was written as shadowed.
    bpy = bpy_module
    sb.plane(scene, "Ground", 10.0)
    ball = sb.uv_sphere(scene, "Ball", 24, 12, 1.0, (0, 0, 1.5))
    ball.data.flip_normals()
    sb.sun(scene, "Sun", 50.0, 20.0)
    sb.camera(scene, (3, -6, 4), (0, 0, 1.0), size=(64, 48))
    assert _database_iou(bpy, scene, tmp_path, "flipped") >= 0.99


def _label(bpy, scene, body, extrude):
    curve = bpy.data.curves.new("Label", 'FONT')
    curve.body, curve.extrude = body, extrude
    obj = bpy.data.objects.new("Label", curve)
    scene.collection.objects.link(obj)
    obj.location, obj.rotation_euler = (-1.5, 0, 0.5), (1.2, 0, 0.3)
    return obj


def test_a_text_objects_shadows_on_its_own_letters_are_cut(bpy_module, scene, tmp_path):
    # Issue 16 item 9.  Was 0.94 on "Umbra": a text (like any curve) cast shadows in the
    # database but was never cut as a receiver, so its letters' shadows on their own
    # walls and caps stayed lit; volumes and scan-line scored 1.0.
    bpy = bpy_module
    sb.plane(scene, "Ground", 10.0)
    _label(bpy, scene, "Umbra", 0.2)
    sb.sun(scene, "Sun", 40.0, 30.0)
    sb.camera(scene, (1, -6, 4), (0, 0, 0.6), size=(128, 96))
    ious = _ious(bpy, scene, tmp_path, "text", ["polygon_db", "shadow_volume"])
    assert ious["shadow_volume"] >= 0.99, ious
    assert ious["polygon_db"] >= 0.99, ious


def test_the_database_cuts_a_text_into_fragments_with_its_materials(bpy_module, scene):
    bpy = bpy_module
    sb.plane(scene, "Ground", 10.0)
    label = _label(bpy, scene, "Ub", 0.2)
    red = bpy.data.materials.new("Red")
    label.data.materials.append(red)
    sb.sun(scene, "Sun", 40.0, 30.0)
    assert bpy.ops.umbra.polygon_db() == {'FINISHED'}
    from addon.operators.polygon_db import database_objects, faces_of
    out = [o for o in database_objects() if "Label" in o.data["umbra_sources"]]
    assert len(out) == 1 and label.hide_render
    mine = faces_of(out[0], "Label")
    lit = np.zeros(len(out[0].data.polygons), dtype=bool)
    out[0].data.attributes["umbra_lit"].data.foreach_get("value", lit)
    lit = lit[mine]
    assert lit.any() and (~lit).any()  # its letters shadow themselves
    names = [out[0].data.materials[p.material_index].name for p, m in zip(out[0].data.polygons, mine) if m]
    assert {n for n, l in zip(names, lit) if l} == {"Red"} and {n for n, l in zip(names, lit) if not l} == \
        {"Red (Umbra shaded)"}
    # The walls were smooth-shaded in the text; their fragments are too.
    smooth = np.empty(len(out[0].data.polygons), dtype=bool)
    out[0].data.polygons.foreach_get("use_smooth", smooth)
    smooth = smooth[mine]
    assert smooth.any() and not smooth.all()


def test_a_closed_surface_split_along_its_edges_is_closed_to_the_light():
    # A text's caps and walls (and any mesh split along sharp edges or seams) share
    # positions, not vertices: it was taken as open, so its back faces shadowed it
    # again under its front faces' shadows, which then could not merge.
    from addon.core.closed_objects import closed_objects
    from addon.core.geometry import Light
    from tests.helpers import cube_arrays
    v, f = cube_arrays(1.0, (0, 0, 1))
    split_v, split_f = v[f].reshape(-1, 3), np.arange(3 * len(f)).reshape(-1, 3)
    closed, outward = closed_objects(split_v, split_f, np.zeros(len(split_f), dtype=np.int64),
                                     Light.sun([0.3, 0.2, 1.0]))
    assert closed.tolist() == [True] and outward.tolist() == [1.0]
    # Gapped by a hair it is open again: only shared positions count.
    split_v[0] += 1e-9
    assert closed_objects(split_v, split_f, np.zeros(len(split_f), dtype=np.int64),
                          Light.sun([0.3, 0.2, 1.0]))[0].tolist() == [False]


def test_shadows_that_reach_across_a_receiver_do_not_split_it_into_thousands_of_cells():
    # Long slivers fanned across a receiver follow every split into all four children:
    # the quadtree grew to 4^7 cells times the shadows (gigabytes on a text's walls).
    # Cells are split only where that lowers the work, and the cut is the same.
    from addon.core import batch_clip as bc
    from addon.core.shadow_units import cell_units
    from addon.core.tolerance import TOL
    base = np.array([[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]])
    count = np.array([4])
    angles = np.linspace(0.05, 1.5, 200)
    tip = np.array([-0.5, -0.5])
    far = tip + 4.0 * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    shadows = np.stack([np.broadcast_to(tip, far.shape), far, far + 0.004 * np.stack(
        [-np.sin(angles), np.cos(angles)], axis=1)], axis=1)
    unit = np.zeros(len(shadows), dtype=np.int64)
    u_pts, u_cnt, u_receiver, u_shadows, u_unit = cell_units(base, count, shadows, unit, TOL)
    assert len(u_shadows) <= 4 * len(shadows), len(u_shadows)
    (lp, lc, _), (sp, sc, _) = bc.split_units(u_pts, u_cnt, u_shadows, u_unit, TOL.fragment_area)
    (lp0, lc0, _), (sp0, sc0, _) = bc.split_units(base, count, shadows, unit, TOL.fragment_area)
    shadowed, shadowed0 = _area(sp, sc), _area(sp0, sc0)
    assert 0.1 < shadowed < 0.9 and abs(shadowed - shadowed0) < 1e-9, (shadowed, shadowed0)
    assert abs(_area(lp, lc) + shadowed - 1.0) < 1e-9


def _area(flat, count):
    from addon.core.polygon2d import signed_area
    return sum(signed_area(p) for p in np.split(flat, np.cumsum(count)[:-1])) if len(count) else 0.0


def test_a_rebuild_over_the_memory_budget_leaves_the_earlier_database_as_it_was(bpy_module, scene):
    # Issue 14 item 4: the refusal came after the earlier database was removed, so a
    # refused rebuild lost it and showed its sources again.  Now it is refused first.
    bpy = bpy_module
    from addon.operators.polygon_db import DB_KIND, STOOD_IN
    ground = sb.plane(scene, "Ground", 8.0)
    ball = sb.uv_sphere(scene, "Ball", 16, 8, 1.0, (0, 0, 2.0))
    sb.sun(scene, "Sun", 60.0, 10.0)
    assert bpy.ops.umbra.polygon_db() == {'FINISHED'}

    def state():
        outputs = sorted((o.name, len(o.data.polygons)) for o in bpy.data.objects if o.get("umbra_kind") == DB_KIND)
        sources = {o.name: (o.hide_render, o.hide_get(), dict(o[STOOD_IN]) if STOOD_IN in o.keys() else None,
                            [c.name for c in o.users_collection]) for o in (ground, ball)}
        return outputs, sources
    before = state()
    assert len(before[0]) == 1 and all(s[0] and s[2] for s in before[1].values())
    assert_refused_over_memory_budget(bpy)
    assert state() == before
    # And a rebuild within the budget replaces it as before.
    assert bpy.ops.umbra.polygon_db() == {'FINISHED'}
    assert len(state()[0]) == 1 and ball.hide_render


def test_a_collection_instances_shadows_on_itself_are_cut(bpy_module, scene, tmp_path):
    # Was 0.78: a collection instance (an empty) cast shadows in the database but was
    # not cut, so its parts' shadows on each other stayed lit.
    bpy = bpy_module
    sb.plane(scene, "Ground", 10.0)
    parts = bpy.data.collections.new("Parts")
    scene.collection.children.link(parts)
    for obj in (sb.uv_sphere(scene, "Ball", 16, 8, 0.5, (0, 0, 1.6)),
                sb.uv_sphere(scene, "Post", 16, 8, 0.8, (0.2, 0.1, 0.5))):
        scene.collection.objects.unlink(obj)
        parts.objects.link(obj)
    scene.view_layers[0].layer_collection.children["Parts"].exclude = True
    empty = bpy.data.objects.new("Inst", None)
    empty.instance_type, empty.instance_collection = 'COLLECTION', parts
    scene.collection.objects.link(empty)
    sb.sun(scene, "Sun", 50.0, 30.0)
    sb.camera(scene, (2, -6, 4), (0, 0, 0.8), size=(96, 72))
    assert _database_iou(bpy, scene, tmp_path, "instance") >= 0.99


def test_fragments_that_meet_a_vertex_twice_are_left_out_of_the_mesh():
    # A bevelled text's fragments held a triangle whose two corners clean_polygons had
    # merged; Blender crashed setting custom normals on it.  A corner repeating the one
    # before it goes, a face of under three corners goes, the data follow.
    from addon.core.ground_shadow import PolygonMesh
    from addon.operators.polygon_db import _without_repeated_corners
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    corners = np.array([0, 1, 2, 0, 2, 2, 1, 1, 2, 3, 2, 3, 0])
    sizes = np.array([3, 3, 4, 3])  # fine; meets 2 twice (no area); a quad repeating 1; fine
    ids = np.arange(len(corners))
    clean, kept, (i, j, t) = _without_repeated_corners(PolygonMesh(v, corners, sizes), np.arange(4),
                                                     (ids, ids + 100, ids * 0.0))
    assert clean.sizes.tolist() == [3, 3, 3] and kept.tolist() == [0, 2, 3]
    assert clean.corners.tolist() == [0, 1, 2, 1, 2, 3, 2, 3, 0]
    assert i.tolist() == [0, 1, 2, 6, 8, 9, 10, 11, 12] and (j == i + 100).all()
