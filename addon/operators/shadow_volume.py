"""``umbra.shadow_volume``: the closed shadow volume of every caster, shown as one wire mesh.

The volumes are computed as arrays (addon.core.shadow_volume) and kept, as they are, for
the mask of this session (:func:`built_volumes`): the mask never reads them back from
the mesh.  The mesh is for the user to see: one object, "Umbra Volumes", whose faces
carry the integer face attribute ``umbra_source`` (an index into the mesh's
``umbra_sources`` list of caster names), written in one go and replaced in one
``batch_remove``, so a run costs the same on a scene with many casters and a long
history.  To see one caster's volume: Edit Mode, select by the attribute (or look it up
in the spreadsheet).
"""
import bpy

from .common import NO_LIGHT, InputsPollMixin, as_rendered, per_caster

VOLUME_COLLECTION = "Umbra Volumes"
VOLUME_KIND = "shadow_volume"
#: The one output object (and its mesh).
VOLUME_OBJECT = "Umbra Volumes"

#: The last build's volumes as the core made them: ``(token, [(source, ShadowVolume)],
#: (vertices, faces))``, the token also stored on the mesh it was written to.  Only the
#: last build is kept: an older mesh (after an undo past it, or in a file opened again)
#: is read back instead (addon.masks.read_volumes).
_LAST = {"token": None, "volumes": [], "counts": (0, 0)}


def volume_inputs(context):
    """``(light, casters, problem)``: the light and the meshes that get volumes."""
    from .. import scene_read
    scene = context.scene
    light = scene_read.chosen_light(scene)
    if light is None:
        return None, [], NO_LIGHT
    selected = [o for o in getattr(context, "selected_objects", []) or []
                if o.type in scene_read.GEOMETRY_TYPES and not scene_read.is_umbra_output(o)]
    # Every rendered mesh can hide the light from another, receivers included.
    casters = selected or scene_read.shadow_meshes(scene, context.view_layer)
    if not casters:
        return light, [], "No mesh to cast shadows: add or select meshes"
    return light, casters, ""


def build_volumes(context, casters, light, infinite):
    """``[(caster, (ShadowVolume, reach) or None)]``: every caster's volume, None for a
    flat caster with nothing behind it.  The scene-wide quantities (bounds, reach, far
    plane levels, which boxes are flat) are worked out once for all casters, and the
    volumes of all casters are built in one pass (addon.core.shadow_volume.shadow_volumes)."""
    import numpy as np

    from .. import scene_read
    from ..core.shadow_volume import VolumeScene, box_normals, flat_boxes, shadow_volumes, shadows_nothing
    from ..scene_batch import world_meshes
    depsgraph = context.evaluated_depsgraph_get()
    # One read of the scene for the boxes and the casters (addon.scene_batch), kept for
    # the mask when the caller's block is open.
    with scene_read.reading_once():
        boxes = scene_read.scene_boxes(context.scene, depsgraph)
        meshes = world_meshes(casters, depsgraph)
    names = list(boxes)
    stack = np.array(list(boxes.values()), dtype=np.float64).reshape(-1, 8, 3)
    scene_points = stack.reshape(-1, 3)
    flat = flat_boxes(stack)
    # A flat object's plane (a tilted ground) is a good place for volumes to stop.
    scene = VolumeScene(light, scene_points, box_normals(stack[flat]))
    index = {name: i for i, name in enumerate(names)}
    where = [index.get(caster.name) for caster in casters]
    # Only flat casters (and any outside the boxes) can shadow nothing: they alone are
    # asked, one by one, with progress; every other caster goes straight on.
    ask = [k for k, i in enumerate(where) if i is None or flat[i]]

    position = {casters[k].name: k for k in ask}

    def needed(caster):
        k = position[caster.name]
        i = where[k]
        # Model no more than the scene needs: a flat receiver with everything on its
        # lit side would get a volume that holds nothing.
        others = scene_points if i is None else np.delete(stack, i, axis=0).reshape(-1, 3)
        return not shadows_nothing(meshes[k][0], light, others, box=None if i is None else stack[i])

    kept = {position[c.name]: ok for c, ok in per_caster(context, [casters[k] for k in ask], needed)}
    prepared = [(caster, mesh if kept.get(k, True) else None) for k, (caster, mesh) in enumerate(zip(casters, meshes))]
    todo = [p for _, p in prepared if p is not None]
    # Every caster's reach, far plane and volume in one pass over all their vertices.
    reach = scene.reaches([p[0] for p in todo])
    far = None if infinite else scene.far_planes([p[0] for p in todo], reach)
    volumes = iter(shadow_volumes(todo, light, reach=reach, infinite=infinite, far=far))
    reaches = iter(reach)
    return [(caster, None if p is None else (next(volumes), next(reaches))) for caster, p in prepared]


