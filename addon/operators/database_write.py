"""The polygon database written as Blender meshes in bulk (issues 14, 17): one joined mesh
for the fragments of every receiver, whatever their number.

Layout (the one the ground shadows and the shadow volumes use): one mesh object,
*Umbra Polygon DB*, in the collection of that name; each face's integer FACE attribute
``umbra_source`` is an index into the mesh's custom property ``umbra_sources`` (the
receivers' names, a receiver's faces next to one another), ``umbra_lit`` says lit or
shadowed; the material slots are the receivers' materials merged (each once), then
their shaded copies in the same order.  Receivers whose render settings differ (ray
visibility, holdout, shadow catcher, terminator offsets: object settings, which one
object cannot hold per face) get one such object per set of settings, *Umbra Polygon
DB 2* and on.

Why one mesh rather than one per receiver: on 2,000 objects the per-receiver objects
cost 2,000 objects, meshes and links to write (most of a 150 s writer), their removal
grew with the file, and every view read them back one by one; the joined mesh is one
write, refilled in place by the next build (``mesh_write.reusable_output``).  What a user
does next still works: one receiver's fragments are *Select > By Attribute* (or the
Spreadsheet's ``umbra_source``) and *Separate*; a glTF export holds one node with a
primitive per material; Undo takes it away; a rebuild replaces it whole.
"""
import numpy as np

from .. import compat, mesh_write

#: The joined object (and mesh) of the database; further ones add " 2", " 3", ...
DB_NAME = "Umbra Polygon DB"


def render_key(obj):
    """What a render reads from ``obj`` that the fragments must take over (see
    :data:`RENDER_FLAGS`): receivers with the same key share one joined object."""
    key = tuple(getattr(obj, name) for name in RENDER_FLAGS if hasattr(obj, name))
    if not hasattr(obj, "shadow_terminator_geometry_offset") and hasattr(obj, "cycles"):
        key += tuple(getattr(obj.cycles, name) for name in ("shadow_terminator_geometry_offset",
                                                             "shadow_terminator_offset") if hasattr(obj.cycles, name))
    return key


#: Object settings a render reads that the fragments take from their source: ray
#: visibility, holdout and shadow catching, and Cycles' terminator offsets.
RENDER_FLAGS = ("visible_camera", "visible_diffuse", "visible_glossy", "visible_transmission",
                "visible_volume_scatter", "visible_shadow", "is_holdout", "is_shadow_catcher",
                "shadow_terminator_geometry_offset", "shadow_terminator_normal_offset",
                "shadow_terminator_offset")


def _subset(mesh, keep):
    """The faces ``keep`` ``(f,) bool`` of ``mesh`` (a ``PolygonMesh``) with only the
    vertices they use, and the corner indices ``(c',) int64`` they keep."""
    from ..core.ground_shadow import PolygonMesh
    if keep.all():
        return mesh, np.arange(len(mesh.corners))
    corner = np.flatnonzero(np.repeat(keep, mesh.sizes))
    used, local = np.unique(mesh.corners[corner], return_inverse=True)
    return PolygonMesh(mesh.vertices[used], local.reshape(-1).astype(np.int64), mesh.sizes[keep]), corner


