"""Blender's own shadow renderers as methods of the comparison: the built-in alternatives a
Blender user would reach for, timed and scored like Umbra's methods."""
from addon import compat

from .methods import MethodRun, chosen_light
from .reference import render_ratio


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
    from addon import scene_read
    scene = context.scene
    run = MethodRun("workbench", {"engine": "BLENDER_WORKBENCH"})
    light_obj = chosen_light(run, scene)
    if light_obj is None:
        return run
    if light_obj.data.type != 'SUN':
        run.status, run.reason = "unsupported", (
            f"Workbench shadows come from one direction only; the light is a {light_obj.data.type.lower()} light")
        return run
    l = scene_read.light_of(light_obj, context.evaluated_depsgraph_get()).vector
    display, shading = scene.display, scene.display.shading
    direction = (float(l[0]), float(l[2]), float(-l[1]))
    settings = [
        (scene.render, "engine", 'BLENDER_WORKBENCH'),
        (display, "render_aa", 'OFF'), (display, "light_direction", direction),
        (display, "shadow_focus", 1.0), (display, "shadow_shift", 0.0),
        (shading, "light", 'STUDIO'), (shading, "color_type", 'SINGLE'), (shading, "single_color", (0.8, 0.8, 0.8)),
        (shading, "show_specular_highlight", False), (shading, "show_cavity", False),
        (shading, "show_object_outline", False), (shading, "shadow_intensity", 1.0),
    ]
    run.params.update(light_direction=[round(x, 6) for x in direction])
    return _finish(run, scene, light_obj, size, settings, (shading, "show_shadows"))


#: Cycles anchors of the atlas: samples per pixel, with Cycles' default pixel filter.
CYCLES_SAMPLES = (1, 4, 16, 64)


def cycles(context, size, samples=CYCLES_SAMPLES):
    """Cycles as a user renders it, one run per count of ``samples``: its default pixel
    filter (Blackman-Harris, 1.5 px) instead of the reference's point samples, no
    denoising, otherwise the reference's settings.  Seconds are the render with shadows
    alone, the one render a user would make; the mask is the two renders' ratio below
    0.5, as for the reference."""
    scene = context.scene
    runs = []
    for n in samples:
        run = MethodRun("cycles", {"engine": "CYCLES", "samples": int(n), "pixel_filter": "BLACKMAN_HARRIS",
                                   "filter_width": 1.5}, variant=f"{int(n)}spp")
        light_obj = chosen_light(run, scene)
        if light_obj is None:
            return [run]
        c = scene.cycles
        settings = [(scene.render, "engine", 'CYCLES'), (c, "device", 'CPU'), (c, "samples", int(n)),
                    (c, "use_adaptive_sampling", False), (c, "use_denoising", False),
                    (c, "pixel_filter_type", 'BLACKMAN_HARRIS'), (c, "filter_width", 1.5),
                    (c, "max_bounces", 0), (c, "use_light_tree", False)]
        timings = []
        visibility, domain, both, _ = render_ratio(scene, light_obj, size, settings, _outputs(scene),
                                                   timings=timings)
        run.seconds_mask = timings[0]
        run.params["seconds_both_renders"] = round(both, 4)
        run.shadow = domain & (visibility < 0.5)
        runs.append(run)
    return runs


def _outputs(scene):
    from addon.scene_read import is_umbra_output
    return [o for o in scene.objects if is_umbra_output(o)]


def eevee(context, size):
    """EEVEE's shadow maps (its virtual shadow maps), soft shadows off.

    How the mask is made: the same two renders as the Cycles reference (the light's
    shadows on and off, their ratio below 0.5 is shadow) with EEVEE: one sample per
    pixel, a pixel filter of 0, the light's radius or angle 0 with shadow jitter off
    and shadow filtering 0 (hard shadows), full shadow resolution.  The first EEVEE
    render of a process compiles its shaders (tens of seconds here); it is rendered once,
    untimed, and reported as ``params.warmup_seconds``.
    """
    scene = context.scene
    run = MethodRun("eevee", {"engine": "BLENDER_EEVEE"})
    light_obj = chosen_light(run, scene)
    if light_obj is None:
        return run
    eevee_settings = scene.eevee
    settings = [
        (scene.render, "engine", compat.EEVEE), (scene.render, "filter_size", 0.0),
        (eevee_settings, "taa_render_samples", 1), (eevee_settings, "use_shadows", True),
        (eevee_settings, "shadow_resolution_scale", 1.0),
        (light_obj.data, "use_shadow_jitter", False), (light_obj.data, "shadow_filter_radius", 0.0),
    ]
    return _finish(run, scene, light_obj, size, settings, None)


def _finish(run, scene, light_obj, size, settings, toggle):
    from addon.scene_read import is_umbra_output
    hidden = [o for o in scene.objects if is_umbra_output(o)]
    visibility, domain, seconds, warm = render_ratio(scene, light_obj, size, settings, hidden, toggle, warmup=True)
    run.seconds_mask = seconds
    run.params["warmup_seconds"] = round(warm, 4)
    run.shadow = domain & (visibility < 0.5)
    return run
