"""``umbra.polygon_db``: the shadow polygon database as meshes whose faces are the lit and
shadowed fragments of the receivers, with the receivers' materials (lit) and darkened
copies of them (shadowed), so any render or glTF viewer shows the shadows."""
from dataclasses import dataclass

import bpy
import numpy as np

from .. import compat, mesh_write
from ..scene_read import DATABASE_COLLECTION
from .common import NO_LIGHT, InputsPollMixin, as_rendered

DB_COLLECTION = DATABASE_COLLECTION
DB_KIND = "POLYGON_DB"
SHADED_SUFFIX = " (Umbra shaded)"
#: The lit material of fragments whose source has none (glTF's default would be a
#: white metal, single-sided): one real material, and its shaded copy.
DEFAULT_MATERIAL = "Umbra Default"
#: A hidden source in the exporter's "not exported" collection stays out of a default
#: glTF export, where its fragments stand in for it.
GLTF_NOT_EXPORTED = mesh_write.GLTF_NOT_EXPORTED
#: On each source the database hid: what it changed, so that removing the database puts
#: back exactly that (``{"hide_render": 1, "hide_viewport": 1, "not_exported": 1}``, each
#: there only when the database changed it).  On the object itself, so deleting or moving
#: a collection cannot lose it.
STOOD_IN = "umbra_stood_in"


def _hidden_by_database():
    """The sources an earlier database hid (they come back when it is rebuilt)."""
    return [o for o in bpy.data.objects if STOOD_IN in o.keys()]


def hidden_sources():
    """The sources a polygon database stands in for, hidden from renders and exports."""
    return _hidden_by_database()


def _receivers(context):
    """The objects to cut: the selected ones with a surface or instances, or every one a
    render shows.  Curves, surfaces, metaballs, text and instancers (a collection
    instance) receive as meshes do: they cast shadows in the database, so they must be
    cut by theirs too (a text left uncut kept its letters' shadows on themselves lit)."""
    from .. import scene_read
    selected = [o for o in context.selected_objects if (o.type in scene_read.GEOMETRY_TYPES or scene_read.instancer(o))
                and not scene_read.is_umbra_output(o)]
    if selected:
        return selected
    shown = scene_read.render_meshes(context.scene)
    return shown + [o for o in _hidden_by_database() if o not in shown]


def hide_source(obj, depsgraph):
    """Hide a source whose fragments now stand in for it, from renders, from the viewport
    (unless it places instances: hidden there, it would lose them from the viewport's
    depsgraph, where every method reads them) and from glTF exports, noting on the object
    what was changed."""
    from .. import scene_read
    changed = {}
    if not obj.hide_render:
        obj.hide_render = True
        changed["hide_render"] = 1
    if obj.name in bpy.context.view_layer.objects and not obj.hide_get() \
            and not scene_read.places_instances(obj, depsgraph):
        obj.hide_set(True)
        changed["hide_viewport"] = 1
    coll = mesh_write.not_exported_collection()
    if obj.name not in coll.objects:
        coll.objects.link(obj)
        changed["not_exported"] = 1
    obj[STOOD_IN] = changed


def restore_source(obj):
    """Undo :func:`hide_source` on ``obj``: only what it changed."""
    changed = obj.get(STOOD_IN) or {}
    if changed.get("hide_render"):
        obj.hide_render = False
    if changed.get("hide_viewport") and obj.name in bpy.context.view_layer.objects:
        obj.hide_set(False)
    coll = bpy.data.collections.get(GLTF_NOT_EXPORTED)
    if changed.get("not_exported") and coll is not None and obj.name in coll.objects:
        coll.objects.unlink(obj)
    del obj[STOOD_IN]


def remove_database(scene):
    """Show again the sources an earlier database hid (as they were before it), and remove
    that database's fragments, wherever they now are."""
    for obj in _hidden_by_database():
        restore_source(obj)
    mesh_write.remove_outputs(None, DB_KIND)
    coll = bpy.data.collections.get(GLTF_NOT_EXPORTED)
    if coll is not None and coll.get("umbra_made") and not coll.objects and not coll.children:
        bpy.data.collections.remove(coll)
    bpy.context.view_layer.update()


