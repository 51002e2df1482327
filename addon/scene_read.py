"""Reading Blender data into the numpy arrays that addon.core works on."""
import contextlib

import numpy as np

#: Names of the collections that hold Umbra's outputs; scene readers skip them.
OUTPUT_COLLECTIONS = ("Umbra Shadows", "Umbra Volumes")


def matrix_to_numpy(matrix):
    """A mathutils Matrix as ``(4, 4) float64``."""
    return np.array(matrix, dtype=np.float64)


# Hostile input is stopped here, where the scene is read, once for every method: NaN or
# infinite coordinates and transforms that flatten space (a zero scale on some axis) give
# a message that names the object and the fix instead of a LinAlgError or NaN deep in
# the core.

def checked_matrix(name, matrix):
    """``matrix`` ``(4, 4)``, the world matrix of the object ``name``, when it is finite
    and invertible; else NonFiniteError or SingularTransformError for the user."""
    import math

    from .core.errors import NonFiniteError, SingularTransformError
    from .core.tolerance import TOL
    matrix = np.asarray(matrix, dtype=np.float64)
    # On 16 Python floats: this runs for every object read, where numpy's per-call cost
    # on tiny arrays was most of the time on scenes of thousands of objects (and a
    # generator over them, a frame per float, most of what was left).
    rows = matrix.tolist()
    if not all(map(math.isfinite, [x for row in rows for x in row])):
        raise NonFiniteError(f"'{name}' has a transform with NaN or infinite values: reset its location, "
                             "rotation and scale (Object > Clear) or those of its parents")
    a, b, c = rows[0], rows[1], rows[2]
    columns = math.sqrt(a[0] ** 2 + b[0] ** 2 + c[0] ** 2) * math.sqrt(a[1] ** 2 + b[1] ** 2 + c[1] ** 2) \
        * math.sqrt(a[2] ** 2 + b[2] ** 2 + c[2] ** 2)
    # projection.determinant's closed form of the upper 3 x 3, on the same floats.
    det = a[0] * (b[1] * c[2] - b[2] * c[1]) + a[1] * (b[2] * c[0] - b[0] * c[2]) + a[2] * (b[0] * c[1] - b[1] * c[0])
    if abs(det) <= TOL.zero * columns:
        raise SingularTransformError(f"'{name}' has zero scale on an axis (its transform flattens it): give "
                                     "every axis of its scale (and its parents') a non-zero value")
    return matrix


def checked_points(name, points):
    """``points`` ``(n, 3)`` of the object ``name`` when every coordinate is finite, else
    NonFiniteError for the user."""
    from .core.errors import NonFiniteError
    # Blender stores an infinite coordinate as float32's largest value: that is inf too.
    finite = np.abs(points) < np.finfo(np.float32).max
    if not finite.all():
        bad = int((~finite.reshape(len(points), -1).all(axis=1)).sum()) if len(points) else 0
        raise NonFiniteError(f"'{name}' has {bad} vertex(es) with NaN or infinite coordinates: fix or delete "
                             "them (or the modifier that makes them) before Umbra can read it")
    return points


def is_umbra_output(obj):
    return "umbra_kind" in obj.keys()


#: Instancing that places an object's children at its vertices or faces.
ELEMENT_INSTANCING = {'VERTS', 'FACES'}
#: Object types whose evaluated geometry is a mesh a render shows.
GEOMETRY_TYPES = {'MESH', 'CURVE', 'SURFACE', 'META', 'FONT'}


def render_meshes(scene, view_layer=None):
    """Objects with surface geometry that a render of ``scene`` shows (meshes, and curves,
    surfaces, metaballs and text through their evaluated mesh, and instancers such as a
    collection instance, whose instances :func:`world_mesh` reads as their geometry),
    Umbra's outputs left out.  An object in a collection that is disabled in renders or
    excluded from the view layer is left out too, as a render leaves it out."""
    view_layer = view_layer or scene.view_layers[0]
    # Inside a reading_once block the list is made once (a few RNA reads per object, six
    # times a run on scenes of thousands); a layer that gains or loses objects (a method's
    # output added) is listed again.
    store = reading_once._store
    key = ("render meshes", view_layer.as_pointer(), len(view_layer.objects))
    if store is not None and key in store:
        return list(store[key])
    rendered = _rendered_objects(view_layer)
    stood_in = _hidden_by_database()
    # Right after objects are removed the layer can still list them, as None.
    found = [o for o in view_layer.objects
             if o is not None and (o.type in GEOMETRY_TYPES or instancer(o))
             and (not o.hide_render or o.name in stood_in)
             and not is_umbra_output(o) and o.name in rendered and not _placed_by_parent(o)]
    if store is not None:
        store[key] = tuple(found)
    return found


#: The polygon database's collection (see addon.operators.polygon_db).
DATABASE_COLLECTION = "Umbra Polygon DB"


