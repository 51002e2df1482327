"""Many small meshes read from Blender in one pass (issue 17, scenes of thousands of objects).

:func:`addon.scene_read.world_mesh` reads one object at a time: its evaluated object, its
matrix, a few ``foreach_get`` calls, then a dozen numpy calls to triangulate, transform
and check it.  On a scene of 5,000 small objects those fixed costs were most of every
method's time (about 0.9 ms an object against Cycles' 0.4).  Here the objects whose
evaluated mesh is their own data (a mesh object with no modifier, no shape key, not in
Edit Mode, placing no instances: :func:`batchable`) are read together:

* every object's matrix in one ``foreach_get`` over ``bpy.data.objects`` (an object's
  ``matrix_world`` is the evaluated one: the depsgraph writes it back to the original);
* each mesh once, however many objects use it, straight from ``obj.data`` (no evaluated
  copy), each attribute into one preallocated buffer for all meshes;
* the triangulation (tris and quads, split as Blender splits them), the world transform
  (by object index, in one compiled pass) and the checks of every object at once.

The arrays are the ones ``world_mesh`` gives, bit for bit (tests/test_scene_batch.py);
every other object (modifiers, instancers, curves, n-gons) is read by ``world_mesh``.
"""
import numpy as np

from . import scene_read

#: Meshes of more vertices than this have their box from Blender's ``bound_box`` in
#: :func:`boxes` (one call, where a read of all their vertices would cost more).
LARGE = 10_000


def batchable(obj):
    """True when ``obj``'s evaluated mesh is its own mesh data as stored: a mesh object with
    no modifier, no shape key, not being edited and placing no instances."""
    if obj.type != 'MESH' or obj.instance_type != 'NONE' or len(obj.modifiers):
        return False
    data = obj.data
    return data is not None and data.shape_keys is None and not data.is_editmode


def object_matrices(objects):
    """World matrices ``(k, 4, 4) float64`` of ``objects``, read for all of ``bpy.data.objects``
    in one call and picked by each object's session id."""
    import bpy
    every = bpy.data.objects
    uids = np.empty(len(every), dtype=np.int64)
    every.foreach_get("session_uid", uids)
    flat = np.empty(len(every) * 16, dtype=np.float32)
    every.foreach_get("matrix_world", flat)
    order = np.argsort(uids)
    want = np.fromiter((o.session_uid for o in objects), dtype=np.int64, count=len(objects))
    at = order[np.searchsorted(uids, want, sorter=order)]
    # RNA gives Blender's column-major floats: each matrix comes transposed.
    return flat.reshape(-1, 4, 4)[at].transpose(0, 2, 1).astype(np.float64)


def check_matrices(objects, matrices):
    """``scene_read.checked_matrix`` of every object at once: raises its error for the
    first object whose matrix it refuses."""
    from .core.tolerance import TOL
    m = matrices[:, :3, :3]
    a, b, c = m[:, 0], m[:, 1], m[:, 2]
    columns = np.sqrt(a[:, 0] ** 2 + b[:, 0] ** 2 + c[:, 0] ** 2) * np.sqrt(a[:, 1] ** 2 + b[:, 1] ** 2 + c[:, 1] ** 2) \
        * np.sqrt(a[:, 2] ** 2 + b[:, 2] ** 2 + c[:, 2] ** 2)
    det = a[:, 0] * (b[:, 1] * c[:, 2] - b[:, 2] * c[:, 1]) + a[:, 1] * (b[:, 2] * c[:, 0] - b[:, 0] * c[:, 2]) \
        + a[:, 2] * (b[:, 0] * c[:, 1] - b[:, 1] * c[:, 0])
    with np.errstate(invalid="ignore"):
        bad = ~np.isfinite(matrices).all(axis=(1, 2)) | ~(np.abs(det) > TOL.zero * columns)
    for k in np.flatnonzero(bad):
        scene_read.checked_matrix(objects[k].name, matrices[k])  # raises, naming the object
    return matrices


