"""``python -m pipeline bench --scale``: the methods at production scale against one Cycles render.

The grid (issue 17): a UV sphere over a plane at 100k, 1M and 3M triangles (512 x 512, a
sun; a point light at 1M and 3M; 2048 x 2048 at 1M and 3M), and scenes of many small
objects (2,000 objects of 16k triangles in all up to 20,000 of 3M).  Each row (a scene and
a method) runs in a subprocess of its own so that its peak memory is its own: the scene is
built, the Cycles reference rendered (its two renders, for the IoU), then the method and
one Cycles 1-spp render alternate ``repeats`` times and the fastest of each is kept, so
load on the machine hits both alike.  A row that runs past the time or memory budget is
killed and printed as ``skipped: over N s budget`` (never cut short and called done).
"""
import json
import math
import os
import selectors
import subprocess
import sys
import time

import numpy as np

#: Rows as ``(label, kind, triangles, objects, resolution, light)``.
GRID = [
    ("sphere 100k", "sphere", 100_000, 1, 512, "SUN"),
    ("sphere 1M", "sphere", 1_000_000, 1, 512, "SUN"),
    ("sphere 3M", "sphere", 3_000_000, 1, 512, "SUN"),
    ("sphere 1M point", "sphere", 1_000_000, 1, 512, "POINT"),
    ("sphere 3M point", "sphere", 3_000_000, 1, 512, "POINT"),
    ("sphere 1M 2048", "sphere", 1_000_000, 1, 2048, "SUN"),
    ("sphere 3M 2048", "sphere", 3_000_000, 1, 2048, "SUN"),
    ("2,000 objects", "objects", 16_000, 2_000, 512, "SUN"),
    ("5,000 objects", "objects", 100_000, 5_000, 512, "SUN"),
    ("10,000 objects", "objects", 1_000_000, 10_000, 512, "SUN"),
    ("20,000 objects", "objects", 3_000_000, 20_000, 512, "SUN"),
]
#: The rows of ``--quick``: one of each shape, at the smaller sizes.
QUICK = ("sphere 100k", "sphere 1M", "sphere 1M point", "sphere 1M 2048", "2,000 objects")
METHODS = ("ground_plane", "shadow_volume", "shadow_map", "scanline", "polygon_db")


def build_scene(kind, triangles, objects, resolution, light):
    """The row's scene in the current bpy process; returns ``(scene, light object)``."""
    from . import scene_build as sb
    size = (resolution, resolution)
    scene = sb.empty_scene()
    sb.plane(scene, "Ground", 12.0)
    if kind == "sphere":
        rings = max(3, int(round(math.sqrt(triangles / 4.0))))
        sb.uv_sphere(scene, "Caster", 2 * rings, rings, 1.0, (0, 0, 1.5))
    else:
        _many_objects(scene, triangles, objects)
    lamp = sb.sun(scene, "Sun", 50.0, -10.0) if light == "SUN" else sb.point_light(scene, "Lamp", (1.5, -1.0, 6.0))
    sb.camera(scene, (3.6, -4.4, 3.0), (-0.4, 0.3, 0.9), lens=30.0, size=size)
    scene.umbra.map_resolution = 2048
    return scene, lamp


