"""``umbra.polygon_db``: the shadow polygon database as meshes whose faces are the lit and
shadowed fragments of the receivers, with the receivers' materials (lit) and darkened
copies of them (shadowed), so any render or glTF viewer shows the shadows."""
from dataclasses import dataclass

import bpy
import numpy as np

from .. import compat
from ..scene_read import DATABASE_COLLECTION
from .common import NO_LIGHT, InputsPollMixin, as_rendered

DB_COLLECTION = DATABASE_COLLECTION
DB_KIND = "POLYGON_DB"
SHADED_SUFFIX = " (Umbra shaded)"


def _hidden_by_database():
    """The sources an earlier database hid (they come back when it is rebuilt)."""
    coll = bpy.data.collections.get(DB_COLLECTION)
    names = coll.get("umbra_hidden", []) if coll is not None else []
    return [bpy.data.objects[n] for n in names if n in bpy.data.objects]


def _receivers(context):
    from .. import scene_read
    selected = [o for o in context.selected_objects
                if o.type == 'MESH' and not scene_read.is_umbra_output(o)]
    if selected:
        return selected
    shown = [o for o in scene_read.render_meshes(context.scene) if o.type == 'MESH']
    return shown + [o for o in _hidden_by_database() if o not in shown]


def remove_database(scene):
    """Show again the sources an earlier database hid, and remove that database."""
    from .. import mesh_write
    coll = bpy.data.collections.get(DB_COLLECTION)
    if coll is None:
        return
    for obj in _hidden_by_database():
        obj.hide_render = False
        if obj.name in bpy.context.view_layer.objects:
            obj.hide_set(False)
    coll["umbra_hidden"] = []
    mesh_write.remove_outputs(coll, DB_KIND)
    bpy.context.view_layer.update()


def shaded_material(material, factor):
    """The shadowed variant of ``material`` (None: the default grey): a copy with its
    diffuse and base colours multiplied by ``factor``."""
    name = (material.name if material else "Umbra Default") + SHADED_SUFFIX
    shaded = bpy.data.materials.get(name)
    if shaded is None:
        shaded = material.copy() if material else bpy.data.materials.new(name)
        shaded.name = name
    base = material.diffuse_color if material else (0.8, 0.8, 0.8, 1.0)
    shaded.diffuse_color = (base[0] * factor, base[1] * factor, base[2] * factor, base[3])
    if shaded.node_tree is not None:
        for node in shaded.node_tree.nodes:
            if node.type == 'BSDF_PRINCIPLED' and not node.inputs["Base Color"].is_linked:
                source = (material.node_tree.nodes.get(node.name) if material and material.node_tree else None)
                c = source.inputs["Base Color"].default_value if source else base
                node.inputs["Base Color"].default_value = (c[0] * factor, c[1] * factor, c[2] * factor, c[3])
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
    """The :class:`SourceFaces` of a mesh object, None for other types and instancers."""
    from .. import scene_read
    evaluated = obj.evaluated_get(depsgraph)
    # An instancer's triangles are its instances' too, which its own mesh does not hold.
    if evaluated.type != 'MESH' or scene_read.places_instances(obj, depsgraph) \
            or not scene_read.own_surface_shown(obj):
        return None
    mesh = evaluated.data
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


def write_fragments(obj, depsgraph, fmesh, collection, factor, corner_normals=None):
    """A new object in ``collection`` for the fragments ``fmesh`` of ``obj``, whose
    ``fmesh.face`` number the triangles within ``obj``.

    ``corner_normals`` ``(m, 3, 3)`` (world space, per triangle of ``obj``) become the
    fragments' custom normals, blended at each corner, so a smooth surface shades as
    its source did rather than as the welded fragments would average it."""
    from .. import mesh_write
    from ..core.ground_shadow import PolygonMesh
    data = mesh_write.polygon_mesh(f"{obj.name} Polygon DB", PolygonMesh(fmesh.vertices, fmesh.corners, fmesh.sizes),
                                   validate=False)
    source = source_faces(obj, depsgraph)
    slots = [s.material for s in obj.material_slots] or [None]
    for m in slots:
        data.materials.append(m)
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
        from ..core.fragment_mesh import fragment_mesh
        from ..core.polygon_db import polygon_database
        from ..core.silhouette import is_closed
        scene = context.scene
        receivers = _receivers(context)
        remove_database(scene)
        depsgraph = context.evaluated_depsgraph_get()
        wm = context.window_manager
        wm.progress_begin(0, 2)
        start = time.perf_counter()
        try:
            light, vertices, faces, owners, pairs = masks.scanline_preprocess(scene, depsgraph)
            wm.progress_update(1)
            meshes = scene_read.render_meshes(scene)
            index = {o.name: i for i, o in enumerate(meshes)}
            wanted = [index[o.name] for o in receivers if o.name in index]
            faces_of = np.flatnonzero(np.isin(owners, wanted))
            normals = np.concatenate([scene_read.world_corner_normals(o, depsgraph, np.arange(np.sum(owners == i)))
                                      for i, o in enumerate(meshes)]) if meshes else None
            fragments = polygon_database(vertices, faces, light, pairs, receivers=faces_of, owners=owners,
                                         corner_normals=normals)
        except UmbraError as err:
            self.report({'ERROR'}, str(err))
            return {'CANCELLED'}
        finally:
            wm.progress_end()
        coll = mesh_write.output_collection(scene, DB_COLLECTION)
        first_face = np.searchsorted(owners, np.arange(len(meshes)))
        written, n_lit, n_shadowed = [], 0, 0
        for i in wanted:
            obj = meshes[i]
            part = fragments.select(np.flatnonzero(owners[fragments.face] == i))
            if len(part.lit) == 0:
                continue  # no surface to cut (a mesh of loose edges or points): nothing replaces it
            fmesh = fragment_mesh(part, vertices, faces)
            fmesh.face = fmesh.face - first_face[i]
            out = write_fragments(obj, depsgraph, fmesh, coll, scene.umbra.polygon_db_shade,
                                  normals[first_face[i]:first_face[i] + np.sum(owners == i)])
            # A closed source's fragments close up too: views need not draw their backs.
            out["umbra_closed"] = bool(is_closed(faces[owners == i], len(vertices)))
            n_lit += int(part.lit.sum())
            n_shadowed += int((~part.lit).sum())
            written.append(obj)
        # Sources are hidden only once all their fragments are written, so a failure
        # part way leaves none of them hidden.
        for obj in written:
            obj.hide_render = True
            # An instancer hidden in the viewport loses its instances from the viewport's
            # depsgraph, where every method reads them: it stays shown there.
            if not scene_read.places_instances(obj, depsgraph):
                obj.hide_set(True)
        hidden = [obj.name for obj in written]
        coll["umbra_hidden"] = hidden
        n = len(faces)
        # The pruning's outcome, for the benchmark: pairs clipped against all n^2.
        coll["umbra_pairs"], coll["umbra_polygons"] = len(pairs.shadowers), n
        self.report({'INFO'}, f"{DB_COLLECTION}: {n_lit} lit and {n_shadowed} shadowed fragments of "
                              f"{len(hidden)} objects in {time.perf_counter() - start:.2f} s; "
                              f"{len(pairs.shadowers)} pairs tested ({len(pairs.shadowers) / max(n * n, 1):.2%} of n^2)")
        return {'FINISHED'}