class _Carried:
    """The per-triangle data of the receivers gathered over the scene's triangles, so that
    each layer of the joined mesh is one gather and one blend: per scene triangle its
    merged material slot, smooth flag, and for each UV layer and attribute the rows of
    its corners in one table (-1 where the triangle's receiver has no such layer)."""

    def __init__(self, n_triangles):
        self.n = n_triangles
        self.material = np.zeros(n_triangles, np.int64)
        self.smooth = np.zeros(n_triangles, bool)
        self.any_smooth = False
        self.layers = {}  # (kind, name) -> [data_type, [tables], rows (n, 3) or (n,)]

    def _layer(self, kind, name, data_type, width):
        if (kind, name) not in self.layers:
            shape = (self.n, 3) if kind != "face" else (self.n,)
            self.layers[(kind, name)] = [data_type, [], np.full(shape, -1, np.int64), 0, width]
        return self.layers[(kind, name)]

    def add(self, first, source, slot_index, render_uv_name):
        """Triangles ``first + arange(m)`` of one receiver (``source`` a SourceFaces, None
        for an instancer), ``slot_index`` ``(slots,)`` its material slots' merged indices."""
        if source is None:
            return
        m = len(source.corners)
        span = slice(first, first + m)
        self.material[span] = slot_index[np.minimum(source.material, len(slot_index) - 1)]
        self.smooth[span] = source.smooth
        self.any_smooth |= bool(source.smooth.any())
        for name, uv in source.uvs.items():
            # A receiver's render UV (what its image textures read by default) goes into
            # the joined mesh's render layer, whatever its name there.
            target = render_uv_name if name == source.render_uv else name
            if target == render_uv_name and name != source.render_uv:
                continue  # its own layer of that name is not its render one: that wins
            self._gather("uv", target, "FLOAT2", uv, source.corners, span)
        for name, (data_type, values) in source.corner_values.items():
            self._gather("corner", name, data_type, values, source.corners, span)
        for name, (data_type, values) in source.face_values.items():
            self._gather("face", name, data_type, values, None, span)

    def _gather(self, kind, name, data_type, values, corners, span):
        values = np.asarray(values)
        layer = self._layer(kind, name, data_type, values.shape[1] if values.ndim > 1 else 1)
        if layer[0] != data_type or (values.shape[1] if values.ndim > 1 else 1) != layer[4]:
            return  # another receiver's layer of this name has another type: it keeps its own
        offset = layer[3]
        layer[1].append(values.reshape(len(values), -1))
        layer[2][span] = offset + (corners if corners is not None else np.arange(len(values)))
        layer[3] = offset + len(values)

    def blended(self, kind, name, corner_tri, weights, face_tri):
        """The layer's values on the joined mesh: per corner, blended by ``weights`` (corner
        kinds), or per face, copied; zeros where the receiver has no such layer."""
        data_type, tables, rows, _, width = self.layers[(kind, name)]
        table = np.concatenate(tables + [np.zeros((1, width))])  # the last row: no layer
        rows = np.where(rows < 0, len(table) - 1, rows)
        if kind == "face":
            return data_type, table[rows[face_tri]]
        return data_type, np.einsum("cj,cjk->ck", weights, table[rows[corner_tri]])


def write_database(receivers, depsgraph, fmesh, owners, first_face, corner_normals, closed, collection, factor,
                   reuse=None):
    """The joined objects of the fragments ``fmesh`` (a ``FragmentMesh`` whose ``face``
    numbers the scene's triangles) of ``receivers`` ``{mesh index: object}``, in
    ``collection``; ``owners`` ``(m,)`` each scene triangle's mesh index, ``first_face``
    ``(meshes,)`` where each mesh's triangles start, ``corner_normals`` ``(m, 3, 3)``
    (world space; the fragments' custom normals where a receiver is smooth), ``closed``
    ``{mesh index: bool}`` whose fragments close up, ``reuse`` an object of ours to fill
    again.  Returns ``(objects, written receivers)``."""
    import bpy

    from ..core.ground_shadow import PolygonMesh
    from .polygon_db import (DB_KIND, _without_repeated_corners, default_material, shaded_material,
                             source_faces)
    # No face of no area reaches the file; the per-face and per-corner data follow.
    clean, kept, (i, j, t) = mesh_write.clean_polygons(PolygonMesh(fmesh.vertices, fmesh.corners, fmesh.sizes))
    clean, kept, (i, j, t) = _without_repeated_corners(clean, kept, (i, j, t))
    weights = fmesh.weights[i] * (1.0 - t)[:, None] + fmesh.weights[j] * t[:, None]
    face, lit = fmesh.face[kept], fmesh.lit[kept]
    owner = owners[face]
    keys, groups = {}, []
    for index, obj in receivers.items():
        groups.append(keys.setdefault(render_key(obj), len(keys)))
    group_of = np.full(len(first_face), -1, np.int64)
    group_of[list(receivers)] = groups
    outputs, written = [], []
    for g in range(len(keys)):
        members = [index for index, k in zip(receivers, groups) if k == g]
        keep = group_of[owner] == g
        if not keep.any():
            continue
        sub, corner = _subset(clean, keep)
        sub_face, sub_lit, sub_owner = face[keep], lit[keep], owner[keep]
        sub_weights = weights[corner]
        with_faces = set(np.unique(sub_owner).tolist())
        present = [index for index in members if index in with_faces]
        # Faces of one receiver together, receivers in their order.
        source_id = np.full(len(first_face), -1, np.int64)
        source_id[present] = np.arange(len(present))
        order = np.argsort(source_id[sub_owner], kind="stable")
        if np.any(np.diff(order) != 1):
            starts = np.cumsum(sub.sizes) - sub.sizes
            corner_order = np.repeat(starts[order] - np.cumsum(sub.sizes[order]) + sub.sizes[order],
                                     sub.sizes[order]) + np.arange(len(sub.corners))
            sub = PolygonMesh(sub.vertices, sub.corners[corner_order], sub.sizes[order])
            sub_face, sub_lit, sub_owner = sub_face[order], sub_lit[order], sub_owner[order]
            sub_weights = sub_weights[corner_order]
        carried = _Carried(len(owners))
        slots, slot_of = [], {}
        render_uv = None
        sources = {}
        for index in present:
            source = source_faces(receivers[index], depsgraph)
            sources[index] = source
            if render_uv is None and source is not None and source.render_uv is not None:
                render_uv = source.render_uv
        for index in present:
            obj = receivers[index]
            own = [s.material for s in obj.material_slots] or [None]
            slot_index = []
            for m in own:
                m = m or default_material()
                if m.name not in slot_of:
                    slot_of[m.name] = len(slots)
                    slots.append(m)
                slot_index.append(slot_of[m.name])
            carried.add(first_face[index], sources[index], np.array(slot_index, np.int64), render_uv)
        name = DB_NAME if not outputs else f"{DB_NAME} {len(outputs) + 1}"
        into = reuse.data if reuse is not None and reuse.name == name else None
        data = mesh_write.polygon_mesh(name, sub, validate=False, clean=False, into=into)
        if into is not None:
            data.materials.clear()
            for layer in list(data.uv_layers):
                data.uv_layers.remove(layer)
        for m in slots:
            data.materials.append(m)
        for m in slots:
            data.materials.append(shaded_material(m, factor))
        material = carried.material[sub_face] + np.where(sub_lit, 0, len(slots))
        _face_values(data, "material_index", 'INT', material.astype(np.int32))
        _face_values(data, "sharp_face", 'BOOLEAN', ~carried.smooth[sub_face])
        mesh_write.face_attribute(data, "umbra_source", 'INT', source_id[sub_owner])
        flag = data.attributes.new("umbra_lit", 'BOOLEAN', 'FACE')
        flag.data.foreach_set("value", sub_lit.astype(bool))
        corner_tri = np.repeat(sub_face, sub.sizes)
        _write_layers(data, carried, corner_tri, sub_weights, sub_face, render_uv)
        data["umbra_sources"] = [receivers[index].name for index in present]
        data.update()
        if corner_normals is not None and carried.any_smooth and len(sub.corners):
            blended = np.einsum("cj,cjk->ck", sub_weights, corner_normals[corner_tri])
            blended /= np.maximum(np.linalg.norm(blended, axis=1, keepdims=True), 1e-300)
            data.normals_split_custom_set(blended.astype(np.float32))
        out = reuse if into is not None else bpy.data.objects.new(name, data)
        out["umbra_kind"] = DB_KIND
        out["umbra_source"] = ""
        # A view need not draw the backs of a closed receiver's fragments.
        out["umbra_closed"] = [bool(closed.get(index, False)) for index in present]
        first = receivers[present[0]]
        for flag_name in RENDER_FLAGS:
            if hasattr(first, flag_name):
                setattr(out, flag_name, getattr(first, flag_name))
        compat.copy_cycles_object_settings(first, out)
        if out.name not in collection.objects:
            collection.objects.link(out)
        outputs.append(out)
        written += [receivers[index] for index in present]
    return outputs, written


