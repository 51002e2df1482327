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

    from addon.camera_view import output_mask
    from addon.operators.ground_shadow import SHADOW_COLLECTION, SHADOW_KIND, ground_inputs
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
    shadows = [o for o in bpy.data.collections[SHADOW_COLLECTION].objects if o.get("umbra_kind") == SHADOW_KIND]
    run.shadow = output_mask(scene, context.evaluated_depsgraph_get(), shadows, size)
    run.seconds_mask = time.perf_counter() - start
    return run


METHODS = {
    "ground_plane": ground_plane,
}