def _hidden_by_database():
    """Names of the sources a polygon database hides from renders: its fragments stand in
    for them there, and every method still reads them as the scene.  The mark is on each
    source (``umbra_stood_in``, see addon.operators.polygon_db), so it holds wherever the
    database's collection has gone."""
    import bpy
    return {o.name for o in bpy.data.objects if "umbra_stood_in" in o.keys()}


def _placed_by_parent(obj):
    """True for the child of a vertex or face instancer: a render shows it only where
    its parent places it, which the parent's world mesh holds."""
    return obj.parent is not None and obj.parent.instance_type in ELEMENT_INSTANCING


def camera_meshes(scene, view_layer=None):
    """The :func:`render_meshes` the camera sees."""
    return [o for o in render_meshes(scene, view_layer) if seen_by_camera(o)]


def shadow_meshes(scene, view_layer=None):
    """The :func:`render_meshes` that cast shadows."""
    return [o for o in render_meshes(scene, view_layer) if casts_shadow(o)]


def casts_shadow(obj):
    """Whether Cycles' shadow rays see ``obj`` (its *Shadow* ray visibility)."""
    return bool(getattr(obj, "visible_shadow", True))


def seen_by_camera(obj):
    """Whether the camera sees ``obj`` (its *Camera* ray visibility)."""
    return bool(getattr(obj, "visible_camera", True))


def _rendered_objects(view_layer):
    """Names of the objects in the layer's collections that a render includes: none of
    the collections on the way down excluded or disabled in renders."""
    names, stack = set(), [view_layer.layer_collection]
    while stack:
        layer = stack.pop()
        if layer.exclude or layer.collection.hide_render:
            continue
        names.update(o.name for o in layer.collection.objects)
        stack.extend(layer.children)
    return names


def instancer(obj):
    """True when ``obj`` may place instances a render shows: a collection instance, vertex
    or face instancing, a particle system or Geometry Nodes (which can output instances)."""
    if obj.instance_type == 'COLLECTION':
        return obj.instance_collection is not None
    if obj.instance_type in ELEMENT_INSTANCING:
        return True
    return any(m.type in {'NODES', 'PARTICLE_SYSTEM'} for m in getattr(obj, "modifiers", ()))


def _attribute(mesh, name, dtype, width=1):
    """A mesh attribute as a flat numpy array through the fast raw foreach_get path, or None."""
    attr = mesh.attributes.get(name)
    if attr is None:
        return None
    out = np.empty(len(attr.data) * width, dtype=dtype)
    attr.data.foreach_get("vector" if name == "position" else "value", out)
    return out


def triangle_corners(mesh):
    """The face corner (loop) of each corner of each triangle, ``(m, 3) int64``, in the
    order :func:`mesh_triangles` gives the triangles."""
    corner_vert = _attribute(mesh, ".corner_vert", np.int32)
    n_faces = len(mesh.polygons)
    if corner_vert is not None and len(corner_vert) == 3 * n_faces:
        return np.arange(3 * n_faces, dtype=np.int64).reshape(-1, 3)
    if corner_vert is not None and len(corner_vert) <= 4 * n_faces:
        starts = np.empty(n_faces, dtype=np.int32)
        mesh.polygons.foreach_get("loop_start", starts)
        sizes = np.diff(np.append(starts, len(corner_vert)))
        if sizes.max(initial=3) <= 4 and sizes.min(initial=3) >= 3:
            positions = _attribute(mesh, "position", np.float32, 3).reshape(-1, 3)
            t = starts[sizes == 3][:, None] + np.arange(3)
            c = starts[sizes == 4][:, None] + np.arange(4)
            flip = _quad_flip(positions, corner_vert[c].astype(np.int64))
            c = np.where(flip[:, None], np.roll(c, -1, axis=1), c)
            return np.concatenate([t, c[:, [0, 1, 2]], c[:, [0, 2, 3]]]).astype(np.int64)
    mesh.calc_loop_triangles()
    loops = np.empty(len(mesh.loop_triangles) * 3, dtype=np.int32)
    mesh.loop_triangles.foreach_get("loops", loops)
    return loops.reshape(-1, 3).astype(np.int64)


def triangle_polygons(mesh, corners=None):
    """The polygon ``(m,) int64`` each triangle of :func:`mesh_triangles` comes from, given
    (or working out) its :func:`triangle_corners`."""
    corners = triangle_corners(mesh) if corners is None else corners
    starts = np.empty(len(mesh.polygons), dtype=np.int64)
    mesh.polygons.foreach_get("loop_start", starts)
    return np.searchsorted(starts, corners[:, 0], side="right") - 1


def world_corner_normals(obj, depsgraph, triangles):
    """World-space corner normals ``(k, 3, 3)`` of the given triangles (indices into the
    order of :func:`world_mesh`) of ``obj``'s evaluated mesh, unit length."""
    if instancer(obj):
        # Its own surface's triangles, then each instance's, as world_mesh merges them.
        parts = [_corner_normals_to_world(_mesh_corner_normals(mesh), checked_matrix(obj.name, matrix))
                 for mesh, matrix in _surfaces(obj, depsgraph)]
        return np.concatenate(parts)[triangles] if parts else np.zeros((len(triangles), 3, 3))
    evaluated = obj.evaluated_get(depsgraph)
    matrix = checked_matrix(obj.name, matrix_to_numpy(evaluated.matrix_world))
    with _evaluated_mesh(evaluated) as mesh:
        normals = _vertex_domain_normals(obj, depsgraph, mesh, triangles, matrix)
        if normals is None:
            normals = _mesh_corner_normals(mesh, triangles)
    return _corner_normals_to_world(normals, matrix)