class Batch:
    """The world meshes of :func:`batchable` objects read together.

    ``vertices`` ``(n, 3) float64`` world, object after object (``v_bounds`` ``(k + 1,)``);
    ``faces`` and ``face_edges`` ``(m, 3) int64``, each object's indices its own, as
    :func:`addon.scene_read.world_mesh` gives them (``f_bounds`` ``(k + 1,)``); ``boxes``
    ``(k, 8, 3)`` the world corners of each object's bounding box, as
    :func:`addon.scene_read.scene_boxes` gives them; ``mirrored`` ``(k,) bool`` the
    objects whose transform mirrors (their faces turned round); ``matrices`` ``(k, 4, 4)``.
    """

    def __init__(self, objects, vertices, faces, face_edges, v_bounds, f_bounds, boxes, mirrored, matrices):
        self.objects, self.vertices, self.faces, self.face_edges = objects, vertices, faces, face_edges
        self.v_bounds, self.f_bounds, self.boxes = v_bounds, f_bounds, boxes
        self.mirrored, self.matrices = mirrored, matrices

    def part(self, k):
        """``world_mesh``'s ``(vertices, faces, face_edges)`` of object ``k`` (views)."""
        v0, v1, f0, f1 = self.v_bounds[k], self.v_bounds[k + 1], self.f_bounds[k], self.f_bounds[k + 1]
        return self.vertices[v0:v1], self.faces[f0:f1], self.face_edges[f0:f1]


def _read_into(mesh, attribute, items, field, out):
    """Fill ``out`` from the mesh attribute (numpy's raw copy), else from ``items``'
    ``field``: ``loops.foreach_get("vertex_index")`` goes corner by corner through RNA,
    0.3 s for 2M corners against 2 ms for ``.corner_vert``."""
    attr = mesh.attributes.get(attribute)
    if attr is not None:
        attr.data.foreach_get("vector" if attribute == "position" else "value", out)
    else:
        items.foreach_get(field, out)


def read(objects):
    """``(Batch, taken, rest)``: the :func:`batchable` ``objects`` that the one pass can read
    (tris and quads, at least one face) and their indices into ``objects``, and the
    indices of the others, to be read one by one."""
    k_all = len(objects)
    taken, meshes, mesh_of, index = [], [], [], {}
    for i, obj in enumerate(objects):
        if not batchable(obj):
            continue
        data = obj.data
        key = data.as_pointer()
        j = index.get(key)
        if j is None:
            j = index[key] = len(meshes)
            meshes.append(data)
        taken.append(i)
        mesh_of.append(j)
    # Per mesh: its counts, then every attribute into one buffer for all meshes.
    n_m = len(meshes)
    nv = np.fromiter((len(m.vertices) for m in meshes), dtype=np.int64, count=n_m)
    nc = np.fromiter((len(m.loops) for m in meshes), dtype=np.int64, count=n_m)
    nf = np.fromiter((len(m.polygons) for m in meshes), dtype=np.int64, count=n_m)
    ok = (nf > 0) & (nv > 0) & (nc <= 4 * nf)
    vo, co = np.cumsum(nv) - nv, np.cumsum(nc) - nc
    positions = np.empty(int(nv.sum()) * 3, dtype=np.float32)
    corner_vert = np.empty(int(nc.sum()), dtype=np.int32)
    corner_edge = np.empty(int(nc.sum()), dtype=np.int32)
    loop_start = np.empty(int(nf.sum()), dtype=np.int32)
    fo = np.cumsum(nf) - nf
    n_edges = np.zeros(n_m, dtype=np.int64)
    for j, mesh in enumerate(meshes):
        if not ok[j]:
            continue
        a, b = int(vo[j]), int(vo[j] + nv[j])
        _read_into(mesh, "position", mesh.vertices, "co", positions[3 * a:3 * b])
        a, b = int(co[j]), int(co[j] + nc[j])
        _read_into(mesh, ".corner_vert", mesh.loops, "vertex_index", corner_vert[a:b])
        _read_into(mesh, ".corner_edge", mesh.loops, "edge_index", corner_edge[a:b])
        if nc[j] != 3 * nf[j]:
            mesh.polygons.foreach_get("loop_start", loop_start[int(fo[j]):int(fo[j] + nf[j])])
            n_edges[j] = len(mesh.edges)
    positions = positions.reshape(-1, 3)
    # Face sizes, where a mesh is not all triangles: n-gons go to world_mesh.
    face_mesh = np.repeat(np.arange(n_m), nf)
    sizes = np.full(len(loop_start), 3, dtype=np.int64)
    quad_meshes = np.flatnonzero(ok & (nc != 3 * nf))
    if len(quad_meshes):
        rows = np.isin(face_mesh, quad_meshes)
        ends = np.append(loop_start[1:], 0).astype(np.int64)
        last = np.zeros(len(loop_start), dtype=bool)
        last[(fo + nf - 1)[nf > 0]] = True
        ends[last] = nc[face_mesh[last]]
        sizes[rows] = ends[rows] - loop_start[rows]
        big = np.zeros(n_m, dtype=bool)
        big[face_mesh[rows & ((sizes > 4) | (sizes < 3))]] = True
        ok &= ~big
    mesh_of = np.asarray(mesh_of, dtype=np.int64)
    keep = ok[mesh_of] if len(mesh_of) else np.zeros(0, dtype=bool)
    taken = np.asarray(taken, dtype=np.int64)[keep]
    mesh_of = mesh_of[keep]
    rest = np.setdiff1d(np.arange(k_all), taken)
    chosen = [objects[i] for i in taken]
    mesh_faces, mesh_edges, mf = _triangles(positions, corner_vert, corner_edge, loop_start, sizes, nv, nc, nf,
                                            vo, co, fo, n_edges, ok)
    matrices = check_matrices(chosen, object_matrices(chosen)) if len(chosen) else np.zeros((0, 4, 4))
    from .core.batch_transform import inverses3, transform_owned
    _, det = inverses3(matrices[:, :3, :3])
    mirrored = det < 0
    counts = nv[mesh_of]
    vertices = transform_owned(matrices[:, :3], positions, vo[mesh_of], counts)
    v_bounds = np.concatenate([[0], np.cumsum(counts)])
    finite = np.abs(vertices) < np.finfo(np.float32).max
    if not finite.all():
        k = int(np.searchsorted(v_bounds, int(np.flatnonzero(~finite.all(axis=1))[0]), side="right") - 1)
        scene_read.checked_points(chosen[k].name, vertices[v_bounds[k]:v_bounds[k + 1]])
    n_tri = mf[1:] - mf[:-1]
    per = n_tri[mesh_of]
    f_bounds = np.concatenate([[0], np.cumsum(per)])
    if len(mesh_of) == len(meshes) and np.array_equal(mesh_of, np.arange(len(meshes))):
        # Each mesh read once, for one object, in order: its rows are already in place
        # (a gather of every face costs more than the read on a million triangles).
        faces, face_edges = mesh_faces, mesh_edges
    else:
        pick = np.repeat(mf[:-1][mesh_of] - f_bounds[:-1], per) + np.arange(int(f_bounds[-1]))
        faces, face_edges = mesh_faces[pick], mesh_edges[pick]
    if mirrored.any():
        # A mirroring transform turns the faces inside out; turn them back (as world_mesh).
        rows = np.repeat(mirrored, per)
        faces[rows] = faces[rows][:, ::-1]
        face_edges[rows] = face_edges[rows][:, [1, 0, 2]]
    boxes = _boxes(chosen, positions, nv, vo, mesh_of, matrices)
    return Batch(chosen, vertices, faces, face_edges, v_bounds, f_bounds, boxes, mirrored, matrices), taken, rest


