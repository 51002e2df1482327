"""``umbra.polygon_db``: the shadow polygon database as a mesh whose faces are the lit and
shadowed fragments of the receivers, with the receivers' materials (lit) and darkened
copies of them (shadowed), so any render or glTF viewer shows the shadows (written by
:mod:`.database_write`: one joined mesh, each face naming its receiver)."""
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


def hide_sources(objects, depsgraph):
    """Hide the sources whose fragments now stand in for them, from renders, from the
    viewport (unless one places instances: hidden there, it would lose them from the
    viewport's depsgraph, where every method reads them) and from glTF exports, noting on
    each object what was changed.

    In passes, each kind of change for every object before the next: a link to a
    collection marks the view layer for a resync, which the next ``hide_set`` does over
    every object, so interleaving them was quadratic (70 s on 5,000 objects under load).
    Membership is looked up in sets made once, for the same reason."""
    from .. import scene_read
    if not objects:
        return
    changed = {obj.name: {} for obj in objects}
    in_layer = {o.name for o in bpy.context.view_layer.objects}
    viewport = [obj for obj in objects if obj.name in in_layer and not obj.hide_get()
                and not scene_read.places_instances(obj, depsgraph)]
    for obj in objects:
        if not obj.hide_render:
            obj.hide_render = True
            changed[obj.name]["hide_render"] = 1
    for obj in viewport:
        obj.hide_set(True)
        changed[obj.name]["hide_viewport"] = 1
    coll = mesh_write.not_exported_collection()
    linked = {o.name for o in coll.objects}
    for obj in objects:
        if obj.name not in linked:
            coll.objects.link(obj)
            changed[obj.name]["not_exported"] = 1
    for obj in objects:
        obj[STOOD_IN] = changed[obj.name]


def hide_source(obj, depsgraph):
    """:func:`hide_sources` of one object."""
    hide_sources([obj], depsgraph)


def restore_sources(objects):
    """Undo :func:`hide_sources` on ``objects``: only what it changed (in passes, as there)."""
    if not objects:
        return
    in_layer = {o.name for o in bpy.context.view_layer.objects}
    notes = [(obj, obj.get(STOOD_IN) or {}) for obj in objects]
    for obj, changed in notes:
        if changed.get("hide_render"):
            obj.hide_render = False
    for obj, changed in notes:
        if changed.get("hide_viewport") and obj.name in in_layer:
            obj.hide_set(False)
    coll = bpy.data.collections.get(GLTF_NOT_EXPORTED)
    linked = {o.name for o in coll.objects} if coll is not None else set()
    for obj, changed in notes:
        if changed.get("not_exported") and obj.name in linked:
            coll.objects.unlink(obj)
    for obj, _ in notes:
        del obj[STOOD_IN]


def restore_source(obj):
    """:func:`restore_sources` of one object."""
    restore_sources([obj])


def remove_database(scene, keep=None, keep_hidden=()):
    """Show again the sources an earlier database hid (as they were before it), and remove
    that database's fragments, wherever they now are.  ``keep``: an object of ours to
    fill again rather than remove; ``keep_hidden``: names of sources a rebuild is about to
    hide again, left hidden (showing and hiding thousands of objects again was most of a
    rebuild's time)."""
    restore_sources([o for o in _hidden_by_database() if o.name not in keep_hidden])
    mesh_write.remove_outputs(None, DB_KIND, keep=keep)
    coll = bpy.data.collections.get(GLTF_NOT_EXPORTED)
    if coll is not None and coll.get("umbra_made") and not coll.objects and not coll.children:
        bpy.data.collections.remove(coll)
    bpy.context.view_layer.update()


def database_objects():
    """The database's joined objects (see addon.operators.database_write), wherever they are."""
    return [o for o in bpy.data.objects if o.get("umbra_kind") == DB_KIND]


