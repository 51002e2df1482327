"""``cycles_bake``: Cycles' own shadow bake (bake type SHADOW) as a method of the
comparison, so exact polygon fragments and baked textures stand side by side.

The build bakes each mesh's shadow into a texture of ``texels`` x ``texels``; a view
looks every camera pixel up in the texture of the surface it sees (nearest texel), so a
bake, like the polygon database, is made once and reused from any viewpoint.  Nothing of
the user's scene is changed: each mesh is baked through a temporary copy of its data
(a Smart UV Project layout and one image-texture material), and the originals are put
back before the views are masked.
"""
import time

import numpy as np

from .methods import MethodRun, chosen_light
from .reference import temporarily

BAKE_UV = "Umbra Bake"
#: Texture sizes the comparison runs, as issue 5 asks.
BAKE_SIZES = (256, 1024, 4096)


def _bake_settings(scene, light_obj):
    """Hard shadows from ``light_obj`` alone, one sample per texel, as the reference renders
    (a black world too: with a bright one, light samples of the world would speckle the
    shadow pass)."""
    from .reference import _plain_world_and_material, cycles_settings, no_size_settings, only_light_settings
    world, _ = _plain_world_and_material()
    return cycles_settings(scene, 1) + no_size_settings(light_obj) + only_light_settings(scene, light_obj) + [
        (scene.render.bake, "margin", 2), (scene.render.bake, "use_clear", True), (scene, "world", world)]


def _unwrap(context, objects):
    """Smart UV Project every object's (copied) data into the layer BAKE_UV; seconds."""
    import bpy
    start = time.perf_counter()
    view_layer = context.view_layer
    for obj in context.scene.objects:
        obj.select_set(obj in objects)
    view_layer.objects.active = objects[0]
    for obj in objects:
        layer = obj.data.uv_layers.new(name=BAKE_UV)
        # Both: the unwrap writes the active layer, the bake reads the active render one.
        obj.data.uv_layers.active = layer
        layer.active_render = True
    bpy.ops.object.mode_set(mode='EDIT')
    bpy.ops.mesh.select_all(action='SELECT')
    bpy.ops.uv.smart_project(angle_limit=1.15, island_margin=0.01, scale_to_bounds=False)
    bpy.ops.object.mode_set(mode='OBJECT')
    return time.perf_counter() - start


def _bake_material(name, image):
    import bpy
    from addon import compat
    material = bpy.data.materials.new(name)
    nodes = compat.node_tree(material).nodes
    node = nodes.new('ShaderNodeTexImage')
    node.image = image
    nodes.active = node
    return material