def _triangles(positions, corner_vert, corner_edge, loop_start, sizes, nv, nc, nf, vo, co, fo, n_edges, ok):
    """Every readable mesh's triangles ``(t, 3) int64`` and their edge ids, local to each
    mesh, in the order :func:`addon.scene_read.mesh_triangles` lists them (a mesh's
    triangles, then its quads' first halves, then their second halves), and the bounds
    ``(meshes + 1,)`` of each mesh's rows (empty for the meshes not read)."""
    n_m = len(nv)
    face_mesh = np.repeat(np.arange(n_m), nf)
    tri_mesh = ok & (nc == 3 * nf)
    quad_mesh = ok & (nc != 3 * nf)
    # All-triangle meshes: each face is three corners in a row.
    corner_mesh = np.repeat(np.arange(n_m), nc)
    tri_corners = tri_mesh[corner_mesh]
    t_faces = corner_vert[tri_corners].astype(np.int64).reshape(-1, 3)
    t_edges = corner_edge[tri_corners].astype(np.int64).reshape(-1, 3)
    t_mesh = np.repeat(np.flatnonzero(tri_mesh), nf[tri_mesh])
    if not quad_mesh.any():
        per = np.where(tri_mesh, nf, 0)
        return t_faces, t_edges, np.concatenate([[0], np.cumsum(per)])
    rows = quad_mesh[face_mesh]
    start = loop_start.astype(np.int64) + co[face_mesh]
    fm = face_mesh[rows]
    s, z = start[rows], sizes[rows]
    ts, tm = s[z == 3], fm[z == 3]
    qs, qm = s[z == 4], fm[z == 4]
    t = ts[:, None] + np.arange(3)
    c = qs[:, None] + np.arange(4)
    q = corner_vert[c].astype(np.int64)
    e = corner_edge[c].astype(np.int64)
    flip = scene_read._quad_flip(positions, q + vo[qm][:, None])
    # Each quad's diagonal gets the next id after its mesh's edges, in quad order.
    first_quad = np.searchsorted(qm, np.arange(n_m))
    diagonal = n_edges[qm] + np.arange(len(qs)) - first_quad[qm]
    q = np.where(flip[:, None], np.roll(q, -1, axis=1), q)
    e = np.where(flip[:, None], np.roll(e, -1, axis=1), e)
    faces = np.concatenate([t_faces, corner_vert[t].astype(np.int64), q[:, [0, 1, 2]], q[:, [0, 2, 3]]])
    edges = np.concatenate([t_edges, corner_edge[t].astype(np.int64),
                            np.column_stack([e[:, 0], e[:, 1], diagonal]),
                            np.column_stack([diagonal, e[:, 2], e[:, 3]])])
    owner = np.concatenate([t_mesh, tm, qm, qm])
    group = np.concatenate([np.zeros(len(t_mesh) + len(tm), np.int64), np.ones(len(qm), np.int64),
                            np.full(len(qm), 2, np.int64)])
    order = np.argsort(owner * 3 + group, kind="stable")
    per = np.bincount(owner, minlength=n_m)
    return faces[order], edges[order], np.concatenate([[0], np.cumsum(per)])