def faces_of(obj, source):
    """``(f,) bool``: the faces of the database object ``obj`` cut from the receiver named
    ``source`` (its ``umbra_source`` face attribute)."""
    names = list(obj.data.get("umbra_sources", []))
    index = np.zeros(len(obj.data.polygons), dtype=np.int32)
    if len(index):
        obj.data.attributes["umbra_source"].data.foreach_get("value", index)
    return index == names.index(source) if source in names else np.zeros(len(index), bool)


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
    #: The UV layer a render reads by default (image textures without a UV Map node).
    render_uv: str = None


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
    render_uv = next((layer.name for layer in mesh.uv_layers if layer.active_render), None)
    return SourceFaces(corners, material[polygon], smooth[polygon], uvs, corner_values, face_values, render_uv)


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
    """Cut the receivers (selected meshes, or all) into lit and shadowed fragments: one
    mesh "Umbra Polygon DB" that shows the shadows in any render or export"""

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
        from ..core.closed_objects import closed_objects
        from ..core.errors import UmbraError
        from ..core.fragment_mesh import fragment_mesh, triangulated
        from ..core.polygon_db import estimated_bytes, polygon_database
        from .database_write import DB_NAME, write_database
        scene = context.scene
        receivers = _receivers(context)
        depsgraph = context.evaluated_depsgraph_get()
        wm = context.window_manager
        start = time.perf_counter()
        progress = BuildProgress(wm, start)
        removed = False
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
            coll = mesh_write.output_collection(scene, DB_COLLECTION)
            # The earlier database's object is filled again, and the sources it hid that
            # this build cuts stay hidden: a rebuild costs what the first build did.
            reuse = mesh_write.reusable_output(coll, DB_KIND, DB_NAME)
            remove_database(scene, keep=reuse, keep_hidden={o.name for o in receivers})
            removed = True
            depsgraph = context.evaluated_depsgraph_get()
            index = {o.name: i for i, o in enumerate(meshes)}
            wanted = [index[o.name] for o in receivers if o.name in index]
            faces_of_wanted = np.flatnonzero(np.isin(owners, wanted))
            per_object = np.bincount(owners, minlength=len(meshes))
            normals = np.concatenate([scene_read.world_corner_normals(o, depsgraph, np.arange(per_object[i]))
                                      for i, o in enumerate(meshes)]) if meshes else None
            fragments = polygon_database(vertices, faces, light, pairs, receivers=faces_of_wanted, owners=owners,
                                         corner_normals=normals, progress=progress)
            # Every receiver's fragment mesh in one pass, each welded and repaired on its
            # own (its welds and T-junctions are its own, the work the object's size).
            fmesh = triangulated(fragment_mesh(fragments, vertices, faces, groups=owners))
            first_face = np.searchsorted(owners, np.arange(len(meshes)))
            # (Per object with triangles: a mesh after the last of those has none.)
            closed, outward = np.zeros(len(meshes), bool), np.ones(len(meshes))
            if len(faces):
                shut, out = closed_objects(vertices, faces, owners, light)
                closed[:len(shut)], outward[:len(out)] = shut, out
            # A closed source's fragments close up too (wound outwards): views need not
            # draw their backs.
            is_closed = {i: bool(closed[i] and outward[i] > 0) for i in wanted}
            outputs, written = write_database({i: meshes[i] for i in wanted}, depsgraph, fmesh, owners, first_face,
                                              normals, is_closed, coll, scene.umbra.polygon_db_shade, reuse)
        except Exception as err:
            if removed:
                # Nothing half made stays: the sources kept hidden are shown again.
                remove_database(scene)
            if isinstance(err, UmbraError):
                self.report({'ERROR'}, str(err))
                return {'CANCELLED'}
            raise
        finally:
            progress.end()
        if reuse is not None and reuse not in outputs:
            bpy.data.batch_remove([reuse, reuse.data])  # no fragments of its settings this time
        # Sources are hidden only once all their fragments are written, so a failure
        # part way leaves none of them hidden; one kept hidden that has no fragments now
        # (no surface left to cut) is shown again.
        hide_sources([o for o in written if STOOD_IN not in o.keys()], depsgraph)
        shown = {o.name for o in written}
        restore_sources([o for o in _hidden_by_database() if o.name not in shown])
        n = len(faces)
        n_lit = int(fragments.lit.sum())
        n_shadowed = len(fragments.lit) - n_lit
        # The pruning's outcome, for the benchmark: pairs clipped against all n^2.
        coll["umbra_pairs"], coll["umbra_polygons"] = len(pairs.shadowers), n
        self.report({'INFO'}, f"{DB_COLLECTION}: {n_lit} lit and {n_shadowed} shadowed fragments of "
                              f"{len(written)} objects in {time.perf_counter() - start:.2f} s; "
                              f"{len(pairs.shadowers)} pairs tested ({len(pairs.shadowers) / max(n * n, 1):.2%} of n^2)")
        return {'FINISHED'}
