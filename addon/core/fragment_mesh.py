"""The polygon database's fragments as one mesh that holds together: corners welded along
the cuts, and no T-junctions (a corner of one fragment in the middle of a neighbour's
edge), which a renderer would show as hairline cracks where the two edges tessellate
differently."""
from dataclasses import dataclass

import numpy as np

from .tolerance import TOL, Tolerance


@dataclass
class FragmentMesh:
    """Fragments as one polygon mesh, ready for ``foreach_set``.

    ``vertices`` ``(k, 3) float64`` (welded: fragments that meet along a cut share their
    corners); ``corners`` ``(c,) int64`` vertex of each face corner, face after face;
    ``sizes`` ``(f,) int64``; ``face`` ``(f,) int64`` source triangle of each fragment;
    ``lit`` ``(f,) bool``; ``weights`` ``(c, 3) float64`` barycentric weights of each
    corner in its source triangle, for carrying corner attributes (UVs) across.
    """

    vertices: np.ndarray
    corners: np.ndarray
    sizes: np.ndarray
    face: np.ndarray
    lit: np.ndarray
    weights: np.ndarray

    @property
    def n_faces(self):
        return len(self.sizes)


def barycentric(points, triangles, tol: Tolerance = TOL):
    """Barycentric weights ``(c, 3)`` of ``points`` ``(c, 3)`` in ``triangles`` ``(c, 3, 3)``;
    a degenerate triangle gives its first corner full weight rather than NaN."""
    a, b, c = triangles[:, 0], triangles[:, 1], triangles[:, 2]
    e1, e2, d = b - a, c - a, points - a
    d11, d12, d22 = (np.einsum("ij,ij->i", e1, e1), np.einsum("ij,ij->i", e1, e2),
                     np.einsum("ij,ij->i", e2, e2))
    p1, p2 = np.einsum("ij,ij->i", d, e1), np.einsum("ij,ij->i", d, e2)
    det = d11 * d22 - d12 * d12
    ok = det > tol.zero * np.maximum(d11 * d22, tol.zero)
    safe = np.where(ok, det, 1.0)
    v = np.where(ok, (d22 * p1 - d12 * p2) / safe, 0.0)
    w = np.where(ok, (d11 * p2 - d12 * p1) / safe, 0.0)
    return np.stack([1.0 - v - w, v, w], axis=1)


def _weld(points, distance, group=None):
    """``(unique points, inverse)``: points within about ``distance`` of each other as one.

    ``distance`` is one length or one per point ``(n,)``; with ``group`` ``(n,) int64``
    only points of one group are welded (each object's mesh is welded on its own, in one
    pass for all of them).  The points come out sorted by group, then by position, so a
    group's vertices are the ones its own weld would give, in the same order."""
    step = np.asarray(distance, dtype=np.float64)
    keys = np.round(points / (step[:, None] if step.ndim else step)).astype(np.int64)
    if group is not None:
        keys = np.column_stack([np.asarray(group, dtype=np.int64), keys])
    if not len(keys):
        return points[:0], np.zeros(0, np.int64)
    # np.unique(axis=0)'s order and first occurrences, from one stable lexsort of the
    # columns (its sort of rows as records was most of the weld).
    order = np.lexsort(keys.T[::-1])
    ranked = keys[order]
    new = np.ones(len(keys), dtype=bool)
    new[1:] = np.any(ranked[1:] != ranked[:-1], axis=1)
    inverse = np.empty(len(keys), dtype=np.int64)
    inverse[order] = np.cumsum(new) - 1
    return points[order[new]], inverse


def _group_max(values, group, n_groups):
    """``(n_groups,) float64``: the largest of ``values`` ``(k,)`` in each group, 1 at least
    (the tolerances' scale: lengths under 1 are measured against 1)."""
    out = np.ones(n_groups)
    np.maximum.at(out, group, values)
    return out


