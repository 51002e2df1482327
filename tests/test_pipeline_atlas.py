"""The atlas: units in parallel processes, shards and their merge, the summary."""
import json
import os
import subprocess
import sys

from pipeline.atlas import shard_of, work_units
from pipeline.atlas_report import pareto_front, summary_rows

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_shards_split_the_units_without_overlap():
    units = work_units(["a", "b", "c"])
    assert units == ["a", "b", "c", "growth"]
    parts = [shard_of(units, (i, 3)) for i in (1, 2, 3)]
    assert sorted(sum(parts, [])) == sorted(units)
    assert parts[0] == ["a", "growth"]


def test_pareto_front_and_summary():
    pts = [(1.0, 0.1, "a"), (2.0, 0.05, "b"), (3.0, 0.2, "c"), (0.5, 0.3, "d")]
    assert [p[2] for p in pareto_front(pts)] == ["d", "a", "b"]

    def row(method, seconds, iou, **params):
        return {"method": method, "status": "ok", "seconds_build": 0.0, "seconds_mask": seconds, "iou": iou,
                "params": params, "mask": f"{method}.png", "reason": ""}
    results = [{"scene": "s", "methods": [row("shadow_volume", 0.01, 0.999), row("shadow_map", 0.005, 0.95),
                                          row("cycles", 0.02, 1.0, samples=1), row("workbench", 0.03, 0.96)]}]
    summary = summary_rows(results)[0]
    assert summary["best"]["method"] == "shadow_volume"
    assert summary["faster_than_cycles_1spp_within_bar"]
    assert summary["workbench"]["beaten_by_front"] and summary["eevee"] is None


def test_two_shards_merge_into_one_atlas(tmp_path):
    for i in (1, 2):
        out = tmp_path / f"shard{i}"
        done = subprocess.run([sys.executable, "-m", "pipeline", "atlas", "--out", str(out), "--quick",
                               "--scenes", "two_polygons", "--resolution", "32", "32", "--bake-sizes", "32",
                               "--shard", f"{i}/2"], cwd=ROOT, capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
        assert "s left" in done.stdout or "estimating" in done.stdout
    merged = tmp_path / "atlas"
    done = subprocess.run([sys.executable, "-m", "pipeline", "atlas", "merge", str(tmp_path / "shard1"),
                           str(tmp_path / "shard2"), "--out", str(merged)], cwd=ROOT, capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    doc = json.loads((merged / "atlas.json").read_text())
    assert [r["scene"] for r in doc["scenes"]] == ["two_polygons"]
    methods = {r["method"] for r in doc["scenes"][0]["methods"]}
    assert {"ground_plane", "shadow_volume", "shadow_map", "auto", "cycles", "workbench"} <= methods
    assert doc["growth"]["triangles"] and doc["growth"]["slopes"]["triangles"]["shadow_volume"] is not None
    assert doc["summary"][0]["scene"] == "two_polygons"
    for name in ("atlas.html", "pareto_two_polygons.png", "growth_triangles.png", "growth_resolution.png",
                 "two_polygons/reference.png", "two_polygons/shadow_map_256.png"):
        assert (merged / name).exists(), name


def test_quick_methods_run_until_they_are_warm_and_keep_the_fastest(monkeypatch):
    from pipeline import compare
    from pipeline.methods import MethodRun
    seconds = iter([0.03, 0.02, 0.01, 0.015, 0.012, 0.011, 0.02, 0.03, 0.04, 0.05])
    calls = []

    def quick(context, size):
        calls.append(1)
        return MethodRun("quick", seconds_mask=next(seconds))

    def slow(context, size):
        calls.append(2)
        import time
        time.sleep(0.3)
        return MethodRun("slow", seconds_mask=0.3)
    monkeypatch.setitem(compare.METHODS, "quick", quick)
    monkeypatch.setitem(compare.METHODS, "slow", slow)
    [run] = compare.run_method("quick", None, (8, 8), [None], repeats=2)
    # Runs that add up to far less than the budget go on to the cap; the fastest counts.
    assert len(calls) == compare.MAX_REPEATS and run.params["repeats"] == compare.MAX_REPEATS
    assert run.seconds_mask == 0.01
    calls.clear()
    [run] = compare.run_method("slow", None, (8, 8), [None], repeats=2)
    assert len(calls) == 2  # two runs are past the budget already
    calls.clear()
    [run] = compare.run_method("slow", None, (8, 8), [None], repeats=1)
    assert len(calls) == 1 and "repeats" not in run.params


def test_an_engine_with_sample_counts_is_repeated_per_count(monkeypatch):
    from pipeline import compare
    from pipeline.engines import CYCLES_SAMPLES
    from pipeline.methods import MethodRun
    asked = []

    def engine(context, size, samples=CYCLES_SAMPLES):
        asked.append(tuple(samples))
        return [MethodRun("engine", {"samples": n}, seconds_mask=0.001 * n, variant=f"{n}spp") for n in samples]
    monkeypatch.setitem(compare.METHODS, "engine", engine)
    runs = compare.run_method("engine", None, (8, 8), [None], repeats=2)
    assert [r.params["samples"] for r in runs] == list(CYCLES_SAMPLES)
    # Each count on its own, as often as any quick method: the one-sample run is not
    # held back by the 64-sample one.
    assert {a for a in asked} == {(n,) for n in CYCLES_SAMPLES}
    assert all(r.params["repeats"] == compare.MAX_REPEATS for r in runs)
    asked.clear()
    assert len(compare.run_method("engine", None, (8, 8), [None], repeats=1)) == len(CYCLES_SAMPLES)
    assert asked == [tuple(CYCLES_SAMPLES)]
