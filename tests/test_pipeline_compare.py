"""The comparison harness against Cycles, on small images so the suite stays quick."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from pipeline import scene_build as sb
from pipeline.images import read_png_rgb
from tests.helpers import ball_over_ground, saved_blend

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FIELDS = {"method", "params", "status", "reason", "seconds_build", "seconds_mask", "iou",
          "wrong_fraction", "max_edge_distance_px", "mask"}


@pytest.mark.parametrize("name", ["sphere_on_plane", "two_polygons", "occluders", "textured"])
def test_methods_match_cycles_on_the_builtin_scenes(bpy_module, tmp_path, name):
    from pipeline.compare import compare
    # textured's shadows are small details on Suzanne: a few more pixels keep its IoU stable.
    size = (256, 256) if name == "textured" else (64, 64)
    results = compare(name, str(tmp_path), ["ground_plane", "shadow_volume", "shadow_map", "scanline"],
                      resolution=size, log=lambda *_: None)
    rows = {r["method"]: r for r in results["methods"]}
    for row in rows.values():
        assert row["status"] == "ok", row["reason"]
        assert set(row) == FIELDS
    # The ground-plane method shadows only the ground; occluders and textured have
    # shadows on a wall and on the casters, which it does not claim.
    if name in ("sphere_on_plane", "two_polygons"):
        assert rows["ground_plane"]["iou"] >= 0.98
    assert rows["shadow_volume"]["iou"] >= 0.99
    assert rows["shadow_map"]["iou"] >= 0.98  # with the add-on's default parameters
    assert rows["scanline"]["iou"] >= 0.99
    assert 0 < rows["scanline"]["params"]["pairs"] < rows["scanline"]["params"]["polygons"] ** 2
    assert rows["shadow_volume"]["params"]["count"] in ("zpass", "zfail", "zfail+zpass")
    assert results["reference"]["engine"] == "CYCLES" and results["reference"]["seconds"] > 0
    on_disk = json.loads((tmp_path / "results.json").read_text())
    assert on_disk["scene"] == name and on_disk["resolution"] == list(size)
    for f in ("reference.png", "ground_plane.png", "diff_ground_plane.png", "shadow_volume.png",
              "diff_shadow_volume.png", "chart.png", "report.html"):
        assert (tmp_path / f).stat().st_size > 0
    ref = read_png_rgb(str(tmp_path / "reference.png"))
    assert ref.shape == (size[1], size[0], 3)
    # Some shadow, some lit, some outside the domain: the reference is not trivial.
    colours = {tuple(c) for c in ref.reshape(-1, 3)}
    assert {(0, 0, 0), (255, 255, 255)} <= colours


def test_eevee_shadow_maps_stand_beside_ours(bpy_module, tmp_path):
    """EEVEE is slow to start (it compiles shaders), so one small image."""
    from pipeline.compare import compare
    rows = compare("sphere_on_plane", str(tmp_path), ["eevee"], resolution=(32, 32), log=lambda *_: None)["methods"]
    assert rows[0]["status"] == "ok" and rows[0]["iou"] >= 0.9
    assert rows[0]["params"]["warmup_seconds"] > 0


def test_cycles_reference_shadow_is_where_the_geometry_says(bpy_module, scene):
    """The reference itself: a ball's shadow under a sun is the analytic ellipse."""
    from addon.camera_view import camera_raster
    from addon.scene_read import camera_matrix
    from pipeline.reference import render_visibility
    ground = sb.plane(scene, "Ground", 8.0)
    ball = sb.uv_sphere(scene, "Ball", 64, 32, 1.0, (0, 0, 2))
    elevation = np.radians(60.0)
    sun = sb.sun(scene, "Sun", 60.0, 0.0)
    sb.camera(scene, (0, -0.01, 14), (0, 0, 0), lens=50, size=(64, 64))
    ref = render_visibility(scene, sun, (64, 64))
    depsgraph = bpy_module.context.evaluated_depsgraph_get()
    raster, owner = camera_raster(scene, depsgraph, [ground, ball])
    rows, cols = np.nonzero(owner == 0)
    inv = np.linalg.inv(camera_matrix(scene, depsgraph, (64, 64)))
    ndc = np.column_stack([(cols + 0.5) / 32 - 1, 1 - (rows + 0.5) / 32, raster.depth[rows, cols], np.ones(len(rows))])
    world = ndc @ inv.T
    world = world[:, :3] / world[:, 3:]
    np.testing.assert_allclose(world[:, 2], 0.0, atol=1e-6)
    cx, a = -2.0 / np.tan(elevation), 1.0 / np.sin(elevation)
    e = np.sqrt(((world[:, 0] - cx) / a) ** 2 + world[:, 1] ** 2)
    clear = np.abs(e - 1.0) > 0.05  # away from the rim, where faceting decides
    shadow = ref.shadow[rows, cols]
    assert shadow.sum() > 50
    assert np.all(shadow[clear] == (e[clear] < 1.0))


def test_method_that_does_not_apply_is_unsupported_and_the_run_goes_on(bpy_module, scene, tmp_path):
    from pipeline.compare import compare
    sb.uv_sphere(scene, "Ball", 16, 8, 1.0, (0, 0, 0))
    sb.uv_sphere(scene, "Ball 2", 16, 8, 1.0, (0, 3, 0))
    sb.sun(scene, "Sun", 45, 0)
    sb.camera(scene, (0, -8, 2), (0, 0, 0), size=(32, 32))
    path = saved_blend(bpy_module, tmp_path, "no_ground")
    results = compare(path, str(tmp_path / "out"), ["ground_plane"], log=lambda *_: None)
    row = results["methods"][0]
    assert row["status"] == "unsupported" and "ground" in row["reason"].lower()
    assert row["iou"] is None and row["mask"] is None
    assert (tmp_path / "out" / "report.html").exists()


