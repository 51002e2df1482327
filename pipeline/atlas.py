"""``python -m pipeline atlas``: every method, with its parameter grid, on every built-in
scene, beside Blender's engines as anchors, in parallel processes (one bpy each); and
``atlas merge``, which joins the shards a batch scheduler ran on several machines.

The work is a list of units (one per scene, and one for the cost-growth runs); a shard
``I/N`` takes every N-th unit from the I-th.  Each unit runs in its own process through
``python -m pipeline atlas-unit``, writing its folder; the parent shows progress and,
when it ran every unit, merges.
"""
import json
import os
import queue
import subprocess
import sys
import threading
import time

from . import scenes

#: What the atlas runs on each scene, Umbra's methods first, the anchors last.
OURS = ("ground_plane", "shadow_volume", "shadow_map", "scanline", "polygon_db", "auto", "cycles_bake")
ANCHORS = ("cycles", "workbench", "eevee")
#: Parameter grids: umbra settings per run.
GRID = {"shadow_map": [{"map_resolution": r} for r in (512, 1024, 2048, 4096)]}
#: The bakes' texture sizes in the atlas (4096 costs tens of seconds per mesh; ask with --bake-sizes).
BAKE_SIZES = (256, 1024)
GROWTH = "growth"
#: Each method runs at least this many times per scene, more while it is quick (see
#: pipeline.compare.REPEAT_BUDGET), and its fastest run counts (the bakes and EEVEE too:
#: the same rule for everyone).
REPEATS = 2


def work_units(scene_names=None, growth=True):
    """The atlas's units, in order: the scenes, then the cost-growth unit."""
    return list(scene_names or scenes.BUILTIN) + ([GROWTH] if growth else [])


def shard_of(units, shard):
    """The units of shard ``(i, n)`` (1-based i): every n-th from the i-th."""
    if shard is None:
        return list(units)
    i, n = shard
    if not 1 <= i <= n:
        from addon.core.errors import UmbraError
        raise UmbraError(f"Shard {i}/{n}: the shard number must be between 1 and {n}.")
    return [u for k, u in enumerate(units) if k % n == i - 1]


def expected_rows(unit, quick=False):
    """How many result lines a unit prints (for the progress estimate)."""
    if unit == GROWTH:
        from . import growth
        g = QUICK["growth"] if quick else {}
        n = len(g.get("methods", growth.METHODS_GROWN))
        return n * (len(g.get("triangles", growth.TRIANGLES)) + len(g.get("resolutions", growth.RESOLUTIONS)))
    return len(OURS) - 2 + len(GRID["shadow_map"]) + len(BAKE_SIZES) + 4 + 2


#: ``--quick``: the same atlas in miniature, for tests and a first look (no EEVEE, whose
#: shader compilation alone takes tens of seconds; two map sizes; tiny growth series).
QUICK = {"anchors": ("cycles", "workbench"), "grid": {"shadow_map": [{"map_resolution": r} for r in (256, 1024)]},
         "growth": {"triangles": (1_000, 4_000), "resolutions": (64, 128), "base_size": 64,
                    "base_triangles": 1_000, "methods": ("ground_plane", "shadow_volume", "cycles")}}


def run_unit(unit, out_dir, resolution=None, bake_sizes=BAKE_SIZES, quick=False, log=print):
    """Run one unit in this process: a scene's comparison, or the cost-growth runs."""
    if unit == GROWTH:
        from .growth import growth
        return growth(out_dir, log=log, **(QUICK["growth"] if quick else {}))
    from .compare import compare
    anchors = QUICK["anchors"] if quick else ANCHORS
    return compare(unit, out_dir, list(OURS + anchors), resolution, log=log, bake_sizes=bake_sizes,
                   grid=QUICK["grid"] if quick else GRID, repeats=1 if quick else REPEATS)


def _unit_command(unit, out_dir, resolution, bake_sizes, quick):
    cmd = [sys.executable, "-m", "pipeline", "atlas-unit", unit, "--out", out_dir,
           "--bake-sizes", ",".join(str(b) for b in bake_sizes)]
    if resolution:
        cmd += ["--resolution", str(resolution[0]), str(resolution[1])]
    if quick:
        cmd.append("--quick")
    return cmd


