"""Where methods break, pinned: each breakdown the stability sweeps find, and the
sweeps' own bookkeeping."""
import pytest

from pipeline.stability import SWEEPS, breakdowns

SIZE = (64, 64)


def _measure(sweep, value, methods, size=None):
    import bpy

    from addon import scene_read
    from addon.core.metrics import compare_masks
    from pipeline.compare import run_method
    from pipeline.reference import render_visibility
    size = size or SIZE
    SWEEPS[sweep]["build"](value, size)
    scene = bpy.context.scene
    reference = render_visibility(scene, scene_read.chosen_light(scene), size)
    out = {}
    for method in methods:
        run = run_method(method, bpy.context, size, [scene.camera])[0]
        out[method] = (run, compare_masks(run.shadow, reference.shadow, reference.domain)["iou"]
                       if run.status == "ok" else None)
    return out


def test_a_grazing_sun_keeps_the_shadow_map_and_the_exact_methods(bpy_module):
    got = _measure("light_elevation", 1.0, ("shadow_map", "shadow_volume", "polygon_db", "ground_plane"))
    # The ground's depth changes by tan(89 deg) = 57 texels across a texel: the map's
    # bias follows that footprint uncapped (issue 16 item 8; it scored below 0.9 when the
    # slope factor stopped at tan 10).
    assert got["shadow_map"][1] >= 0.98
    assert got["shadow_volume"][1] >= 0.98 and got["polygon_db"][1] >= 0.98
    # The ground plane refuses, with the reason, instead of drawing a shadow to the horizon.
    run = got["ground_plane"][0]
    assert run.status == "failed" and "horizon" in run.reason


def test_the_camera_deep_in_a_shadow_volume_is_counted_right(bpy_module):
    got = _measure("camera_into_volume", 1.0, ("shadow_volume",))
    run, iou = got["shadow_volume"]
    assert iou >= 0.98 and "zfail" in run.params["count"]


@pytest.mark.parametrize("height", [0.0, -0.5])
def test_a_caster_sunk_into_the_ground_is_cut_at_it(bpy_module, height):
    got = _measure("caster_sinking", height, ("ground_plane", "shadow_volume"))
    assert got["ground_plane"][0].status == "ok"
    assert got["shadow_volume"][1] >= 0.98


def test_holes_in_a_caster_let_light_through_for_the_exact_methods(bpy_module):
    got = _measure("mesh_holes", 0.2, ("shadow_volume", "polygon_db"))
    assert got["shadow_volume"][1] >= 0.98 and got["polygon_db"][1] >= 0.98


def test_a_point_light_almost_touching_the_caster(bpy_module):
    got = _measure("point_light_near", 0.05, ("shadow_volume", "polygon_db", "ground_plane"))
    assert all(iou >= 0.98 for _, iou in got.values())


def test_breakdowns_find_the_first_failure_along_a_sweep():
    rows = [{"sweep": "s", "method": "m", "value": v, "status": st, "reason": r, "iou": i, "wrong_pixels": w}
            for v, st, r, i, w in [(1, "ok", "", 1.0, 0), (2, "ok", "", 0.5, 3), (3, "ok", "", 0.9, 400),
                                   (4, "failed", "why", None, None)]]
    table = breakdowns(rows)
    # Value 2 is below the IoU bar on a handful of pixels only: not a breakdown.
    assert table == [{"sweep": "s", "method": "m", "breaks": {"value": 3, "how": "below", "iou": 0.9,
                                                               "wrong_pixels": 400}}]


def test_stability_writes_its_table_and_charts(bpy_module, tmp_path):
    from pipeline.stability import stability
    result = stability(str(tmp_path), ["point_light_near"], (32, 32), log=lambda *_: None)
    assert {r["method"] for r in result["rows"]} >= {"ground_plane", "shadow_volume", "workbench"}
    assert (tmp_path / "stability.json").exists() and (tmp_path / "point_light_near.png").exists()
    assert "holds" in (tmp_path / "stability.md").read_text() or "at " in (tmp_path / "stability.md").read_text()


def test_holes_break_the_ground_plane_only_off_the_ground(bpy_module):
    import bpy
    import numpy as np

    from addon import scene_read
    from addon.camera_view import camera_raster
    from addon.core.metrics import compare_masks
    from pipeline.compare import run_method
    from pipeline.reference import render_visibility
    size = (96, 96)
    SWEEPS["mesh_holes"]["build"](0.05, size)
    scene = bpy.context.scene
    reference = render_visibility(scene, scene_read.chosen_light(scene), size)
    run = run_method("ground_plane", bpy.context, size, [scene.camera])[0]
    meshes = scene_read.render_meshes(scene)
    _, owner = camera_raster(scene, bpy.context.evaluated_depsgraph_get(), meshes, size)
    on_ground = owner == [o.name for o in meshes].index("Ground")
    # Through the holes the camera sees the ball's shadowed inside, which the method,
    # shadowing the ground alone, does not claim; on the ground it stays right.
    assert compare_masks(run.shadow, reference.shadow, reference.domain)["iou"] < 0.98
    assert compare_masks(run.shadow, reference.shadow, reference.domain & on_ground)["iou"] >= 0.98
    assert np.any(reference.shadow & ~on_ground & ~run.shadow)


def test_shadow_map_acne_without_bias_and_blur_at_low_resolution(bpy_module):
    full = (256, 256)
    assert _measure("map_bias", 0.0, ("shadow_map",), full)["shadow_map"][1] < 0.5  # acne everywhere
    assert _measure("map_bias", 4.0, ("shadow_map",), full)["shadow_map"][1] >= 0.98
    assert _measure("map_resolution", 2048, ("shadow_map",), full)["shadow_map"][1] >= 0.99
    coarse = _measure("map_resolution", 256, ("shadow_map",), full)["shadow_map"][1]
    assert 0.9 < coarse < 0.98  # blocky edges, not a wrong shadow


def test_workbench_misses_the_terminator_and_point_lights(bpy_module):
    got = _measure("light_elevation", 60, ("workbench", "shadow_volume"), (256, 256))
    # Workbench's volumes shadow a smooth sphere's facets near the terminator, which
    # Cycles lifts its shadow rays over.
    assert got["workbench"][1] < 0.98 <= got["shadow_volume"][1]
    run = _measure("point_light_near", 1.0, ("workbench",))["workbench"][0]
    assert run.status == "unsupported" and "one direction" in run.reason


def test_holes_blur_the_shadow_map_where_the_exact_methods_hold(bpy_module):
    got = _measure("mesh_holes", 0.2, ("shadow_map", "shadow_volume"), (256, 256))
    # Light through a fifth of the faces removed: spots of a few texels, which the map's
    # bias and filtering round off, while the count sees them exactly.
    assert 0.9 < got["shadow_map"][1] < 0.98 <= got["shadow_volume"][1]