def _vertex_domain_normals(obj, depsgraph, mesh, triangles, matrix):
    """:func:`_mesh_corner_normals` of a mesh whose normals are per vertex (Blender's
    Point normals domain: no sharp face or edge, no custom normals), where Blender's
    corner normals are its vertex normals gathered by each corner's vertex: read from
    the vertex normals and the faces :func:`world_mesh` already holds (a fraction of the
    corner normals and corners), else None."""
    if getattr(mesh, "normals_domain", None) != 'POINT':
        return None
    faces = world_mesh(obj, depsgraph)[1]
    if len(faces) != len(mesh.loops) - 2 * len(mesh.polygons):
        return None  # not this mesh's triangles (a polygon of k corners is k - 2 of them)
    from .core.projection import determinant
    corners = faces[triangles]
    if determinant(matrix[:3, :3]) < 0:
        corners = corners[:, ::-1]  # world_mesh turned the mirrored faces round
    vertex = np.empty(len(mesh.vertices) * 3, dtype=np.float32)
    mesh.vertex_normals.foreach_get("vector", vertex)
    return vertex.reshape(-1, 3)[corners].astype(np.float64)


def _corner_normals_to_world(normals, matrix):
    from .core.batch_transform import rows_times
    from .core.projection import determinant, inverse
    # (The products and sums the batched read of many objects makes too: the same bits.)
    world = rows_times(normals, inverse(matrix[:3, :3]))
    if determinant(matrix[:3, :3]) < 0:
        world = world[:, ::-1]  # world_mesh turns mirrored faces round
    return world / np.maximum(np.linalg.norm(world, axis=2, keepdims=True), 1e-300)


def _mesh_corner_normals(mesh, triangles=None):
    """Object-space corner normals ``(m, 3, 3)`` of the triangles of ``mesh`` (all, or
    the indices ``triangles``): the normals Cycles shades with (:func:`shading_normals`)."""
    corners = triangle_corners(mesh)
    if triangles is not None:
        corners = corners[triangles]
    return shading_normals(mesh, corners)


def shading_normals(mesh, corners=None):
    """The normal Cycles shades each face corner of ``mesh`` with, ``(corners, 3) float64``,
    object space (only the corner indices ``corners`` when given: just those go to float64).

    Why not ``mesh.corner_normals``: Cycles reads a mesh with ``normals_domain(true)``
    (intern/cycles/blender/mesh.cpp, ``create_mesh``), which says it handles sharp faces
    itself.  Where the only sharpness is ``sharp_face`` (no sharp edge, no custom normal),
    that is the Point domain: the sharp faces are drawn flat and the smooth ones
    interpolate the VERTEX normals, averaged over every face round the vertex, the sharp
    ones included.  ``corner_normals`` (Blender's ``normals_domain()``) splits the smooth
    fans at the sharp faces instead, so on an arch with sharp fronts the normals along the
    edge differed from Cycles' by up to 40 degrees, and points Cycles lights near the
    terminator were called turned away.  Every other mesh gets ``corner_normals``, as
    Cycles does (its Corner domain)."""
    n_corners = len(mesh.loops)
    normals = np.empty(n_corners * 3, dtype=np.float32)
    sharp_face = _attribute(mesh, "sharp_face", bool)
    sharp_edge = _attribute(mesh, "sharp_edge", bool)
    point_domain = (sharp_face is not None and sharp_face.any() and not sharp_face.all()
                    and (sharp_edge is None or not sharp_edge.any()) and not mesh.has_custom_normals)
    if not point_domain:
        mesh.corner_normals.foreach_get("vector", normals)
        normals = normals.reshape(-1, 3)
        return (normals if corners is None else normals[corners]).astype(np.float64)
    vertex = np.empty(len(mesh.vertices) * 3, dtype=np.float32)
    mesh.vertex_normals.foreach_get("vector", vertex)
    face = np.empty(len(mesh.polygons) * 3, dtype=np.float32)
    mesh.polygon_normals.foreach_get("vector", face)
    corner_vert = np.empty(n_corners, dtype=np.int32)
    mesh.loops.foreach_get("vertex_index", corner_vert)
    starts = np.empty(len(mesh.polygons), dtype=np.int64)
    mesh.polygons.foreach_get("loop_start", starts)
    face_of_corner = np.repeat(np.arange(len(starts)), np.diff(np.append(starts, n_corners)))
    out = vertex.reshape(-1, 3).astype(np.float64)[corner_vert]
    flat = sharp_face[face_of_corner]
    out[flat] = face.reshape(-1, 3).astype(np.float64)[face_of_corner[flat]]
    return out if corners is None else out[corners]


