"""``python -m pipeline bench``: the methods against Cycles on casters of growing size, and
on scanned-style models (``--scans``).

Every ratio is against ONE Cycles render at 1 sample per pixel (the one with shadows on,
the render a user would make), timed in the same process just before the methods run;
the reference mask itself still comes from two renders (shadows on and off).
"""
import json
import math

import numpy as np

from . import scene_build as sb
from .methods import METHODS


def _report(rows, table, out, log):
    """Print ``table``, write ``rows`` as JSON to ``out`` when given; return ``rows``."""
    log(table)
    if out:
        with open(out, "w", encoding="utf-8") as f:
            json.dump(rows, f, indent=2)
    return rows


ONE_RENDER = "ratios against one Cycles 1-spp render (shadows on), timed in this process"


def reference_and_one_render(scene, light, size, hidden=()):
    """The Cycles reference of ``scene`` and the seconds of its one render with shadows on."""
    from pipeline.reference import render_visibility
    timings = []
    reference = render_visibility(scene, light, size, hidden=hidden, timings=timings)
    return reference, timings[0]


def bench_scene(triangles, size):
    """A UV sphere of about ``triangles`` triangles over a ground plane, one sun, a camera."""
    rings = max(3, int(round(math.sqrt(triangles / 4.0))))
    scene = sb.empty_scene()
    sb.plane(scene, "Ground", 12.0)
    ball = sb.uv_sphere(scene, "Caster", 2 * rings, rings, 1.0, (0, 0, 1.5))
    sun = sb.sun(scene, "Sun", 50.0, -10.0)
    sb.camera(scene, (3.6, -4.4, 3.0), (-0.4, 0.3, 0.9), lens=30.0, size=size)
    # The shadow-map benchmark is specified at a 2048 x 2048 map.
    scene.umbra.map_resolution = 2048
    return scene, ball, sun


def bench(triangle_counts, size=(512, 512), out=None, methods=("ground_plane", "shadow_volume", "shadow_map"),
          log=print):
    """Time each method and the Cycles reference in the same run; print and return the table."""
    import bpy

    from addon.core.metrics import compare_masks
    rows = []
    for n in triangle_counts:
        scene, ball, sun = bench_scene(n, size)
        n_tris = len(ball.data.polygons)
        reference, one = reference_and_one_render(scene, sun, size)
        for method in methods:
            run = METHODS[method](bpy.context, size)
            row = {"method": method, "triangles": n_tris, "resolution": list(size),
                   "cycles_seconds": round(one, 4), "status": run.status}
            if "pairs" in run.params:
                row["pairs"], row["polygons"] = run.params["pairs"], run.params["polygons"]
            if run.status == "ok":
                total = run.seconds_build + run.seconds_mask
                row.update(seconds_build=round(run.seconds_build, 4), seconds_mask=round(run.seconds_mask, 4),
                           ratio=round(total / one, 4),
                           iou=round(compare_masks(run.shadow, reference.shadow, reference.domain)["iou"], 5))
            else:
                row["reason"] = run.reason
            rows.append(row)
    return _report(rows, format_table(rows), out, log)


#: Methods of the scan rows: the exact counts, a 2048 shadow map, and AUTO's choice.
SCAN_METHODS = ("shadow_volume", "scanline", "shadow_map", "auto")


def warm_up(methods, log=print):
    """One untimed Cycles render and one untimed run of each of ``methods`` on a small
    scene, so that what a process pays once (Cycles' device and kernels; numba's import
    and its cached kernels) is out of both sides of every ratio that follows."""
    import time

    import bpy
    start = time.perf_counter()
    # Large enough that every compiled kernel runs (below a few thousand points some
    # steps take numpy's path instead), so none is first loaded inside a timed row.
    scene, _, sun = bench_scene(20000, (64, 64))
    reference_and_one_render(scene, sun, (64, 64))
    for method in methods:
        METHODS[method](bpy.context, (64, 64))
    log(f"warm-up (untimed, both sides): {time.perf_counter() - start:.2f} s")