class UMBRA_OT_shadow_volume(InputsPollMixin, bpy.types.Operator):
    """Build the shadow volume of each caster: silhouette sides, near and far caps"""

    bl_idname = "umbra.shadow_volume"
    bl_label = "Shadow Volumes"
    bl_options = {'REGISTER', 'UNDO'}

    @staticmethod
    def problem(context):
        return volume_inputs(context)[2]

    @as_rendered
    def execute(self, context):
        from .. import mesh_write, scene_read
        from ..core.errors import UmbraError

        settings = context.scene.umbra
        light_obj, casters, problem = volume_inputs(context)
        if problem:
            self.report({'ERROR'}, problem)
            return {'CANCELLED'}
        try:
            light = scene_read.light_of(light_obj, context.evaluated_depsgraph_get())
            results = build_volumes(context, casters, light, settings.volume_infinite)
        except UmbraError as err:
            self.report({'ERROR'}, str(err))
            return {'CANCELLED'}

        collection = mesh_write.output_collection(context.scene, VOLUME_COLLECTION)
        paths, built = [], []
        for caster, result in results:
            volume, reach = result if result is not None else (None, None)
            if volume is None:
                paths.append(f"{caster.name}: flat, nothing behind it, no volume needed")
                continue
            if volume.empty:
                paths.append(f"{caster.name}: no face sees the light")
                continue
            built.append((caster.name, volume, reach))
            paths.append(f"{caster.name}: {volume.path} ({volume.silhouette_edges} silhouette edges, "
                         f"{len(volume.faces)} faces)")
        # Each build replaces the last one whole (one mesh holds every caster's volume),
        # in the same object when there is one: a new object costs a rebuild of the whole
        # scene's dependency graph.
        reuse = mesh_write.reusable_output(collection, VOLUME_KIND, VOLUME_OBJECT) if built else None
        mesh_write.remove_outputs(collection, VOLUME_KIND, keep=reuse)
        if built:
            obj = write_volumes(collection, built, reuse)
            # Set only what differs: setting hide_render, even to its value, rebuilds the
            # scene's dependency graph.
            if obj.display_type != 'WIRE':
                obj.display_type = 'WIRE'
            if not obj.hide_render:
                obj.hide_render = True
            # A volume is a tool, not a surface: a default glTF export must not carry it
            # as a solid that hides the scene.
            hidden = mesh_write.not_exported_collection()
            if obj.name not in hidden.objects:
                hidden.objects.link(obj)
        else:
            remember([], None)
        shown = paths if len(paths) <= 12 else paths[:12] + [f"... {len(paths) - 12} more"]
        self.report({'INFO'}, f"Shadow volumes of {len(casters)} mesh(es) from '{light_obj.name}'"
                              f"{' to infinity' if settings.volume_infinite else ''}: " + "; ".join(shown))
        return {'FINISHED'}


def remember(volumes, data):
    """Keep ``volumes`` ``[(source, ShadowVolume)]`` as the last build's, tied to the mesh
    ``data`` they were written to (None: no mesh)."""
    import uuid
    token = uuid.uuid4().hex
    if data is not None:
        data["umbra_run"] = token
        counts = (len(data.vertices), len(data.polygons))
    else:
        counts = (0, 0)
    _LAST.update(token=token, volumes=list(volumes), counts=counts)


def built_volumes(obj):
    """The ``[(source, ShadowVolume)]`` the output ``obj`` was written from in this
    session, straight from the build (in world space, the object's own transform
    applied, as when it is read back), or None when they are gone (an older build, a
    file opened again) or its mesh no longer has their vertex and face counts."""
    import numpy as np

    from .. import scene_read
    from ..core.shadow_volume import ShadowVolume
    data = obj.data
    if data is None or _LAST["token"] is None or data.get("umbra_run") != _LAST["token"]:
        return None
    if (len(data.vertices), len(data.polygons)) != _LAST["counts"]:
        return None
    matrix = scene_read.matrix_to_numpy(obj.matrix_world)
    if np.allclose(matrix, np.eye(4)):
        return list(_LAST["volumes"])
    # A moved volume's far plane is not worked out again; it just goes unused.
    return [(source, ShadowVolume(v.vertices @ matrix.T, v.faces, v.n_cap, v.path, v.silhouette_edges, None))
            for source, v in _LAST["volumes"]]


