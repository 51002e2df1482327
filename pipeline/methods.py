"""The shadow methods as the pipeline runs them: through the add-on's own operators."""
import time
from dataclasses import dataclass, field

import numpy as np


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


def _deselect_all(scene):
    for obj in scene.objects:
        obj.select_set(False)


def ground_plane(context, size):
    """Ground-plane shadows: ``umbra.ground_shadow``, then its shadow meshes from the camera."""
    import bpy

    from addon.masks import ground_plane_mask
    from addon.operators.ground_shadow import ground_inputs
    scene = context.scene
    settings = scene.umbra
    run = MethodRun("ground_plane", {
        "offset": round(settings.shadow_offset, 6),
        "horizon_limit_deg": round(float(np.degrees(settings.horizon_limit)), 4),
        "clip_to_ground": bool(settings.clip_to_ground),
    })
    _deselect_all(scene)
    light, ground, casters, problem = ground_inputs(context)
    if problem:
        run.status, run.reason = "unsupported", problem
        return run
    run.params.update(light=light.name, ground=ground.name)
    start = time.perf_counter()
    try:
        bpy.ops.umbra.ground_shadow()
    except RuntimeError as err:
        run.status, run.reason = "failed", str(err).removeprefix("Error: ").strip()
        return run
    run.seconds_build = time.perf_counter() - start
    start = time.perf_counter()
    run.shadow, _ = ground_plane_mask(scene, context.evaluated_depsgraph_get(), size)
    run.seconds_mask = time.perf_counter() - start
    return run


def shadow_volume(context, size):
    """Shadow volumes: ``umbra.shadow_volume``, then the +1/-1 count from the camera."""
    import bpy

    from addon.masks import shadow_volume_mask
    from addon.operators.shadow_volume import volume_inputs
    scene = context.scene
    settings = scene.umbra
    run = MethodRun("shadow_volume", {"infinite": bool(settings.volume_infinite),
                                      "count_setting": settings.volume_count.lower()})
    _deselect_all(scene)
    light, casters, problem = volume_inputs(context)
    if problem:
        run.status, run.reason = "unsupported", problem
        return run
    run.params["light"] = light.name
    start = time.perf_counter()
    try:
        bpy.ops.umbra.shadow_volume()
    except RuntimeError as err:
        run.status, run.reason = "failed", str(err).removeprefix("Error: ").strip()
        return run
    run.seconds_build = time.perf_counter() - start
    start = time.perf_counter()
    run.shadow, info = shadow_volume_mask(scene, context.evaluated_depsgraph_get(), size,
                                          settings.volume_count.lower())
    run.seconds_mask = time.perf_counter() - start
    run.params.update(info)
    return run


def _workbench(context, size):
    from .engines import workbench
    return workbench(context, size)


METHODS = {
    "ground_plane": ground_plane,
    "shadow_volume": shadow_volume,
    "workbench": _workbench,
}
