"""``python -m pipeline texture SCENE --out DIR``: every baked (S, O) UV layer against the
exact mapping, per pixel, rendered with Cycles; each S mapping's INTERMEDIATE bake against
Cycles' own Image Texture projection (a reference that shares none of the bake's code),
both seen through one texel image; and how fine a mesh each mapping needs."""
import json
import os
import tempfile
import time

import numpy as np

from .charts import figure

#: UV errors are given in texels of a texture this size.
TEXELS = 1024


def texture_report(scene_arg, out_dir, size=None, levels=(8, 16, 32, 64, 128), objects=None, s_maps=None,
                   o_maps=None, log=print):
    """Bake every (S, O) pair on every mesh of the scene and score it; write texture.json,
    texture.md, charts and a few UV images into ``out_dir``.  Returns the result dict.

    ``objects``, ``s_maps`` and ``o_maps`` narrow the run (names), for quick checks.
    """
    import bpy

    from addon import scene_read
    from addon.core.texture_map import O_MAPS, S_MAPS

    from . import scenes
    from .blender_env import ensure_addon
    ensure_addon()
    name = scenes.load(scene_arg)
    scene = bpy.context.scene
    if scene.camera is None:
        from addon.core.errors import UmbraError
        raise UmbraError(f"The scene '{name}' has no camera: the texture comparison renders from it.")
    size = tuple(size) if size else (160, 120)
    os.makedirs(out_dir, exist_ok=True)
    meshes = [o for o in scene_read.render_meshes(scene)
              if o.type == 'MESH' and (o.name in objects if objects else len(o.data.polygons) > 1)]
    depsgraph = bpy.context.evaluated_depsgraph_get()
    for obj in meshes:
        # Refused before any work (NaN coordinates, a zero scale), as the readers refuse them.
        scene_read.world_mesh(obj, depsgraph)
    rows, blender, cycles_rows = [], [], []
    for obj in meshes:
        blender += blender_agreement(bpy, scene, obj)
        cycles_rows += cycles_projection_agreement(bpy, scene, obj, size,
                                                   [m for m in (s_maps or S_MAPS) if m in CYCLES_PROJECTIONS])
        for r in cycles_rows[-len(s_maps or S_MAPS):]:
            log(f"[{name}] {obj.name} {r['s_map']} vs Cycles {r['cycles_projection']}: mean {r['mean_texels']:.2f}, "
                f"median {r['median_texels']:.2f}, > 32 texels {100 * r['over_32_fraction']:.2f}%")
        for s_map in s_maps or S_MAPS:
            for o_map in o_maps or O_MAPS:
                rows.append(_score_pair(bpy, scene, obj, s_map, o_map, size, out_dir))
                log(f"[{name}] {obj.name} {s_map} {o_map}: mean {rows[-1]['mean_texels']:.2f}, "
                    f"p99 {rows[-1]['p99_texels']:.2f} texels")
    levels_rows = _subdivision_sweep(bpy, scene, levels, size, o_maps or O_MAPS, log)
    result = {"scene": name, "resolution": list(size), "texels": TEXELS, "pairs": rows, "levels": levels_rows,
              "blender": blender, "cycles_projection": cycles_rows}
    with open(os.path.join(out_dir, "texture.json"), "w", encoding="utf-8") as f:
        json.dump(result, f, indent=2)
    with open(os.path.join(out_dir, "texture.md"), "w", encoding="utf-8") as f:
        f.write(format_table(rows) + "\n\n" + format_blender(blender) + "\n\n" + format_cycles(cycles_rows) + "\n")
    _charts(out_dir, result)
    return result