def _boxes(objects, positions, nv, vo, mesh_of, matrices):
    """World bounding-box corners ``(k, 8, 3)``: Blender's box of each mesh (its vertices'
    float32 extremes, corners in ``bound_box`` order) through the object's matrix, as
    :func:`addon.scene_read.scene_boxes` does."""
    from .core.batch_transform import transform_owned
    k = len(objects)
    lo = np.zeros((len(nv), 3), dtype=np.float32)
    hi = np.zeros((len(nv), 3), dtype=np.float32)
    some = np.flatnonzero(nv > 0)
    if len(some):
        # Every mesh's segment of the buffer, each column reduced along its rows.
        for axis in range(3):
            column = np.ascontiguousarray(positions[:, axis])
            lo[some, axis] = np.minimum.reduceat(column, vo[some])
            hi[some, axis] = np.maximum.reduceat(column, vo[some])
    corners = np.empty((k, 8, 3), dtype=np.float32)
    for axis, pattern in enumerate(_CORNER_HIGH):
        corners[:, :, axis] = np.where(pattern, hi[mesh_of, axis][:, None], lo[mesh_of, axis][:, None])
    world = transform_owned(matrices[:, :3], corners.reshape(-1, 3), 8 * np.arange(k), np.full(k, 8))
    return world.reshape(k, 8, 3)


#: Which corners of Blender's bound_box take the high x, y and z (BKE_boundbox_init_from_minmax).
_CORNER_HIGH = (np.array([0, 0, 0, 0, 1, 1, 1, 1], bool), np.array([0, 0, 1, 1, 0, 0, 1, 1], bool),
                np.array([0, 1, 1, 0, 0, 1, 1, 0], bool))


def _store_batch(store, batch):
    """Keep a batch's parts (read-only) in the reading_once ``store``, by object."""
    for a in (batch.vertices, batch.faces, batch.face_edges, batch.boxes):
        a.flags.writeable = False
    parts = [batch.part(k) for k in range(len(batch.objects))]
    for k, obj in enumerate(batch.objects):
        if scene_read.is_umbra_output(obj):
            continue
        key = obj.as_pointer()
        store[key] = parts[k]
        store[("box", key)] = batch.boxes[k]
    return parts


def world_meshes(objects, depsgraph):
    """``[scene_read.world_mesh(obj, depsgraph) for obj in objects]``, the same arrays, with
    the :func:`batchable` objects read in one pass (inside a ``reading_once`` block, once
    per block, as ``world_mesh`` is)."""
    store = scene_read.reading_once._store
    out = [None] * len(objects)
    todo = []
    for i, obj in enumerate(objects):
        got = store.get(obj.as_pointer()) if store is not None and not scene_read.is_umbra_output(obj) else None
        if got is None:
            todo.append(i)
        else:
            out[i] = got
    if not todo:
        return out
    batch, taken, rest = read([objects[i] for i in todo])
    parts = _store_batch(store, batch) if store is not None else [batch.part(k) for k in range(len(taken))]
    for k, i in enumerate(taken):
        out[todo[i]] = parts[k]
    for i in rest:
        out[todo[i]] = scene_read.world_mesh(objects[todo[i]], depsgraph)
    return out


