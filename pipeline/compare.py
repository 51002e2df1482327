"""``compare``: every requested method against the Cycles reference on one scene."""
import contextlib
import json
import os
import time

import numpy as np

from . import images, scenes
from .blender_env import ensure_addon
from .methods import DEFAULT_METHODS, METHODS
from .views import camera_views, looking_from, remove_orbits


def _metrics_row(run, reference, out_dir):
    from addon.core.metrics import compare_masks
    row = {"method": run.method, "params": run.params, "status": run.status, "reason": run.reason,
           "seconds_build": round(run.seconds_build, 6), "seconds_mask": round(run.seconds_mask, 6),
           "iou": None, "wrong_fraction": None, "max_edge_distance_px": None, "mask": None}
    if run.status != "ok":
        return row
    row.update(compare_masks(run.shadow, reference.shadow, reference.domain))
    row["mask"] = f"{run.label}.png"
    images.write_png(os.path.join(out_dir, row["mask"]), images.mask_image(run.shadow, reference.domain))
    images.write_png(os.path.join(out_dir, f"diff_{run.label}.png"),
                     images.diff_image(run.shadow, reference.shadow, reference.domain))
    return row


def _view_rows(runs, views, references, out_dir, context, size, log):
    """Results of the cameras after the first: ``[{camera, reference_seconds, methods}]``.

    Methods that take ``views`` built once and masked from every camera (``run.views``);
    the others (the render engines) run again from each camera."""
    out = []
    for k, (camera, reference) in enumerate(zip(views[1:], references[1:]), start=1):
        view_dir = os.path.join(out_dir, f"view_{k}")
        os.makedirs(view_dir, exist_ok=True)
        images.write_png(os.path.join(view_dir, "reference.png"),
                         images.mask_image(reference.shadow, reference.domain))
        rows, rerun = [], {}
        for run in runs:
            if run.status == "ok" and len(run.views) >= k:
                shadow, seconds = run.views[k - 1]
                again = type(run)(run.method, dict(run.params), seconds_mask=seconds, shadow=shadow,
                                  variant=run.variant)
            else:
                # Run again from this camera, once per method (a method may give several
                # runs, one per setting: take the one of the same variant).
                if run.method not in rerun:
                    with looking_from(context.scene, camera):
                        made = METHODS[run.method](context, size)
                    rerun[run.method] = made if isinstance(made, list) else [made]
                again = next((r for r in rerun[run.method] if r.variant == run.variant), rerun[run.method][0])
            row = _metrics_row(again, reference, view_dir)
            row = {key: row[key] for key in ("method", "params", "status", "reason", "seconds_build", "seconds_mask",
                                             "iou")}
            rows.append(row)
            if row["status"] == "ok":
                log(f"[view {k}: {camera.name}] {run.label}: IoU {row['iou']:.4f}, mask {row['seconds_mask']:.3f} s")
        out.append({"camera": camera.name, "reference_seconds": round(reference.seconds, 6), "methods": rows})
    return out


#: With repeats, a method that takes less than this many seconds in all keeps being run
#: (up to MAX_REPEATS times): a run of a few milliseconds is not at its steady speed
#: until the process has made a few (numpy's and the allocator's first large arrays,
#: Blender's first evaluation), for Cycles as for Umbra, so the fastest of a handful counts.
REPEAT_BUDGET = 0.5
MAX_REPEATS = 8


def run_method(method, context, size, views, bake_sizes=None, grid=None, repeats=1):
    """``[MethodRun]`` of ``method`` (see :func:`run_methods`)."""
    return run_methods([method], context, size, views, bake_sizes, grid, repeats)[method]


def run_methods(methods, context, size, views, bake_sizes=None, grid=None, repeats=1, log=None):
    """``{method: [MethodRun]}``: one run per setting of a method's ``grid`` (a list of
    ``{umbra setting: value}``, each run's variant naming its values), else as it comes.

    With ``repeats`` > 1 each is run at least that many times, and on while its runs add
    up to less than REPEAT_BUDGET seconds (at most MAX_REPEATS), and the fastest kept:
    timings of a few milliseconds move with whatever ran just before.  The repeats go in
    rounds, every method once a round, so that each method's runs are spread over the
    whole sequence and no method is timed only in the wake of another (a 4096-texel map
    or the database leave the process's memory in another state for what follows).
    ``log`` gets a line as each method starts and one with its first run's outcome.
    """
    import inspect

    jobs = []
    for method in methods:
        takes = inspect.signature(METHODS[method]).parameters
        options = {"views": views} if "views" in takes and len(views) > 1 else {}
        if "bake_sizes" in takes and bake_sizes:
            options["bake_sizes"] = tuple(bake_sizes)
        # A method that makes one run per sample count (the Cycles anchor) is repeated
        # per count, so that its one-sample run gets the repeats any quick method gets.
        counts = [None]
        if "samples" in takes and repeats > 1:
            from .engines import CYCLES_SAMPLES
            counts = [(n,) for n in CYCLES_SAMPLES]
        for settings in (grid or {}).get(method) or [None]:
            for count in counts:
                extra = dict(options, **({"samples": count} if count else {}))
                jobs.append({"method": method, "settings": settings, "options": extra, "best": None,
                             "done": 0, "spent": 0.0})

    def wants(job):
        return job["done"] < max(1, repeats) or (repeats > 1 and job["spent"] < REPEAT_BUDGET
                                                 and job["done"] < MAX_REPEATS)
    from addon.render_evaluation import as_rendered
    # Every method reads the scene as a render evaluates it, set once for all of them.
    with as_rendered(context) if context is not None else contextlib.nullcontext():
        _run_rounds(jobs, wants, context, size, log)
    out = {method: [] for method in methods}
    for job in jobs:
        for run in job["best"]:
            if repeats > 1:
                run.params["repeats"] = int(job["done"])
            out[job["method"]].append(run)
    return out