def _score_pair(bpy, scene, obj, s_map, o_map, size, out_dir):
    for other in scene.objects:
        other.select_set(other == obj)
    bpy.context.view_layer.objects.active = obj
    start = time.perf_counter()
    bpy.ops.umbra.bake_uv(s_map=s_map, o_map=o_map)
    seconds = time.perf_counter() - start
    from addon.operators.bake_uv import layer_name
    layer = layer_name(s_map, o_map)
    baked, seen = render_uv(bpy, scene, obj, layer, size)
    exact, covered = exact_uv(bpy, scene, obj, s_map, o_map, size)
    both = seen & covered
    err = uv_error(baked[both], exact[both])
    obj.data.uv_layers.remove(obj.data.uv_layers[layer])
    if s_map == "SPHERE" and o_map in ("NORMAL", "REFLECTION") and obj.name == "Sphere":
        from .images import write_png
        for tag, uv in (("baked", baked), ("exact", exact)):
            img = np.zeros(baked.shape[:2] + (3,), np.uint8)
            img[both, 0] = (np.mod(uv[both, 0], 1.0) * 255).astype(np.uint8)
            img[both, 1] = (np.clip(uv[both, 1], 0, 1) * 255).astype(np.uint8)
            write_png(os.path.join(out_dir, f"uv_{obj.name}_{s_map}_{o_map}_{tag}.png"), img)
    return {"object": obj.name, "s_map": s_map, "o_map": o_map, "corners": len(obj.data.loops),
            "bake_seconds": round(seconds, 5), "pixels": int(both.sum()),
            "mean_texels": round(float(err.mean()) if len(err) else 0.0, 4),
            "p99_texels": round(float(np.percentile(err, 99)) if len(err) else 0.0, 4)}


def uv_error(a, b):
    """Per-pixel UV distance in texels of a TEXELS texture, u taken modulo 1."""
    du = np.abs(np.mod(a[:, 0] - b[:, 0] + 0.5, 1.0) - 0.5)
    dv = np.abs(a[:, 1] - b[:, 1])
    return np.hypot(du, dv) * TEXELS


def render_uv(bpy, scene, obj, layer, size):
    """Cycles' view of ``obj`` alone with its UV layer ``layer`` as emission colour:
    ``(uv (h, w, 2), seen (h, w) bool)``, top row first."""
    def build(nodes, links):
        uvmap = nodes.new("ShaderNodeUVMap")
        uvmap.uv_map = layer
        return uvmap.outputs["UV"]
    return _render_emission(bpy, scene, obj, size, build)


def _render_emission(bpy, scene, obj, size, build):
    """Cycles' view of ``obj`` alone, its material an emission of the colour socket that
    ``build(nodes, links)`` returns: ``(rg (h, w, 2), seen (h, w) bool)``, top row first."""
    from .reference import temporarily
    from addon import compat
    mat = bpy.data.materials.new("Umbra UV probe")
    tree = compat.node_tree(mat)
    nodes, links = tree.nodes, tree.links
    nodes.clear()
    out, emit = nodes.new("ShaderNodeOutputMaterial"), nodes.new("ShaderNodeEmission")
    links.new(build(nodes, links), emit.inputs["Color"])
    links.new(emit.outputs["Emission"], out.inputs["Surface"])
    width, height = size
    cycles, render = scene.cycles, scene.render
    settings = [(render, "engine", 'CYCLES'), (render, "resolution_x", width), (render, "resolution_y", height),
                (render, "resolution_percentage", 100), (render, "film_transparent", True),
                (cycles, "samples", 1), (cycles, "pixel_filter_type", 'BOX'), (cycles, "filter_width", 0.01),
                (cycles, "use_denoising", False), (cycles, "use_adaptive_sampling", False),
                (scene.view_layers[0], "material_override", mat),
                (scene.view_settings, "view_transform", 'Standard'), (scene.view_settings, "look", 'None'),
                (render.image_settings, "file_format", 'OPEN_EXR'), (render.image_settings, "color_depth", '32'),
                (render.image_settings, "color_mode", 'RGBA')]
    settings += [(o, "hide_render", o != obj) for o in scene.objects if o.type != 'CAMERA']
    with tempfile.TemporaryDirectory(prefix="umbra_uv_") as tmp, temporarily(settings):
        path = os.path.join(tmp, "uv.exr")
        with temporarily([(render, "filepath", path)]):
            bpy.ops.render.render(write_still=True)
        image = bpy.data.images.load(path)
        px = np.empty(width * height * 4, dtype=np.float32)
        image.pixels.foreach_get(px)
        bpy.data.images.remove(image)
    bpy.data.materials.remove(mat)
    px = px.reshape(height, width, 4)[::-1]
    return px[..., :2].astype(np.float64), px[..., 3] > 0.5