def default_material():
    """The one real material of fragments whose source has none: what Cycles renders
    such a source with (a grey 0.8 diffuse, no specular), as a double-sided, non-metallic
    Principled BSDF that any glTF viewer reads alike."""
    mat = bpy.data.materials.get(DEFAULT_MATERIAL)
    if mat is None or not mat.get("umbra_default"):
        mat = bpy.data.materials.new(DEFAULT_MATERIAL)
        mat["umbra_default"] = True
        mat.diffuse_color = (0.8, 0.8, 0.8, 1.0)
        mat.use_backface_culling = False
        bsdf = compat.node_tree(mat).nodes.get("Principled BSDF")
        if bsdf is not None:
            bsdf.inputs["Base Color"].default_value = (0.8, 0.8, 0.8, 1.0)
            bsdf.inputs["Metallic"].default_value = 0.0
            bsdf.inputs["Roughness"].default_value = 1.0
            bsdf.inputs["Specular IOR Level"].default_value = 0.0
    return mat


#: Shader nodes and the input that holds their surface colour.
_COLOUR_INPUTS = {'BSDF_PRINCIPLED': "Base Color", 'BSDF_DIFFUSE': "Color"}


def _darken(tree, socket, factor):
    """Multiply what ``socket`` (a colour input) receives by ``factor``: its own value
    when nothing feeds it; the constant of a Multiply Mix that feeds it; else a new
    Multiply Mix (factor 1) between its source and it, the layout the glTF exporter writes
    as the texture (or vertex colour) times a ``baseColorFactor``."""
    if not socket.is_linked:
        c = socket.default_value
        socket.default_value = (c[0] * factor, c[1] * factor, c[2] * factor, c[3])
        return
    link = socket.links[0]
    node = link.from_node
    if node.type == 'MIX' and node.data_type == 'RGBA' and node.blend_type == 'MULTIPLY' \
            and not node.inputs[0].is_linked and node.inputs[0].default_value == 1.0:
        for name in ("A", "B"):
            side = next(i for i in node.inputs if i.name == name and i.type == 'RGBA')
            if not side.is_linked:
                c = side.default_value
                side.default_value = (c[0] * factor, c[1] * factor, c[2] * factor, c[3])
                return
    mix = tree.nodes.new("ShaderNodeMix")
    mix.data_type, mix.blend_type, mix.label = 'RGBA', 'MULTIPLY', "Umbra Shade"
    mix.inputs[0].default_value = 1.0
    a = next(i for i in mix.inputs if i.name == "A" and i.type == 'RGBA')
    b = next(i for i in mix.inputs if i.name == "B" and i.type == 'RGBA')
    out = next(o for o in mix.outputs if o.name == "Result" and o.type == 'RGBA')
    b.default_value = (factor, factor, factor, 1.0)
    mix.location = (node.location.x + 150, node.location.y - 200)
    tree.links.new(link.from_socket, a)
    tree.links.new(out, socket)


def shaded_material(material, factor):
    """The shadowed variant of ``material`` (None: :func:`default_material`): a copy whose
    surface colour, whatever feeds it (a constant, an image texture, a colour attribute),
    is multiplied by ``factor``, so it keeps the receiver's look, darkened.  Made afresh
    on each build (one left unused by the database just removed is replaced), so a
    changed Shade or source is followed; within a build, receivers share it."""
    material = material or default_material()
    name = material.name + SHADED_SUFFIX
    old = bpy.data.materials.get(name)
    if old is not None and old.get("umbra_shaded_of") == material.name:
        if old.users and old.get("umbra_shade") == factor:
            return old
        if not old.users:
            bpy.data.materials.remove(old)
    shaded = material.copy()
    shaded.name = name
    shaded["umbra_shaded_of"] = material.name
    shaded["umbra_shade"] = factor
    base = material.diffuse_color
    shaded.diffuse_color = (base[0] * factor, base[1] * factor, base[2] * factor, base[3])
    if shaded.node_tree is not None:
        for node in list(shaded.node_tree.nodes):
            if node.type in _COLOUR_INPUTS:
                _darken(shaded.node_tree, node.inputs[_COLOUR_INPUTS[node.type]], factor)
    return shaded


