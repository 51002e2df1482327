"""``python -m pipeline bench``: the methods against Cycles on casters of growing size."""
import json
import math



from . import scene_build as sb
from .methods import METHODS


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
    from pipeline.reference import render_visibility
    rows = []
    for n in triangle_counts:
        scene, ball, sun = bench_scene(n, size)
        n_tris = len(ball.data.polygons)
        reference = render_visibility(scene, sun, size)
        for method in methods:
            run = METHODS[method](bpy.context, size)
            row = {"method": method, "triangles": n_tris, "resolution": list(size),
                   "cycles_seconds": round(reference.seconds, 4), "status": run.status}
            if run.status == "ok":
                total = run.seconds_build + run.seconds_mask
                row.update(seconds_build=round(run.seconds_build, 4), seconds_mask=round(run.seconds_mask, 4),
                           ratio=round(total / reference.seconds, 4),
                           iou=round(compare_masks(run.shadow, reference.shadow, reference.domain)["iou"], 5))
            else:
                row["reason"] = run.reason
            rows.append(row)
    log(format_table(rows))
    if out:
        with open(out, "w", encoding="utf-8") as f:
            json.dump(rows, f, indent=2)
    return rows


def format_table(rows):
    head = f"{'method':<14}{'triangles':>11}{'build s':>10}{'mask s':>10}{'ours s':>10}{'Cycles s':>10}" \
           f"{'ours/Cycles':>13}{'IoU':>9}"
    lines = [head, "-" * len(head)]
    for r in rows:
        if r["status"] != "ok":
            lines.append(f"{r['method']:<14}{r['triangles']:>11}  {r['status']}: {r.get('reason', '')}")
            continue
        ours = r["seconds_build"] + r["seconds_mask"]
        lines.append(f"{r['method']:<14}{r['triangles']:>11}{r['seconds_build']:>10.4f}{r['seconds_mask']:>10.4f}"
                     f"{ours:>10.4f}{r['cycles_seconds']:>10.4f}{r['ratio']:>13.4f}{r['iou']:>9.4f}")
    return "\n".join(lines)