def test_failed_method_reports_why(bpy_module, scene, tmp_path):
    from pipeline.compare import compare
    sb.plane(scene, "Ground", 10.0)
    sb.uv_sphere(scene, "Ball", 16, 8, 1.0, (0, 0, 2))
    sb.sun(scene, "Sun", 1.0, 0)
    sb.camera(scene, (0, -8, 4), (0, 0, 0), size=(32, 32))
    path = saved_blend(bpy_module, tmp_path, "low_sun")
    row = compare(path, str(tmp_path / "out"), ["ground_plane"], log=lambda *_: None)["methods"][0]
    assert row["status"] == "failed" and "limit" in row["reason"]


def test_command_line_as_blender_would_run_it(tmp_path):
    """``blender --background --python pipeline/run.py -- compare ...`` runs the same main()."""
    out = tmp_path / "cli"
    proc = subprocess.run([sys.executable, os.path.join(ROOT, "pipeline", "run.py"), "--", "compare",
                           "two_polygons", "--out", str(out), "--methods", "ground_plane",
                           "--resolution", "40", "30"], cwd=str(tmp_path), capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert "report.html" in proc.stdout
    results = json.loads((out / "results.json").read_text())
    assert results["resolution"] == [40, 30] and results["methods"][0]["status"] == "ok"
    bad = subprocess.run([sys.executable, "-m", "pipeline", "compare", "no_such_scene", "--out", str(out)],
                         cwd=ROOT, capture_output=True, text=True)
    assert bad.returncode == 2 and "Unknown scene" in bad.stderr


@pytest.mark.parametrize("name", ["sphere_on_plane", "occluders"])
def test_polygon_database_is_built_once_and_matches_cycles_from_three_cameras(bpy_module, tmp_path, name):
    import bpy
    from pipeline.compare import compare
    results = compare(name, str(tmp_path), ["polygon_db"], resolution=(64, 64), log=lambda *_: None, cameras=3)
    first = results["methods"][0]
    assert first["status"] == "ok" and first["iou"] >= 0.99 and first["seconds_build"] > 0
    assert len(results["views"]) == 2
    cameras = {v["camera"] for v in results["views"]}
    assert results["camera"] not in cameras and len(cameras) == 2
    for view in results["views"]:
        row = view["methods"][0]
        assert row["status"] == "ok" and row["iou"] >= 0.99
        assert row["seconds_build"] == 0.0 and row["seconds_mask"] > 0  # the one build serves every view
        assert view["reference_seconds"] > 0
        assert (tmp_path / f"view_{results['views'].index(view) + 1}" / "diff_polygon_db.png").exists()
    # The orbit cameras are gone again, and the receivers are back on show.
    assert not [o for o in bpy.data.objects if o.name.startswith("Umbra Orbit")]
    assert all(not o.hide_render for o in bpy.context.scene.objects if o.type == 'MESH')


def test_orbit_cameras_of_a_scene_built_in_this_script_look_at_it(bpy_module):
    import numpy as np

    from pipeline.views import camera_views, remove_orbits
    scene = sb.empty_scene()
    sb.plane(scene, "Ground", 8.0)
    sb.camera(scene, (0, -9, 4), (0, 0, 0), size=(32, 32))
    try:
        views = camera_views(scene, 3)
        positions = np.array([v.matrix_world.translation[:] for v in views])
        # Turned by 120 degrees round the centre: same height and distance, not the origin.
        assert np.allclose(positions[:, 2], 4.0, atol=1e-5)
        assert np.allclose(np.linalg.norm(positions[:, :2], axis=1), 9.0, atol=1e-4)
        assert np.linalg.norm(positions[1] - positions[0]) > 10
    finally:
        remove_orbits()


def test_engines_with_several_runs_are_measured_again_from_each_camera(bpy_module, tmp_path):
    import bpy

    from pipeline.compare import compare
    ball_over_ground(sb.empty_scene(), (24, 24))
    path = saved_blend(bpy, tmp_path)
    results = compare(path, str(tmp_path / "out"), ["shadow_volume", "cycles"], cameras=2, log=lambda *_: None)
    view = results["views"][0]
    assert [r["method"] for r in view["methods"]] == ["shadow_volume"] + ["cycles"] * 4
    assert all(r["status"] == "ok" for r in view["methods"])
    assert [r["params"].get("samples") for r in view["methods"][1:]] == [1, 4, 16, 64]


def test_the_reference_of_a_dim_lamp_has_no_speckle(bpy_module, scene):
    from pipeline.reference import render_visibility
    sb.plane(scene, "Ground", 40.0)
    lamp = sb.point_light(scene, "Lamp", (0, 0, 5), power=2.0)  # far below Cycles' 0.01 light threshold
    sb.camera(scene, (0, -2, 6), (0, 0, 0), size=(48, 48))
    ref = render_visibility(scene, lamp, (48, 48))
    # The ground fills the view: every pixel is lit, none dropped at random.
    assert ref.domain.all() and not ref.shadow.any()