@dataclass
class SourceFaces:
    """What the fragments take from their source triangles (in the order scene_read gives
    the triangles of ``obj``): face ``corners`` ``(m, 3) int64`` (turned round for a
    mirroring transform, as scene_read turns the triangles), ``material`` and ``smooth``
    ``(m,)`` of their polygons, the UV layers ``{name: (loops, 2) float64}``, and the
    other attributes a fragment can carry: ``corner_values`` ``{name: (data_type,
    (loops, k) float64)}`` (corner and point attributes, the latter read at each corner's
    vertex) and ``face_values`` ``{name: (data_type, (m, ...) values)}`` per triangle."""

    corners: np.ndarray
    material: np.ndarray
    smooth: np.ndarray
    uvs: dict
    corner_values: dict
    face_values: dict


#: Attribute types that carry across by barycentric blending, with their value widths.
_BLENDED = {'FLOAT': ("value", 1), 'FLOAT2': ("vector", 2), 'FLOAT_VECTOR': ("vector", 3),
            'FLOAT_COLOR': ("color", 4), 'BYTE_COLOR': ("color", 4)}
#: Face attributes copied from each fragment's source face.
_COPIED = {'FLOAT': ("value", 1, np.float32), 'INT': ("value", 1, np.int32), 'BOOLEAN': ("value", 1, bool),
           'FLOAT_VECTOR': ("vector", 3, np.float32), 'FLOAT_COLOR': ("color", 4, np.float32),
           'BYTE_COLOR': ("color", 4, np.float32)}


def _carried_attributes(mesh, polygon):
    """The :class:`SourceFaces` ``corner_values`` and ``face_values`` of ``mesh``."""
    corner_vert = np.empty(len(mesh.loops), dtype=np.int64)
    mesh.loops.foreach_get("vertex_index", corner_vert)
    uv_names = {layer.name for layer in mesh.uv_layers}
    corner_values, face_values = {}, {}
    for attr in mesh.attributes:
        name = attr.name
        if name.startswith(".") or name in uv_names or name in ("position", "sharp_face", "material_index") \
                or name.startswith("umbra_"):
            continue
        if attr.domain in ('CORNER', 'POINT') and attr.data_type in _BLENDED:
            prop, width = _BLENDED[attr.data_type]
            values = np.empty(len(attr.data) * width, dtype=np.float32)
            attr.data.foreach_get(prop, values)
            values = values.reshape(-1, width).astype(np.float64)
            corner_values[name] = (attr.data_type, values[corner_vert] if attr.domain == 'POINT' else values)
        elif attr.domain == 'FACE' and attr.data_type in _COPIED:
            prop, width, dtype = _COPIED[attr.data_type]
            values = np.empty(len(attr.data) * width, dtype=dtype)
            attr.data.foreach_get(prop, values)
            face_values[name] = (attr.data_type, values.reshape(-1, width)[polygon])
    return corner_values, face_values


def source_faces(obj, depsgraph):
    """The :class:`SourceFaces` of an object with a surface (a mesh, or a curve, surface,
    metaball or text through its evaluated mesh), None for instancers."""
    from .. import scene_read
    evaluated = obj.evaluated_get(depsgraph)
    # An instancer's triangles are its instances' too, which its own mesh does not hold.
    if evaluated.type not in scene_read.GEOMETRY_TYPES or scene_read.places_instances(obj, depsgraph) \
            or not scene_read.own_surface_shown(obj):
        return None
    with scene_read.evaluated_mesh(evaluated) as mesh:
        return _source_faces(mesh, evaluated)


def _source_faces(mesh, evaluated):
    """:func:`source_faces` of the evaluated object's ``mesh``, read while it lives."""
    from .. import scene_read
    corners = scene_read.triangle_corners(mesh)
    polygon = scene_read.triangle_polygons(mesh, corners)
    if np.linalg.det(np.array(evaluated.matrix_world)[:3, :3]) < 0:
        corners = corners[:, ::-1]
    material = np.empty(len(mesh.polygons), dtype=np.int32)
    mesh.polygons.foreach_get("material_index", material)
    smooth = np.empty(len(mesh.polygons), dtype=bool)
    mesh.polygons.foreach_get("use_smooth", smooth)
    uvs = {}
    for layer in mesh.uv_layers:
        uv = np.empty(len(mesh.loops) * 2, dtype=np.float32)
        layer.uv.foreach_get("vector", uv)
        uvs[layer.name] = uv.reshape(-1, 2).astype(np.float64)
    corner_values, face_values = _carried_attributes(mesh, polygon)
    return SourceFaces(corners, material[polygon], smooth[polygon], uvs, corner_values, face_values)


