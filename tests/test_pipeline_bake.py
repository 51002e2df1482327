"""``cycles_bake``: Cycles' SHADOW bake as a method beside the exact ones."""
import numpy as np

from pipeline import scene_build as sb
from tests.helpers import ball_over_ground, saved_blend


def _scene_state(bpy):
    # The reference's own white material comes and stays; the bake must leave nothing.
    return (sorted(m.name for m in bpy.data.meshes),
            sorted(m.name for m in bpy.data.materials if m.name != "Umbra Reference White"),
            sorted(i.name for i in bpy.data.images if i.type != "RENDER_RESULT"),
            {o.name: (o.data.name, [s.material.name if s.material else None for s in o.material_slots],
                      [layer.name for layer in o.data.uv_layers])
             for o in bpy.data.objects if o.type == 'MESH'})


def test_bake_matches_cycles_better_with_more_texels_and_leaves_the_scene_as_it_was(bpy_module, tmp_path):
    bpy = bpy_module
    from pipeline.compare import compare
    scene = sb.empty_scene()
    ground = sb.plane(scene, "Ground", 8.0)
    grass = bpy.data.materials.new("Grass")
    ground.data.materials.append(grass)
    sb.uv_sphere(scene, "Ball", 16, 8, 1.0, (0, 0, 1.5))
    sb.sun(scene, "Sun", 55, 20)
    sb.camera(scene, (0, -9, 5), (0, 0, 0.5), size=(64, 64))
    path = saved_blend(bpy, tmp_path)
    before = _scene_state(bpy)
    results = compare(path, str(tmp_path / "out"), ["cycles_bake"], resolution=(64, 64), bake_sizes=(16, 256),
                      log=lambda *_: None)
    rows = results["methods"]
    assert [r["method"] for r in rows] == ["cycles_bake", "cycles_bake"]
    assert [r["params"]["texels"] for r in rows] == [16, 256]
    assert all(r["status"] == "ok" and r["seconds_build"] > 0 for r in rows)
    coarse, fine = rows
    assert fine["iou"] >= 0.97
    assert coarse["iou"] < fine["iou"]  # 16 texels across an 8 m ground blur the shadow's edge
    assert (tmp_path / "out" / "cycles_bake_256.png").exists()
    assert (tmp_path / "out" / "diff_cycles_bake_16.png").exists()
    assert _scene_state(bpy) == before


def test_bake_lookup_reads_the_texel_under_each_pixel(bpy_module):
    bpy = bpy_module
    from pipeline.bake import bake_mask
    scene = sb.empty_scene()
    sb.plane(scene, "Ground", 2.0)
    sb.camera(scene, (0, 0, 5), (0, 0, 0), size=(32, 32))
    ground = scene.objects["Ground"]
    from addon.operators.polygon_db import source_faces
    depsgraph = bpy.context.evaluated_depsgraph_get()
    faces = source_faces(ground, depsgraph)
    # A made-up layout: u, v = the ground's x, y mapped to [0, 1]; a texture dark for u < 1/2.
    co = np.array([v.co[:] for v in ground.data.vertices])
    loop_vert = np.array([l.vertex_index for l in ground.data.loops])
    uv = co[loop_vert, :2] / 2.0 + 0.5
    texture = np.ones((8, 8))
    texture[:, :4] = 0.0
    shadow = bake_mask(scene, depsgraph, {"Ground": texture}, {"Ground": uv[faces.corners]}, (32, 32))
    seen = np.flatnonzero(shadow.any(axis=0))
    assert shadow.sum() > 0 and seen.max() < 20 and not shadow[:, 20:].any()


def test_bake_runs_after_the_polygon_database_in_one_compare(bpy_module, tmp_path):
    bpy = bpy_module
    from pipeline.compare import compare
    ball_over_ground(sb.empty_scene(), (32, 32))
    path = saved_blend(bpy, tmp_path)
    results = compare(path, str(tmp_path / "out"), ["polygon_db", "cycles_bake"], resolution=(32, 32),
                      bake_sizes=(64,), log=lambda *_: None)
    assert [(r["method"], r["status"]) for r in results["methods"]] == [("polygon_db", "ok"), ("cycles_bake", "ok")]