def _many_objects(scene, triangles, objects):
    """``objects`` small UV spheres of ``triangles / objects`` triangles each (at least 8),
    on a square grid over the middle of the ground at heights that vary, each its own mesh."""
    import bpy
    import numpy as np

    from . import scene_build as sb
    per = max(8, triangles // objects)
    # A UV sphere has 2 segments (rings - 1) triangles.
    rings = max(2, int(round(math.sqrt(per / 4.0))))
    segments = max(3, int(round(per / (2.0 * (rings - 1)))))
    side = int(math.ceil(math.sqrt(objects)))
    spacing = 6.0 / side
    v, f = sb.uv_sphere_arrays(segments, rings, 0.35 * spacing)
    template = sb.mesh_object(scene, "Part", v, f)
    rng = np.random.default_rng(17)
    heights = rng.uniform(0.2, 1.5, objects)
    for k in range(objects):
        obj = template if k == 0 else bpy.data.objects.new(f"Part.{k:05d}", template.data.copy())
        if k:
            scene.collection.objects.link(obj)
        obj.location = ((k % side + 0.5) * spacing - 3.0, (k // side + 0.5) * spacing - 3.0, heights[k])


def _memory_kb(field):
    with open("/proc/self/status", encoding="ascii") as f:
        for line in f:
            if line.startswith(field + ":"):
                return int(line.split()[1])
    return 0


def _reset_peak():
    """Start the peak-memory count afresh (Linux's clear_refs); False where it cannot."""
    try:
        with open("/proc/self/clear_refs", "w", encoding="ascii") as f:
            f.write("5")
        return True
    except OSError:
        return False


def run_row(label, method, repeats, reruns=0):
    """The child's work: build, reference, then the method and one Cycles render in turn.
    With ``reruns`` above ``repeats``, the method then runs on alone (no Cycles between)
    to ``reruns`` runs in all, and the row gets every run's seconds (``runs``) and the
    second's and the last's over the first's (``rerun_growth``): re-runs must not grow.

    Prints JSON lines: ``{"event": "cycles", ...}`` after the reference and
    ``{"event": "start"}`` and ``{"event": "stop"}`` round each method run (the parent's
    budget clock counts the method's time only), then the result ``{"event": "row", ...}``.
    """
    import bpy

    from addon.core.metrics import compare_masks

    from .blender_env import ensure_addon
    from .methods import METHODS as RUNNERS
    from .reference import render_visibility
    ensure_addon()
    _, kind, triangles, objects, resolution, light = next(g for g in GRID if g[0] == label)
    start = time.perf_counter()
    scene, lamp = build_scene(kind, triangles, objects, resolution, light)
    size = (resolution, resolution)
    # A polygon of k corners is k - 2 triangles.
    n_tris = sum(len(o.data.loops) - 2 * len(o.data.polygons) for o in scene.objects
                 if o.type == 'MESH' and o.name != "Ground")
    build = time.perf_counter() - start
    timings = []
    reference = render_visibility(scene, lamp, size, timings=timings)
    settle()
    cycles = [timings[0]]
    _emit(event="cycles", seconds=timings[0], scene_build=build)
    rss = _memory_kb("VmRSS")
    exact_peak = _reset_peak()
    best, run, runs = None, None, []
    for k in range(max(repeats, reruns)):
        _emit(event="start")
        run = RUNNERS[method](bpy.context, size)
        _emit(event="stop")
        if run.status != "ok":
            break
        seconds = run.seconds_build + run.seconds_mask
        runs.append(seconds)
        if k >= repeats:
            continue
        if best is None or seconds < best[0]:
            best = (seconds, run.seconds_build, run.seconds_mask)
        again = []
        render_visibility(scene, lamp, size, timings=again)
        settle()
        cycles.append(again[0])
    peak = (_memory_kb("VmHWM") if exact_peak else _maxrss_kb()) - rss
    row = {"row": label, "method": method, "triangles": n_tris, "objects": objects, "resolution": resolution,
           "light": light, "cycles_seconds": round(min(cycles), 4), "status": run.status,
           "added_peak_mb": round(max(peak, 0) / 1024.0, 1)}
    if run.status == "ok":
        row.update(seconds=round(best[0], 4), seconds_build=round(best[1], 4), seconds_mask=round(best[2], 4),
                   ratio=round(best[0] / min(cycles), 3),
                   iou=round(compare_masks(run.shadow, reference.shadow, reference.domain)["iou"], 5))
        if reruns > repeats:
            row["runs"] = [round(s, 4) for s in runs]
            row["rerun_growth"] = {str(n): round(runs[n - 1] / runs[0], 3) for n in (2, len(runs)) if n <= len(runs)}
    else:
        row["reason"] = run.reason
    _emit(event="row", **row)


def settle():
    """Bring the viewport's depsgraph up to date, untimed, after a reference render: the
    render swaps the world, a material override and render settings and puts them back,
    which leaves every object to be evaluated again at the next update (1.2-1.8 s at
    5,000 objects, on two cores), a cost of the harness that the next method would be
    charged for (``bpy.ops`` updates the view layer before it runs an operator).  Cycles'
    own renders build their depsgraph afresh, inside their timed seconds."""
    import bpy
    bpy.context.view_layer.update()


def _maxrss_kb():
    import resource
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss


def _emit(**fields):
    print("UMBRA_SCALE " + json.dumps(fields), flush=True)


def _child(label, method, repeats, budget_s, memory_mb, log, reruns=0):
    """Run one row in a subprocess under the budgets; returns its row dict."""
    cmd = [sys.executable, "-m", "pipeline.bench_scale", "--row", label, method, str(repeats), str(reruns)]
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    proc = subprocess.Popen(cmd, cwd=root, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ)
    base = {"row": label, "method": method}
    spent, started, result, why = 0.0, None, None, None
    while result is None and why is None:
        if sel.select(timeout=1.0):
            line = proc.stdout.readline()
            if not line:
                break
            if not line.startswith("UMBRA_SCALE "):
                continue
            msg = json.loads(line[len("UMBRA_SCALE "):])
            event = msg.pop("event")
            if event == "cycles":
                base["cycles_seconds"] = round(msg["seconds"], 4)
                log(f"  {label}: scene built in {msg['scene_build']:.1f} s, Cycles 1 spp {msg['seconds']:.2f} s")
            elif event == "start":
                started = time.perf_counter()
            elif event == "stop":
                spent, started = spent + time.perf_counter() - started, None
            else:
                result = msg
        if spent + (time.perf_counter() - started if started else 0.0) > budget_s:
            why = f"skipped: over {budget_s:g} s budget"
        elif _rss_mb(proc.pid) > memory_mb:
            why = f"skipped: over {memory_mb / 1024:g} GB memory budget"
    if why:
        proc.kill()
    proc.wait()
    if why:
        return {**base, "status": "skipped", "reason": why.removeprefix("skipped: ")}
    return result or {**base, "status": "failed", "reason": f"exit {proc.returncode}"}


def _rss_mb(pid):
    try:
        with open(f"/proc/{pid}/status", encoding="ascii") as f:
            return next((int(l.split()[1]) for l in f if l.startswith("VmRSS:")), 0) / 1024.0
    except OSError:
        return 0.0


def bench_scale(quick=False, rows=None, methods=METHODS, repeats=2, budget_s=120.0, memory_mb=6144,
                out="out/bench_scale", log=print, reruns=0):
    """Run the grid (``quick``: :data:`QUICK`; ``rows``: labels, which win), print the table, write
    ``scale.json`` and the log-log charts into ``out``; returns the rows.  ``reruns``: see
    :func:`run_row` (each row's re-runs are printed after it)."""
    known = [g[0] for g in GRID]
    labels = rows or [g for g in known if not quick or g in QUICK]
    unknown = [r for r in labels if r not in known]
    if unknown:
        raise ValueError(f"unknown rows {unknown}; the grid has {known}")
    results = []
    for i, label in enumerate(labels):
        for method in methods:
            log(f"[{i + 1}/{len(labels)}] {label}: {method} ...")
            start = time.perf_counter()
            results.append(_child(label, method, repeats, budget_s, memory_mb, log, reruns))
            log(f"  {time.perf_counter() - start:.0f} s wall: " + format_table(results[-1:]).splitlines()[-1])
            if results[-1].get("runs"):
                log("  " + format_reruns(results[-1]))
    os.makedirs(out, exist_ok=True)
    with open(os.path.join(out, "scale.json"), "w", encoding="utf-8") as f:
        json.dump(results, f, indent=2)
    log(format_table(results))
    slopes = loglog_slopes(results)
    if slopes:
        with open(os.path.join(out, "slopes.json"), "w", encoding="utf-8") as f:
            json.dump(slopes, f, indent=2)
        log(format_slopes(slopes))
    scale_charts(results, out)
    return results


def _on_the_triangle_axis(row):
    """The rows of the seconds-against-triangles line: one sun-lit sphere at 512."""
    return row.get("status") == "ok" and row["objects"] == 1 and row["resolution"] == 512 and row["light"] == "SUN"


def loglog_slopes(rows):
    """``{method: {"slope", "from", "to", "cycles_slope"}}``: the least-squares slope of
    log seconds against log triangles over each method's sphere rows (sun, 512), and of
    the Cycles renders timed beside them; a method needs two sizes.  A slope of 1 is
    linear in triangles (issue 17 asks at most 1.05 from 100k to 3M)."""
    out = {}
    for method in sorted({r["method"] for r in rows}):
        chosen = sorted((r for r in rows if r["method"] == method and _on_the_triangle_axis(r)),
                        key=lambda r: r["triangles"])
        if len({r["triangles"] for r in chosen}) < 2:
            continue
        x = np.log([r["triangles"] for r in chosen])
        fit = {key: float(np.polyfit(x, np.log([r[key] for r in chosen]), 1)[0])
               for key in ("seconds", "cycles_seconds")}
        out[method] = {"slope": round(fit["seconds"], 3), "cycles_slope": round(fit["cycles_seconds"], 3),
                       "from": chosen[0]["triangles"], "to": chosen[-1]["triangles"]}
    return out


def format_slopes(slopes):
    lines = ["log-log slope of seconds against triangles (sphere, sun, 512):"]
    for method, s in slopes.items():
        lines.append(f"  {method:<15}{s['slope']:>6.2f}   Cycles beside it {s['cycles_slope']:.2f}"
                     f"   ({s['from']:,} to {s['to']:,} triangles)")
    return "\n".join(lines)


def format_table(rows):
    head = f"{'scene':<17}{'method':<15}{'triangles':>10}{'objects':>8}{'ours s':>9}{'Cycles s':>10}" \
           f"{'ours/Cycles':>12}{'IoU':>8}{'added MB':>10}"
    lines = [head, "-" * len(head)]
    for r in rows:
        cyc = f"{r['cycles_seconds']:>10.3f}" if "cycles_seconds" in r else f"{'-':>10}"
        if r.get("status") != "ok":
            lines.append(f"{r['row']:<17}{r['method']:<15}{r.get('triangles', ''):>10}{r.get('objects', ''):>8}"
                         f"{'':>9}{cyc}  {r.get('status')}: {r.get('reason', '')}")
            continue
        lines.append(f"{r['row']:<17}{r['method']:<15}{r['triangles']:>10}{r['objects']:>8}{r['seconds']:>9.3f}"
                     f"{cyc}{r['ratio']:>12.2f}{r['iou']:>8.4f}{r['added_peak_mb']:>10.0f}")
    return "\n".join(lines)


def format_reruns(row):
    """``runs: 1st 1.20 s, 2nd 1.22 s (x1.02), 10th 1.25 s (x1.04)`` for a row with ``runs``."""
    runs = row["runs"]
    parts = [f"1st {runs[0]:.3f} s"]
    for n in sorted({2, len(runs)}):
        if 1 < n <= len(runs):
            parts.append(f"{n}{'nd' if n == 2 else 'th'} {runs[n - 1]:.3f} s (x{runs[n - 1] / runs[0]:.2f})")
    return "runs: " + ", ".join(parts)


def scale_charts(rows, out):
    """Log-log seconds against triangles (the sun sphere rows at 512) and against objects,
    one line per method, Cycles' 1-spp render beside them."""
    from .charts import figure
    groups = [("triangles", _on_the_triangle_axis),
              ("objects", lambda r: r["objects"] > 1)]
    with figure(os.path.join(out, "scale.png"), figsize=(11, 4), ncols=2) as (fig, axes):
        for ax, (axis, keep) in zip(axes, groups):
            chosen = [r for r in rows if r.get("status") == "ok" and keep(r)]
            series = {}
            for r in chosen:
                series.setdefault(r["method"], []).append((r[axis], r["seconds"]))
                series.setdefault("Cycles 1 spp", []).append((r[axis], r["cycles_seconds"]))
            for name, points in sorted(series.items()):
                points = sorted(set(points))
                xs, ys = zip(*points) if points else ((), ())
                style = dict(color="black", linestyle="--", linewidth=2) if name.startswith("Cycles") else {}
                ax.plot(xs, ys, marker="o", label=name, **style)
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel(axis)
            ax.set_ylabel("seconds (build + mask)")
            ax.grid(True, which="both", alpha=0.3)
            if series:
                ax.legend(fontsize=8)
        fig.suptitle("Umbra at scale against one Cycles 1-spp render (same process, fastest of N)")


if __name__ == "__main__":
    if sys.argv[1:2] == ["--row"]:
        run_row(sys.argv[2], sys.argv[3], int(sys.argv[4]), int(sys.argv[5]) if len(sys.argv) > 5 else 0)
