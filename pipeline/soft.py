"""``python -m pipeline soft``: soft shadows (a sun with an angle, a lamp with a radius)
from each method's soft mode (stratified light samples, masks averaged) against Cycles'
own soft shadows rendered to convergence: mean absolute visibility error and penumbra
width, against light samples and seconds."""
import json
import math
import os
import time

import numpy as np

from . import images, scenes
from .charts import figure
from .methods import METHODS

SOFT_METHODS = ("ground_plane", "shadow_volume", "shadow_map", "scanline")
LIGHT_SAMPLES = (1, 4, 16, 64)
CYCLES_SAMPLES = (1, 4, 16, 64)
#: Sizes given to a scene's light when it has none: a sun of 5 degrees, a lamp of 0.2.
DEFAULT_SIZE = {"SUN": math.radians(5.0), "POINT": 0.2}


def _set_light_size(light_obj, size):
    data = light_obj.data
    if data.type == 'SUN':
        data.angle = size
    elif data.type == 'AREA':
        data.size = data.size_y = 2.0 * size
    else:
        data.shadow_soft_size = size


def cycles_soft(scene, light_obj, size, samples, seed=0):
    """Cycles' soft visibility at pixel centres (BOX 0.01 px, as the hard reference, so
    only the light's sampling is left): ``(visibility, domain, seconds)``."""
    from .reference import render_visibility
    hidden = [o for o in scene.objects if o.get("umbra_kind")]
    ref = render_visibility(scene, light_obj, size, samples, hidden, hard=False, seed=seed)
    return ref.visibility, ref.domain, ref.seconds


def soft_visibility(method, context, size, n):
    """Method ``method`` in soft mode with ``n`` light samples: ``(visibility or None,
    seconds, status, reason)``, the scene read as a render evaluates it."""
    from addon.render_evaluation import as_rendered
    with as_rendered(context):
        return _soft_visibility(method, context, size, n)


def _soft_visibility(method, context, size, n):
    from addon import scene_read, soft_light
    scene = context.scene
    light_obj = scene_read.chosen_light(scene)
    depsgraph = context.evaluated_depsgraph_get()
    start = time.perf_counter()
    samples = soft_light.sample_lights(scene, depsgraph, light_obj, n)
    shadows, seconds = [], time.perf_counter() - start
    for sample in samples:
        with soft_light.posed_as(light_obj, sample):
            made = METHODS[method](context, size)
        run = made[0] if isinstance(made, list) else made
        if run.status != "ok":
            return None, seconds, run.status, run.reason
        shadows.append(run.shadow)
        seconds += run.seconds_build + run.seconds_mask
    start = time.perf_counter()
    visibility = soft_light.averaged_visibility(scene, context.evaluated_depsgraph_get(), samples, shadows, size)
    return visibility, seconds + time.perf_counter() - start, "ok", ""


