"""Blender's own shadow renderers as methods of the comparison: the built-in alternatives a
Blender user would reach for, timed and scored like Umbra's methods."""
import os
import tempfile
import time

import numpy as np

from .methods import MethodRun
from .reference import read_exr, temporarily


def _outputs_hidden(scene):
    from addon.scene_read import is_umbra_output
    return [(o, "hide_render", True) for o in scene.objects if is_umbra_output(o)]


def workbench(context, size):
    """Workbench's stencil shadow volumes (workbench_shadow.cc).

    How the mask is made: Workbench ignores scene lights and casts its shadow from one
    direction, ``scene.display.light_direction``.  Set to the sun's direction towards the
    light, written as (x, z, -y) (Workbench's lighting space is y-up; checked against
    Cycles on flat casters, where the two masks agree pixel for pixel), with studio
    lighting, one grey colour, no specular, no anti-aliasing, shadow intensity 1, shadow
    focus 1 and shift 0.  It renders once with shadows and once without; shadow is a
    ratio below 0.5, as for the Cycles reference.  A point or spot light has no
    Workbench equivalent: the method is unsupported there.
    """
    import bpy

    from addon import scene_read
    scene = context.scene
    light_obj = scene_read.chosen_light(scene)
    run = MethodRun("workbench", {"engine": "BLENDER_WORKBENCH"})
    if light_obj is None:
        run.status, run.reason = "unsupported", "the scene has no light"
        return run
    if light_obj.data.type != 'SUN':
        run.status, run.reason = "unsupported", (
            f"Workbench shadows come from one direction only; the light is a {light_obj.data.type.lower()} light")
        return run
    l = scene_read.light_of(light_obj, context.evaluated_depsgraph_get()).vector
    width, height = size
    display, shading, render = scene.display, scene.display.shading, scene.render
    settings = [
        (render, "engine", 'BLENDER_WORKBENCH'), (render, "resolution_x", width),
        (render, "resolution_y", height), (render, "resolution_percentage", 100),
        (render, "film_transparent", False),
        (scene.view_settings, "view_transform", 'Standard'), (scene.view_settings, "look", 'None'),
        (scene.view_settings, "exposure", 0.0), (scene.view_settings, "gamma", 1.0),
        (render.image_settings, "file_format", 'OPEN_EXR'), (render.image_settings, "color_depth", '32'),
        (display, "render_aa", 'OFF'), (display, "light_direction", (l[0], l[2], -l[1])),
        (display, "shadow_focus", 1.0), (display, "shadow_shift", 0.0),
        (shading, "light", 'STUDIO'), (shading, "color_type", 'SINGLE'), (shading, "single_color", (0.8, 0.8, 0.8)),
        (shading, "show_specular_highlight", False), (shading, "show_cavity", False),
        (shading, "show_object_outline", False), (shading, "shadow_intensity", 1.0),
    ] + _outputs_hidden(scene)
    run.params.update(light_direction=[round(float(x), 6) for x in (l[0], l[2], -l[1])])
    with tempfile.TemporaryDirectory(prefix="umbra_workbench_") as tmp, temporarily(settings):
        path = os.path.join(tmp, "wb.exr")
        images = {}
        with temporarily([(render, "filepath", path), (shading, "show_shadows", False)]):
            # The first Workbench render of a process sets up its GPU context (about a
            # second here); that is start-up, not the method's cost.
            start = time.perf_counter()
            bpy.ops.render.render(write_still=True)
            run.params["warmup_seconds"] = round(time.perf_counter() - start, 4)
        start = time.perf_counter()
        for shadows in (True, False):
            with temporarily([(render, "filepath", path), (shading, "show_shadows", shadows)]):
                bpy.ops.render.render(write_still=True)
            images[shadows] = read_exr(path, width, height)
        run.seconds_mask = time.perf_counter() - start
    lit, unshadowed = images[True], images[False]
    domain = unshadowed > 1e-6
    ratio = np.divide(lit, unshadowed, out=np.ones_like(lit), where=domain)
    run.shadow = domain & (ratio < 0.5)
    return run