def _run_rounds(jobs, wants, context, size, log):
    """Run the jobs of :func:`run_methods` in rounds until none wants another run."""
    from .reference import temporarily
    started = set()
    while any(wants(job) for job in jobs):
        for job in jobs:
            if not wants(job):
                continue
            if log and job["method"] not in started:
                started.add(job["method"])
                log(f"{job['method']} ...")
            start = time.perf_counter()
            with temporarily([(context.scene.umbra, k, v) for k, v in (job["settings"] or {}).items()]):
                made = METHODS[job["method"]](context, size, **job["options"])
            job["spent"] += time.perf_counter() - start
            job["done"] += 1
            made = made if isinstance(made, list) else [made]
            for run in made:
                if job["settings"]:
                    run.variant = "_".join(str(v) for v in job["settings"].values())
            if log and job["done"] == 1:
                for run in made:
                    log(run)
            best = job["best"]
            job["best"] = made if best is None else [
                a if a.seconds_build + a.seconds_mask <= b.seconds_build + b.seconds_mask else b
                for a, b in zip(made, best)]


def check_reference(domain, name, camera=None):
    """EmptyReferenceError when the Cycles reference ``domain`` ``(h, w) bool`` (the pixels
    the light reaches with shadows off) is empty: every method would score 1.0 against it."""
    from addon.core.errors import EmptyReferenceError
    if not np.asarray(domain).any():
        where = f" from the camera '{camera}'" if camera else ""
        raise EmptyReferenceError(
            f"The Cycles reference of '{name}'{where} is empty: no pixel the camera sees is reached by the "
            "light, so there is nothing to score. Check that the receivers render (a saved polygon database "
            "hides them: remove it first), that the light points at them and that the camera sees them.")


def compare(scene_arg, out_dir, methods=None, resolution=None, samples=1, log=print, cameras=1, bake_sizes=None,
            grid=None, repeats=1):
    """Run ``methods`` on ``scene_arg`` (a built-in name or a .blend path) and write
    results.json, the masks, difference images, chart.png and report.html into ``out_dir``.

    With ``cameras`` > 1 the methods are also measured from further cameras (see
    pipeline.views): one build, a mask per camera, each against its own Cycles reference,
    in ``results["views"]`` and ``view_K/`` folders.

    ``bake_sizes`` are the texture sizes of ``cycles_bake`` (default 256, 1024, 4096);
    ``grid`` ``{method: [{umbra setting: value}]}`` runs a method once per setting;
    ``repeats`` runs each that many times and keeps the fastest.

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
    # An unreadable scene (NaN coordinates, a zero scale) is refused before the reference.
    scene_read.check_scene(scene, bpy.context.evaluated_depsgraph_get())
    os.makedirs(out_dir, exist_ok=True)

    log(f"[{name}] Cycles reference at {size[0]}x{size[1]}, {samples} spp ...")
    outputs = [o for o in scene.objects if scene_read.is_umbra_output(o)]
    reference = render_visibility(scene, light, size, samples, hidden=outputs)
    check_reference(reference.domain, name)
    images.write_png(os.path.join(out_dir, "reference.png"), images.mask_image(reference.shadow, reference.domain))
    views = camera_views(scene, cameras) if cameras > 1 else [scene.camera]
    references = [reference]
    for camera in views[1:]:
        log(f"[{name}] Cycles reference from camera {camera.name} ...")
        with looking_from(scene, camera):
            references.append(render_visibility(scene, light, size, samples, hidden=outputs))
            check_reference(references[-1].domain, name, camera.name)
    from addon.core.metrics import compare_masks

    def progress(item):
        if isinstance(item, str):
            log(f"[{name}] {item}")
        elif item.status == "ok":
            iou = compare_masks(item.shadow, reference.shadow, reference.domain)["iou"]
            log(f"[{name}] {item.label}: IoU {iou:.4f}, "
                f"build {item.seconds_build:.3f} s, mask {item.seconds_mask:.3f} s")
        else:
            log(f"[{name}] {item.label}: {item.status}: {item.reason}")
    rows, runs = [], []
    by_method = run_methods(methods, bpy.context, size, views, bake_sizes, grid, repeats, progress)
    for method in methods:
        for run in by_method[method]:
            runs.append(run)
            rows.append(_metrics_row(run, reference, out_dir))
            if repeats > 1 and run.status == "ok":
                log(f"[{name}] {run.label}, fastest of {run.params.get('repeats', 1)} runs: "
                    f"build {run.seconds_build:.3f} s, mask {run.seconds_mask:.3f} s")
    view_results = []
    if len(views) > 1:
        try:
            view_results = _view_rows(runs, views, references, out_dir, bpy.context, size, log)
        finally:
            remove_orbits()
    results = {
        "scene": name,
        "resolution": [int(size[0]), int(size[1])],
        "reference": {"engine": "CYCLES", "samples": int(samples), "seconds": round(reference.seconds, 6),
                      "light": light.name},
        "methods": rows,
    }
    if view_results:
        results["camera"] = views[0].name
        results["views"] = view_results
    with open(os.path.join(out_dir, "results.json"), "w", encoding="utf-8") as f:
        json.dump(results, f, indent=2)
    speed_accuracy_chart(os.path.join(out_dir, "chart.png"), rows, reference.seconds,
                         f"{name}: speed against accuracy")
    write_report(os.path.join(out_dir, "report.html"), results)
    return results