#: Umbra's S mappings and the Image Texture projection of Cycles' that is each of them
#: with the INTERMEDIATE O mapping (the intermediate surface's own normal lines).
CYCLES_PROJECTIONS = {"PLANE": 'FLAT', "CYLINDER": 'TUBE', "SPHERE": 'SPHERE', "BOX": 'BOX'}


def texel_image(bpy, texels=TEXELS):
    """A float image whose every texel holds its own centre (u, v) in red and green: a
    texture seen through it tells which texel a render read."""
    name = f"Umbra texel probe {texels}"
    image = bpy.data.images.get(name)
    if image is None:
        image = bpy.data.images.new(name, texels, texels, float_buffer=True)
        image.colorspace_settings.name = 'Non-Color'
        centres = (np.arange(texels) + 0.5) / texels
        px = np.zeros((texels, texels, 4), dtype=np.float32)
        px[..., 0] = centres[None, :]
        px[..., 1] = centres[:, None]  # row 0 is the image's bottom, v = 0
        px[..., 3] = 1.0
        image.pixels.foreach_set(px.ravel())
    return image


def _image_node(nodes, image, projection='FLAT'):
    tex = nodes.new("ShaderNodeTexImage")
    tex.image, tex.interpolation, tex.extension = image, 'Closest', 'REPEAT'
    tex.projection, tex.projection_blend = projection, 0.0
    return tex


def enclosing_mapping(s_map, local_vertices, factor=1.1):
    """Location and scale of a Mapping node that takes Object coordinates into the [0, 1]
    box Cycles' projections read, for the intermediate surface Umbra's bake fits
    (README: bounding sphere, cylinder about z or box of the object, times ``factor``;
    a plane over the bounding rectangle).  Worked out here from the vertices, apart
    from the bake's code, so the reference does not share its arithmetic."""
    v = np.asarray(local_vertices, dtype=np.float64)
    lo, hi = v.min(axis=0), v.max(axis=0)
    centre = 0.5 * (lo + hi)
    d = v - centre
    if s_map == "SPHERE":
        half = np.full(3, np.sqrt((d * d).sum(axis=1)).max())
    elif s_map == "CYLINDER":
        half = np.array([np.hypot(d[:, 0], d[:, 1]).max()] * 2 + [np.abs(d[:, 2]).max()])
    else:
        half = 0.5 * (hi - lo)
    half = np.maximum(half * factor, 1e-6 * float(np.linalg.norm(hi - lo)) + 1e-30)
    # unit = (p - centre) / half; Cycles wants (unit + 1) / 2.
    return 0.5 - centre / (2.0 * half), 1.0 / (2.0 * half)


def render_texels(bpy, scene, obj, size, layer=None, s_map=None):
    """The texel of :func:`texel_image` Cycles shows at each pixel of ``obj``: through the
    UV layer ``layer``, or (``s_map``) through Cycles' own projection of that S mapping
    on Object coordinates.  ``(texel (h, w, 2) int64, seen (h, w) bool)``."""
    image = texel_image(bpy)

    def build(nodes, links):
        if layer is not None:
            uvmap = nodes.new("ShaderNodeUVMap")
            uvmap.uv_map = layer
            tex = _image_node(nodes, image)
            links.new(uvmap.outputs["UV"], tex.inputs["Vector"])
            return tex.outputs["Color"]
        positions = np.empty(len(obj.data.vertices) * 3)
        obj.data.vertices.foreach_get("co", positions)
        location, scale = enclosing_mapping(s_map, positions.reshape(-1, 3))
        coords, mapping = nodes.new("ShaderNodeTexCoord"), nodes.new("ShaderNodeMapping")
        mapping.vector_type = 'POINT'
        mapping.inputs["Location"].default_value = tuple(location)
        mapping.inputs["Scale"].default_value = tuple(scale)
        tex = _image_node(nodes, image, CYCLES_PROJECTIONS[s_map])
        links.new(coords.outputs["Object"], mapping.inputs["Vector"])
        links.new(mapping.outputs["Vector"], tex.inputs["Vector"])
        return tex.outputs["Color"]
    rg, seen = _render_emission(bpy, scene, obj, size, build)
    texel = np.clip(np.floor(rg * TEXELS), 0, TEXELS - 1).astype(np.int64)
    return texel, seen