def fragment_mesh(fragments, vertices, faces, tol: Tolerance = TOL, repair=True, groups=None):
    """The fragments (a ``polygon_db.Fragments``) of triangles ``faces`` ``(m, 3) int64``
    of ``vertices`` ``(n, 3) float64`` as a :class:`FragmentMesh`.

    Corners closer than the tolerance's ``weld`` distance become one vertex, so that the
    mesh holds together along the cuts; with ``repair``, T-junctions are removed too
    (see :func:`remove_t_junctions`).  ``groups`` ``(m,) int64`` (the object of each
    triangle) keeps the welds and the repair within each group, with each group's own
    scale, as if each were built alone (one pass for thousands of objects); None is one
    group.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    sizes = np.asarray(fragments.sizes, dtype=np.int64)
    if not len(sizes):
        return FragmentMesh(np.zeros((0, 3)), np.zeros(0, np.int64), sizes, fragments.face,
                            fragments.lit, np.zeros((0, 3)))
    groups = np.zeros(len(faces), np.int64) if groups is None else np.asarray(groups, dtype=np.int64)
    n_groups = int(groups.max(initial=0)) + 1
    points = np.asarray(fragments.points, dtype=np.float64)
    corner_face = np.repeat(fragments.face, sizes)
    weights = barycentric(points, vertices[faces[corner_face]], tol)
    corner_group = groups[corner_face]
    scale = _group_max(np.abs(points).max(axis=1), corner_group, n_groups)
    welded, corners = _weld(points, tol.weld * scale[corner_group], corner_group)
    mesh = _without_repeats(FragmentMesh(welded, corners, sizes, fragments.face, fragments.lit, weights))
    return _without_repeats(remove_t_junctions(mesh, vertices, faces, tol, groups=groups)) if repair else mesh


def _next_corner(sizes):
    """Index ``(c,)`` of the next corner of the same face, for faces of ``sizes`` ``(f,)``."""
    starts = np.repeat(np.cumsum(sizes) - sizes, sizes)
    return starts + (np.arange(int(sizes.sum())) - starts + 1) % np.repeat(sizes, sizes)


def _without_repeats(mesh: FragmentMesh):
    """``mesh`` with no corner repeating the one before it (a clip through a corner, or a
    weld, makes them), and without faces of fewer than three corners (they have no area).

    A face that still touches a vertex twice (Blender needs faces without them) is cut
    at that vertex into its loops, and the loops of three corners or more stay: the
    T-junction repair puts a neighbour's corner a hair from one of the face's own
    corners into both edges there, and dropping the whole face left a hole in the
    mesh, a pixel of the bunny's wrong (the other loop is a sliver of no area)."""
    if not len(mesh.corners):
        return mesh
    nxt = _next_corner(mesh.sizes)
    keep = mesh.corners != mesh.corners[nxt]
    face_of = np.repeat(np.arange(mesh.n_faces), mesh.sizes)
    sizes = np.bincount(face_of[keep], minlength=mesh.n_faces)
    # A vertex twice in one face: (face, vertex) pairs that are not unique.
    pairs = face_of[keep] * max(len(mesh.vertices), 1) + mesh.corners[keep]
    uniq, counts = np.unique(pairs, return_counts=True)
    twice = np.zeros(mesh.n_faces, dtype=bool)
    twice[uniq[counts > 1] // max(len(mesh.vertices), 1)] = True
    good = (sizes >= 3) & ~twice
    if keep.all() and good.all():
        return mesh
    kept = np.flatnonzero(keep)
    # Corner indices of each face left, in order, and where each face's run starts.
    run = np.r_[0, np.cumsum(sizes)]
    loops, loop_face = [], []
    for f in np.flatnonzero(twice & (sizes >= 3)):
        for loop in _loops(kept[run[f]:run[f + 1]], mesh.corners):
            loops.append(loop)
            loop_face.append(f)
    plain = kept[good[face_of[kept]]]
    corner = np.concatenate([plain] + loops) if loops else plain
    owner = np.concatenate([face_of[plain], np.repeat(np.array(loop_face, dtype=np.int64),
                                                      [len(x) for x in loops])]) if loops else face_of[plain]
    order = np.argsort(owner, kind="stable")  # faces in their order, a face's loops together
    corner, owner = corner[order], owner[order]
    loop_sizes = [len(x) for x in loops]
    piece = np.concatenate([np.flatnonzero(good), np.array(loop_face, dtype=np.int64)])
    piece_size = np.concatenate([sizes[good], np.array(loop_sizes, dtype=np.int64)])
    by = np.argsort(piece, kind="stable")
    piece, piece_size = piece[by], piece_size[by]
    return FragmentMesh(mesh.vertices, mesh.corners[corner], piece_size.astype(np.int64), mesh.face[piece],
                        mesh.lit[piece], mesh.weights[corner])


def _loops(ring, corners):
    """The simple loops ``[(k,) int64]`` of a face's ring of corner indices ``ring`` (into
    ``corners``) that meets a vertex more than once: walking round it, a vertex met again
    closes the loop since its first meeting (the vertex stays, for the loop round it);
    what is left at the end is the last loop.  Loops of under three corners are dropped."""
    out, stack, at = [], [], {}
    for c in ring:
        v = int(corners[c])
        if v in at:
            loop = stack[at[v]:]
            del stack[at[v]:]
            for w in loop:
                at.pop(int(corners[w]), None)
            out.append(loop)
        at[v] = len(stack)
        stack.append(c)
    out.append(stack)
    return [np.array(loop, dtype=np.int64) for loop in out if len(loop) >= 3]


def _candidates(mesh, vertices, faces, distance, group):
    """``(triangle, vertex)`` pairs ``(p,) int64`` each: every fragment vertex that may lie
    on an edge of a fragment of that source triangle.  Those are the corners of the
    triangle's own fragments, and the corners of other triangles' fragments that lie on a
    source edge the triangle shares (found by position, so meshes split at seams count),
    within the triangle's group (``group`` ``(m,)``; ``distance`` ``(groups,)``)."""
    corner_face = np.repeat(mesh.face, mesh.sizes)
    tri = [corner_face]
    vert = [mesh.corners]
    # The source corners welded within each group (a vertex is its triangles' object's).
    corner_group = np.repeat(group, 3)
    source_points, source_id = _weld(vertices[faces].reshape(-1, 3), distance[corner_group], corner_group)
    tri_ids = source_id.reshape(-1, 3)
    # Source edges as sorted welded vertex pairs, and the triangles on each.
    local = np.array([[1, 2], [2, 0], [0, 1]])  # the edge opposite each corner
    edge_keys = np.sort(tri_ids[:, local], axis=2).reshape(-1, 2)
    _, edge_of = np.unique(edge_keys[:, 0] * len(source_points) + edge_keys[:, 1], return_inverse=True)
    edge_of = edge_of.reshape(-1, 3)
    # A corner lies on the edge opposite corner k when its weight there is (near) zero,
    # measured as a distance: the weight times that corner's height over the edge.
    t = vertices[faces[corner_face]]
    heights = np.stack([_distance_to_line(t[:, k], t[:, (k + 1) % 3], t[:, (k + 2) % 3]) for k in range(3)],
                       axis=1)
    on_edge = np.abs(mesh.weights) * heights <= distance[group[corner_face]][:, None]
    which_corner, which_k = np.nonzero(on_edge)
    edges_hit = edge_of[corner_face[which_corner], which_k]
    # Every triangle on each edge hit.
    by_edge = np.argsort(edge_of.reshape(-1), kind="stable")
    sorted_edges = edge_of.reshape(-1)[by_edge]
    lo = np.searchsorted(sorted_edges, edges_hit, side="left")
    hi = np.searchsorted(sorted_edges, edges_hit, side="right")
    count = hi - lo
    first = np.repeat(lo - np.cumsum(count) + count, count) + np.arange(count.sum())
    tri.append(by_edge[first] // 3)
    vert.append(np.repeat(mesh.corners[which_corner], count))
    n = max(len(mesh.vertices), 1)
    pairs = np.unique(np.concatenate(tri) * n + np.concatenate(vert))
    return pairs // n, pairs % n


def _distance_to_line(p, a, b):
    d = b - a
    length = np.maximum(np.linalg.norm(d, axis=1), 1e-300)
    return np.linalg.norm(np.cross(p - a, d), axis=1) / length


def remove_t_junctions(mesh: FragmentMesh, vertices, faces, tol: Tolerance = TOL, groups=None):
    """``mesh`` with every vertex that lies inside a fragment's edge inserted into that
    edge, so that neighbouring fragments share all their vertices along a common edge.

    Only vertices that can lie on the edge are tested: those of the same source
    triangle's fragments, and those on the source edges it shares.  The polygons stay
    convex (the new corners are on straight edges) and keep their area; the new
    corners get barycentric weights in their source triangle like the others.
    ``groups`` ``(m,) int64`` (see :func:`fragment_mesh`): each group's vertices go
    into its own edges only, within its own scale's reach.
    """
    n_corners = len(mesh.corners)
    if not n_corners:
        return mesh
    groups = np.zeros(len(faces), np.int64) if groups is None else np.asarray(groups, dtype=np.int64)
    n_groups = int(groups.max(initial=0)) + 1
    corner_group = groups[np.repeat(mesh.face, mesh.sizes)]
    # Each vertex is its corners' group's (the weld keeps groups apart); one no corner
    # uses any more counts for none.
    used = np.unique(mesh.corners)
    vertex_group = np.zeros(len(mesh.vertices), np.int64)
    vertex_group[mesh.corners] = corner_group
    vertex_group, placed = vertex_group[used], mesh.vertices[used]
    scale = _group_max(np.abs(placed).max(axis=1), vertex_group, n_groups)
    reach = tol.weld * scale * 4.0
    cand_tri, cand_vert = _candidates(mesh, vertices, faces, reach, groups)
    # Each corner starts an edge to the next corner of its face.
    nxt = _next_corner(mesh.sizes)
    u, v = mesh.corners, mesh.corners[nxt]
    edge_tri = np.repeat(mesh.face, mesh.sizes)
    # Only candidates within the edge's range along its triangle's longest axis: sort
    # them by (triangle, coordinate) in one float key, and search each edge's range.
    # Coordinates run over each group's own box, as a group built alone measured them.
    axis = np.argmax(np.ptp(vertices[faces], axis=1), axis=1)
    low = np.full((n_groups, 3), np.inf)
    np.minimum.at(low, vertex_group, placed)
    high = np.full((n_groups, 3), -np.inf)
    np.maximum.at(high, vertex_group, placed)
    span = np.maximum(np.where(np.isfinite(low), high - low, 0.0).max(axis=1), 1e-300)

    def coordinate(tri, vert):
        g = groups[tri]
        return (mesh.vertices[vert, axis[tri]] - low[g, axis[tri]]) / span[g]

    keys = cand_tri * 4.0 + 2.0 * coordinate(cand_tri, cand_vert)
    order = np.argsort(keys, kind="stable")
    keys, cand_vert = keys[order], cand_vert[order]
    cu, cv = coordinate(edge_tri, u), coordinate(edge_tri, v)
    margin = 2.0 * (reach / span + 1e-9)[corner_group]
    lo = np.searchsorted(keys, edge_tri * 4.0 + 2.0 * (np.minimum(cu, cv) - margin), side="left")
    count = np.searchsorted(keys, edge_tri * 4.0 + 2.0 * (np.maximum(cu, cv) + margin), side="right") - lo
    # Every (edge, candidate) pair of those runs tested in one compiled pass.
    from .t_junction_kernel import vertices_on_edges
    edge, t, w = vertices_on_edges(mesh.vertices, u, v, reach[corner_group], lo, count, cand_vert)
    if not len(edge):
        return mesh
    order = np.lexsort((t, edge))
    edge, w = edge[order], w[order]
    # The new corner list: each old corner, then the vertices found on its edge.
    extra = np.bincount(edge, minlength=n_corners)
    slot = np.arange(n_corners) + np.cumsum(extra) - extra
    corners = np.empty(n_corners + len(edge), dtype=np.int64)
    corners[slot] = mesh.corners
    inserted = np.repeat(slot + 1, extra) + (np.arange(len(edge)) - np.repeat(np.cumsum(extra) - extra, extra))
    corners[inserted] = w
    weights = np.empty((len(corners), 3))
    weights[slot] = mesh.weights
    weights[inserted] = barycentric(mesh.vertices[w], vertices[faces[edge_tri[edge]]], tol)
    sizes = mesh.sizes + np.add.reduceat(extra, np.cumsum(mesh.sizes) - mesh.sizes)
    return FragmentMesh(mesh.vertices, corners, sizes, mesh.face, mesh.lit, weights)


def _tiles(outline, triangles):
    """True when ``triangles`` of ``outline`` ``(k, 2)`` are counter-clockwise and their
    areas add up to the outline's."""
    t = outline[triangles]
    areas = 0.5 * ((t[:, 1, 0] - t[:, 0, 0]) * (t[:, 2, 1] - t[:, 0, 1])
                   - (t[:, 2, 0] - t[:, 0, 0]) * (t[:, 1, 1] - t[:, 0, 1]))
    total = abs(0.5 * float(np.sum(outline[:, 0] * np.roll(outline[:, 1], -1)
                                   - np.roll(outline[:, 0], -1) * outline[:, 1])))
    return bool(areas.min() >= -1e-9 * total and abs(areas.sum() - total) <= 1e-9 * total)


def _loops_nest(outlines):
    """True when some outline's first corner lies inside another (counter-clockwise loops
    of one region nest only around a hole, which such a region would need)."""
    from .polygon2d import points_in_polygon
    return any(points_in_polygon(a[:1], b)[0] for i, a in enumerate(outlines)
               for j, b in enumerate(outlines) if i != j)


def planar_regions(vertices, faces, groups, tol: Tolerance = TOL, loops_allowed=1, polygons=None, min_faces=16):
    """Triangles that draw the same surface as ``faces`` with fewer of them, for a view.

    The triangles ``faces`` ``(m, 3)`` of ``vertices`` ``(n, 3)`` (welded, without
    T-junctions, as :func:`fragment_mesh` makes them) that share a plane and a group
    (``groups`` ``(m,) int64``: the object each belongs to) form a region; where the
    region's outline is one simple loop (or up to ``loops_allowed`` disjoint simple
    counter-clockwise loops, none a hole), the loops' triangulations stand for it.
    ``polygons`` ``(m,) int64`` (the polygon each triangle was cut from) gives every
    triangle of a polygon that polygon's plane, slivers included.  Regions of fewer than
    ``min_faces`` faces are left as they are.

    Returns ``(cover (c, 3) int64, cover_group (c,) int64, covered (m,) bool)``: the
    outline triangles and, per input face, whether such a cover stands for it.  A view
    draws the covers and then only those faces it must tell apart (a database's
    shadowed fragments) slightly nearer, in place of all of them.
    """
    from .geometry import Plane
    from .polygon2d import signed_area, triangulate
    from .silhouette import boundary_edges, chain_loops
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    covered = np.zeros(len(faces), dtype=bool)
    if not len(faces):
        return np.zeros((0, 3), np.int64), np.zeros(0, np.int64), covered
    tri = vertices[faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    length = np.linalg.norm(normal, axis=1)
    unit = normal / np.maximum(length, 1e-300)[:, None]
    scale = max(float(np.abs(vertices).max()), 1.0)
    offset = np.einsum("ij,ij->i", unit, tri[:, 0]) / scale
    # Planes as rounded keys: faces of one flat mesh agree to far better than this.
    keys = np.column_stack([np.asarray(groups, dtype=np.int64), np.round(unit * 1e6).astype(np.int64),
                            np.round(offset * 1e6).astype(np.int64)])
    _, region = np.unique(keys, axis=0, return_inverse=True)
    region = region.reshape(-1)
    flat = length <= tol.zero * scale * scale
    if polygons is not None and flat.any():
        # Slivers of no area (a polygon with corners inserted along its edges) take
        # the plane of their polygon's largest triangle.
        polygons = np.asarray(polygons, dtype=np.int64)
        by_size = np.lexsort((-length, polygons))
        first = np.ones(len(by_size), dtype=bool)
        first[1:] = polygons[by_size][1:] != polygons[by_size][:-1]
        largest = np.empty(int(polygons.max()) + 1, dtype=np.int64)
        largest[polygons[by_size][first]] = by_size[first]
        region = region[largest[polygons]]
        flat = flat[largest[polygons]]
    covers, cover_groups = [], []
    # Only regions of many faces are worth their outline (a few is not worth the work).
    sizes = np.bincount(region)
    big = sizes[region] >= min_faces
    order = np.flatnonzero(big)[np.argsort(region[big], kind="stable")]
    bounds = np.flatnonzero(np.diff(region[order])) + 1
    for members in (np.split(order, bounds) if len(order) else []):
        if np.any(flat[members]):
            continue
        loops = chain_loops(boundary_edges(faces[members], len(vertices)), len(vertices))
        if loops is None or not 1 <= len(loops) <= loops_allowed:
            continue
        solid = members[np.argmax(length[members])]
        plane = Plane.from_point_normal(tri[solid, 0], unit[solid])
        outlines = [plane.to_2d(vertices[loop]) for loop in loops]
        if any(signed_area(o) <= 0 for o in outlines):
            continue  # a hole
        # The loops bound a tiling without T-junctions, so they are simple up to
        # rounding (corners a weld apart may touch); the triangulation is checked by
        # its area instead: ears that overlap or fold over would not add up.
        pieces = [triangulate(o, tol) for o in outlines]
        if any(len(p) != len(loop) - 2 or not _tiles(o, p) for p, loop, o in zip(pieces, loops, outlines)):
            continue
        if len(loops) > 1 and _loops_nest(outlines):
            continue
        for p, loop in zip(pieces, loops):
            covers.append(loop[p])
            cover_groups.append(np.full(len(p), groups[members[0]], dtype=np.int64))
        covered[members] = True
    if not covers:
        return np.zeros((0, 3), np.int64), np.zeros(0, np.int64), covered
    return np.concatenate(covers), np.concatenate(cover_groups), covered


def triangulated(mesh: FragmentMesh, tol: Tolerance = TOL):
    """``mesh`` with every fragment as triangles none of which has zero area.

    A fragment is convex, but the T-junction repair puts corners in the middle of its
    edges, where a fan from one corner (what Blender and glTF exporters do with an
    n-gon) makes triangles of no area.  A fragment without such flat corners is fanned
    from its first corner; one with them from a new vertex at its centroid, which lies
    inside it, off every edge's line.  The edges stay as they were, so the mesh keeps
    no T-junctions, and every triangle keeps its fragment's winding.
    """
    if not len(mesh.corners):
        return mesh
    nxt = _next_corner(mesh.sizes)
    starts = np.cumsum(mesh.sizes) - mesh.sizes
    prev = np.empty_like(nxt)
    prev[nxt] = np.arange(len(nxt))
    p = mesh.vertices[mesh.corners]
    e1, e2 = p - p[prev], p[nxt] - p
    cross = np.linalg.norm(np.cross(e1, e2), axis=1)
    flat = cross <= tol.flat_corner * np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1)
    face_of = np.repeat(np.arange(mesh.n_faces), mesh.sizes)
    has_flat = np.bincount(face_of[flat], minlength=mesh.n_faces) > 0
    has_flat &= mesh.sizes > 3
    # Fans from the first corner: corners 1 .. k-2 of each plain fragment start one.
    within = np.arange(len(mesh.corners)) - starts[face_of]
    plain = ~has_flat[face_of] & (within >= 1) & (within <= mesh.sizes[face_of] - 2)
    i = np.flatnonzero(plain)
    fan = np.stack([mesh.corners[starts[face_of[i]]], mesh.corners[i], mesh.corners[nxt[i]]], axis=1)
    fan_weights = np.stack([mesh.weights[starts[face_of[i]]], mesh.weights[i], mesh.weights[nxt[i]]], axis=1)
    # Centroid fans: every edge of the fragment with the new vertex.
    j = np.flatnonzero(has_flat[face_of])
    centred = np.flatnonzero(has_flat)
    counts = mesh.sizes[centred]
    centre = np.add.reduceat(p[j], np.cumsum(counts) - counts, axis=0) / counts[:, None] if len(j) else np.zeros((0, 3))
    centre_w = np.add.reduceat(mesh.weights[j], np.cumsum(counts) - counts, axis=0) / counts[:, None] \
        if len(j) else np.zeros((0, 3))
    centre_id = np.full(mesh.n_faces, -1, dtype=np.int64)
    centre_id[centred] = len(mesh.vertices) + np.arange(len(centred))
    star = np.stack([centre_id[face_of[j]], mesh.corners[j], mesh.corners[nxt[j]]], axis=1)
    star_weights = np.stack([centre_w[np.searchsorted(centred, face_of[j])], mesh.weights[j], mesh.weights[nxt[j]]],
                            axis=1)
    tri = np.concatenate([fan, star]).astype(np.int64)
    weights = np.concatenate([fan_weights, star_weights]).reshape(-1, 3)
    face = np.concatenate([mesh.face[face_of[i]], mesh.face[face_of[j]]])
    lit = np.concatenate([mesh.lit[face_of[i]], mesh.lit[face_of[j]]])
    # Triangles of a plain fragment come out in its own order, then the centred ones.
    vertices = np.concatenate([mesh.vertices, centre])
    return FragmentMesh(vertices, tri.reshape(-1), np.full(len(tri), 3, dtype=np.int64), face, lit, weights)