@contextlib.contextmanager
def _evaluated_mesh(evaluated):
    """The mesh of an evaluated object: its own data, or (a curve, text, metaball) a
    temporary mesh, freed when the block ends."""
    if evaluated.type == 'MESH':
        yield evaluated.data
        return
    try:
        yield evaluated.to_mesh()
    finally:
        evaluated.to_mesh_clear()


#: :func:`_evaluated_mesh` for the operators that read a source's faces.
evaluated_mesh = _evaluated_mesh


def _surfaces(obj, depsgraph):
    """``(mesh, matrix (4, 4))`` of what a render shows of ``obj``: its own evaluated
    surface (where shown), then each mesh instance it places.  Each mesh is valid only
    until the next one is asked for."""
    evaluated = obj.evaluated_get(depsgraph)
    if own_surface_shown(obj):
        with _evaluated_mesh(evaluated) as mesh:
            yield mesh, matrix_to_numpy(evaluated.matrix_world)
    if instancer(obj):
        yield from _instances(obj, depsgraph)


def _quad_flip(positions, q):
    """Blender's is_quad_flip_v3_first_third_fast on quads ``q`` ``(k, 4)``: split along 1-3."""
    p = positions
    d12, d13, d14 = p[q[:, 1]] - p[q[:, 0]], p[q[:, 2]] - p[q[:, 0]], p[q[:, 3]] - p[q[:, 0]]
    return np.einsum("ij,ij->i", np.cross(d12, d13), np.cross(d14, d13)) > 0


def mesh_triangles(mesh):
    """Triangles of a Mesh datablock, as Blender itself triangulates it.

    Returns ``(positions (n, 3) float32 or float64 object space, faces (m, 3) int64,
    face_edges (m, 3) int64 or None)``.  ``face_edges`` are the ids of the triangle
    sides' edges (mesh edges, and one id per quad diagonal), which make outline
    searches linear; they are None for meshes with faces of more than four corners,
    which are read through ``loop_triangles`` instead.
    """
    positions = _attribute(mesh, "position", np.float32, 3)
    corner_vert = _attribute(mesh, ".corner_vert", np.int32)
    corner_edge = _attribute(mesh, ".corner_edge", np.int32)
    if positions is None or corner_vert is None or corner_edge is None:
        return _loop_triangles(mesh)
    positions = positions.reshape(-1, 3)
    n_faces, n_corners = len(mesh.polygons), len(corner_vert)
    if n_corners == 3 * n_faces:
        return (positions, corner_vert.reshape(-1, 3).astype(np.int64),
                corner_edge.reshape(-1, 3).astype(np.int64))
    if n_corners > 4 * n_faces:
        return _loop_triangles(mesh)
    starts = np.empty(n_faces, dtype=np.int32)
    mesh.polygons.foreach_get("loop_start", starts)
    sizes = np.diff(np.append(starts, n_corners))
    if sizes.max(initial=3) > 4 or sizes.min(initial=3) < 3:
        return _loop_triangles(mesh)
    return _tris_and_quads(positions, corner_vert, corner_edge, starts, sizes, len(mesh.edges))


def _tris_and_quads(positions, corner_vert, corner_edge, starts, sizes, n_edges):
    tri_start = starts[sizes == 3]
    quad_start = starts[sizes == 4]
    c = quad_start[:, None] + np.arange(4)
    q = corner_vert[c].astype(np.int64)
    e = corner_edge[c].astype(np.int64)
    # Blender splits a quad along 0-2 unless its two halves face opposite ways
    # (is_quad_flip_v3_first_third_fast), then along 1-3; the same test, in float32
    # object space, gives the same triangles.
    flip = _quad_flip(positions, q)
    diagonal = n_edges + np.arange(len(q), dtype=np.int64)
    q = np.where(flip[:, None], np.roll(q, -1, axis=1), q)
    e = np.where(flip[:, None], np.roll(e, -1, axis=1), e)
    t = tri_start[:, None] + np.arange(3)
    faces = np.concatenate([corner_vert[t].astype(np.int64), q[:, [0, 1, 2]], q[:, [0, 2, 3]]])
    face_edges = np.concatenate([corner_edge[t].astype(np.int64),
                                 np.column_stack([e[:, 0], e[:, 1], diagonal]),
                                 np.column_stack([diagonal, e[:, 2], e[:, 3]])])
    return positions, faces, face_edges


def _loop_triangles(mesh):
    mesh.calc_loop_triangles()
    co = np.empty(len(mesh.vertices) * 3, dtype=np.float64)
    mesh.vertices.foreach_get("co", co)
    tri = np.empty(len(mesh.loop_triangles) * 3, dtype=np.int32)
    mesh.loop_triangles.foreach_get("vertices", tri)
    return co.reshape(-1, 3), tri.reshape(-1, 3).astype(np.int64), None