def soft_compare(scene_arg, out_dir, methods=SOFT_METHODS, light_samples=LIGHT_SAMPLES, light_size=None,
                 reference_samples=256, resolution=None, log=print):
    """Write soft.json, soft.md, the charts and visibility images into ``out_dir``."""
    import bpy

    from addon import scene_read
    from addon.core.soft import penumbra_width
    from addon.soft_light import light_size as size_of
    name = scenes.load(scene_arg)
    scene = bpy.context.scene
    light_obj = scene_read.chosen_light(scene)
    from .sweep import _check_inputs
    _check_inputs(scene, name, light_obj)
    size = tuple(resolution) if resolution else scene_read.render_size(scene)
    kind = "SUN" if light_obj.data.type == 'SUN' else "POINT"
    if light_size is not None or size_of(light_obj) <= 0:
        _set_light_size(light_obj, light_size if light_size is not None else DEFAULT_SIZE[kind])
    os.makedirs(out_dir, exist_ok=True)
    log(f"[{name}] Cycles soft reference, 2 x {reference_samples} spp ...")
    v1, domain, s1 = cycles_soft(scene, light_obj, size, reference_samples, seed=1)
    from .compare import check_reference
    check_reference(domain, name)
    v2, _, s2 = cycles_soft(scene, light_obj, size, reference_samples, seed=2)
    reference = 0.5 * (v1 + v2)
    noise = float(np.abs(v1 - v2)[domain].mean()) / 2.0
    ref_width = penumbra_width(reference, domain)
    images.write_png(os.path.join(out_dir, "reference.png"), _grey(reference, domain))
    rows = []

    def score(method, n, visibility, seconds, status="ok", reason=""):
        row = {"method": method, "samples": int(n), "status": status, "reason": reason,
               "seconds": round(seconds, 5), "mae": None, "penumbra_width_px": None}
        if visibility is not None:
            row["mae"] = round(float(np.abs(visibility - reference)[domain].mean()), 6)
            row["penumbra_width_px"] = round(penumbra_width(visibility, domain), 3)
        rows.append(row)
        shown = f"MAE {row['mae']:.4f}, penumbra {row['penumbra_width_px']:.2f} px" if row["mae"] is not None \
            else f"{status}: {reason}"
        log(f"[{name}] {method} x{n}: {shown}, {seconds:.3f} s")
        return row

    for method in methods:
        for n in light_samples:
            visibility, seconds, status, reason = soft_visibility(method, bpy.context, size, n)
            score(method, n, visibility, seconds, status, reason)
            if visibility is not None and n == max(light_samples):
                images.write_png(os.path.join(out_dir, f"{method}.png"), _grey(visibility, domain))
    for n in CYCLES_SAMPLES:
        start = time.perf_counter()
        visibility, _, _ = cycles_soft(scene, light_obj, size, n, seed=3)
        score("cycles", n, visibility, time.perf_counter() - start)
    result = {"scene": name, "resolution": list(size), "light": light_obj.name, "light_size": size_of(light_obj),
              "reference": {"samples": 2 * reference_samples, "seconds": round(s1 + s2, 4),
                            "noise_mae": round(noise, 6), "penumbra_width_px": round(ref_width, 3)},
              "rows": rows}
    with open(os.path.join(out_dir, "soft.json"), "w", encoding="utf-8") as f:
        json.dump(result, f, indent=2)
    with open(os.path.join(out_dir, "soft.md"), "w", encoding="utf-8") as f:
        f.write(f"# Soft shadows: {name}\n\n```\n{format_table(result)}\n```\n\n"
                "![error against samples](error_vs_samples.png) ![error against seconds](error_vs_seconds.png)\n")
    _charts(out_dir, result)
    return result


def _grey(visibility, domain):
    v = np.where(domain, np.clip(visibility, 0, 1), 0.5)
    return (np.repeat(v[..., None], 3, axis=2) * 255).astype(np.uint8)


def format_table(result):
    ref = result["reference"]
    lines = [f"reference: Cycles {ref['samples']} spp in {ref['seconds']:.2f} s, its own noise (MAE) "
             f"{ref['noise_mae']:.4f}, penumbra {ref['penumbra_width_px']:.2f} px",
             f"{'method':<15}{'samples':>8}{'seconds':>10}{'MAE':>10}{'penumbra px':>13}", "-" * 56]
    for r in result["rows"]:
        if r["mae"] is None:
            lines.append(f"{r['method']:<15}{r['samples']:>8}  {r['status']}: {r['reason']}")
            continue
        lines.append(f"{r['method']:<15}{r['samples']:>8}{r['seconds']:>10.3f}{r['mae']:>10.4f}"
                     f"{r['penumbra_width_px']:>13.2f}")
    return "\n".join(lines)


def _charts(out_dir, result):
    methods = list(dict.fromkeys(r["method"] for r in result["rows"]))
    for x_key, path, xlabel in (("samples", "error_vs_samples.png", "light samples (Cycles: samples per pixel)"),
                                ("seconds", "error_vs_seconds.png", "seconds")):
        with figure(os.path.join(out_dir, path)) as (fig, ax):
            for k, method in enumerate(methods):
                pts = [(r[x_key], r["mae"]) for r in result["rows"] if r["method"] == method and r["mae"] is not None]
                ax.plot([p[0] for p in pts], [max(p[1], 1e-5) for p in pts], marker="*" if method == "cycles" else "o",
                        color=f"C{k}", label=method)
            ax.axhline(max(result["reference"]["noise_mae"], 1e-5), color="grey", ls="--", lw=0.8,
                       label="the reference's own noise")
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel(xlabel)
            ax.set_ylabel("mean |visibility - reference|")
            ax.set_title(f"{result['scene']}: soft shadows")
            ax.grid(True, which="both", alpha=0.3)
            ax.legend(fontsize=7)


