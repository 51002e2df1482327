"""Hostile scenes for the shadow polygon database (issue 16 items 4, 5 and 6), each scored
against the Cycles reference."""
import numpy as np
import pytest

from pipeline import scene_build as sb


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
