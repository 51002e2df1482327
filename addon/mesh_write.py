"""Writing Umbra's results back into Blender: meshes, collections, materials, images."""
import numpy as np


#: The glTF exporter leaves out every object in a collection of this name, whatever its
#: options (io_scene_gltf2, blender/com/blender_default.py).
GLTF_NOT_EXPORTED = "glTF_not_exported"


def not_exported_collection():
    """The exporter's "not exported" collection, kept in the file (a fake user: it is
    linked to no scene) so that no render or view layer sees it.  What Umbra links there
    (a database's hidden sources, shadow volumes) stays out of a default glTF export."""
    import bpy
    coll = bpy.data.collections.get(GLTF_NOT_EXPORTED)
    if coll is None:
        coll = bpy.data.collections.new(GLTF_NOT_EXPORTED)
        coll.use_fake_user = True
        coll["umbra_made"] = True
    return coll


def output_collection(scene, name):
    """The collection ``name`` linked under the scene's master collection (created if missing)."""
    import bpy
    coll = bpy.data.collections.get(name)
    if coll is None:
        coll = bpy.data.collections.new(name)
    if coll.name not in scene.collection.children:
        scene.collection.children.link(coll)
    return coll


def outputs_of(kind, sources=None):
    """Umbra's objects of ``kind`` wherever they are (in any collection, or in none after
    their collection was deleted): the bookkeeping is on the objects themselves.  Only
    those of the ``sources`` names when given, and always those whose source is gone."""
    import bpy
    found, names = [], None
    for obj in bpy.data.objects:
        if obj.get("umbra_kind") != kind:
            continue
        source = obj.get("umbra_source", "")
        if sources is None or source in sources:
            found.append(obj)
            continue
        # One set of names for all: a name lookup in bpy.data.objects per output made
        # replacing outputs quadratic in their number.
        names = {o.name for o in bpy.data.objects} if names is None else names
        if source not in names:
            found.append(obj)
    return found


def reusable_output(collection, kind, name):
    """Umbra's mesh object ``name`` of ``kind`` in ``collection``, when nothing else uses
    its mesh, to be filled again in place (:func:`polygon_mesh` ``into=``), or None.

    Why: adding or removing an object (or a mesh) makes Blender rebuild the dependency
    graph of the whole scene, over a second on a scene of thousands of objects, where
    new geometry in a mesh it has already is re-evaluated alone."""
    import bpy
    for obj in outputs_of(kind):
        data = obj.data
        if obj.name == name and isinstance(data, bpy.types.Mesh) and data.users == 1 \
                and data.shape_keys is None and obj.name in collection.objects:
            return obj
    return None


def remove_outputs(collection, kind, sources=None, keep=None):
    """Delete Umbra's objects of ``kind`` (see :func:`outputs_of`; ``collection`` is where
    new ones go and no longer limits the search), their meshes with them when nothing else
    uses those.  One ``bpy.data.batch_remove`` for all of them: removing ID blocks one by
    one costs time in the number of ID blocks in the file each, so replacing outputs would
    grow with the scene's history.  ``keep``: an object to leave (one to be filled again)."""
    import bpy
    objects = [obj for obj in outputs_of(kind, sources) if obj != keep]
    if not objects:
        return
    from collections import Counter
    used = Counter(obj.data for obj in objects if isinstance(obj.data, bpy.types.Mesh))
    # A mesh another object (or a fake user) still holds stays.
    orphans = [mesh for mesh, n in used.items() if mesh.users <= n]
    bpy.data.batch_remove(list(objects) + orphans)


