"""The Cycles reference: which camera pixels the light reaches, from two renders."""
import os
import tempfile
import time
from dataclasses import dataclass

import numpy as np

from addon import compat
from addon.overrides import temporarily


@dataclass
class Reference:
    """``visibility`` ``(h, w)`` in [0, 1] (0 outside the domain); ``domain`` ``(h, w) bool``,
    the pixels the light reaches with shadows off; ``shadow`` = visibility below 0.5."""

    visibility: np.ndarray
    domain: np.ndarray
    seconds: float
    samples: int

    @property
    def shadow(self):
        return self.domain & (self.visibility < 0.5)


def _plain_world_and_material():
    import bpy
    world = bpy.data.worlds.get("Umbra Black World") or bpy.data.worlds.new("Umbra Black World")
    world.color = (0.0, 0.0, 0.0)
    bg = world.node_tree.nodes.get("Background") if world.node_tree else None
    if bg is not None:
        bg.inputs["Color"].default_value = (0.0, 0.0, 0.0, 1.0)
        bg.inputs["Strength"].default_value = 0.0
    mat = bpy.data.materials.get("Umbra Reference White") or bpy.data.materials.new("Umbra Reference White")
    bsdf = compat.node_tree(mat).nodes.get("Principled BSDF")
    if bsdf is not None:
        bsdf.inputs["Base Color"].default_value = (0.8, 0.8, 0.8, 1.0)
        bsdf.inputs["Roughness"].default_value = 1.0
        bsdf.inputs["Specular IOR Level"].default_value = 0.0
    return world, mat


def read_exr(path, width, height):
    import bpy
    image = bpy.data.images.load(path)
    try:
        pixels = np.empty(width * height * 4, dtype=np.float32)
        image.pixels.foreach_get(pixels)
    finally:
        bpy.data.images.remove(image)
    # Blender's rows run bottom-up; Umbra's images are top row first.
    return pixels.reshape(height, width, 4)[::-1, :, :3].mean(axis=2).astype(np.float64)


def cycles_settings(scene, samples):
    """The ``(owner, attribute, value)`` triples that make Cycles sample only what the
    shadow measures need, the same on every run: CPU, ``samples`` per pixel (or texel),
    no adaptive sampling, no denoising, no bounces, no light tree, and no light
    threshold (a dim light's samples would otherwise be dropped at random below the
    0.01 default, which speckles the ratio)."""
    cycles = scene.cycles
    return [(scene.render, "engine", 'CYCLES'), (cycles, "device", 'CPU'), (cycles, "samples", int(samples)),
            (cycles, "use_adaptive_sampling", False), (cycles, "use_denoising", False),
            (cycles, "max_bounces", 0), (cycles, "use_light_tree", False),
            (cycles, "light_sampling_threshold", 0.0)]


def only_light_settings(scene, light):
    """Triples that turn every light but ``light`` off for a render."""
    return [(obj, "hide_render", True) for obj in scene.objects if obj.type == 'LIGHT' and obj != light] \
        + [(light, "hide_render", False)]


def no_size_settings(light):
    """Triples that give ``light`` no size, for hard shadows: a sun's angle 0, a lamp's
    radius 0, an area light a millimetre across (of size 0 it emits nothing)."""
    if light.data.type == 'SUN':
        return [(light.data, "angle", 0.0)]
    if light.data.type == 'AREA':
        return [(light.data, "size", 1e-3), (light.data, "size_y", 1e-3)]
    return [(light.data, "shadow_soft_size", 0.0)]