def boxes(objects, depsgraph):
    """``{name: (8, 3) world corners}`` as ``scene_read.scene_boxes`` gives them: the small
    :func:`batchable` objects' from one read of their meshes (kept for the block's later
    readers, as :func:`world_meshes` keeps them), every other object's one by one."""
    store = scene_read.reading_once._store
    out, todo = {}, []
    for obj in objects:
        got = store.get(("box", obj.as_pointer())) if store is not None and not scene_read.is_umbra_output(obj) \
            else None
        if got is not None:
            out[obj.name] = got
        elif batchable(obj) and len(obj.data.vertices) <= LARGE:
            todo.append(obj)
        else:
            out[obj.name] = None
    if todo:
        batch, taken, _ = read(todo)
        if store is not None:
            _store_batch(store, batch)
        for k, i in enumerate(taken):
            out[todo[i].name] = batch.boxes[k]
    for obj in objects:
        if out.get(obj.name) is None:
            out[obj.name] = scene_read.object_box(obj, depsgraph)
    return {obj.name: out[obj.name] for obj in objects}


def corner_normals(objects, depsgraph, owner, triangles):
    """World corner normals ``(k, 3, 3)`` of the triangles ``triangles`` ``(k,)`` (indices
    into each object's :func:`addon.scene_read.world_mesh` faces) of the objects
    ``objects[owner]`` (``owner`` ``(k,)``): what ``scene_read.world_corner_normals``
    gives for each object's, bit for bit.  The :func:`batchable` objects whose normals
    are per vertex (Blender's Point domain) are worked out together: their vertex
    normals read into one buffer, gathered by their world faces, turned to world space by
    each object's inverse in one pass; the others one object at a time."""
    from .core.batch_transform import inverses3, rows_times
    owner = np.asarray(owner, dtype=np.int64)
    triangles = np.asarray(triangles, dtype=np.int64)
    out = np.zeros((len(owner), 3, 3))
    if not len(owner):
        return out
    order = np.argsort(owner, kind="stable")
    held, first = np.unique(owner[order], return_index=True)
    bounds = np.append(first, len(order))
    point = [j for j, i in enumerate(held) if batchable(objects[i]) and objects[i].data.normals_domain == 'POINT']
    parts = world_meshes([objects[held[j]] for j in point], depsgraph)
    together, meshes, mesh_of, index = [], [], [], {}
    for j, (_, faces, _) in zip(point, parts):
        mesh = objects[held[j]].data
        if len(faces) != len(mesh.loops) - 2 * len(mesh.polygons):
            continue  # not this mesh's triangles: one object at a time
        key = mesh.as_pointer()
        if key not in index:
            index[key] = len(meshes)
            meshes.append(mesh)
        together.append((j, faces))
        mesh_of.append(index[key])
    alone = sorted(set(range(len(held))) - {j for j, _ in together})
    for j in alone:
        sel = order[bounds[j]:bounds[j + 1]]
        out[sel] = scene_read.world_corner_normals(objects[held[j]], depsgraph, triangles[sel])
    if not together:
        return out
    nv = np.fromiter((len(m.vertices) for m in meshes), dtype=np.int64, count=len(meshes))
    vo = np.cumsum(nv) - nv
    vertex = np.empty(int(nv.sum()) * 3, dtype=np.float32)
    for m, a, n in zip(meshes, vo, nv):
        m.vertex_normals.foreach_get("vector", vertex[3 * a:3 * (a + n)])
    vertex = vertex.reshape(-1, 3)
    objs = [objects[held[j]] for j, _ in together]
    matrices = check_matrices(objs, object_matrices(objs))
    inverse, det = inverses3(matrices[:, :3, :3])
    mesh_of = np.asarray(mesh_of, dtype=np.int64)
    sel = np.concatenate([order[bounds[j]:bounds[j + 1]] for j, _ in together])
    row = np.repeat(np.arange(len(together)), [bounds[j + 1] - bounds[j] for j, _ in together])
    corners = np.concatenate([faces[triangles[order[bounds[j]:bounds[j + 1]]]] for j, faces in together])
    mirrored = det[row] < 0
    corners[mirrored] = corners[mirrored][:, ::-1]  # world_mesh turned the mirrored faces round
    normals = vertex[corners + vo[mesh_of[row]][:, None]].astype(np.float64)
    world = rows_times(normals, inverse[row][:, None])
    world[mirrored] = world[mirrored][:, ::-1]
    out[sel] = world / np.maximum(np.linalg.norm(world, axis=2, keepdims=True), 1e-300)
    return out