def bake_shadows(context, texels):
    """Bake the shadow of the chosen light into every render mesh.

    Returns ``(textures, uvs, seconds)``: ``textures`` ``{name: (texels, texels) float64}``
    (1 lit, 0 shadowed; row 0 at v = 0), ``uvs`` ``{name: (m, 3, 2) float64}`` the bake
    layout at each triangle's corners (in scene_read's triangle order), and ``seconds``
    ``{"unwrap": s, "bake": s}``.
    """
    import bpy

    from addon import scene_read
    from addon.operators.polygon_db import source_faces
    scene = context.scene
    light_obj = scene_read.chosen_light(scene)
    # A mesh's own surface gets a bake; instances have no texture space of their own, so
    # what an instancer places counts as lit in the mask (their shadows on the baked
    # meshes are baked all the same).
    depsgraph = context.evaluated_depsgraph_get()
    objects = [o for o in scene_read.render_meshes(scene) if o.type == 'MESH' and len(o.data.polygons)
               and scene_read.own_surface_shown(o) and not scene_read.places_instances(o, depsgraph)]
    if not objects:
        from addon.core.errors import UmbraError
        raise UmbraError("No mesh with faces to bake shadows into.")
    originals = {o.name: o.data for o in objects}
    made = []
    try:
        for obj in objects:
            obj.data = obj.data.copy()
            made.append(obj.data)
        unwrap = _unwrap(context, objects)
        images = {}
        for obj in objects:
            image = bpy.data.images.new(f"{obj.name} Umbra Bake", texels, texels, float_buffer=True)
            images[obj.name] = image
            obj.data.materials.clear()
            obj.data.materials.append(_bake_material(image.name, image))
        for obj in scene.objects:
            obj.select_set(obj in objects)
        depsgraph = context.evaluated_depsgraph_get()
        uvs = {}
        for obj in objects:
            faces = source_faces(obj, depsgraph)
            uvs[obj.name] = faces.uvs[BAKE_UV][faces.corners]
        with temporarily(_bake_settings(scene, light_obj)):
            start = time.perf_counter()
            bpy.ops.object.bake(type='SHADOW')
            bake = time.perf_counter() - start
        textures = {}
        for name, image in images.items():
            pixels = np.empty(texels * texels * 4, dtype=np.float32)
            image.pixels.foreach_get(pixels)
            textures[name] = pixels.reshape(texels, texels, 4)[:, :, 0].astype(np.float64)
    finally:
        for obj in objects:
            obj.data = originals[obj.name]
        for data in made:
            for material in list(data.materials):
                if material is not None and material.name.endswith("Umbra Bake"):
                    if material.node_tree:
                        for node in material.node_tree.nodes:
                            if node.type == 'TEX_IMAGE' and node.image is not None:
                                bpy.data.images.remove(node.image)
                    bpy.data.materials.remove(material)
            bpy.data.meshes.remove(data)
    return textures, uvs, {"unwrap": unwrap, "bake": bake}


def bake_mask(scene, depsgraph, textures, uvs, size):
    """``(h, w) bool``: each camera pixel's surface point looked up (nearest texel) in the
    baked texture of its object; pixels on surfaces without a bake count as lit."""
    from addon import scene_read
    from addon.camera_view import visible_surface
    objects = scene_read.camera_meshes(scene)
    seen = visible_surface(scene, depsgraph, objects, size)
    covered, face, owners, weights = seen.covered, seen.face, seen.owners, seen.weights
    layout = np.concatenate([uvs.get(o.name, np.full((np.sum(owners == i), 3, 2), np.nan))
                             for i, o in enumerate(objects)])
    uv = np.einsum("pj,pjk->pk", weights, layout[face])
    value = np.ones(len(face))
    for i, obj in enumerate(objects):
        texture = textures.get(obj.name)
        here = (owners[face] == i) & np.isfinite(uv).all(axis=1)
        if texture is None or not here.any():
            continue
        n = texture.shape[0]
        col = np.clip((uv[here, 0] * n).astype(np.int64), 0, n - 1)
        row = np.clip((uv[here, 1] * n).astype(np.int64), 0, n - 1)
        value[here] = texture[row, col]
    shadow = np.zeros(len(covered), dtype=bool)
    shadow[covered] = value < 0.5
    width, height = size
    return shadow.reshape(height, width)


def cycles_bake(context, size, texels=1024, views=None):
    """Method ``cycles_bake``: the bake is the build (once for every view), the texture
    lookup from each camera the mask."""
    from .methods import _other_views
    scene = context.scene
    run = MethodRun("cycles_bake", {"texels": int(texels), "engine": "CYCLES", "bake_type": "SHADOW"},
                    variant=str(int(texels)))
    if chosen_light(run, scene) is None:
        return run
    from addon.core.errors import UmbraError
    try:
        textures, uvs, seconds = bake_shadows(context, texels)
    except UmbraError as err:
        run.status, run.reason = "failed", str(err)
        return run
    run.seconds_build = seconds["bake"]
    run.params["unwrap_seconds"] = round(seconds["unwrap"], 4)
    depsgraph = context.evaluated_depsgraph_get()
    start = time.perf_counter()
    run.shadow = bake_mask(scene, depsgraph, textures, uvs, size)
    run.seconds_mask = time.perf_counter() - start
    run.views = _other_views(scene, views,
                             lambda: (bake_mask(scene, context.evaluated_depsgraph_get(), textures, uvs, size), {}))
    return run