def bench_scans(names=None, sizes=(256, 512), methods=SCAN_METHODS, out=None, map_resolution=2048, log=print,
                warm=True, repeats=2):
    """The methods on the scanned-style scenes of pipeline.scan_meshes (the bunny, Spot,
    a noise-displaced stone, a subdivided Suzanne, a group of them, an arcade) at each
    square size of ``sizes``, against one Cycles 1-spp render of the same scene in the
    same run; a scene whose model is missing gets a row saying so.  With ``warm`` (the
    default) :func:`warm_up` runs first; without it, the first row of each side carries
    the process's start-up.  Each method runs ``repeats`` times, a Cycles render after
    each run but the last, and the fastest of each side is kept (as ``bench --scale``
    does), so a moment of load on the machine, or the first large allocations of the
    process, hit neither side alone.  Print and return."""
    import bpy

    from dataclasses import replace

    from addon import scene_read
    from addon.auto_facts import scene_facts
    from addon.core.machine_speed import probe_seconds
    from addon.core.metrics import compare_masks
    from addon.render_evaluation import as_rendered

    from . import scan_meshes
    rows = []
    if warm:
        warm_up(methods, log)
    log(f"each side the fastest of {max(1, repeats)} run(s), interleaved")
    log("\n".join(format_scan_table([]).splitlines()[:3]))
    for name in names or list(scan_meshes.SCAN_SCENES):
        for side in sizes:
            size = (int(side), int(side))
            scene = scan_meshes.build(name, size)
            if scene is None:
                rows.append({"scene": name, "resolution": list(size), "method": "-", "status": "skipped",
                             "reason": f"model missing from {scan_meshes.MODELS}"})
                continue
            scene.umbra.map_resolution = map_resolution
            light = scene_read.chosen_light(scene)
            reference, one = reference_and_one_render(scene, light, size)
            cycles = [one]
            # As compare runs them: every method reads the geometry a render evaluates.
            with as_rendered(bpy.context):
                depsgraph = bpy.context.evaluated_depsgraph_get()
                triangles = sum(len(scene_read.world_mesh(o, depsgraph)[1]) for o in scene_read.render_meshes(scene))
                facts = scene_facts(scene, depsgraph, 1, size)
                runs, probes = [], []
                for method in methods:
                    best = None
                    for k in range(max(1, repeats)):
                        # AUTO times its probe just before the method it picks runs: so here.
                        probe = probe_seconds(fresh=True)
                        run = METHODS[method](bpy.context, size)
                        if best is None or (run.status == "ok" and _seconds(run) < _seconds(best[0])):
                            best = (run, probe)
                        if run.status != "ok":
                            break
                        if k + 1 < repeats:
                            cycles.append(reference_and_one_render(scene, light, size)[1])
                    runs.append(best[0])
                    probes.append(best[1])
            one = min(cycles)
            for method, run, probe in zip(methods, runs, probes):
                row = {"scene": name, "method": method, "triangles": triangles, "resolution": list(size),
                       "cycles_seconds": round(one, 4), "status": run.status, "probe_seconds": round(probe, 5),
                       "repeats": int(max(1, repeats))}
                if run.status == "ok":
                    total = run.seconds_build + run.seconds_mask
                    row.update(seconds_build=round(run.seconds_build, 4), seconds_mask=round(run.seconds_mask, 4),
                               ratio=round(total / one, 4),
                               iou=round(compare_masks(run.shadow, reference.shadow, reference.domain)["iou"], 5))
                    for key in ("chosen", "estimates", "terminator", "terminator_points", "choose_seconds"):
                        if key in run.params:
                            row[key] = run.params[key]
                    if "resolution" in run.params:
                        row["map_resolution"] = run.params["resolution"]
                    row["estimate_seconds"] = _estimate(row, run, replace(facts, probe_seconds=probe))
                else:
                    row["reason"] = run.reason
                rows.append(row)
                log(format_scan_row(row))
    log(format_refit(rows))
    return _report(rows, format_scan_table(rows), out, lambda *_: None)


def _seconds(run):
    return run.seconds_build + run.seconds_mask


def _estimate(row, run, facts):
    """AUTO's estimate of the row's method (for the auto row, of the method it chose, as
    it estimated it), in seconds, or None where AUTO has no cost function for it."""
    from addon.core.auto import method_seconds
    if row["method"] == "auto":
        value = (run.params.get("estimates") or {}).get(run.params.get("chosen"))
        return None if value is None else round(float(value), 4)
    value = method_seconds(row["method"], facts, row.get("map_resolution"))
    return None if value is None else round(float(value), 4)


def _measured(r):
    """The seconds an estimate is held against: the method's own (for the auto row, less
    the seconds AUTO took to gather its facts and choose)."""
    return r["seconds_build"] + r["seconds_mask"] - (r.get("choose_seconds") or 0.0)


def format_refit(rows):
    """Per method: the spread of est/ours (AUTO's estimate over the measured seconds) over
    the rows; dividing the method's cost constants in addon/core/auto.py by the median
    refits them."""
    lines = ["est/ours per method (AUTO's estimate over the measured seconds; to refit, divide the method's "
             "cost constants in addon/core/auto.py by the median):"]
    by_method = {}
    for r in rows:
        if r["status"] == "ok" and r.get("estimate_seconds"):
            by_method.setdefault(r["method"], []).append(r["estimate_seconds"] / _measured(r))
    for method, ratios in by_method.items():
        ratios = np.array(ratios)
        inside = np.mean((ratios >= 0.5) & (ratios <= 2.0))
        lines.append(f"  {method:<14} rows {len(ratios):>3}   min {ratios.min():6.2f}   median {np.median(ratios):6.2f}"
                     f"   max {ratios.max():6.2f}   within 0.5-2.0: {inside:.0%}")
    return "\n".join(lines)