def clean_polygons(mesh, tol=None):
    """``mesh`` (a ``PolygonMesh``) without faces of no area.  A triangle with a straight
    corner (a sliver of no area between a T-junction vertex and the edge across) is
    dropped, and its straight vertex put into the face across that edge, so no crack
    opens; an n-gon with a straight corner (a T-junction vertex on its edge, which keeps
    the mesh crack-free) is cut here into triangles of positive area, since a viewer's own
    triangulation of it would give triangles of no area.  Every other face is kept as it
    is; vertices are unchanged.

    Returns ``(PolygonMesh, face (f',) int64, (i, j, t))``: for each face written the input
    face it came from, and for each corner written the input corners ``i``, ``j``
    ``(c',) int64`` and ``t`` ``(c',) float64`` whose data it takes, ``(1 - t) d[i] + t d[j]``
    (``t`` is 0 but for a vertex put into an edge), so per-face and per-corner data follow.
    """
    from .core.ear_clip import ear_clip_rings
    from .core.ground_shadow import PolygonMesh
    from .core.tolerance import TOL
    tol = tol or TOL
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    corners = np.asarray(mesh.corners, dtype=np.int64)
    sizes = np.asarray(mesh.sizes, dtype=np.int64)
    n = len(sizes)
    if not n:
        empty = np.zeros(0, np.int64)
        return mesh, empty, (empty, empty, np.zeros(0))
    # Judged on the positions as written (float32): corners a float32 step apart meet.
    written = vertices.astype(np.float32).astype(np.float64)
    floor = 8.0 * float(np.finfo(np.float32).eps) * max(float(np.abs(written).max()), 1e-30)
    corners, sizes, source, (owner, starts, nxt, prv, straight) = _drop_lone_straight(written, corners, sizes, tol,
                                                                                     floor)
    bad = np.bincount(owner, weights=straight, minlength=n) > 0
    # Corners of those faces a float32 step apart are one vertex (else the faces beside
    # a needle, once it is dropped, would meet along two edges that do not match).
    b = written[corners[nxt]] - written[corners]
    short = bad[owner] & (np.linalg.norm(b, axis=1) <= floor) & (corners != corners[nxt])
    if short.any():
        corners = _merged(len(vertices), corners[short], corners[nxt[short]])[corners]

    # Faces cut here: those with a straight corner, and those another face's corner of no
    # area is put into (so that dropping that face, or a chain of them along one line,
    # opens no crack).  Each one's ring: its corners (a corner on the vertex before it
    # left out), each followed by the vertices put into the edge it starts, by t.
    ce, cv, ct = _on_edges(written, corners, nxt, owner, np.unique(corners[bad[owner]]), tol, floor)
    cut = bad.copy()
    cut[owner[ce]] = True
    again = corners == corners[prv]
    entry = np.flatnonzero(cut[owner] & ~again)
    put = ~again[ce]  # the edge's start merged into its neighbour: the edge is gone
    ce, cv, ct = ce[put], cv[put], ct[put]
    at = np.concatenate([entry, ce])
    kind = np.concatenate([np.zeros(len(entry), np.int64), np.ones(len(ce), np.int64)])
    t_of = np.concatenate([np.zeros(len(entry)), ct])
    by = np.lexsort((t_of, kind, at))
    r_vertex = np.concatenate([corners[entry], cv])[by]
    r_i, r_t = at[by], t_of[by]
    r_j = np.where(kind[by] == 1, nxt[r_i], r_i)
    r_face = owner[r_i]
    rings = np.flatnonzero(cut)
    ring_size = np.bincount(r_face, minlength=n)[rings]
    tri, tri_ring = ear_clip_rings(written[r_vertex], ring_size, tol.straight, floor)
    keep = ~cut
    k_corner = np.flatnonzero(keep[owner])
    out_face = [np.flatnonzero(keep), rings[tri_ring]]
    out_i, out_j = [k_corner, r_i[tri].ravel()], [k_corner, r_j[tri].ravel()]
    out_t = [np.zeros(len(k_corner)), r_t[tri].ravel()]
    out_v = [corners[k_corner], r_vertex[tri].ravel()]
    out_size = [sizes[keep], np.full(len(tri), 3, dtype=np.int64)]
    face, size = np.concatenate(out_face), np.concatenate(out_size).astype(np.int64)
    ci, cj, ct, vertex = (np.concatenate(out_i), np.concatenate(out_j), np.concatenate(out_t),
                          np.concatenate(out_v).astype(np.int64))
    ci, cj = source[ci], source[cj]  # back to the input's corners
    # Faces in their input order, so a mesh's face order follows what was asked (a
    # stable sort keeps each face's corners, and an n-gon's triangles, in their order).
    by_face = np.argsort(np.repeat(face, size), kind="stable")
    ci, cj, ct, vertex = ci[by_face], cj[by_face], ct[by_face], vertex[by_face]
    order = np.argsort(face, kind="stable")
    face, size = face[order], size[order]
    return PolygonMesh(vertices, vertex, size), face, (ci, cj, ct)


