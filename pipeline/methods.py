"""The shadow methods as the pipeline runs them: through the add-on's own operators."""
import time
from dataclasses import dataclass, field

import numpy as np

from addon.scene_read import reading_once


@dataclass
class MethodRun:
    """One method's outcome on one scene; ``shadow`` is ``(h, w) bool`` when status is ok."""

    method: str
    params: dict = field(default_factory=dict)
    status: str = "ok"
    reason: str = ""
    seconds_build: float = 0.0
    seconds_mask: float = 0.0
    shadow: np.ndarray = None
    #: ``[(shadow, seconds_mask)]`` from the cameras after the first, one build for all.
    views: list = field(default_factory=list)
    #: Tells apart the runs one method makes at several settings (``cycles_bake`` at each
    #: texture size): their masks are ``<method>_<variant>.png``.
    variant: str = ""

    @property
    def label(self):
        return f"{self.method}_{self.variant}" if self.variant else self.method


def _deselect_all(scene):
    for obj in scene.objects:
        obj.select_set(False)


def chosen_light(run, scene):
    """The light the methods use; with none, ``run`` is marked unsupported and None returned."""
    from addon import scene_read
    light = scene_read.chosen_light(scene)
    if light is None:
        run.status, run.reason = "unsupported", "the scene has no light"
    return light


def _other_views(scene, views, mask):
    """``[(shadow, seconds)]`` of ``mask()`` from each camera of ``views`` after the first."""
    from .views import looking_from
    out = []
    for camera in (views or [])[1:]:
        with looking_from(scene, camera):
            start = time.perf_counter()
            shadow = mask()[0]
            out.append((shadow, time.perf_counter() - start))
    return out


def _stage(run, stage, seconds):
    """A progress line for a stage that took over a second."""
    if seconds > 1.0:
        print(f"umbra: {run.method}: {stage} done ({seconds:.1f} s)", flush=True)


def _run_two_stages(run, build, mask, scene=None, views=None):
    """Time ``build()`` and ``mask(built)``, core calls that raise UmbraError; fill ``run``
    (and ``run.views`` from the further cameras of ``views``, with the same build)."""
    from addon.core.errors import UmbraError
    try:
        start = time.perf_counter()
        built = build()
        run.seconds_build = time.perf_counter() - start
        _stage(run, "build", run.seconds_build)
        start = time.perf_counter()
        run.shadow, info = mask(built)
        run.seconds_mask = time.perf_counter() - start
        _stage(run, "mask", run.seconds_mask)
        run.views = _other_views(scene, views, lambda: mask(built))
    except UmbraError as err:
        run.status, run.reason = "failed", str(err)
        return run
    run.params.update(info)
    return run


def _run_operator_method(run, context, problem, build, mask, views=None):
    """Time ``build()`` (an Umbra operator) and ``mask()``; fill ``run``'s status (and
    ``run.views`` from the further cameras of ``views``, with the same build)."""
    if problem:
        run.status, run.reason = "unsupported", problem
        return run
    start = time.perf_counter()
    try:
        build()
    except RuntimeError as err:
        run.status, run.reason = "failed", str(err).removeprefix("Error: ").strip()
        return run
    run.seconds_build = time.perf_counter() - start
    _stage(run, "build", run.seconds_build)
    from addon.core.errors import UmbraError
    start = time.perf_counter()
    try:
        run.shadow, info = mask(context.scene, context.evaluated_depsgraph_get())
        run.seconds_mask = time.perf_counter() - start
        _stage(run, "mask", run.seconds_mask)
        run.views = _other_views(context.scene, views,
                                 lambda: mask(context.scene, context.evaluated_depsgraph_get()))
    except UmbraError as err:
        run.status, run.reason, run.shadow = "failed", str(err), None
        return run
    run.params.update(info)
    return run


def ground_plane(context, size, views=None):
    """Ground-plane shadows: ``umbra.ground_shadow``, then its shadow meshes from the camera."""
    import bpy

    from addon.masks import ground_plane_mask
    from addon.operators.ground_shadow import ground_inputs
    settings = context.scene.umbra
    run = MethodRun("ground_plane", {
        "offset": round(settings.shadow_offset, 6),
        "horizon_limit_deg": round(float(np.degrees(settings.horizon_limit)), 4),
        "clip_to_ground": bool(settings.clip_to_ground),
    })
    _deselect_all(context.scene)
    # As umbra.render_mask does: the build and the mask share one read of the sources
    # (the ground search here and in the operator's poll and execute included).
    with reading_once():
        light, ground, _, problem = ground_inputs(context)
        if not problem:
            run.params.update(light=light.name, ground=ground.name)
        return _run_operator_method(run, context, problem, bpy.ops.umbra.ground_shadow,
                                    lambda scene, dg: ground_plane_mask(scene, dg, size), views)


def shadow_volume(context, size, views=None):
    """Shadow volumes: ``umbra.shadow_volume``, then the +1/-1 count from the camera."""
    import bpy

    from addon.masks import shadow_volume_mask
    from addon.operators.shadow_volume import volume_inputs
    settings = context.scene.umbra
    run = MethodRun("shadow_volume", {"infinite": bool(settings.volume_infinite),
                                      "count_setting": settings.volume_count.lower()})
    from addon import scene_read
    _deselect_all(context.scene)
    light, _, problem = volume_inputs(context)
    if not problem:
        run.params["light"] = light.name
    # As umbra.render_mask does: the build and the masks share one read of the sources.
    with scene_read.reading_once():
        return _run_operator_method(run, context, problem, bpy.ops.umbra.shadow_volume,
                                    lambda scene, dg: shadow_volume_mask(scene, dg, size,
                                                                         settings.volume_count.lower()), views)


