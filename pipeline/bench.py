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
            if "pairs" in run.params:
                row["pairs"], row["polygons"] = run.params["pairs"], run.params["polygons"]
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
    log("\n".join(lines))
    if out:
        with open(out, "w", encoding="utf-8") as f:
            json.dump(rows, f, indent=2)
    return rows