def _corner_rings(written, corners, sizes, tol, floor):
    """Per corner: its face, the face's first corner, the next and previous corners, and
    whether the corner is straight (:func:`_flat`)."""
    n = len(sizes)
    starts = np.cumsum(sizes) - sizes
    owner = np.repeat(np.arange(n), sizes)
    local = np.arange(len(corners)) - starts[owner]
    nxt = starts[owner] + (local + 1) % sizes[owner]
    prv = starts[owner] + (local - 1) % sizes[owner]
    p = written[corners]
    straight = _flat(written[corners[prv]] - p, written[corners[nxt]] - p, tol, floor)
    return owner, starts, nxt, prv, straight


def _drop_lone_straight(written, corners, sizes, tol, floor):
    """The faces without their straight corners whose vertex no other corner uses.

    Such a corner holds no T-junction (nothing else meets it), so leaving it out changes
    no surface and opens no crack; what stays for ear clipping (whose cost grows with
    the square of a face's corners for each corner) are the shared ones.  A long
    outline (a ground shadow of thousands of corners) has many lone straight corners.
    Corners next to one another are dropped in turn, and a face keeps three.

    Returns ``(corners, sizes, source, rings)``: ``source`` the input corner of each
    corner kept, ``rings`` :func:`_corner_rings` of what is kept.
    """
    source = np.arange(len(corners))
    uses = np.bincount(corners, minlength=len(written))
    while True:
        rings = _corner_rings(written, corners, sizes, tol, floor)
        owner, _, _, prv, straight = rings
        lone = straight & (uses[corners] == 1)
        lone &= ~lone[prv]
        # At most size - 3 corners go from a face.
        rank = np.cumsum(lone) - lone
        first = np.concatenate([[0], np.cumsum(np.bincount(owner, weights=lone, minlength=len(sizes)))[:-1]])
        lone &= (rank - first[owner]) < sizes[owner] - 3
        if not lone.any():
            return corners, sizes, source, rings
        sizes = sizes - np.bincount(owner[lone], minlength=len(sizes)).astype(np.int64)
        corners, source = corners[~lone], source[~lone]


def _merged(n, a, b):
    """``(n,) int64``: each vertex's representative (the least of its group) once the
    pairs ``a``, ``b`` are one.  Labels spread along the pairs and jump to their own
    labels' labels until nothing changes, in whole-array steps."""
    label = np.arange(n)
    a, b = np.asarray(a, dtype=np.int64), np.asarray(b, dtype=np.int64)
    while True:
        low = np.minimum(label[a], label[b])
        before = label.copy()
        np.minimum.at(label, label[a], low)
        np.minimum.at(label, label[b], low)
        np.minimum.at(label, a, low)
        np.minimum.at(label, b, low)
        label = label[label]
        if np.array_equal(label, before):
            return label


def _on_edges(points, corners, nxt, owner, candidates, tol, floor):
    """``(corner (k,) int64, vertex (k,) int64, t (k,) float64)``: each candidate vertex
    that lies inside the edge from ``corner`` to the next corner of its face, at ``t`` of
    the way along it (only edges with an end among the candidates are looked at: a chain
    of faces of no area shares its corners with the faces along it), sorted by corner
    and t."""
    if not len(candidates):
        return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0)
    is_candidate = np.zeros(len(points), dtype=bool)
    is_candidate[candidates] = True
    edges = np.flatnonzero(is_candidate[corners] | is_candidate[corners[nxt]])
    from .core.polygon_union import _candidates
    u, v = points[corners[edges]], points[corners[nxt[edges]]]
    d = v - u
    length2 = np.maximum(np.einsum("ij,ij->i", d, d), 1e-300)
    length = np.sqrt(length2)
    # Only the (vertex, edge) pairs whose edge's box, widened by what counts as on it,
    # holds the vertex: every vertex against every edge is quadratic (a scan's
    # fragments have tens of thousands of each).
    reach = np.maximum(tol.straight * length, floor)
    lo, hi = np.minimum(u, v) - reach[:, None], np.maximum(u, v) + reach[:, None]
    q_all = points[candidates]
    found_e, found_v, found_t = [], [], []
    for first in range(0, len(candidates), 4096):
        block = np.arange(first, min(first + 4096, len(candidates)))
        qi, e = _candidates(lo[:, 0], hi[:, 0], q_all[block, 0], q_all[block, 0])
        qi = block[qi]
        inside = np.all((q_all[qi] >= lo[e]) & (q_all[qi] <= hi[e]), axis=1)
        qi, e = qi[inside], e[inside]
        q = q_all[qi]
        t = np.einsum("ij,ij->i", q - u[e], d[e]) / length2[e]
        off = np.linalg.norm(u[e] + t[:, None] * d[e] - q, axis=1)
        near = (off <= reach[e]) & (t * length[e] > floor) & ((1 - t) * length[e] > floor)
        vertex = candidates[qi]
        near &= (corners[edges[e]] != vertex) & (corners[nxt[edges[e]]] != vertex)
        found_e.append(edges[e[near]])
        found_v.append(vertex[near])
        found_t.append(t[near])
    ce, cv, ct = np.concatenate(found_e), np.concatenate(found_v), np.concatenate(found_t)
    order = np.lexsort((ct, ce))
    return ce[order], cv[order], ct[order]