def shadow_map(context, size, views=None):
    """Shadow maps: pass 1 (the light's depth, as ``umbra.shadow_map`` renders it) is the
    build, pass 2 (each camera point against the map) the mask."""
    from addon.masks import shadow_map_mask, shadow_map_pass1
    from addon.operators.shadow_map import map_inputs
    scene = context.scene
    settings = scene.umbra
    run = MethodRun("shadow_map", {"resolution": int(settings.map_resolution), "bias": round(settings.map_bias, 4),
                                   "slope_bias": round(settings.map_slope_bias, 4),
                                   "kernel": int(settings.map_kernel)})
    light_obj, problem = map_inputs(context)
    if problem:
        run.status, run.reason = "unsupported", problem
        return run
    run.params["light"] = light_obj.name
    depsgraph = context.evaluated_depsgraph_get()
    # Pass 1 and pass 2 share one read of the scene, as in umbra.render_mask.
    with reading_once():
        return _run_two_stages(run, lambda: shadow_map_pass1(scene, depsgraph),
                               lambda built: shadow_map_mask(scene, depsgraph, built[0], built[1], size),
                               scene, views)


def scanline(context, size, views=None):
    """Scan-line shadows: the light-centred preprocessing is the build (reusable for any
    view), the row-by-row render the mask."""
    from addon.masks import scanline_mask, scanline_preprocess
    scene = context.scene
    run = MethodRun("scanline")
    light = chosen_light(run, scene)
    if light is None:
        return run
    run.params["light"] = light.name
    depsgraph = context.evaluated_depsgraph_get()
    with reading_once():
        return _run_two_stages(run, lambda: scanline_preprocess(scene, depsgraph),
                               lambda prepared: scanline_mask(scene, depsgraph, prepared, size)[:2], scene, views)


def polygon_db(context, size, views=None):
    """The shadow polygon database: ``umbra.polygon_db`` is the build (once for every
    view), a raster of its fragments the mask.  The database is removed afterwards and
    its sources shown again, so the methods after it see the scene as it was."""
    import bpy

    from addon.database_view import PolygonDbView, polygon_db_mask
    from addon.operators.polygon_db import DB_COLLECTION, remove_database
    run = MethodRun("polygon_db", {"shade": round(context.scene.umbra.polygon_db_shade, 4)})
    light = chosen_light(run, context.scene)
    if light is None:
        return run
    run.params["light"] = light.name
    _deselect_all(context.scene)
    read = []  # the database is read once, by the first view, and reused by the others

    def mask(scene, depsgraph):
        if not read:
            read.append(PolygonDbView(scene, depsgraph))
        return polygon_db_mask(scene, depsgraph, size, read[0])
    try:
        run = _run_operator_method(run, context, "", bpy.ops.umbra.polygon_db, mask, views)
        coll = bpy.data.collections.get(DB_COLLECTION)
        if run.status == "ok" and coll is not None:
            run.params.update(pairs=int(coll.get("umbra_pairs", 0)), polygons=int(coll.get("umbra_polygons", 0)))
        return run
    finally:
        remove_database(context.scene)


def auto(context, size, views=None):
    """AUTO: the cheapest method exact for the scene (addon.core.auto), run as itself;
    the row is ``auto`` with ``params.chosen`` and ``params.why``."""
    from addon import scene_read
    from addon.auto_facts import scene_facts
    from addon.core.auto import choose_method

    from .reference import temporarily
    scene = context.scene
    run = MethodRun("auto")
    if chosen_light(run, scene) is None:
        return run
    # As umbra.render_mask does: the facts, the build and the masks share one read of
    # the source meshes.
    with scene_read.reading_once():
        from addon.core.errors import UmbraError
        start = time.perf_counter()
        try:
            choice = choose_method(scene_facts(scene, context.evaluated_depsgraph_get(), len(views or [None]), size))
        except UmbraError as err:
            run.status, run.reason = "failed", str(err)
            return run
        seconds = time.perf_counter() - start
        settings = [(scene.umbra, "map_resolution", choice.params["resolution"])] if "resolution" in choice.params \
            else []
        with temporarily(settings):
            chosen = METHODS[choice.method](context, size, views=views)
    chosen.method = "auto"
    chosen.params = {"chosen": choice.method, "why": choice.why, "choose_seconds": round(seconds, 6),
                     "estimates": {m: round(s, 4) for m, s in choice.estimates.items()}, **chosen.params}
    chosen.seconds_build += seconds
    return chosen


def _cycles_bake(context, size, views=None, bake_sizes=None):
    from .bake import BAKE_SIZES, cycles_bake
    return [cycles_bake(context, size, texels, views) for texels in (bake_sizes or BAKE_SIZES)]


def _cycles(context, size, samples=None):
    from .engines import CYCLES_SAMPLES, cycles
    return cycles(context, size, samples or CYCLES_SAMPLES)


def _workbench(context, size):
    from .engines import workbench
    return workbench(context, size)


def _eevee(context, size):
    from .engines import eevee
    return eevee(context, size)


METHODS = {
    "ground_plane": ground_plane,
    "shadow_volume": shadow_volume,
    "shadow_map": shadow_map,
    "scanline": scanline,
    "polygon_db": polygon_db,
    "auto": auto,
    "cycles_bake": _cycles_bake,
    "cycles": _cycles,
    "workbench": _workbench,
    "eevee": _eevee,
}

#: Methods run when none are named: all but EEVEE, whose first render compiles shaders
#: for tens of seconds, and Cycles' bakes, whose 4096-texel bake takes tens of seconds
#: per mesh (ask for them with --methods ...,eevee,cycles_bake).
DEFAULT_METHODS = ("ground_plane", "shadow_volume", "shadow_map", "scanline", "polygon_db", "workbench")