def _write_carried(data, fmesh, source):
    """UV layers, corner and point attributes (blended at each fragment corner) and face
    attributes (copied from the source face) of ``source`` onto the fragments' mesh."""
    corner_tri = np.repeat(fmesh.face, fmesh.sizes)
    for name, uv in source.uvs.items():
        carried = np.einsum("cj,cjk->ck", fmesh.weights, uv[source.corners[corner_tri]])
        layer = data.uv_layers.new(name=name)
        layer.uv.foreach_set("vector", carried.astype(np.float32).ravel())
    for name, (data_type, values) in source.corner_values.items():
        carried = np.einsum("cj,cjk->ck", fmesh.weights, values[source.corners[corner_tri]])
        prop, _ = _BLENDED[data_type]
        attr = data.attributes.new(name, data_type, 'CORNER')
        attr.data.foreach_set(prop, carried.astype(np.float32).ravel())
    for name, (data_type, values) in source.face_values.items():
        prop, _, dtype = _COPIED[data_type]
        attr = data.attributes.new(name, data_type, 'FACE')
        attr.data.foreach_set(prop, values[fmesh.face].astype(dtype).ravel())


def _without_repeated_corners(clean, kept, corner_data):
    """The cleaned fragments with no face meeting one vertex twice (clean_polygons can
    merge two corners of a face): a corner repeating the one before it is left out, and
    a face left with under three corners, or still meeting a vertex twice, is dropped
    (it has no area); per-face and per-corner data follow.  Blender takes such a face as
    an invalid mesh, and setting custom normals on it crashed Blender (a bevelled text)."""
    from ..core.ground_shadow import PolygonMesh
    i, j, t = corner_data
    corners, sizes = clean.corners, clean.sizes
    starts = np.cumsum(sizes) - sizes
    owner = np.repeat(np.arange(len(sizes)), sizes)
    local = np.arange(len(owner)) - starts[owner]
    again = corners == corners[starts[owner] + (local - 1) % sizes[owner]]
    if not again.any():
        return clean, kept, corner_data
    again &= np.bincount(owner, weights=~again, minlength=len(sizes))[owner] > 0  # keep one of an all-same face
    corners, owner, i, j, t = corners[~again], owner[~again], i[~again], j[~again], t[~again]
    sizes = np.bincount(owner, minlength=len(sizes))
    starts = np.cumsum(sizes) - sizes
    local = np.arange(len(owner)) - starts[owner]
    bad = sizes < 3
    for k in range(1, int(sizes.max(initial=1))):
        same = (corners == corners[starts[owner] + (local + k) % np.maximum(sizes[owner], 1)]) & (k < sizes[owner])
        bad[owner[same]] = True
    keep = ~bad[owner]
    return (PolygonMesh(clean.vertices, corners[keep], sizes[~bad]), kept[~bad], (i[keep], j[keep], t[keep]))


