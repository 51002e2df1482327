"""``python -m pipeline sweep shadow_map``: the shadow map's resolution x bias x kernel grid
against the Cycles reference, with its table and charts."""
import json
import os
import time

import numpy as np

from .charts import figure

RESOLUTIONS = (256, 512, 1024, 2048, 4096)
BIASES = (0.0, 0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0)
KERNELS = (1, 3, 5)
#: Slope-scaled bias off (the constant bias alone, where acne and peter panning show) and
#: at the add-on's default.
SLOPES = (0.0, None)


def sweep_shadow_map(scene_arg, out_dir, resolution=None, resolutions=RESOLUTIONS, biases=BIASES,
                     kernels=KERNELS, slopes=SLOPES, log=print):
    """Every combination on one scene; writes sweep.json, sweep.md and three charts."""
    import bpy

    from addon import scene_read
    from addon.core.metrics import compare_masks
    from addon.masks import shadow_map_mask, shadow_map_pass1

    from . import scenes
    from .blender_env import ensure_addon
    from .reference import render_visibility
    ensure_addon()
    name = scenes.load(scene_arg)
    scene = bpy.context.scene
    size = tuple(resolution) if resolution else scene_read.render_size(scene)
    light = scene_read.chosen_light(scene)
    _check_inputs(scene, name, light)
    reference = render_visibility(scene, light, size, hidden=[o for o in scene.objects if scene_read.is_umbra_output(o)])
    from .compare import check_reference
    check_reference(reference.domain, name)
    settings = scene.umbra
    slopes = [settings.map_slope_bias if s is None else s for s in slopes]
    rows = []
    depsgraph = bpy.context.evaluated_depsgraph_get()
    for res in resolutions:
        start = time.perf_counter()
        core_light, shadow_map = shadow_map_pass1(scene, depsgraph, res)
        pass1 = time.perf_counter() - start
        for slope, bias, k in ((s, b, k) for s in slopes for b in biases for k in kernels):
            settings.map_bias, settings.map_kernel, settings.map_slope_bias = bias, k, slope
            start = time.perf_counter()
            shadow, _ = shadow_map_mask(scene, depsgraph, core_light, shadow_map, size)
            pass2 = time.perf_counter() - start
            m = compare_masks(shadow, reference.shadow, reference.domain)
            false_shadow = np.count_nonzero(shadow & ~reference.shadow & reference.domain)
            false_lit = np.count_nonzero(~shadow & reference.shadow & reference.domain)
            rows.append({"resolution": res, "bias": bias, "slope_bias": slope, "kernel": k,
                         "seconds_pass1": round(pass1, 5), "seconds_pass2": round(pass2, 5),
                         "iou": round(m["iou"], 6), "wrong_fraction": round(m["wrong_fraction"], 6),
                         "false_shadow_px": int(false_shadow), "false_lit_px": int(false_lit)})
        log(f"[{name}] resolution {res}: pass 1 {pass1:.3f} s, best IoU "
            f"{max(r['iou'] for r in rows if r['resolution'] == res):.4f}")
    os.makedirs(out_dir, exist_ok=True)
    result = {"scene": name, "resolution": list(size), "reference_seconds": round(reference.seconds, 5),
              "rows": rows}
    with open(os.path.join(out_dir, "sweep.json"), "w", encoding="utf-8") as f:
        json.dump(result, f, indent=2)
    with open(os.path.join(out_dir, "sweep.md"), "w", encoding="utf-8") as f:
        f.write(format_table(rows) + "\n")
    _charts(out_dir, result)
    return result


def _check_inputs(scene, name, light):
    from addon.core.errors import UmbraError
    if light is None:
        raise UmbraError(f"The scene '{name}' has no light: add a sun, spot or point light.")
    if scene.camera is None:
        raise UmbraError(f"The scene '{name}' has no camera to compare from.")
    import bpy

    from addon import scene_read
    scene_read.check_scene(scene, bpy.context.evaluated_depsgraph_get())


def format_table(rows):
    head = "| resolution | bias | slope bias | kernel | pass 1 s | pass 2 s | IoU | false shadow px | false lit px |"
    lines = [head, "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['resolution']} | {r['bias']:g} | {r['slope_bias']:g} | {r['kernel']} | {r['seconds_pass1']:.4f} | "
                     f"{r['seconds_pass2']:.4f} | {r['iou']:.4f} | {r['false_shadow_px']} | {r['false_lit_px']} |")
    return "\n".join(lines)


def _charts(out_dir, result):
    all_rows = result["rows"]
    slopes = sorted({r["slope_bias"] for r in all_rows})
    # Resolution and cost at the default slope bias; the bias chart with it off.
    rows = [r for r in all_rows if r["slope_bias"] == slopes[-1]]
    flat = [r for r in all_rows if r["slope_bias"] == slopes[0]]
    kernels = sorted({r["kernel"] for r in rows})
    best_bias = {k: _best(rows, "bias", k) for k in kernels}

    with figure(os.path.join(out_dir, "error_vs_resolution.png")) as (fig, ax):
        for k in kernels:
            pts = sorted((r["resolution"], 1 - r["iou"]) for r in rows if r["kernel"] == k and r["bias"] == best_bias[k])
            ax.plot(*zip(*pts), marker="o", label=f"PCF {k}x{k}, bias {best_bias[k]:g}")
        ax.set_xscale("log", base=2)
        ax.set_xlabel("shadow map resolution (texels)")
        ax.set_ylabel("error = 1 - IoU")
        ax.set_title(f"{result['scene']}: error against resolution")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)

    # The bias chart at the largest map of at most 2048 texels (or the smallest there is).
    small = [r["resolution"] for r in rows if r["resolution"] <= 2048]
    res = max(small) if small else min(r["resolution"] for r in rows)
    with figure(os.path.join(out_dir, "error_vs_bias.png")) as (fig, ax):
        for k in kernels:
            sel = sorted((r for r in flat if r["kernel"] == k and r["resolution"] == res), key=lambda r: r["bias"])
            b = [max(r["bias"], 0.1) for r in sel]
            ax.plot(b, [r["false_shadow_px"] for r in sel], marker="o", label=f"false shadow (acne), PCF {k}")
            ax.plot(b, [r["false_lit_px"] for r in sel], marker="s", linestyle="--", label=f"false lit (peter panning), PCF {k}")
        ax.set_xscale("log")
        ax.set_yscale("symlog")
        ax.set_ylim(bottom=0)
        ax.set_xlabel("constant bias (texels; 0 drawn at 0.1)")
        ax.set_ylabel("wrong pixels")
        ax.set_title(f"{result['scene']}: error against bias at {res} texels, slope bias {slopes[0]:g}")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)

    with figure(os.path.join(out_dir, "seconds_vs_error.png")) as (fig, ax):
        for k in kernels:
            sel = [r for r in all_rows if r["kernel"] == k]
            ax.scatter([r["seconds_pass1"] + r["seconds_pass2"] for r in sel], [1 - r["iou"] for r in sel], s=12,
                       label=f"PCF {k}x{k}")
        ax.axvline(result["reference_seconds"], color="black", linestyle=":", label="Cycles reference")
        ax.set_xscale("log")
        ax.set_yscale("symlog", linthresh=1e-3)
        ax.set_xlabel("seconds (pass 1 + pass 2)")
        ax.set_ylabel("error = 1 - IoU")
        ax.set_title(f"{result['scene']}: seconds against error")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)


def _best(rows, key, kernel):
    sel = [r for r in rows if r["kernel"] == kernel]
    return max(sel, key=lambda r: (r["iou"], -r[key]))[key]