def format_scan_row(r):
    if r["status"] != "ok":
        return f"{r['scene']:<16}{r['resolution'][0]:>5} {r['method']:<14} {r['status']}: {r.get('reason', '')}"
    ours = r["seconds_build"] + r["seconds_mask"]
    extra = ""
    if r["method"] == "auto":
        extra = f"   chose {r.get('chosen')} (est/ours without the {r.get('choose_seconds') or 0:.3f} s of choosing)"
    estimate = r.get("estimate_seconds")
    est = f"{estimate:>9.3f}{estimate / _measured(r):>9.2f}" if estimate else f"{'-':>9}{'-':>9}"
    return (f"{r['scene']:<16}{r['resolution'][0]:>5} {r['method']:<14}{r['triangles']:>9}{r['seconds_build']:>9.3f}"
            f"{r['seconds_mask']:>9.3f}{ours:>9.3f}{r['cycles_seconds']:>10.3f}{r['ratio']:>13.3f}{r['iou']:>9.4f}"
            f"{est}{1000 * r.get('probe_seconds', 0):>9.1f}{extra}")


def format_scan_table(rows):
    head = f"{'scene':<16}{'px':>5} {'method':<14}{'tris':>9}{'build s':>9}{'mask s':>9}{'ours s':>9}" \
           f"{'Cycles s':>10}{'ours/Cycles':>13}{'IoU':>9}{'est s':>9}{'est/ours':>9}{'probe ms':>9}"
    return "\n".join([ONE_RENDER, head, "-" * len(head)] + [format_scan_row(r) for r in rows])


