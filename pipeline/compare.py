"""``compare``: every requested method against the Cycles reference on one scene."""
import json
import os

from . import images, scenes
from .blender_env import ensure_addon
from .methods import DEFAULT_METHODS, METHODS


def _metrics_row(run, reference, out_dir):
    from addon.core.metrics import compare_masks
    row = {"method": run.method, "params": run.params, "status": run.status, "reason": run.reason,
           "seconds_build": round(run.seconds_build, 6), "seconds_mask": round(run.seconds_mask, 6),
           "iou": None, "wrong_fraction": None, "max_edge_distance_px": None, "mask": None}
    if run.status != "ok":
        return row
    row.update(compare_masks(run.shadow, reference.shadow, reference.domain))
    row["mask"] = f"{run.method}.png"
    images.write_png(os.path.join(out_dir, row["mask"]), images.mask_image(run.shadow, reference.domain))
    images.write_png(os.path.join(out_dir, f"diff_{run.method}.png"),
                     images.diff_image(run.shadow, reference.shadow, reference.domain))
    return row


def compare(scene_arg, out_dir, methods=None, resolution=None, samples=1, log=print):
    """Run ``methods`` on ``scene_arg`` (a built-in name or a .blend path) and write
    results.json, the masks, difference images, chart.png and report.html into ``out_dir``.

    Returns the results dictionary.
    """
    import bpy

    from addon import scene_read
    from addon.core.errors import UmbraError
    from pipeline.charts import speed_accuracy_chart
    from pipeline.report import write_report
    from pipeline.reference import render_visibility

    ensure_addon()
    methods = list(methods or DEFAULT_METHODS)
    unknown = [m for m in methods if m not in METHODS]
    if unknown:
        raise UmbraError(f"Unknown method(s) {', '.join(unknown)}; known: {', '.join(METHODS)}.")
    name = scenes.load(scene_arg)
    scene = bpy.context.scene
    if scene.camera is None:
        raise UmbraError(f"The scene '{name}' has no camera to compare from.")
    if scene.camera.data.type == 'PANO':
        raise UmbraError(f"The scene '{name}' has a panoramic camera; Umbra's rasterizer draws "
                         "perspective and orthographic cameras only.")
    light = scene_read.chosen_light(scene)
    if light is None:
        raise UmbraError(f"The scene '{name}' has no light.")
    size = tuple(resolution) if resolution else scene_read.render_size(scene)
    os.makedirs(out_dir, exist_ok=True)

    log(f"[{name}] Cycles reference at {size[0]}x{size[1]}, {samples} spp ...")
    outputs = [o for o in scene.objects if scene_read.is_umbra_output(o)]
    reference = render_visibility(scene, light, size, samples, hidden=outputs)
    images.write_png(os.path.join(out_dir, "reference.png"), images.mask_image(reference.shadow, reference.domain))
    rows = []
    for method in methods:
        log(f"[{name}] {method} ...")
        run = METHODS[method](bpy.context, size)
        row = _metrics_row(run, reference, out_dir)
        rows.append(row)
        if row["status"] == "ok":
            log(f"[{name}] {method}: IoU {row['iou']:.4f}, build {row['seconds_build']:.3f} s, "
                f"mask {row['seconds_mask']:.3f} s")
        else:
            log(f"[{name}] {method}: {row['status']}: {row['reason']}")
    results = {
        "scene": name,
        "resolution": [int(size[0]), int(size[1])],
        "reference": {"engine": "CYCLES", "samples": int(samples), "seconds": round(reference.seconds, 6),
                      "light": light.name},
        "methods": rows,
    }
    with open(os.path.join(out_dir, "results.json"), "w", encoding="utf-8") as f:
        json.dump(results, f, indent=2)
    speed_accuracy_chart(os.path.join(out_dir, "chart.png"), rows, reference.seconds,
                         f"{name}: speed against accuracy")
    write_report(os.path.join(out_dir, "report.html"), results)
    return results