class reading_once:
    """``with scene_read.reading_once():`` every :func:`world_mesh` of an object inside
    the block reads Blender once and hands the same (read-only) arrays to every later
    caller in it.  For work that reads a scene several times while nothing changes its
    meshes: AUTO's facts, then the chosen method's build, then its mask; every light
    sample of a soft mask.  Umbra's outputs are always read afresh."""

    _store = None  # {object pointer: arrays} while a block is open, else None

    def __enter__(self):
        self._outer = reading_once._store
        if reading_once._store is None:
            reading_once._store = {}
        return self

    def __exit__(self, *exc):
        reading_once._store = self._outer
        return False

    @staticmethod
    def kept(key, compute):
        """``compute()`` (arrays: a tuple, or a dict of them), worked out once per open
        block for ``key`` and handed out read-only after; worked out afresh each call
        outside a block."""
        store = reading_once._store
        if store is None:
            return compute()
        if key not in store:
            value = compute()
            for a in (value.values() if isinstance(value, dict) else value):
                if a is not None:
                    a.flags.writeable = False
            store[key] = value
        return store[key]


def world_mesh(obj, depsgraph):
    """The evaluated mesh of ``obj`` (modifiers applied) in world space.

    Returns ``(vertices (n, 3) float64, faces (m, 3) int64, face_edges (m, 3) int64 or None)``.
    """
    # Umbra's own outputs are replaced as methods run; only sources stay put.
    if is_umbra_output(obj):
        return _read_world_mesh(obj, depsgraph)
    return reading_once.kept(obj.as_pointer(), lambda: _read_world_mesh(obj, depsgraph))


def _read_world_mesh(obj, depsgraph):
    vertices, faces, face_edges = _merged_world([(*mesh_triangles(mesh), checked_matrix(obj.name, matrix))
                                                 for mesh, matrix in _surfaces(obj, depsgraph)])
    return checked_points(obj.name, vertices), faces, face_edges


def _to_world(positions, faces, face_edges, matrix):
    from .core.projection import apply_homogeneous, determinant
    vertices = apply_homogeneous(matrix[:3], positions)
    if determinant(matrix[:3, :3]) < 0:
        # A mirroring transform turns the faces inside out; turn them back.
        faces = faces[:, ::-1]
        face_edges = None if face_edges is None else face_edges[:, [1, 0, 2]]
    return vertices, faces, face_edges


def _merged_world(parts):
    """One world mesh from ``[(positions, faces, face_edges, matrix)]``; edge ids are
    kept apart per part, and dropped if a part has none."""
    if len(parts) == 1:
        return _to_world(*parts[0])
    vertices, faces, edges, offset, edge_offset = [], [], [], 0, 0
    for part in parts:
        v, f, e = _to_world(*part)
        vertices.append(v)
        faces.append(f + offset)
        offset += len(v)
        if edges is not None and e is not None:
            edges.append(e + edge_offset)
            edge_offset += int(e.max()) + 1 if len(e) else 0
        else:
            edges = None
    if not vertices:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), None
    return np.concatenate(vertices), np.concatenate(faces), (np.concatenate(edges) if edges else None)


def own_surface_shown(obj):
    """Whether a render shows ``obj``'s own surface (an instancer of vertices, faces or
    particles shows it only with *Show Instancer for Render*)."""
    if obj.type not in GEOMETRY_TYPES:
        return False
    if obj.instance_type in ELEMENT_INSTANCING or any(m.type == 'PARTICLE_SYSTEM' for m in obj.modifiers):
        return bool(obj.show_instancer_for_render)
    return True


def places_instances(obj, depsgraph):
    """True when ``obj`` places at least one mesh instance a render shows."""
    return instancer(obj) and next(_instances(obj, depsgraph), None) is not None


def _instances(obj, depsgraph):
    """``(mesh, matrix (4, 4))`` of every mesh instance ``obj`` places, as the depsgraph
    lists them (the viewport's), less what a render leaves out: a collection disabled in
    renders places no instances, nor does an object disabled in renders.  Each mesh is
    valid only until the next one is yielded."""
    if obj.instance_type == 'COLLECTION' and obj.instance_collection is not None \
            and obj.instance_collection.hide_render:
        return
    for inst in depsgraph.object_instances:
        if not inst.is_instance or inst.parent is None or inst.parent.original != obj.original:
            continue
        source = inst.object.original
        # Geometry Nodes' instances name the instancer itself, whose own flag is render_meshes'.
        if source != obj.original and source.hide_render:
            continue
        if inst.object.type == 'MESH' and inst.object.data is not None:
            yield inst.object.data, matrix_to_numpy(inst.matrix_world)


def world_triangles(obj, depsgraph):
    """``(vertices (n, 3) float64, faces (m, 3) int64)`` of ``obj`` in world space."""
    vertices, faces, _ = world_mesh(obj, depsgraph)
    return vertices, faces