def texel_error(a, b):
    """Distance in texels between texel indices ``a`` and ``b`` ``(k, 2)``, both axes
    taken round the texture (it repeats)."""
    d = np.abs(a - b)
    d = np.minimum(d, TEXELS - d)
    return np.hypot(d[:, 0], d[:, 1])


def cycles_projection_agreement(bpy, scene, obj, size, s_maps=None):
    """Each S mapping baked with INTERMEDIATE against Cycles' own Image Texture projection
    (FLAT, TUBE, SPHERE, BOX on Object coordinates through a Mapping), both rendered
    through the same texel image: one row per S mapping with the texel error's mean,
    median, p99 and the fraction of pixels more than 32 texels off."""
    from addon.operators.bake_uv import layer_name
    rows = []
    for s_map in s_maps or CYCLES_PROJECTIONS:
        for other in scene.objects:
            other.select_set(other == obj)
        bpy.context.view_layer.objects.active = obj
        bpy.ops.umbra.bake_uv(s_map=s_map, o_map="INTERMEDIATE")
        layer = layer_name(s_map, "INTERMEDIATE")
        baked, seen_baked = render_texels(bpy, scene, obj, size, layer=layer)
        theirs, seen_theirs = render_texels(bpy, scene, obj, size, s_map=s_map)
        obj.data.uv_layers.remove(obj.data.uv_layers[layer])
        both = seen_baked & seen_theirs
        err = texel_error(baked[both], theirs[both])
        rows.append({"object": obj.name, "s_map": s_map, "o_map": "INTERMEDIATE",
                     "cycles_projection": CYCLES_PROJECTIONS[s_map], "pixels": int(both.sum()),
                     "mean_texels": round(float(err.mean()) if len(err) else 0.0, 4),
                     "median_texels": round(float(np.median(err)) if len(err) else 0.0, 4),
                     "p99_texels": round(float(np.percentile(err, 99)) if len(err) else 0.0, 4),
                     "over_32_fraction": round(float((err > 32).mean()) if len(err) else 0.0, 5)})
    return rows


def format_cycles(rows):
    lines = ["| object | S (INTERMEDIATE) | Cycles projection | pixels | mean texels | median texels | p99 texels | "
             "> 32 texels |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['object']} | {r['s_map']} | {r['cycles_projection']} | {r['pixels']} | "
                     f"{r['mean_texels']:.2f} | {r['median_texels']:.2f} | {r['p99_texels']:.2f} | "
                     f"{100 * r['over_32_fraction']:.2f}% |")
    return "\n".join(lines)