def _face_values(data, name, kind, values):
    """One of Blender's own face attributes (``material_index``, ``sharp_face``) in one
    buffer copy: ``polygons.foreach_set`` goes face by face through RNA (0.2 s for a
    million faces)."""
    attr = data.attributes.get(name) or data.attributes.new(name, kind, 'FACE')
    attr.data.foreach_set("value", values)


#: Blended corner attribute types and the foreach property of each.
_PROPS = {'FLOAT': "value", 'FLOAT2': "vector", 'FLOAT_VECTOR': "vector", 'FLOAT_COLOR': "color",
          'BYTE_COLOR': "color", 'INT': "value", 'BOOLEAN': "value"}
_DTYPES = {'INT': np.int32, 'BOOLEAN': bool}


def _write_layers(data, carried, corner_tri, weights, face_tri, render_uv):
    """The UV layers (the receivers' render layers first, as the joined mesh's render
    layer), corner attributes (blended) and face attributes (copied) onto ``data``."""
    uv_names = sorted((name for kind, name in carried.layers if kind == "uv"), key=lambda n: n != render_uv)
    for name in uv_names:
        _, values = carried.blended("uv", name, corner_tri, weights, face_tri)
        layer = data.uv_layers.new(name=name)
        layer.uv.foreach_set("vector", values.astype(np.float32).ravel())
    if uv_names:
        data.uv_layers.active = data.uv_layers[uv_names[0]]
        data.uv_layers[uv_names[0]].active_render = True
    for (kind, name), layer in carried.layers.items():
        if kind == "uv":
            continue
        data_type, values = carried.blended(kind, name, corner_tri, weights, face_tri)
        attr = data.attributes.new(name, data_type, 'CORNER' if kind == "corner" else 'FACE')
        attr.data.foreach_set(_PROPS[data_type], values.astype(_DTYPES.get(data_type, np.float32)).ravel())