def merged_triangles(objects, depsgraph):
    """Triangles of several objects in one array.

    Returns ``(vertices (n, 3), faces (m, 3), owner (m,) int64)`` where ``owner`` is the
    index into ``objects`` of each face's object.
    """
    if not objects:
        return np.zeros((0, 3)), np.zeros((0, 3), np.int64), np.zeros(0, np.int64)
    from .scene_batch import world_meshes
    parts = world_meshes(objects, depsgraph)
    if len(parts) <= 64:
        # A few parts (a million-triangle scan): each written once into arrays of the
        # final size, its offset added on the way (a concatenation, then the offsets in
        # place, is two passes over a million faces).
        n_v, n_f = sum(len(v) for v, _, _ in parts), sum(len(f) for _, f, _ in parts)
        vertices = np.empty((n_v, 3), dtype=np.float64)
        faces = np.empty((n_f, 3), dtype=np.int64)
        owner = np.empty(n_f, dtype=np.int64)
        v0 = f0 = 0
        for i, (v, f, _) in enumerate(parts):
            vertices[v0:v0 + len(v)] = v
            np.add(f, v0, out=faces[f0:f0 + len(f)])
            owner[f0:f0 + len(f)] = i
            v0, f0 = v0 + len(v), f0 + len(f)
        return vertices, faces, owner
    n_v = np.array([len(v) for v, _, _ in parts], dtype=np.int64)
    n_f = np.array([len(f) for _, f, _ in parts], dtype=np.int64)
    # Each part once into arrays of the final size, the faces' offsets in one pass.
    vertices = np.concatenate([v for v, _, _ in parts]).astype(np.float64, copy=False).reshape(-1, 3)
    faces = np.concatenate([f for _, f, _ in parts]).astype(np.int64, copy=False).reshape(-1, 3)
    faces += np.repeat(np.cumsum(n_v) - n_v, n_f)[:, None]
    owner = np.repeat(np.arange(len(parts), dtype=np.int64), n_f)
    return vertices, faces, owner


def scene_boxes(scene, depsgraph):
    """World bounding-box corners ``(8, 3)`` of every rendered mesh, by object name.
    Inside a :class:`reading_once` block they are worked out once for the same rendered
    objects (read-only arrays; a new dict each call)."""
    objects = render_meshes(scene)
    return dict(reading_once.kept(("boxes", tuple(o.as_pointer() for o in objects)),
                                  lambda: _scene_boxes(objects, depsgraph)))


def _scene_boxes(objects, depsgraph):
    from .scene_batch import boxes
    return boxes(objects, depsgraph)


def object_box(obj, depsgraph):
    """World bounding-box corners ``(8, 3)`` of one rendered mesh (:func:`scene_boxes`)."""
    from .core.geometry import bounds
    from .core.projection import apply_homogeneous
    if instancer(obj):
        # An instancer's own box leaves its instances out: box its world mesh.
        vertices = world_mesh(obj, depsgraph)[0]
        lo, hi = bounds(vertices) if len(vertices) else (np.zeros(3), np.zeros(3))
        return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                         for z in (lo[2], hi[2])], dtype=np.float64)
    evaluated = obj.evaluated_get(depsgraph)
    # Blender's float32 corners in one copy (a tuple per corner cost 30 times more).
    corners = np.empty(24, dtype=np.float32)
    evaluated.bound_box.foreach_get(corners)
    box = checked_points(obj.name, corners.reshape(8, 3).astype(np.float64))
    matrix = checked_matrix(obj.name, matrix_to_numpy(evaluated.matrix_world))
    # (The sums of apply_homogeneous, as the batched read of many objects makes them.)
    return apply_homogeneous(matrix[:3], box)


def light_of(obj, depsgraph):
    """The core Light for a Blender light object: suns are directions, others points."""
    from .core.errors import NonFiniteError
    from .core.geometry import Light
    matrix = matrix_to_numpy(obj.evaluated_get(depsgraph).matrix_world)
    if not np.all(np.isfinite(matrix)):
        raise NonFiniteError(f"The light '{obj.name}' has a transform with NaN or infinite values: reset its "
                             "location and rotation (Object > Clear)")
    if obj.data.type == 'SUN':
        # A sun shines along its local -Z; the lesson's L points back at the light.
        return Light.sun(matrix[:3, 2])
    return Light.point(matrix[:3, 3])


def spot_cone(obj, depsgraph):
    """``(direction (3,), half_angle)`` of a spot light, None for other lights."""
    if obj.data.type != 'SPOT':
        return None
    matrix = matrix_to_numpy(obj.evaluated_get(depsgraph).matrix_world)
    return -matrix[:3, 2], float(obj.data.spot_size) / 2.0


def render_size(scene):
    """Pixel size ``(width, height)`` of the scene's render."""
    r = scene.render
    return (max(1, int(r.resolution_x * r.resolution_percentage / 100)),
            max(1, int(r.resolution_y * r.resolution_percentage / 100)))