def exact_uv(bpy, scene, obj, s_map, o_map, size):
    """The mapping evaluated exactly at each pixel's surface point (Umbra's rasterizer gives
    the point and its face; the normal is the corner normals' barycentric blend)."""
    from addon import scene_read
    from addon.core.projection import apply_homogeneous
    from addon.core.raster import rasterize, to_clip
    from addon.core.texture_map import enclosing_surface, o_map as o_mapping, s_map as s_mapping
    depsgraph = bpy.context.evaluated_depsgraph_get()
    mesh = obj.data
    mesh.calc_loop_triangles()
    n_tri = len(mesh.loop_triangles)
    tri_loops = np.empty(n_tri * 3, dtype=np.int32)
    mesh.loop_triangles.foreach_get("loops", tri_loops)
    tri_loops = tri_loops.reshape(-1, 3)
    corner_vert = np.empty(len(mesh.loops), dtype=np.int32)
    mesh.loops.foreach_get("vertex_index", corner_vert)
    co = np.empty(len(mesh.vertices) * 3)
    mesh.vertices.foreach_get("co", co)
    co = co.reshape(-1, 3)
    normals = np.empty(len(mesh.loops) * 3)
    mesh.corner_normals.foreach_get("vector", normals)
    normals = normals.reshape(-1, 3)
    matrix = scene_read.matrix_to_numpy(obj.matrix_world)
    world = apply_homogeneous(matrix[:3], co)
    faces = corner_vert[tri_loops]
    cam = scene_read.camera_matrix(scene, depsgraph, size)
    raster = rasterize(to_clip(cam, world), faces, size[0], size[1])
    covered = raster.covered
    rows, cols = np.nonzero(covered)
    ndc = np.column_stack([(cols + 0.5) / size[0] * 2 - 1, 1 - (rows + 0.5) / size[1] * 2, raster.depth[rows, cols]])
    p = apply_homogeneous(np.linalg.inv(cam), ndc)
    p = p[:, :3] / p[:, 3:]
    tri = raster.face[rows, cols]
    a, b, c = world[faces[tri, 0]], world[faces[tri, 1]], world[faces[tri, 2]]
    n_face = np.cross(b - a, c - a)
    area = np.einsum("ij,ij->i", n_face, n_face)
    w1 = np.einsum("ij,ij->i", np.cross(p - a, c - a), n_face) / area
    w2 = np.einsum("ij,ij->i", np.cross(b - a, p - a), n_face) / area
    w0 = 1.0 - w1 - w2
    corner_n = normals[tri_loops[tri]]
    n = w0[:, None] * corner_n[:, 0] + w1[:, None] * corner_n[:, 1] + w2[:, None] * corner_n[:, 2]
    n = n @ np.linalg.inv(matrix[:3, :3])
    surface = enclosing_surface(s_map, co, matrix, 1.1)
    centroid = apply_homogeneous(matrix[:3], co.mean(axis=0)[None])[0]
    eye = scene_read.matrix_to_numpy(scene.camera.matrix_world)[:3, 3]
    q, axis, _ = o_mapping(o_map, surface, p, n, centroid, eye)
    uv = np.zeros(covered.shape + (2,))
    uv[rows, cols] = s_mapping(s_map, q, axis)
    return uv, covered