def torus_arrays(major=1.0, minor=0.35, segments=32, sides=12, centre=(0, 0, 0)):
    """A closed torus about z as ``(vertices (n, 3), triangles (m, 3))``, outward-facing:
    a caster whose shadow has a hole, so its samples' shadows are not convex."""
    a = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    b = np.linspace(0, 2 * np.pi, sides, endpoint=False)
    u, w = np.meshgrid(a, b, indexing="ij")
    r = major + minor * np.cos(w)
    vertices = np.stack([r * np.cos(u), r * np.sin(u), minor * np.sin(w)], -1).reshape(-1, 3) + np.asarray(centre)
    i, j = np.meshgrid(np.arange(segments), np.arange(sides), indexing="ij")
    a0, a1 = i * sides + j, ((i + 1) % segments) * sides + j
    b0, b1 = i * sides + (j + 1) % sides, ((i + 1) % segments) * sides + (j + 1) % sides
    faces = np.concatenate([np.stack([a0, a1, b1], -1).reshape(-1, 3), np.stack([a0, b1, b0], -1).reshape(-1, 3)])
    return vertices, faces.astype(np.int64)


def bench_penumbra(sample_counts=(16, 64, 256), segments=32, casters=("sphere", "torus"), log=print):
    """Seconds of ``umbra.ground_penumbra`` (every sample's ground shadow, then the umbra
    and penumbra) at each count of light samples, a sun of 5 degrees over a plane, for
    each caster: a UV sphere of ``segments`` (convex: the star-shaped path) and a torus
    of ``segments`` round (a shadow with a hole: the general path); each count's seconds
    over the first's, and the last count's over the first's.  Returns the rows."""
    import bpy

    from . import scene_build as sb
    from .blender_env import ensure_addon
    ensure_addon()
    rows = []
    log("| caster | samples | seconds | x of first | umbra pieces | penumbra pieces |")
    log("|---|---|---|---|---|---|")
    for caster in casters:
        scene = sb.empty_scene()
        sb.plane(scene, "Ground", 12.0)
        if caster == "torus":
            # Tilted a little so the hole's shadow is no ellipse of the samples' common axis.
            v, f = torus_arrays(1.0, 0.35, segments, 12, (0, 0, 1.5))
            tilt = math.radians(20.0)
            rot = np.array([[1, 0, 0], [0, math.cos(tilt), -math.sin(tilt)], [0, math.sin(tilt), math.cos(tilt)]])
            v = (v - [0, 0, 1.5]) @ rot.T + [0, 0, 1.5]
            sb.mesh_object(scene, "Ball", v, f)
        else:
            sb.uv_sphere(scene, "Ball", segments, segments // 2, 1.0, (0, 0, 1.5))
        sun = sb.sun(scene, "Sun", 50.0, 20.0)
        sun.data.angle = math.radians(5.0)
        first = None
        for n in sample_counts:
            scene.umbra.soft_samples = n
            start = time.perf_counter()
            bpy.ops.umbra.ground_penumbra()
            seconds = time.perf_counter() - start
            first = first or seconds
            umbra, penumbra = (bpy.data.objects.get(f"Ball {part}") for part in ("Umbra", "Penumbra"))
            row = {"caster": caster, "samples": n, "seconds": round(seconds, 4),
                   "umbra_faces": len(umbra.data.polygons) if umbra else 0,
                   "penumbra_faces": len(penumbra.data.polygons) if penumbra else 0}
            rows.append(row)
            log(f"| {caster} | {n} | {seconds:.3f} | {seconds / first:.1f} | {row['umbra_faces']} | "
                f"{row['penumbra_faces']} |")
    for caster in casters:
        mine = [r for r in rows if r["caster"] == caster]
        log(f"{caster}: {mine[-1]['samples']}/{mine[0]['samples']} samples take "
            f"{mine[-1]['seconds'] / mine[0]['seconds']:.1f}x the time")
    return rows