def render_visibility(scene, light, size, samples=1, hidden=(), hard=True, seed=None, timings=None):
    """Render the light's visibility at every camera pixel with Cycles.

    Hard shadows at pixel centres, as ../shared/notes/bpy-facts.md sets out: sun angle
    (or light radius) 0, BOX filter of 0.01 px, no denoising or adaptive sampling, no
    bounces, a black world and one white diffuse material over every object, only
    ``light`` on.  One render with the light's shadows on, one with them off; their
    ratio is the visibility.  ``hidden`` objects are left out of both renders.
    ``hard=False`` keeps the light's size (soft shadows); ``seed`` sets Cycles' seed.
    ``timings``, a list, receives the seconds of each render (shadows on, then off).
    """
    settings = cycles_settings(scene, samples) + [
        (scene.render, "use_persistent_data", False),
        (scene.cycles, "pixel_filter_type", 'BOX'), (scene.cycles, "filter_width", 0.01),
    ]
    if seed is not None:
        settings.append((scene.cycles, "seed", int(seed)))
    visibility, domain, seconds, _ = render_ratio(scene, light, size, settings, hidden, hard=hard, timings=timings)
    return Reference(visibility, domain, seconds, samples)


def _sources_shown(hidden):
    """With a polygon database among the ``hidden`` outputs, the sources it stands in for
    are rendered again: a render of the user's scene shows them (a .blend saved after
    Build Polygon Database holds them hidden from renders)."""
    from addon.operators.polygon_db import DB_KIND, hidden_sources
    if not any(o.get("umbra_kind") == DB_KIND for o in hidden):
        return []
    return [(o, "hide_render", False) for o in hidden_sources()]


def render_ratio(scene, light, size, engine_settings, hidden=(), toggle=None, warmup=False, timings=None,
                 hard=True):
    """Render twice with ``engine_settings``, the light's shadows on and off; the ratio.

    Shared by the Cycles reference and the built-in engines compared against it: only
    ``light`` on (hard: sun angle or radius 0), a black world, one white diffuse material
    over everything, linear colour, 32-bit EXR.  ``toggle`` is the ``(owner, name)`` that
    switches shadows (default: the light's own ``use_shadow``).  With ``warmup``, one
    untimed render first (an engine's start-up, such as shader compilation).  ``timings``,
    a list, receives the seconds of each render (shadows on, then off).  ``hard=False``
    keeps the light's size (soft shadows).

    Returns ``(visibility (h, w), domain (h, w) bool, seconds of the two renders,
    warm-up seconds)``.
    """
    import bpy
    width, height = size
    world, material = _plain_world_and_material()
    render = scene.render
    settings = [
        (render, "resolution_x", width), (render, "resolution_y", height),
        (render, "resolution_percentage", 100), (render, "film_transparent", False),
        (scene, "world", world), (scene.view_layers[0], "material_override", material),
        (scene.view_settings, "view_transform", 'Standard'), (scene.view_settings, "look", 'None'),
        (scene.view_settings, "exposure", 0.0), (scene.view_settings, "gamma", 1.0),
        (render.image_settings, "file_format", 'OPEN_EXR'), (render.image_settings, "color_depth", '32'),
    ] + list(engine_settings)
    # Soft shadows (``hard=False``) keep the light's size.
    settings += (no_size_settings(light) if hard else []) + only_light_settings(scene, light)
    for obj in hidden:
        settings.append((obj, "hide_render", True))
    settings += _sources_shown(hidden)
    owner, name = toggle or (light.data, "use_shadow")
    warm = 0.0
    with tempfile.TemporaryDirectory(prefix="umbra_render_") as tmp, temporarily(settings):
        path = os.path.join(tmp, "render.exr")
        if warmup:
            start = time.perf_counter()
            with temporarily([(owner, name, False), (render, "filepath", path)]):
                bpy.ops.render.render(write_still=True)
            warm = time.perf_counter() - start
        start = time.perf_counter()
        images = {}
        for shadows in (True, False):
            one = time.perf_counter()
            with temporarily([(owner, name, shadows), (render, "filepath", path)]):
                bpy.ops.render.render(write_still=True)
            if timings is not None:
                timings.append(time.perf_counter() - one)
            images[shadows] = read_exr(path, width, height)
        seconds = time.perf_counter() - start
    lit, unshadowed = images[True], images[False]
    domain = unshadowed > 1e-6
    visibility = np.zeros_like(lit)
    np.divide(lit, unshadowed, out=visibility, where=domain)
    return np.clip(visibility, 0.0, 1.0), domain, seconds, warm