def camera_matrix(scene, depsgraph, size=None):
    """World-to-clip matrix ``(4, 4)`` of the scene camera, Blender's own camera model
    (sensor fit, shift, clipping, pixel aspect) for an image of ``size`` pixels."""
    width, height = size or render_size(scene)
    cam = scene.camera.evaluated_get(depsgraph)
    checked_matrix(cam.name, matrix_to_numpy(cam.matrix_world))
    projection = cam.calc_matrix_camera(depsgraph, x=width, y=height,
                                        scale_x=scene.render.pixel_aspect_x,
                                        scale_y=scene.render.pixel_aspect_y)
    return matrix_to_numpy(projection) @ matrix_to_numpy(cam.matrix_world.inverted())


def first_light(scene):
    """The scene's first light that a render uses (not disabled in renders, nor in a
    collection disabled or excluded), else its first light of any kind, else None."""
    lights = [obj for obj in scene.objects if obj.type == 'LIGHT']
    rendered = _rendered_objects(scene.view_layers[0]) if lights else set()
    shown = [obj for obj in lights if not obj.hide_render and obj.name in rendered]
    return (shown or lights or [None])[0]


def chosen_light(scene):
    """The light in the Umbra settings, or the scene's first light."""
    light = scene.umbra.light
    return light if light is not None and light.name in scene.objects else first_light(scene)


