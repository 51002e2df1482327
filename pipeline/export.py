"""``python -m pipeline export SCENE --out DIR``: a scene's baked shadows as ``scene.glb``
and ``viewer.html``, the page to send to someone without Blender.

The build is the add-on's operator (the polygon database, every receiver's shadows, or
the ground-plane shadows, the ground's only), the file is ``umbra.export_gltf``'s, and
the page is three.js (pinned in clients/package.json, bundled by ``make clients``) with
the .glb inlined, so it opens from disk with no network and no server.
"""
import base64
import json
import os

from .blender_env import ROOT

CLIENTS = os.path.join(ROOT, "clients")
BUNDLE = os.path.join(CLIENTS, "viewer.bundle.js")
METHODS = ("polygon_db", "ground_plane")


def build(context, method):
    """Run the add-on's build for ``method`` on the whole scene, as a user would."""
    import bpy
    for obj in context.scene.objects:
        obj.select_set(False)
    op = bpy.ops.umbra.polygon_db if method == "polygon_db" else bpy.ops.umbra.ground_shadow
    return op()


def viewer_html(glb_path):
    """The viewer page's text for the .glb at ``glb_path``."""
    from addon.core.errors import UmbraError
    if not os.path.exists(BUNDLE):
        raise UmbraError(f"{os.path.relpath(BUNDLE, ROOT)} is missing: run `make clients` (it needs node and npm).")
    with open(os.path.join(CLIENTS, "viewer.html.in"), encoding="utf-8") as f:
        page = f.read()
    with open(BUNDLE, encoding="utf-8") as f:
        script = f.read().replace("</script", "<\\/script")
    with open(os.path.join(CLIENTS, "node_modules", "three", "package.json"), encoding="utf-8") as f:
        version = json.load(f)["version"]
    with open(glb_path, "rb") as f:
        glb = base64.b64encode(f.read()).decode("ascii")
    return (page.replace("__THREE_VERSION__", version).replace("__GLB_BASE64__", glb)
            .replace("__VIEWER_JS__", script))


def export(scene_arg, out_dir, method="polygon_db", log=print):
    """Build ``method`` on the scene, write ``out_dir``/scene.glb and viewer.html; returns
    their paths."""
    import bpy

    from addon.core.errors import UmbraError
    from . import scenes
    from .blender_env import ensure_addon
    ensure_addon()
    if method not in METHODS:
        raise UmbraError(f"Unknown method {method}; known: {', '.join(METHODS)}.")
    name = scenes.load(scene_arg)
    os.makedirs(out_dir, exist_ok=True)
    log(f"[{name}] building {method} ...")
    try:
        build(bpy.context, method)
    except RuntimeError as err:
        raise UmbraError(f"The scene '{name}': {str(err).strip()}") from None
    glb = os.path.join(out_dir, "scene.glb")
    bpy.ops.umbra.export_gltf(filepath=glb)
    html = os.path.join(out_dir, "viewer.html")
    with open(html, "w", encoding="utf-8") as f:
        f.write(viewer_html(glb))
    log(f"[{name}] wrote {glb} and {html} (open it in a browser: drag to orbit)")
    return glb, html


def render_unshadowed(scene, light, size):
    """``(h, w)``: Cycles' render of ``scene`` as it is (its own materials) lit by
    ``light`` alone with its shadows off, at pixel centres, linear: how bright each visible
    point is before any shadow, so that a file with baked shadows, rendered so, shows them
    as the ratio to the same render of the scene without them."""
    import os as _os
    import tempfile

    import bpy

    from .reference import (_plain_world_and_material, cycles_settings, no_size_settings, only_light_settings,
                            read_exr)
    from addon.overrides import temporarily
    width, height = size
    world, _ = _plain_world_and_material()
    render = scene.render
    settings = cycles_settings(scene, 1) + [
        (render, "resolution_x", width), (render, "resolution_y", height), (render, "resolution_percentage", 100),
        (render, "film_transparent", False), (render, "use_persistent_data", False), (scene, "world", world),
        (scene.cycles, "pixel_filter_type", 'BOX'), (scene.cycles, "filter_width", 0.01),
        (scene.view_settings, "view_transform", 'Standard'), (scene.view_settings, "look", 'None'),
        (scene.view_settings, "exposure", 0.0), (scene.view_settings, "gamma", 1.0),
        (render.image_settings, "file_format", 'OPEN_EXR'), (render.image_settings, "color_depth", '32'),
        (light.data, "use_shadow", False),
    ] + no_size_settings(light) + only_light_settings(scene, light)
    with tempfile.TemporaryDirectory(prefix="umbra_export_") as tmp, temporarily(settings):
        path = _os.path.join(tmp, "render.exr")
        with temporarily([(render, "filepath", path)]):
            bpy.ops.render.render(write_still=True)
        return read_exr(path, width, height)


def view_of(scene):
    """What a fresh scene needs to look at a re-imported file as ``scene`` did: the camera's
    and the chosen light's settings, as plain values."""
    from addon import scene_read
    cam, light = scene.camera, scene_read.chosen_light(scene)
    keys = ("type", "lens", "sensor_width", "sensor_height", "sensor_fit", "shift_x", "shift_y", "clip_start",
            "clip_end", "ortho_scale")
    return {"camera": {k: getattr(cam.data, k) for k in keys}, "camera_matrix": [list(r) for r in cam.matrix_world],
            "light_type": light.data.type, "light_matrix": [list(r) for r in light.matrix_world],
            "light_energy": light.data.energy,
            "size": (scene.render.resolution_x, scene.render.resolution_y)}


def pose_view(scene, view):
    """Put a camera and a light as :func:`view_of` recorded them into ``scene``; returns the light."""
    import bpy
    from mathutils import Matrix
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    for k, v in view["camera"].items():
        setattr(cam.data, k, v)
    cam.matrix_world = Matrix(view["camera_matrix"])
    scene.collection.objects.link(cam)
    scene.camera = cam
    light = bpy.data.objects.new("Light", bpy.data.lights.new("Light", view["light_type"]))
    light.data.energy = view["light_energy"]
    light.matrix_world = Matrix(view["light_matrix"])
    scene.collection.objects.link(light)
    scene.render.resolution_x, scene.render.resolution_y = view["size"]
    return light
