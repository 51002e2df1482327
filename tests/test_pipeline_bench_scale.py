"""The scale benchmark's scenes, table and charts (its timings are the benchmark's, not a test's)."""
import os

import numpy as np
import pytest

from pipeline.bench_scale import GRID, QUICK, bench_scale, build_scene, format_table, scale_charts


def test_many_objects_scene_has_its_own_mesh_per_object(bpy_module):
    scene, lamp = build_scene("objects", 16 * 50, 50, 64, "SUN")
    parts = [o for o in scene.objects if o.name.startswith("Part")]
    assert len(parts) == 50 and lamp.data.type == 'SUN'
    assert len({o.data.name for o in parts}) == 50
    assert all(len(o.data.polygons) == 16 for o in parts)
    # Spread over the ground, not stacked in one place.
    assert len({tuple(round(c, 3) for c in o.location[:2]) for o in parts}) == 50


def test_the_table_says_which_rows_were_skipped_and_why(tmp_path):
    rows = [{"row": "sphere 1M", "method": "ground_plane", "triangles": 998000, "objects": 1, "resolution": 512,
             "light": "SUN", "cycles_seconds": 0.4, "status": "ok", "seconds": 0.1, "ratio": 0.25, "iou": 0.996,
             "added_peak_mb": 120.0},
            {"row": "sphere 3M", "method": "scanline", "cycles_seconds": 1.0, "status": "skipped",
             "reason": "over 60 s budget"}]
    table = format_table(rows)
    assert "skipped: over 60 s budget" in table and "0.25" in table and "0.9960" in table
    scale_charts(rows, str(tmp_path))
    assert os.path.getsize(tmp_path / "scale.png") > 1000


def test_the_grid_is_the_issues_and_unknown_rows_are_refused():
    labels = [g[0] for g in GRID]
    assert set(QUICK) <= set(labels) and len(labels) == 11
    assert {g[2] for g in GRID if g[1] == "sphere"} == {100_000, 1_000_000, 3_000_000}
    assert {g[3] for g in GRID if g[1] == "objects"} == {2_000, 5_000, 10_000, 20_000}
    with pytest.raises(ValueError, match="unknown rows"):
        bench_scale(rows=["sphere 7M"])


def test_reruns_are_printed_against_the_first_run():
    from pipeline.bench_scale import format_reruns
    line = format_reruns({"runs": [1.0, 1.05, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.2]})
    assert line == "runs: 1st 1.000 s, 2nd 1.050 s (x1.05), 10th 1.200 s (x1.20)"


def test_the_loglog_slope_is_fitted_over_the_sun_sphere_rows_only():
    from pipeline.bench_scale import format_slopes, loglog_slopes

    def row(label, tris, seconds, cycles, **kw):
        r = {"row": label, "method": "m", "triangles": tris, "objects": 1, "resolution": 512, "light": "SUN",
             "status": "ok", "seconds": seconds, "cycles_seconds": cycles}
        r.update(kw)
        return r
    rows = [row("a", 10**5, 0.1, 0.1), row("b", 10**6, 1.0, 0.4), row("c", 3 * 10**6, 9.0, 1.2),
            # Not on the line: a point light, 2048 px, many objects, a skipped row.
            row("p", 10**6, 50.0, 1.0, light="POINT"), row("q", 10**6, 50.0, 1.0, resolution=2048),
            row("r", 10**6, 50.0, 1.0, objects=10), row("s", 10**7, 50.0, 1.0, status="skipped")]
    got = loglog_slopes(rows)["m"]
    x, y = np.log([1e5, 1e6, 3e6]), np.log([0.1, 1.0, 9.0])
    assert got["slope"] == pytest.approx(np.polyfit(x, y, 1)[0], abs=1e-3)
    assert got["slope"] > 1.05  # super-linear here: 10x for 10x, then 9x for 3x
    assert got["from"] == 10**5 and got["to"] == 3 * 10**6
    assert loglog_slopes(rows[:1]) == {}  # one size has no slope
    assert "m " in format_slopes({"m": got}) and f"{got['slope']:.2f}" in format_slopes({"m": got})