def _subdivision_sweep(bpy, scene, levels, size, o_maps, log):
    """UV error and bake seconds of SPHERE with each O mapping on ever finer UV spheres."""
    from . import scene_build as sb
    rows = []
    for segments in levels:
        obj = sb.uv_sphere(scene, f"Probe {segments}", segments, max(3, segments // 2), 0.9, (0.0, 0.0, 1.0))
        for o_map in o_maps:
            row = _score_pair(bpy, scene, obj, "SPHERE", o_map, size, tempfile.gettempdir())
            row["segments"] = segments
            rows.append(row)
        log(f"subdivision {segments}: " + ", ".join(f"{r['o_map']} {r['mean_texels']:.2f}"
                                                   for r in rows[-len(o_maps):]))
        mesh = obj.data
        bpy.data.objects.remove(obj)
        bpy.data.meshes.remove(mesh)
    return rows


#: Blender's own UV projections and the Umbra S mapping each implements.
BLENDER_OPS = (("sphere_project", "SPHERE"), ("cylinder_project", "CYLINDER"), ("cube_project", "BOX"))


def blender_agreement(bpy, scene, obj):
    """Blender's uv.sphere_project, cylinder_project and cube_project on ``obj`` against
    Umbra's CENTROID and INTERMEDIATE bakes of the same S mapping: seconds (the operator,
    and with the edit-mode round trip a script needs) and UV agreement per corner."""
    from addon.operators.bake_uv import layer_name
    rows = []
    for op_name, s_map in BLENDER_OPS:
        mesh = obj.data
        if len(mesh.uv_layers) >= 7:
            break
        for other in scene.objects:
            other.select_set(other == obj)
        bpy.context.view_layer.objects.active = obj
        # Edit mode rebuilds the mesh's layers: keep names, not references, across it.
        theirs_name = f"blender {op_name}"
        mesh.uv_layers.active = mesh.uv_layers.new(name=theirs_name)
        start = time.perf_counter()
        bpy.ops.object.mode_set(mode='EDIT')
        bpy.ops.mesh.select_all(action='SELECT')
        op_start = time.perf_counter()
        kwargs = {"correct_aspect": False, "clip_to_bounds": False, "scale_to_bounds": False}
        if op_name != "cube_project":
            kwargs.update(direction='ALIGN_TO_OBJECT', align='POLAR_ZX')
        getattr(bpy.ops.uv, op_name)(**kwargs)
        op_seconds = time.perf_counter() - op_start
        bpy.ops.object.mode_set(mode='OBJECT')
        total = time.perf_counter() - start
        mesh = obj.data
        theirs = _uv_of(mesh, theirs_name)
        for o_map in ("CENTROID", "INTERMEDIATE"):
            start = time.perf_counter()
            bpy.ops.umbra.bake_uv(s_map=s_map, o_map=o_map)
            ours_seconds = time.perf_counter() - start
            ours = _uv_of(mesh, layer_name(s_map, o_map))
            mesh.uv_layers.remove(mesh.uv_layers[layer_name(s_map, o_map)])
            err = uv_error(ours, theirs)
            rows.append({"object": obj.name, "blender": op_name, "s_map": s_map, "o_map": o_map,
                         "corners": len(mesh.loops), "blender_seconds": round(op_seconds, 5),
                         "blender_seconds_with_edit_mode": round(total, 5), "umbra_seconds": round(ours_seconds, 5),
                         "median_texels": round(float(np.median(err)), 4),
                         "p99_texels": round(float(np.percentile(err, 99)), 4)})
        mesh.uv_layers.remove(mesh.uv_layers[theirs_name])
    return rows


def _uv_of(mesh, name):
    layer = mesh.uv_layers[name]
    uv = np.empty(len(layer.data) * 2)
    layer.data.foreach_get("uv", uv)
    return uv.reshape(-1, 2)


def format_blender(rows):
    lines = ["| object | Blender operator | Umbra S | Umbra O | corners | Blender s | with edit mode s | Umbra s | "
             "median texels | p99 texels |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['object']} | uv.{r['blender']} | {r['s_map']} | {r['o_map']} | {r['corners']} | "
                     f"{r['blender_seconds']:.4f} | {r['blender_seconds_with_edit_mode']:.4f} | "
                     f"{r['umbra_seconds']:.4f} | {r['median_texels']:.3f} | {r['p99_texels']:.3f} |")
    return "\n".join(lines)


def format_table(rows):
    lines = ["| object | S | O | corners | bake s | pixels | mean texels | p99 texels |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['object']} | {r['s_map']} | {r['o_map']} | {r['corners']} | {r['bake_seconds']:.4f} | "
                     f"{r['pixels']} | {r['mean_texels']:.2f} | {r['p99_texels']:.2f} |")
    return "\n".join(lines)


def _charts(out_dir, result):
    levels = result["levels"]
    with figure(os.path.join(out_dir, "error_vs_subdivision.png"), (10, 4), ncols=2) as (fig, axes):
        for o_map in sorted({r["o_map"] for r in levels}):
            sel = [r for r in levels if r["o_map"] == o_map]
            axes[0].plot([r["corners"] for r in sel], [max(r["mean_texels"], 1e-3) for r in sel], marker="o", label=o_map)
            axes[1].plot([r["bake_seconds"] for r in sel], [max(r["mean_texels"], 1e-3) for r in sel], marker="o", label=o_map)
        for ax, label in ((axes[0], "mesh corners (UV sphere, finer to the right)"), (axes[1], "bake seconds")):
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel(label)
            ax.set_ylabel(f"mean UV error (texels of {TEXELS}^2)")
            ax.grid(True, which="both", alpha=0.3)
            ax.legend(fontsize=8)
        fig.suptitle(f"{result['scene']}: SPHERE mapping, baked against exact")