def write_fragments(obj, depsgraph, fmesh, collection, factor, corner_normals=None):
    """A new object in ``collection`` for the fragments ``fmesh`` of ``obj``, whose
    ``fmesh.face`` number the triangles within ``obj``.

    ``corner_normals`` ``(m, 3, 3)`` (world space, per triangle of ``obj``) become the
    fragments' custom normals, blended at each corner, so a smooth surface shades as
    its source did rather than as the welded fragments would average it."""
    from types import SimpleNamespace

    from .. import mesh_write
    from ..core.ground_shadow import PolygonMesh
    # No face of no area reaches the file; the per-face and per-corner data follow.
    clean, kept, (i, j, t) = mesh_write.clean_polygons(PolygonMesh(fmesh.vertices, fmesh.corners, fmesh.sizes))
    clean, kept, (i, j, t) = _without_repeated_corners(clean, kept, (i, j, t))
    weights = fmesh.weights[i] * (1.0 - t)[:, None] + fmesh.weights[j] * t[:, None]
    fmesh = SimpleNamespace(vertices=clean.vertices, corners=clean.corners, sizes=clean.sizes, n_faces=clean.n_faces,
                            face=fmesh.face[kept], lit=fmesh.lit[kept], weights=weights)
    data = mesh_write.polygon_mesh(f"{obj.name} Polygon DB", clean, validate=False, clean=False)
    source = source_faces(obj, depsgraph)
    slots = [s.material for s in obj.material_slots] or [None]
    for m in slots:
        data.materials.append(m or default_material())
    for m in slots:
        data.materials.append(shaded_material(m, factor))
    src_mat = source.material[fmesh.face] if source is not None else np.zeros(fmesh.n_faces, np.int32)
    src_mat = np.minimum(src_mat, len(slots) - 1)
    data.polygons.foreach_set("material_index", (src_mat + np.where(fmesh.lit, 0, len(slots))).astype(np.int32))
    lit = data.attributes.new("umbra_lit", 'BOOLEAN', 'FACE')
    lit.data.foreach_set("value", fmesh.lit.astype(bool))
    if source is not None:
        data.polygons.foreach_set("use_smooth", source.smooth[fmesh.face])
        _write_carried(data, fmesh, source)
    data.update()
    if corner_normals is not None and source is not None and source.smooth.any() and len(fmesh.corners):
        blended = np.einsum("cj,cjk->ck", fmesh.weights, corner_normals[np.repeat(fmesh.face, fmesh.sizes)])
        blended /= np.maximum(np.linalg.norm(blended, axis=1, keepdims=True), 1e-300)
        data.normals_split_custom_set(blended.astype(np.float32))
    out = bpy.data.objects.new(data.name, data)
    out["umbra_kind"] = DB_KIND
    out["umbra_source"] = obj.name
    # A render of the fragments should treat them as it treated their source.
    for name in _RENDER_FLAGS:
        if hasattr(obj, name):
            setattr(out, name, getattr(obj, name))
    compat.copy_cycles_object_settings(obj, out)
    collection.objects.link(out)
    return out


#: Object settings a render reads that the fragments take from their source: ray
#: visibility, holdout and shadow catching, and Cycles' terminator offsets.
_RENDER_FLAGS = ("visible_camera", "visible_diffuse", "visible_glossy", "visible_transmission",
                 "visible_volume_scatter", "visible_shadow", "is_holdout", "is_shadow_catcher",
                 "shadow_terminator_geometry_offset", "shadow_terminator_normal_offset",
                 "shadow_terminator_offset")


class BuildProgress:
    """The build's progress on the window manager's progress bar, and for a build over a
    second, a line per stage on the console (the pipeline's log, where bpy runs headless)."""

    def __init__(self, wm, start):
        self.wm, self.start, self.stage = wm, start, None
        wm.progress_begin(0, 100)

    def __call__(self, stage, fraction):
        import time
        self.wm.progress_update(int(round(100 * fraction)))
        elapsed = time.perf_counter() - self.start
        if stage != self.stage and elapsed > 1.0:
            print(f"umbra: polygon database: {stage} ({100 * fraction:.0f}%, {elapsed:.1f} s)", flush=True)
        self.stage = stage

    def end(self):
        self.wm.progress_end()


