"""``python -m pipeline stability``: each method against Cycles while one condition moves
toward where methods break, and where each one stops being within IoU 0.98 of the
reference or stops with a clear error."""
import json
import os

import numpy as np

from . import scene_build as sb
from .charts import figure

METHODS = ("ground_plane", "shadow_volume", "shadow_map", "scanline", "polygon_db", "workbench")
#: The accuracy bar of the breakdown table.
IOU_BAR = 0.98
#: ... counted only where more than this many pixels are wrong: a shadow of a few
#: pixels (a sunk caster's) has an IoU that one pixel moves by tens of percent.
WRONG_BAR = 16


def _base(size, elevation=50.0, sphere_z=1.5, camera=(0.0, -9.0, 5.0), target=(0.0, 0.0, 0.5)):
    scene = sb.empty_scene()
    sb.plane(scene, "Ground", 14.0)
    ball = sb.uv_sphere(scene, "Ball", 24, 12, 1.0, (0.0, 0.0, sphere_z))
    sun = sb.sun(scene, "Sun", elevation, -30.0) if elevation is not None else None
    sb.camera(scene, camera, target, size=size)
    return scene, ball, sun


def _elevation(value, size):
    _base(size, elevation=value)


def _sinking(value, size):
    _base(size, sphere_z=value)


def _holes(value, size):
    import bpy
    scene, ball, _ = _base(size)
    if value > 0:
        faces = ball.data.polygons
        rng = np.random.default_rng(7)
        drop = rng.choice(len(faces), size=max(1, int(round(value * len(faces)))), replace=False)
        import bmesh
        bm = bmesh.new()
        bm.from_mesh(ball.data)
        bm.faces.ensure_lookup_table()
        bmesh.ops.delete(bm, geom=[bm.faces[int(i)] for i in drop], context='FACES_ONLY')
        bm.to_mesh(ball.data)
        bm.free()
        ball.data.update()
    bpy.context.view_layer.update()


def _point_light(value, size):
    scene, _, _ = _base(size, elevation=None)
    sb.point_light(scene, "Lamp", (0.3, 0.2, 2.5 + value))


def _camera_in_volume(value, size):
    """A roof over the ground; the camera moves from outside the roof's shadow volume
    (value 0) to deep inside it (value 1), looking at the shadow."""
    scene = sb.empty_scene()
    sb.plane(scene, "Ground", 14.0)
    sb.plane(scene, "Roof", 4.0, (0.0, 0.0, 3.0))
    sb.sun(scene, "Sun", 75.0, 0.0)
    x = 6.0 * (1.0 - value)
    sb.camera(scene, (x, -2.5 * (1.0 - value), 1.5), (0.0, 0.0, 0.0), lens=20.0, size=size)


def _map_setting(name, **fixed):
    def build(value, size):
        scene, _, _ = _base(size)
        setattr(scene.umbra, name, value)
        for key, other in fixed.items():
            setattr(scene.umbra, key, other)
    return build


SWEEPS = {
    "light_elevation": {"values": [60, 40, 25, 15, 8, 4, 2, 1, 0.5], "build": _elevation, "unit": "degrees",
                        "breaks_toward": "low"},
    "camera_into_volume": {"values": [0.0, 0.25, 0.5, 0.75, 0.9, 1.0], "build": _camera_in_volume,
                           "unit": "share of the way in", "breaks_toward": "high"},
    "map_bias": {"values": [0.0, 0.25, 1.0, 4.0, 16.0, 64.0], "build": _map_setting("map_bias", map_slope_bias=0.0),
                 "unit": "constant bias in texels (slope bias off)", "methods": ("shadow_map",),
                 "breaks_toward": "both"},
    "map_resolution": {"values": [4096, 2048, 1024, 512, 256, 128, 64], "build": _map_setting("map_resolution"),
                       "unit": "texels across", "methods": ("shadow_map",), "breaks_toward": "low"},
    "caster_sinking": {"values": [1.5, 1.0, 0.5, 0.0, -0.5, -0.9], "build": _sinking,
                       "unit": "sphere centre height (radius 1)", "breaks_toward": "low"},
    "mesh_holes": {"values": [0.0, 0.01, 0.05, 0.2, 0.5], "build": _holes, "unit": "share of faces removed",
                   "breaks_toward": "high"},
    "point_light_near": {"values": [5.0, 2.0, 1.0, 0.5, 0.2, 0.05], "build": _point_light,
                         "unit": "light height above the caster's top", "breaks_toward": "low"},
}