def _flat(a, b, tol, floor=0.0):
    """``(k,) bool``: the triangles spanned by edge vectors ``a``, ``b`` ``(k, 3)`` (or
    ``(k, 2)``) from one corner have no area: their height over the longest edge is at
    most ``tol.straight`` times that edge, or ``floor`` (a straight corner, a needle, or
    corners that meet)."""
    a, b = np.atleast_2d(a), np.atleast_2d(b)
    if a.shape[1] == 2:
        twice = np.abs(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])
    else:
        twice = np.linalg.norm(np.cross(a, b), axis=1)
    longest = np.sqrt(np.max([np.einsum("ij,ij->i", e, e) for e in (a, b, a - b)], axis=0))
    return twice <= longest * np.maximum(tol.straight * longest, floor)


def polygon_mesh(name, mesh, validate=True, clean=None, into=None, edges=None):
    """A new Mesh datablock from an ``addon.core.ground_shadow.PolygonMesh``, or the Mesh
    ``into`` emptied and filled with it (see :func:`reusable_output`).  ``edges``: its
    ``(edge_verts (e, 2), corner_edge (c,))`` where the caller knows them (see
    addon.core.mesh_edges); else they are worked out here.

    ``validate=False`` keeps repeated faces, which a shadow volume's count needs.
    ``clean`` (default: as ``validate``) writes it through :func:`clean_polygons`, so it
    holds no face of no area; a caller with per-face data cleans it first itself.
    """
    import bpy
    clean_first = validate if clean is None else clean
    if clean_first:
        mesh = clean_polygons(mesh)[0]
    if into is not None:
        data = into
        # Every attribute goes with the geometry; materials and custom properties stay.
        data.clear_geometry()
    else:
        data = bpy.data.meshes.new(name)
    data.vertices.add(len(mesh.vertices))
    data.loops.add(len(mesh.corners))
    data.polygons.add(mesh.n_faces)
    positions = np.ascontiguousarray(mesh.vertices, dtype=np.float32).ravel()
    corners = np.ascontiguousarray(mesh.corners, dtype=np.int32)
    # The generic attributes take a buffer in one copy; vertices.co and loops.vertex_index
    # go item by item through RNA, ten to a hundred times slower on a large volume.
    position, corner_vert = data.attributes.get("position"), data.attributes.get(".corner_vert")
    if position is not None and corner_vert is not None:
        position.data.foreach_set("vector", positions)
        corner_vert.data.foreach_set("value", corners)
    else:
        data.vertices.foreach_set("co", positions)
        data.loops.foreach_set("vertex_index", corners)
    sizes = np.asarray(mesh.sizes, dtype=np.int64)
    starts = (np.cumsum(sizes) - sizes).astype(np.int32)
    if edges is not None and not clean_first:
        known = edges
        edges = lambda: known  # noqa: E731
    else:
        edges = _edges_beside(corners, sizes, len(mesh.vertices))
    # Blender takes the face starts one by one through RNA; the edges are worked out
    # meanwhile, on another core where there is one (the kernel lets go of the GIL).
    data.polygons.foreach_set("loop_start", starts)
    if not _write_edges(data, len(corners), edges()):
        data.update(calc_edges=True)
    else:
        data.update()
    if validate:
        data.validate(clean_customdata=False)
    return data


def _edges_beside(corners, sizes, n_vertices):
    """Start :func:`addon.core.mesh_edges.corner_edges` on a thread of its own when two
    threads are allowed (``addon.core.jit.thread_count``), else run it now; returns a
    function that gives its result."""
    from .core import jit
    from .core.mesh_edges import corner_edges
    if jit.thread_count() < 2 or len(corners) < 30000:
        result = corner_edges(corners, sizes, n_vertices)
        return lambda: result
    from concurrent.futures import ThreadPoolExecutor
    pool = ThreadPoolExecutor(1)
    future = pool.submit(corner_edges, corners, sizes, n_vertices)
    pool.shutdown(wait=False)
    return future.result