class UMBRA_OT_polygon_db(InputsPollMixin, bpy.types.Operator):
    """Cut the receivers (selected meshes, or all) into lit and shadowed fragments: new
    meshes in "Umbra Polygon DB" that show the shadows in any render or export"""

    bl_idname = "umbra.polygon_db"
    bl_label = "Build Polygon Database"
    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def problem(cls, context):
        from .. import scene_read
        if scene_read.chosen_light(context.scene) is None:
            return NO_LIGHT
        if not _receivers(context):
            return "The scene has no meshes to receive shadows"
        return ""

    @as_rendered
    def execute(self, context):
        import time
        from .. import masks, mesh_write, scene_read
        from ..core.errors import UmbraError
        from ..core.fragment_mesh import fragment_mesh, triangulated
        from ..core.polygon_db import estimated_bytes, polygon_database
        from ..core.closed_objects import closed_objects
        from ..core.silhouette import is_closed
        scene = context.scene
        receivers = _receivers(context)
        depsgraph = context.evaluated_depsgraph_get()
        wm = context.window_manager
        start = time.perf_counter()
        progress = BuildProgress(wm, start)
        try:
            # Read and weighed with an earlier database still in place (it reads as the
            # scene: its hidden sources count, its fragments do not), so a refusal leaves
            # that database, and what it hid, as they were.
            light, vertices, faces, owners, pairs = masks.scanline_preprocess(scene, depsgraph)
            meshes = scene_read.render_meshes(scene)
            progress("light-space index", 0.05)
            need = estimated_bytes(len(faces), pairs.size)
            budget = scene.umbra.polygon_db_memory_gb * 1e9
            if need > budget:
                self.report({'ERROR'}, f"The polygon database of {len(faces)} triangles ({pairs.size} candidate "
                                       f"shadow pairs) would need about {need / 1e9:.1f} GB, over the memory "
                                       f"budget of {budget / 1e9:.1f} GB: raise Memory Budget in the Shadow "
                                       "Polygon Database panel, or select fewer receivers")
                return {'CANCELLED'}
            remove_database(scene)
            depsgraph = context.evaluated_depsgraph_get()
            index = {o.name: i for i, o in enumerate(meshes)}
            wanted = [index[o.name] for o in receivers if o.name in index]
            faces_of = np.flatnonzero(np.isin(owners, wanted))
            per_object = np.bincount(owners, minlength=len(meshes))
            normals = np.concatenate([scene_read.world_corner_normals(o, depsgraph, np.arange(per_object[i]))
                                      for i, o in enumerate(meshes)]) if meshes else None
            fragments = polygon_database(vertices, faces, light, pairs, receivers=faces_of, owners=owners,
                                         corner_normals=normals, progress=progress)
        except UmbraError as err:
            self.report({'ERROR'}, str(err))
            return {'CANCELLED'}
        finally:
            progress.end()
        coll = mesh_write.output_collection(scene, DB_COLLECTION)
        first_face = np.searchsorted(owners, np.arange(len(meshes)))
        outward = closed_objects(vertices, faces, owners, light)[1] if len(faces) else np.ones(len(meshes))
        written, n_lit, n_shadowed = [], 0, 0
        # Each object's fragments and faces as one run of a sort, not a scan of all of
        # them per object (thousands of objects).
        by_object = np.argsort(owners[fragments.face], kind="stable")
        runs = np.searchsorted(owners[fragments.face][by_object], np.arange(len(meshes) + 1))
        last_face = np.r_[first_face[1:], len(faces)]
        for i in wanted:
            obj = meshes[i]
            part = fragments.select(by_object[runs[i]:runs[i + 1]])
            if len(part.lit) == 0:
                continue  # no surface to cut (a mesh of loose edges or points): nothing replaces it
            # The object's own triangles alone: its mesh's welds and T-junctions are its
            # own, and the work stays the object's size, whatever the scene's.
            own = faces[first_face[i]:last_face[i]]
            used, local = np.unique(own, return_inverse=True)
            part.face = part.face - first_face[i]
            fmesh = triangulated(fragment_mesh(part, vertices[used], local.reshape(-1, 3)))
            out = write_fragments(obj, depsgraph, fmesh, coll, scene.umbra.polygon_db_shade,
                                  normals[first_face[i]:last_face[i]])
            # A closed source's fragments close up too: views need not draw their backs.
            # (Wound outwards: a view culls the faces turned from it as its backs.)
            out["umbra_closed"] = bool(is_closed(local.reshape(-1, 3), len(used)) and outward[i] > 0)
            n_lit += int(part.lit.sum())
            n_shadowed += int((~part.lit).sum())
            written.append(obj)
        # Sources are hidden only once all their fragments are written, so a failure
        # part way leaves none of them hidden.
        for obj in written:
            hide_source(obj, depsgraph)
        hidden = [obj.name for obj in written]
        n = len(faces)
        # The pruning's outcome, for the benchmark: pairs clipped against all n^2.
        coll["umbra_pairs"], coll["umbra_polygons"] = len(pairs.shadowers), n
        self.report({'INFO'}, f"{DB_COLLECTION}: {n_lit} lit and {n_shadowed} shadowed fragments of "
                              f"{len(hidden)} objects in {time.perf_counter() - start:.2f} s; "
                              f"{len(pairs.shadowers)} pairs tested ({len(pairs.shadowers) / max(n * n, 1):.2%} of n^2)")
        return {'FINISHED'}