def run_sweep(name, size=(256, 256), log=print):
    """One sweep's rows: ``{value, method, status, reason, iou, seconds}`` per point."""
    import bpy

    from addon import scene_read
    from addon.core.metrics import compare_masks
    from pipeline.compare import run_method
    from pipeline.reference import render_visibility
    sweep = SWEEPS[name]
    rows = []
    for value in sweep["values"]:
        sweep["build"](value, size)
        scene = bpy.context.scene
        reference = render_visibility(scene, scene_read.chosen_light(scene), size)
        for method in sweep.get("methods", METHODS):
            for run in run_method(method, bpy.context, size, [scene.camera], None, None):
                row = {"sweep": name, "value": value, "method": run.method, "status": run.status,
                       "reason": run.reason, "iou": None, "wrong_fraction": None, "wrong_pixels": None,
                       "reference_shadow_pixels": int(reference.shadow.sum()),
                       "seconds": round(run.seconds_build + run.seconds_mask, 5)}
                if run.status == "ok":
                    scores = compare_masks(run.shadow, reference.shadow, reference.domain)
                    row["iou"], row["wrong_fraction"] = round(scores["iou"], 5), round(scores["wrong_fraction"], 6)
                    row["wrong_pixels"] = int(round(scores["wrong_fraction"] * reference.domain.sum()))
                rows.append(row)
                shown = f"IoU {row['iou']:.4f}" if row["iou"] is not None else f"{run.status}: {run.reason}"
                log(f"[{name} = {value}] {run.method}: {shown}")
    return rows


def breakdowns(rows):
    """Per (sweep, method): the first value, along the sweep, where the method is below
    IoU 0.98 (``"below"``) or stops with an error or as unsupported (its status and
    reason); ``None`` where it held all the way."""
    out = {}
    for row in rows:
        key = (row["sweep"], row["method"])
        if key in out and out[key] is not None:
            continue
        out.setdefault(key, None)
        if row["status"] != "ok":
            out[key] = {"value": row["value"], "how": row["status"], "reason": row["reason"]}
        elif row["iou"] < IOU_BAR and row["wrong_pixels"] > WRONG_BAR:
            out[key] = {"value": row["value"], "how": "below", "iou": row["iou"],
                        "wrong_pixels": row["wrong_pixels"]}
    return [{"sweep": s, "method": m, "breaks": b} for (s, m), b in out.items()]


def format_breakdowns(table):
    lines = [f"{'sweep':<20}{'method':<15}where it stops (IoU < {IOU_BAR} with over {WRONG_BAR} pixels wrong, "
             "or an error)", "-" * 100]
    for row in table:
        b = row["breaks"]
        if b is None:
            text = "holds over the whole sweep"
        elif b["how"] == "below":
            text = f"at {b['value']}: IoU {b['iou']:.4f}, {b['wrong_pixels']} pixels wrong"
        else:
            text = f"at {b['value']}: {b['how']}: {b['reason'][:70]}"
        lines.append(f"{row['sweep']:<20}{row['method']:<15}{text}")
    return "\n".join(lines)


def _chart(path, name, rows):
    sweep = SWEEPS[name]
    with figure(path) as (fig, ax):
        for k, method in enumerate(dict.fromkeys(r["method"] for r in rows)):
            pts = [(r["value"], 1 - r["iou"] if r["iou"] is not None else np.nan) for r in rows if r["method"] == method]
            ax.plot([p[0] for p in pts], [max(p[1], 1e-5) for p in pts], marker="o", color=f"C{k}", label=method)
            failed = [r["value"] for r in rows if r["method"] == method and r["status"] != "ok"]
            if failed:
                ax.scatter(failed, [1.0] * len(failed), marker="x", color=f"C{k}", s=60)
        ax.axhline(1 - IOU_BAR, color="grey", ls="--", lw=0.8, label=f"IoU {IOU_BAR}")
        ax.set_yscale("log")
        ax.set_xlabel(sweep["unit"])
        ax.set_ylabel("1 - IoU (x: stopped with an error or unsupported)")
        ax.set_title(name.replace("_", " "))
        if name in ("map_resolution", "light_elevation", "point_light_near"):
            ax.set_xscale("log")
        elif name == "map_bias":
            ax.set_xscale("symlog", linthresh=0.25)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)


def stability(out_dir, names=None, size=(256, 256), log=print):
    """Run the sweeps, write stability.json, stability.md and one chart per sweep;
    returns ``{"rows": [...], "breakdowns": [...]}``."""
    os.makedirs(out_dir, exist_ok=True)
    rows = []
    for name in names or SWEEPS:
        these = run_sweep(name, size, log)
        rows += these
        _chart(os.path.join(out_dir, f"{name}.png"), name, these)
    table = breakdowns(rows)
    result = {"resolution": list(size), "rows": rows, "breakdowns": table}
    with open(os.path.join(out_dir, "stability.json"), "w", encoding="utf-8") as f:
        json.dump(result, f, indent=2)
    with open(os.path.join(out_dir, "stability.md"), "w", encoding="utf-8") as f:
        f.write("# Stability sweeps\n\n```\n" + format_breakdowns(table) + "\n```\n\n"
                + "\n".join(f"![{n}]({n}.png)" for n in (names or SWEEPS)) + "\n")
    return result
