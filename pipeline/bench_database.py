"""The polygon database at real-model scale (issue 14): its build and first mask against
one Cycles render of the same scene in the same process, on the scale grid (a sphere
over a plane at growing triangle counts), a scene of many small objects, and a scanned
model from ../shared/models/.  ``pipeline bench --methods database`` prints the table
(through the one-line hook in pipeline/bench.py)."""
import math
import os
import resource

import numpy as np

from . import scene_build as sb

MODELS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "..", "shared", "models")


def many_objects_scene(count, size):
    """``count`` small UV spheres (48 triangles each) on a grid over a ground, a sun, a camera."""
    scene = sb.empty_scene()
    side = int(math.ceil(math.sqrt(count)))
    sb.plane(scene, "Ground", 12.0)
    v, f = sb.uv_sphere_arrays(8, 4, 0.5 * 10.0 / side)
    for k in range(count):
        i, j = divmod(k, side)
        centre = np.array([(i + 0.5) * 10.0 / side - 5.0, (j + 0.5) * 10.0 / side - 5.0, 0.3 + 0.2 * ((i + j) % 3)])
        sb.mesh_object(scene, f"Ball {k}", v + centre, f)
    sb.sun(scene, "Sun", 50.0, -10.0)
    sb.camera(scene, (0, -11, 9), (0, 0, 0), lens=30.0, size=size)
    return scene


def scan_scene(name, size):
    """A scanned model from ../shared/models/ standing on a ground, a sun, a camera;
    None when the model is not there."""
    import bpy
    path = os.path.join(MODELS, f"{name}.obj")
    if not os.path.exists(path):
        return None
    scene = sb.empty_scene()
    bpy.ops.wm.obj_import(filepath=path, forward_axis='NEGATIVE_Z', up_axis='Y')
    model = bpy.context.selected_objects[0]
    model.name = name
    co = np.array([v.co[:] for v in model.data.vertices])
    scale = 2.0 / np.ptp(co, axis=0).max()
    model.scale = (scale, scale, scale)
    model.location = (-co.mean(axis=0)[0] * scale, -co.mean(axis=0)[1] * scale, -co[:, 2].min() * scale + 0.01)
    sb.plane(scene, "Ground", 8.0)
    sb.sun(scene, "Sun", 45.0, 30.0)
    sb.camera(scene, (3.0, -4.5, 3.2), (0, 0, 0.8), lens=35.0, size=size)
    return scene


def _row(name, scene, size):
    import bpy

    from addon.core.metrics import compare_masks
    from pipeline.methods import METHODS
    from pipeline.reference import render_visibility
    light = next(o for o in scene.objects if o.type == 'LIGHT')
    triangles = 0
    for obj in scene.objects:
        if obj.type == 'MESH':
            obj.data.calc_loop_triangles()
            triangles += len(obj.data.loop_triangles)
    timings = []
    try:
        # One render with shadows on, as bench.py times it where render_visibility reports it.
        reference = render_visibility(scene, light, size, timings=timings)
    except TypeError:
        reference = render_visibility(scene, light, size)
    one = timings[0] if timings else reference.seconds
    # The scene camera twice: the second view is the per-view mask once the database is
    # read (the first also reads it and loads the compiled kernels, once per process).
    run = METHODS["polygon_db"](bpy.context, size, views=[scene.camera, scene.camera])
    row = {"method": "polygon_db", "scene": name, "triangles": triangles, "resolution": list(size),
           "cycles_seconds": round(one, 4), "cycles_renders": 1 if timings else 2, "status": run.status,
           "peak_rss_gb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6, 3)}
    if run.status == "ok":
        row.update(seconds_build=round(run.seconds_build, 4), seconds_mask=round(run.seconds_mask, 4),
                   ratio_build=round(run.seconds_build / one, 3),
                   ratio_mask=round(run.seconds_mask / one, 3),
                   seconds_view=round(run.views[0][1], 4), ratio_view=round(run.views[0][1] / one, 4),
                   iou=round(compare_masks(run.shadow, reference.shadow, reference.domain)["iou"], 5))
    else:
        row["reason"] = run.reason
    return row


def bench_database(triangle_counts, size=(512, 512), objects=(2000,), scans=("spot", "bunny"), log=print):
    """Rows ``[dict]`` of the database on the scale grid, on scenes of ``objects`` small
    objects and on the ``scans``, each beside one Cycles reference in the same process
    (``cycles_seconds``: one render with shadows on where the reference reports it,
    else its two renders, as ``cycles_renders`` says; ``peak_rss_gb``: the process's
    peak so far).  bench.py's hook: ``rows += bench_database(triangle_counts, size,
    log=log)`` when ``--methods`` names ``database``.  ``seconds_mask`` is the first view
    (it reads the database and, once per process, loads the compiled kernels);
    ``seconds_view`` a second view from the same camera, the per-view cost after that.
    Prints the table through ``log``."""
    from .bench import bench_scene
    rows = []
    for n in triangle_counts:
        scene, _, _ = bench_scene(n, size)
        rows.append(_row("sphere over a plane", scene, size))
    for count in objects:
        rows.append(_row(f"{count} small objects", many_objects_scene(count, size), size))
    for name in scans:
        scene = scan_scene(name, size)
        if scene is None:
            rows.append({"method": "polygon_db", "scene": name, "triangles": 0, "status": "skipped",
                         "reason": f"{name}.obj is not in ../shared/models"})
            continue
        rows.append(_row(name, scene, size))
    log(format_database_rows(rows))
    return rows


def format_database_rows(rows):
    head = f"{'scene':<22}{'triangles':>10}{'Cycles s':>10}{'build s':>10}{'mask s':>9}{'view s':>9}" \
           f"{'build/C':>9}{'mask/C':>8}{'view/C':>8}{'IoU':>8}{'peak GB':>9}"
    lines = [head, "-" * len(head)]
    for r in rows:
        if r["status"] != "ok":
            lines.append(f"{r['scene']:<22}{r['triangles']:>10}  {r['status']}: {r.get('reason', '')}")
            continue
        view = f"{r['seconds_view']:>9.3f}" if "seconds_view" in r else f"{'-':>9}"
        view_ratio = f"{r['ratio_view']:>8.3f}" if "ratio_view" in r else f"{'-':>8}"
        lines.append(f"{r['scene']:<22}{r['triangles']:>10}{r['cycles_seconds']:>10.3f}{r['seconds_build']:>10.3f}"
                     f"{r['seconds_mask']:>9.3f}{view}{r['ratio_build']:>9.2f}{r['ratio_mask']:>8.3f}{view_ratio}"
                     f"{r['iou']:>8.4f}{r['peak_rss_gb']:>9.2f}")
    return "\n".join(lines)
