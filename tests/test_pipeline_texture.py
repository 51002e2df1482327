"""``python -m pipeline texture``, narrowed to one object and one pair so it stays quick."""
import json

import pytest


def test_texture_report_scores_bakes_against_the_exact_mapping(bpy_module, tmp_path):
    from pipeline.texture import texture_report
    result = texture_report("textured", str(tmp_path), (64, 48), levels=(8, 16, 32), objects=["Sphere"],
                            s_maps=["SPHERE"], o_maps=["CENTROID", "REFLECTION"], log=lambda *_: None)
    pairs = {(p["s_map"], p["o_map"]): p for p in result["pairs"]}
    # A smooth 32 x 16 sphere: CENTROID is within a couple of texels of 1024 on average.
    assert pairs[("SPHERE", "CENTROID")]["mean_texels"] < 2.0
    assert pairs[("SPHERE", "CENTROID")]["pixels"] > 100
    # Finer meshes bake closer to the exact mapping, about 4x per doubling; REFLECTION,
    # which bends with the normal, needs the finest mesh.
    for o_map in ("CENTROID", "REFLECTION"):
        errors = [r["mean_texels"] for r in result["levels"] if r["o_map"] == o_map]
        assert errors[0] > 2.5 * errors[1] and errors[1] > 2.5 * errors[2]
    level = {(r["segments"], r["o_map"]): r["mean_texels"] for r in result["levels"]}
    assert level[(32, "REFLECTION")] > level[(32, "CENTROID")]
    # Blender's uv.sphere_project is Umbra's SPHERE with INTERMEDIATE (radial from the
    # bounding box's centre), corner for corner away from the poles.
    sphere = [b for b in result["blender"] if b["blender"] == "sphere_project" and b["o_map"] == "INTERMEDIATE"]
    assert sphere and sphere[0]["median_texels"] < 0.01
    on_disk = json.loads((tmp_path / "texture.json").read_text())
    assert on_disk["texels"] == 1024
    for name in ("texture.md", "error_vs_subdivision.png"):
        assert (tmp_path / name).stat().st_size > 0


@pytest.mark.parametrize("o_map", ["NORMAL", "INTERMEDIATE"])
def test_non_uniformly_scaled_object_keeps_finite_uvs(bpy_module, scene, o_map):
    bpy = bpy_module
    import numpy as np
    bpy.ops.mesh.primitive_uv_sphere_add(segments=16, ring_count=8)
    obj = bpy.context.active_object
    obj.scale = (3.0, 0.5, 1.0)
    bpy.context.view_layer.update()
    assert bpy.ops.umbra.bake_uv(s_map='SPHERE', o_map=o_map) == {'FINISHED'}
    layer = obj.data.uv_layers[f"Umbra SPHERE {o_map}"]
    uv = np.empty(len(layer.data) * 2)
    layer.data.foreach_get("uv", uv)
    assert np.all(np.isfinite(uv)) and uv.reshape(-1, 2)[:, 1].min() >= 0.0


def test_box_bake_matches_cycles_box_projection_on_a_scan_like_mesh(bpy_module, scene):
    # Issue 13: the BOX bake with INTERMEDIATE picked the face by the normal but snapped
    # the position's own dominant axis, so about a third of a lumpy mesh read a snapped
    # 0 or 1 (36% of pixels more than 32 texels off Cycles' Box projection; 13% with
    # each corner's own face, whose polygons then smear two projections together).
    # What is left is the part of a polygon where Cycles' per-pixel face is not the one
    # at the polygon's centre: a UV layer cannot hold a jump inside a polygon.
    bpy = bpy_module
    import numpy as np

    from pipeline import scene_build as sb
    from pipeline.texture import cycles_projection_agreement
    v, f = sb.uv_sphere_arrays(48, 24, 1.0, (0, 0, 0))
    v = np.asarray(v)
    r = 1 + 0.15 * np.sin(3 * v[:, 0] + 1) * np.cos(2 * v[:, 1]) + 0.1 * np.sin(5 * v[:, 2])
    obj = sb.mesh_object(scene, "Lumpy", v * r[:, None] * [1.3, 1.0, 0.8], f)
    obj.rotation_euler, obj.location = (0.3, 0.2, 0.5), (0.2, 0.1, 0.3)
    sb.camera(scene, (3, -4, 2.5), (0, 0, 0), size=(64, 64))
    bpy.context.view_layer.update()
    rows = {r["s_map"]: r for r in cycles_projection_agreement(bpy, scene, obj, (64, 64))}
    assert all(r["pixels"] > 300 for r in rows.values())
    assert rows["PLANE"]["p99_texels"] < 1.0
    for s_map in ("CYLINDER", "SPHERE"):
        assert rows[s_map]["median_texels"] < 1.0 and rows[s_map]["over_32_fraction"] < 0.03
    assert rows["BOX"]["median_texels"] < 1.0 and rows["BOX"]["over_32_fraction"] < 0.06, rows["BOX"]