def _write_edges(data, n_corners, edges):
    """Give ``data`` (faces and corners written) the ``edges`` ``(edge_verts, corner_edge)``
    of addon.core.mesh_edges, as attributes in one copy each: a few times quicker than
    ``update(calc_edges=True)`` on a large mesh.  False where that is left to Blender (a
    face with a repeated corner, or a Blender without these attributes)."""
    edge_verts, corner_edge = edges
    links = data.attributes.get(".corner_edge")
    if links is None or len(links.data) != n_corners or (n_corners and not len(corner_edge)):
        return False
    data.edges.add(len(edge_verts))
    data.attributes[".edge_verts"].data.foreach_set("value", edge_verts.ravel())
    data.attributes[".corner_edge"].data.foreach_set("value", corner_edge)
    return True


def point_attribute(data, name, kind, values):
    """Store ``values`` as a POINT attribute ``name`` ('FLOAT' or 'FLOAT_VECTOR') of ``data``."""
    attr = data.attributes.get(name) or data.attributes.new(name, kind, 'POINT')
    attr.data.foreach_set("vector" if kind == 'FLOAT_VECTOR' else "value",
                          np.ascontiguousarray(values, dtype=np.float32).ravel())


def face_attribute(data, name, kind, values):
    """Store ``values`` ``(faces,)`` as a FACE attribute ``name`` ('INT' or 'FLOAT') of ``data``."""
    attr = data.attributes.get(name) or data.attributes.new(name, kind, 'FACE')
    attr.data.foreach_set("value", np.ascontiguousarray(values, dtype=np.int32 if kind == 'INT' else np.float32))


def dark_material(name, color):
    """A diffuse material ``name`` of ``color`` (RGBA), created or updated."""
    import bpy
    mat = bpy.data.materials.get(name) or bpy.data.materials.new(name)
    mat.diffuse_color = color
    from . import compat
    bsdf = compat.node_tree(mat).nodes.get("Principled BSDF")
    if bsdf is not None:
        bsdf.inputs["Base Color"].default_value = color
        bsdf.inputs["Roughness"].default_value = 1.0
    return mat


def link_output(collection, name, data, kind, source, material=None):
    """A new object for ``data`` in ``collection``, tagged as an Umbra output of ``source``."""
    import bpy
    obj = bpy.data.objects.new(name, data)
    obj["umbra_kind"] = kind
    obj["umbra_source"] = source
    if material is not None:
        data.materials.append(material)
    # Umbra's outputs stand for shadows; they must not cast shadows of their own.
    obj.visible_shadow = False
    collection.objects.link(obj)
    return obj


def grey_image(name, grey):
    """Write ``grey`` ``(h, w)`` in [0, 1] (top row first) into the float image ``name``,
    created, or replaced when its size differs."""
    import bpy
    height, width = grey.shape
    image = bpy.data.images.get(name)
    if image is not None and tuple(image.size) != (width, height):
        bpy.data.images.remove(image)
        image = None
    if image is None:
        image = bpy.data.images.new(name, width, height, alpha=False, float_buffer=True)
    rgba = np.empty((height, width, 4), dtype=np.float32)
    rgba[..., :3] = np.asarray(grey, dtype=np.float32)[::-1, :, None]  # Blender's rows run bottom-up
    rgba[..., 3] = 1.0
    image.pixels.foreach_set(rgba.ravel())
    image.update()
    return image


def sourced_polygon_mesh(name, mesh, source, sources, into=None):
    """A new Mesh datablock of ``mesh`` (a ``PolygonMesh``) whose faces come from several
    sources: written through :func:`clean_polygons`, each written face's integer FACE
    attribute ``umbra_source`` the ``source`` ``(f,)`` of the face it came from, an index
    into the mesh's custom property ``umbra_sources`` (the ``sources`` names), then
    validated (the attribute follows any face it drops).  ``into``: a Mesh to fill again
    instead (:func:`reusable_output`)."""
    cleaned, face, _ = clean_polygons(mesh)
    data = polygon_mesh(name, cleaned, validate=False, clean=False, into=into)
    face_attribute(data, "umbra_source", 'INT', np.asarray(source, dtype=np.int64)[face])
    data["umbra_sources"] = [str(s) for s in sources]
    data.validate(clean_customdata=False)
    return data
