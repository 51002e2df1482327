"""The Cycles reference: which camera pixels the light reaches, from two renders."""
import contextlib
import os
import tempfile
import time
from dataclasses import dataclass

import numpy as np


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


@contextlib.contextmanager
def temporarily(pairs):
    """Set ``(owner, attribute, value)`` triples, and put the old values back afterwards."""
    old = [(owner, name, getattr(owner, name)) for owner, name, _ in pairs]
    try:
        for owner, name, value in pairs:
            setattr(owner, name, value)
        yield
    finally:
        # Forward order: the file format must go back before its colour depth can.
        for owner, name, value in old:
            setattr(owner, name, value)


def _plain_world_and_material():
    import bpy
    world = bpy.data.worlds.get("Umbra Black World") or bpy.data.worlds.new("Umbra Black World")
    world.color = (0.0, 0.0, 0.0)
    bg = world.node_tree.nodes.get("Background") if world.node_tree else None
    if bg is not None:
        bg.inputs["Color"].default_value = (0.0, 0.0, 0.0, 1.0)
        bg.inputs["Strength"].default_value = 0.0
    mat = bpy.data.materials.get("Umbra Reference White") or bpy.data.materials.new("Umbra Reference White")
    bsdf = mat.node_tree.nodes.get("Principled BSDF")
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


def render_visibility(scene, light, size, samples=1, hidden=()):
    """Render the light's visibility at every camera pixel with Cycles.

    Hard shadows at pixel centres, as ../shared/notes/bpy-facts.md sets out: sun angle
    (or light radius) 0, BOX filter of 0.01 px, no denoising or adaptive sampling, no
    bounces, a black world and one white diffuse material over every object, only
    ``light`` on.  One render with the light's shadows on, one with them off; their
    ratio is the visibility.  ``hidden`` objects are left out of both renders.
    """
    width, height = size
    cycles, render = scene.cycles, scene.render
    settings = [
        (render, "engine", 'CYCLES'), (render, "use_persistent_data", False),
        (cycles, "device", 'CPU'), (cycles, "samples", samples), (cycles, "use_adaptive_sampling", False),
        (cycles, "use_denoising", False), (cycles, "pixel_filter_type", 'BOX'), (cycles, "filter_width", 0.01),
        (cycles, "max_bounces", 0), (cycles, "use_light_tree", False),
        # A dim light would otherwise be skipped at random (its samples terminated below
        # the 0.01 light threshold), which speckles the ratio.
        (cycles, "light_sampling_threshold", 0.0),
    ]
    visibility, domain, seconds, _ = render_ratio(scene, light, size, settings, hidden)
    return Reference(visibility, domain, seconds, samples)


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
    if not hard:
        pass  # the light keeps its size: soft shadows
    elif light.data.type == 'SUN':
        settings.append((light.data, "angle", 0.0))
    elif light.data.type == 'AREA':
        # An area light of size 0 emits nothing; a tiny one is a point light for shadows.
        settings += [(light.data, "size", 1e-3), (light.data, "size_y", 1e-3)]
    else:
        settings.append((light.data, "shadow_soft_size", 0.0))
    for obj in scene.objects:
        if obj.type == 'LIGHT' and obj != light:
            settings.append((obj, "hide_render", True))
    settings.append((light, "hide_render", False))
    for obj in hidden:
        settings.append((obj, "hide_render", True))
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