def _joined_edges(volumes, offsets):
    """The edges the volumes' build gave (ShadowVolume.edges), joined as their vertices
    are (``offsets``), or None where a volume has none (Blender's are worked out then)."""
    import numpy as np
    if any(v.edges is None for v in volumes):
        return None
    if len(volumes) == 1:
        edge_verts, corner_edge = volumes[0].edges
        return edge_verts, corner_edge.reshape(-1)
    sizes_e = np.array([len(v.edges[0]) for v in volumes], dtype=np.int64)
    edge_start = np.cumsum(sizes_e) - sizes_e
    edge_verts = np.concatenate([v.edges[0] + np.int32(o) for v, o in zip(volumes, offsets)])
    corner_edge = np.concatenate([v.edges[1].reshape(-1) + np.int32(e) for v, e in zip(volumes, edge_start)])
    return edge_verts, corner_edge


def write_volumes(collection, built, reuse=None):
    """The one mesh object of the volumes ``built`` ``[(source, ShadowVolume, reach)]``:
    displayable positions (points at infinity placed ``reach`` out), the FACE attribute
    ``umbra_source`` (index into the mesh's ``umbra_sources`` names) and, per source,
    ``umbra_n_cap``, ``umbra_path`` and ``umbra_far_plane`` (4 numbers each, the plane's
    normal and offset; all 0 for none); for volumes with points at infinity, the
    homogeneous coordinates as the POINT attributes ``umbra_xyz``/``umbra_w``.  ``reuse``:
    an earlier volume object (mesh_write.reusable_output) to fill again instead."""
    import numpy as np

    from .. import mesh_write
    from ..core.ground_shadow import PolygonMesh
    from ..core.shadow_volume import finite_points
    sizes_v = np.array([len(v.vertices) for _, v, _ in built], dtype=np.int64)
    sizes_f = np.array([len(v.faces) for _, v, _ in built], dtype=np.int64)
    offsets = np.cumsum(sizes_v) - sizes_v
    if len(built) == 1:
        homogeneous, faces = built[0][1].vertices, built[0][1].faces
    else:
        homogeneous = np.concatenate([v.vertices for _, v, _ in built])
        faces = np.concatenate([v.faces for _, v, _ in built]) + np.repeat(offsets, sizes_f)[:, None]
    at_infinity = bool(np.any(homogeneous[:, 3] != 1.0))
    positions = finite_points(homogeneous, np.repeat([reach for _, _, reach in built], sizes_v)[:, None]) \
        if at_infinity else homogeneous[:, :3]
    mesh = PolygonMesh(positions, faces.reshape(-1), np.full(len(faces), 3, dtype=np.int64))
    data = mesh_write.polygon_mesh(VOLUME_OBJECT, mesh, validate=False, into=None if reuse is None else reuse.data,
                                   edges=_joined_edges([v for _, v, _ in built], offsets))
    mesh_write.face_attribute(data, "umbra_source", 'INT', np.repeat(np.arange(len(built)), sizes_f))
    if at_infinity:
        # Only points at infinity need more than the positions themselves.
        mesh_write.point_attribute(data, "umbra_xyz", 'FLOAT_VECTOR', homogeneous[:, :3])
        mesh_write.point_attribute(data, "umbra_w", 'FLOAT', homogeneous[:, 3])
    data["umbra_sources"] = [source for source, _, _ in built]
    data["umbra_n_cap"] = [int(v.n_cap) for _, v, _ in built]
    data["umbra_path"] = [v.path for _, v, _ in built]
    far = np.zeros((len(built), 4))
    for k, (_, v, _) in enumerate(built):
        if v.far_plane is not None:
            far[k] = [*map(float, v.far_plane.normal), float(v.far_plane.offset)]
    data["umbra_far_plane"] = far.reshape(-1).tolist()
    obj = reuse if reuse is not None else mesh_write.link_output(collection, VOLUME_OBJECT, data, VOLUME_KIND, "")
    remember([(source, v) for source, v, _ in built], data)
    return obj