def database_scene(receivers, size):
    """About ``receivers`` triangles in all (every one a receiver of the database): a UV
    sphere of 1k to 10k triangles (half the total, within those bounds) over a gridded
    ground holding the rest, one sun, a camera."""
    casters = int(min(max(receivers // 2, 1000), 10000))
    ground_triangles = max(receivers - casters, 2)
    cells = max(1, int(round(math.sqrt(ground_triangles / 2.0))))
    rings = max(3, int(round(math.sqrt(casters / 4.0))))
    scene = sb.empty_scene()
    sb.grid(scene, "Ground", 12.0, cells)
    sb.uv_sphere(scene, "Caster", 2 * rings, rings, 1.0, (0, 0, 1.5))
    sb.sun(scene, "Sun", 50.0, -10.0)
    sb.camera(scene, (3.6, -4.4, 3.0), (-0.4, 0.3, 0.9), lens=30.0, size=size)
    return scene


def bench_polygon_db(receiver_counts, size=(512, 512), views=3, out=None, log=print):
    """Database build seconds, and seconds per view from ``views`` cameras round the
    scene, beside one Cycles render per view in the same run; print and return the table."""
    import bpy

    from addon.core.metrics import compare_masks
    from pipeline.methods import polygon_db
    from pipeline.views import camera_views, looking_from, remove_orbits
    rows = []
    for n in receiver_counts:
        scene = database_scene(n, size)
        light = scene.objects["Sun"]
        counts = {}
        for obj in scene.objects:
            if obj.type == 'MESH':
                obj.data.calc_loop_triangles()
                counts[obj.name] = len(obj.data.loop_triangles)
        cameras = camera_views(scene, views)
        try:
            references, ones = [], []
            for camera in cameras:
                with looking_from(scene, camera):
                    reference, one = reference_and_one_render(scene, light, size)
                    references.append(reference)
                    ones.append(one)
            run = polygon_db(bpy.context, size, views=cameras)
        finally:
            remove_orbits()
        row = {"method": "polygon_db", "receivers": sum(counts.values()), "casters": counts["Caster"],
               "resolution": list(size), "status": run.status, "views": len(cameras),
               "cycles_seconds": round(float(np.mean(ones)), 4)}
        if run.status == "ok":
            masks = [(run.shadow, run.seconds_mask)] + run.views
            ious = [compare_masks(m, r.shadow, r.domain)["iou"] for (m, _), r in zip(masks, references)]
            row["reference_shadow_pixels"] = [int(r.shadow.sum()) for r in references]
            row.update(seconds_build=round(run.seconds_build, 4), pairs=run.params.get("pairs"),
                       seconds_view=round(float(np.mean([t for _, t in masks[1:]] or [masks[0][1]])), 4),
                       seconds_first_view=round(masks[0][1], 4), iou_min=round(min(ious), 5))
            row["view_ratio"] = round(row["seconds_view"] / row["cycles_seconds"], 4)
        else:
            row["reason"] = run.reason
        rows.append(row)
    return _report(rows, format_database_table(rows), out, log)


def format_database_table(rows):
    head = f"{'receivers':>10}{'casters':>9}{'pairs / n^2':>13}{'build s':>10}{'1st view s':>12}{'view s':>9}" \
           f"{'Cycles s':>10}{'view/Cycles':>13}{'IoU (min)':>11}"
    lines = [ONE_RENDER, head, "-" * len(head)]
    for r in rows:
        if r["status"] != "ok":
            lines.append(f"{r['receivers']:>10}{r['casters']:>9}  {r['status']}: {r.get('reason', '')}")
            continue
        pairs = f"{r['pairs'] / r['receivers'] ** 2:.2e}" if r.get("pairs") else "-"
        lines.append(f"{r['receivers']:>10}{r['casters']:>9}{pairs:>13}{r['seconds_build']:>10.3f}"
                     f"{r['seconds_first_view']:>12.4f}{r['seconds_view']:>9.4f}{r['cycles_seconds']:>10.4f}"
                     f"{r['view_ratio']:>13.4f}{r['iou_min']:>11.4f}")
    return "\n".join(lines)


def format_table(rows):
    head = f"{'method':<14}{'triangles':>11}{'build s':>10}{'mask s':>10}{'ours s':>10}{'Cycles s':>10}" \
           f"{'ours/Cycles':>13}{'IoU':>9}"
    lines = [ONE_RENDER, head, "-" * len(head)]
    for r in rows:
        if r["status"] != "ok":
            lines.append(f"{r['method']:<14}{r['triangles']:>11}  {r['status']}: {r.get('reason', '')}")
            continue
        ours = r["seconds_build"] + r["seconds_mask"]
        pairs = (f"   pairs {r['pairs']} = {r['pairs'] / max(r['polygons'] ** 2, 1):.2e} n^2"
                 if "pairs" in r else "")
        lines.append(f"{r['method']:<14}{r['triangles']:>11}{r['seconds_build']:>10.4f}{r['seconds_mask']:>10.4f}"
                     f"{ours:>10.4f}{r['cycles_seconds']:>10.4f}{r['ratio']:>13.4f}{r['iou']:>9.4f}{pairs}")
    return "\n".join(lines)





def bench_texture(corner_counts, out=None, log=print):
    """Bake seconds of SPHERE with each O mapping against Blender's uv.sphere_project on the
    same mesh in the same run (the operator alone, and with the edit-mode round trip)."""
    import time

    import bpy

    from addon.core.texture_map import O_MAPS
    rows = []
    for corners in corner_counts:
        segments = max(4, int(round(math.sqrt(corners / 3.0))))
        scene = sb.empty_scene()
        obj = sb.uv_sphere(scene, "Ball", segments, max(3, segments // 2), 1.0, (0, 0, 0))
        sb.camera(scene, (0, -6, 2), (0, 0, 0))
        for o in scene.objects:
            o.select_set(o == obj)
        bpy.context.view_layer.objects.active = obj
        row = {"corners": len(obj.data.loops)}
        for o_map in O_MAPS:
            start = time.perf_counter()
            bpy.ops.umbra.bake_uv(s_map='SPHERE', o_map=o_map)
            row[o_map] = round(time.perf_counter() - start, 4)
            obj.data.uv_layers.remove(obj.data.uv_layers[-1])
        start = time.perf_counter()
        bpy.ops.object.mode_set(mode='EDIT')
        bpy.ops.mesh.select_all(action='SELECT')
        op = time.perf_counter()
        bpy.ops.uv.sphere_project(direction='ALIGN_TO_OBJECT', align='POLAR_ZX', correct_aspect=False,
                                  clip_to_bounds=False, scale_to_bounds=False)
        row["blender_op"] = round(time.perf_counter() - op, 4)
        bpy.ops.object.mode_set(mode='OBJECT')
        row["blender_with_edit_mode"] = round(time.perf_counter() - start, 4)
        rows.append(row)
    head = f"{'corners':>10}" + "".join(f"{o:>14}" for o in O_MAPS) + f"{'Blender op':>12}{'+edit mode':>12}"
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(f"{r['corners']:>10}" + "".join(f"{r[o]:>14.4f}" for o in O_MAPS)
                     + f"{r['blender_op']:>12.4f}{r['blender_with_edit_mode']:>12.4f}")
    return _report(rows, "\n".join(lines), out, log)