def atlas(out, scene_names=None, jobs=2, shard=None, resolution=None, bake_sizes=BAKE_SIZES, quick=False,
          log=print):
    """Run the atlas's units (or shard ``(i, n)`` of them) in up to ``jobs`` processes
    at once, showing progress; then merge into ``out`` when every unit ran here.

    Returns the merged atlas dictionary, or the list of unit folders for a shard.
    """
    units = shard_of(work_units(scene_names, growth=True), shard)
    os.makedirs(out, exist_ok=True)
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    pending = list(units)
    running, done_rows, failed = {}, {u: 0 for u in units}, []
    lines = queue.Queue()
    total_rows = sum(expected_rows(u, quick) for u in units)
    start = time.perf_counter()

    def pump(unit, proc):
        for line in proc.stdout:
            lines.put((unit, line.rstrip()))
        lines.put((unit, None))

    while pending or running:
        while pending and len(running) < max(1, jobs):
            unit = pending.pop(0)
            cmd = _unit_command(unit, os.path.join(out, unit), resolution, bake_sizes, quick)
            proc = subprocess.Popen(cmd, cwd=root, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
            running[unit] = (proc, [])
            threading.Thread(target=pump, args=(unit, proc), daemon=True).start()
        unit, line = lines.get()
        proc, tail = running[unit]
        if line is None:
            if proc.wait() != 0:
                failed.append(unit)
                log(f"{unit}: the unit stopped with exit status {proc.returncode}:\n" + "\n".join(tail[-20:]))
            del running[unit]
            continue
        tail.append(line)
        if ": IoU " in line or ": unsupported" in line or ": failed" in line or line.startswith("growth:"):
            done_rows[unit] += 1
        if line.startswith("[") or line.startswith("growth"):
            elapsed = time.perf_counter() - start
            share = min(sum(done_rows.values()) / max(total_rows, 1), 0.999)
            left = f"~{elapsed * (1 - share) / share:.0f} s left" if share > 0 else "estimating"
            log(f"[{elapsed:6.0f} s, {left}] {line}")
    log(f"atlas: {len(units) - len(failed)} of {len(units)} units in {time.perf_counter() - start:.0f} s")
    if shard is not None:
        with open(os.path.join(out, f"shard_{shard[0]}_of_{shard[1]}.json"), "w", encoding="utf-8") as f:
            json.dump({"shard": list(shard), "units": units, "failed": failed}, f, indent=2)
        return [os.path.join(out, u) for u in units]
    return merge([out], out, log=log)


def merge(folders, out, log=print):
    """Join the unit folders found under ``folders`` (atlas outputs or shard outputs)
    into ``out``: atlas.json, atlas.html and the charts.  Returns the atlas dictionary."""
    import shutil

    from .atlas_report import summary_rows, write_atlas_html, write_charts
    results, growth_rows = [], None
    os.makedirs(out, exist_ok=True)
    for folder in folders:
        for name in sorted(os.listdir(folder)):
            unit_dir = os.path.join(folder, name)
            path = os.path.join(unit_dir, "results.json")
            if os.path.isfile(path):
                with open(path, encoding="utf-8") as f:
                    results.append(json.load(f))
                target = os.path.join(out, name)
                if os.path.abspath(target) != os.path.abspath(unit_dir):
                    shutil.copytree(unit_dir, target, dirs_exist_ok=True)
            grow = os.path.join(unit_dir, "growth.json")
            if os.path.isfile(grow):
                with open(grow, encoding="utf-8") as f:
                    growth_rows = json.load(f)
    results.sort(key=lambda r: r["scene"])
    atlas_doc = {"scenes": results, "summary": summary_rows(results), "growth": growth_rows}
    with open(os.path.join(out, "atlas.json"), "w", encoding="utf-8") as f:
        json.dump(atlas_doc, f, indent=2)
    write_charts(out, atlas_doc)
    write_atlas_html(os.path.join(out, "atlas.html"), atlas_doc)
    log(f"atlas: {os.path.abspath(os.path.join(out, 'atlas.html'))}")
    return atlas_doc