def flat_upward_plane(obj, depsgraph):
    """The world plane of a flat mesh whose faces look up (+Z), else None."""
    from .core.errors import UmbraError
    from .core.geometry import fit_plane
    from .core.tolerance import TOL
    store = reading_once._store
    key = ("flat", obj.as_pointer())
    if store is not None and not is_umbra_output(obj) and key in store:
        return store[key]
    evaluated = obj.evaluated_get(depsgraph)
    positions = _attribute(evaluated.data, "position", np.float32, 3) if evaluated.type == 'MESH' else None
    if positions is not None:
        # A cheap test first, in object space (an affine map keeps planes planar), so that
        # dense casters cost one pass over their vertices: a plane through a sample of
        # the vertices must hold all the others.
        positions = checked_points(obj.name, positions.reshape(-1, 3))
        checked_matrix(obj.name, matrix_to_numpy(evaluated.matrix_world))
        if len(positions) < 3:
            return None
        sample = positions[:: max(1, len(positions) // 256)].astype(np.float64)
        centre = sample.mean(axis=0)
        normal = np.linalg.svd(sample - centre, full_matrices=False)[2][2]
        # The extent from the bounding box (the vertices' own), and the sample alone
        # rejects a curved caster (the plane must hold it too) before any pass over every
        # vertex.
        box = np.array([tuple(c) for c in evaluated.bound_box], dtype=np.float64)
        limit = 10 * TOL.planar * max(float(np.linalg.norm(box.max(axis=0) - box.min(axis=0))), 1e-30)
        if np.abs((sample - centre) @ normal).max() > limit:
            return _remember(store, key, obj, None)
        heights = positions @ normal.astype(np.float32) - np.float32(centre @ normal)
        if np.abs(heights).max() > limit:
            return _remember(store, key, obj, None)
    vertices, faces = world_triangles(obj, depsgraph)
    if len(faces) == 0:
        return _remember(store, key, obj, None)
    try:
        plane = fit_plane(vertices[np.unique(faces)], up=_mean_normal(vertices, faces))
    except UmbraError:
        return _remember(store, key, obj, None)
    return _remember(store, key, obj, plane if plane.normal[2] > 1e-6 else None)


def _remember(store, key, obj, value):
    """``value``, kept in the :class:`reading_once` store (when a block is open) for the
    next asker about the same source object."""
    if store is not None and not is_umbra_output(obj):
        store[key] = value
    return value


def _mean_normal(vertices, faces):
    from .core.geometry import face_normals
    return face_normals(vertices, faces).sum(axis=0)


def ground_plane(obj, depsgraph):
    """The plane of ``obj``, oriented to the side its faces look at.

    Raises NotPlanarError or DegenerateInputError with a message for the user.
    """
    from .core.geometry import fit_plane
    vertices, faces = world_triangles(obj, depsgraph)
    if len(faces) == 0:
        from .core.errors import DegenerateInputError
        raise DegenerateInputError(f"The ground '{obj.name}' has no faces.")
    used = vertices[np.unique(faces)]
    return fit_plane(used, up=_mean_normal(vertices, faces)), used


def default_ground(scene, depsgraph, flat=None):
    """The lowest flat mesh facing up, or None.  ``flat``, the names of the meshes a
    caller already knows to be flat (``addon.core.geometry.flat_plane``), spares the
    others the test."""
    best, best_height = None, np.inf
    for obj in render_meshes(scene):
        if obj.type != 'MESH' or len(obj.data.polygons) == 0 or (flat is not None and obj.name not in flat):
            continue
        plane = flat_upward_plane(obj, depsgraph)
        if plane is None:
            continue
        height = float(matrix_to_numpy(obj.matrix_world)[2, 3])
        if plane.normal[2] > 0.5:
            # Height of the plane at the object's origin, robust to where the origin is.
            height = plane.offset / plane.normal[2]
        if height < best_height:
            best, best_height = obj, height
    return best


def chosen_ground(scene, depsgraph, flat=None):
    ground = scene.umbra.ground
    if ground is not None and ground.name in scene.objects:
        return ground
    return default_ground(scene, depsgraph, flat)


def chosen_casters(context, ground):
    """Selected meshes, or every rendered mesh but the ground."""
    scene = context.scene
    selected = [o for o in getattr(context, "selected_objects", []) or []
                if o.type in GEOMETRY_TYPES and o != ground and not is_umbra_output(o)]
    if selected:
        return selected
    return [o for o in render_meshes(scene, context.view_layer) if o != ground and casts_shadow(o)]


class Placement:
    """Where the chosen light and the camera are against the scene's meshes, the cases
    that break methods silently: ``light_on`` (a mesh whose surface the point light
    touches: Cycles' shadow rays all end on it), ``light_inside`` (closed meshes that
    enclose the light: everything outside them is in shadow) and ``camera_inside``
    (closed meshes round the camera), each a list of object names.  Only meshes whose
    bounding box holds the point are read."""

    def __init__(self, light_on=(), light_inside=(), camera_inside=()):
        self.light_on, self.light_inside, self.camera_inside = list(light_on), list(light_inside), list(camera_inside)

    def light_on_problem(self, light_name):
        if not self.light_on:
            return ""
        return (f"The light '{light_name}' lies on the surface of '{self.light_on[0]}', so every shadow ray "
                "ends on it and Cycles shadows the whole scene: move the light off the surface")

    def light_inside_problem(self, light_name, method):
        if not self.light_inside:
            return ""
        return (f"The light '{light_name}' is inside the closed mesh '{self.light_inside[0]}', so everything "
                f"outside it is in shadow, which {method} cannot show: move the light out, or use the shadow "
                "volumes, the shadow map or the scan-line method")

    def camera_inside_problem(self, camera_name, method):
        if not self.camera_inside:
            return ""
        return (f"The camera '{camera_name}' is inside the closed mesh '{self.camera_inside[0]}', which {method} "
                "cannot draw from: move the camera out, or use the shadow volumes or the polygon database")


def placement(scene, depsgraph, light_obj=None):
    """The :class:`Placement` of the chosen light (or ``light_obj``) and the scene camera."""
    from .core.geometry import surface_distance, winding_number
    from .core.silhouette import is_closed
    light_obj = light_obj or chosen_light(scene)
    points = {}
    if light_obj is not None and light_obj.data.type != 'SUN':
        points["light"] = light_of(light_obj, depsgraph).vector
    if scene.camera is not None:
        points["camera"] = matrix_to_numpy(scene.camera.evaluated_get(depsgraph).matrix_world)[:3, 3]
    found = Placement()
    if not points:
        return found
    boxes = scene_boxes(scene, depsgraph)
    shadowing = {o.name for o in shadow_meshes(scene)}
    objects = render_meshes(scene)
    if not objects:
        return found
    # All boxes at once, with twice the slack, to find the few objects near a point;
    # those are then tested one by one exactly as before.
    every = np.stack([boxes[o.name] for o in objects])
    lo_all, hi_all = every.min(axis=1), every.max(axis=1)
    wide = 2e-6 * np.maximum(np.sqrt(((hi_all - lo_all) ** 2).sum(axis=1)), 1e-30)[:, None]
    maybe = np.zeros(len(objects), dtype=bool)
    for p in points.values():
        maybe |= np.all(p >= lo_all - wide, axis=1) & np.all(p <= hi_all + wide, axis=1)
    for i in np.flatnonzero(maybe):
        obj = objects[i]
        box = boxes[obj.name]
        lo, hi = box.min(axis=0), box.max(axis=0)
        slack = 1e-6 * max(float(np.linalg.norm(hi - lo)), 1e-30)
        near = {k: p for k, p in points.items() if np.all(p >= lo - slack) and np.all(p <= hi + slack)}
        if not near:
            continue
        vertices, faces, face_edges = world_mesh(obj, depsgraph)
        if len(faces) == 0:
            continue
        closed = is_closed(faces, len(vertices), face_edges)
        for key, p in near.items():
            on = surface_distance(vertices, faces, p) <= slack
            if key == "light" and obj.name in shadowing:
                if on:
                    found.light_on.append(obj.name)
                elif closed and abs(winding_number(vertices, faces, p)) > 0.5:
                    found.light_inside.append(obj.name)
            elif key == "camera" and closed and not on and abs(winding_number(vertices, faces, p)) > 0.5:
                found.camera_inside.append(obj.name)
    return found


def check_scene(scene, depsgraph):
    """Read every rendered mesh, the chosen light and the camera once, so that a scene
    Umbra cannot read (NaN or infinite coordinates, a zero scale) is refused, naming the
    object, before any work; the pipeline calls it before its reference renders."""
    from .scene_batch import world_meshes
    world_meshes(render_meshes(scene), depsgraph)
    light = chosen_light(scene)
    if light is not None:
        light_of(light, depsgraph)
    if scene.camera is not None:
        checked_matrix(scene.camera.name, matrix_to_numpy(scene.camera.evaluated_get(depsgraph).matrix_world))
