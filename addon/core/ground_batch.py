"""Ground-plane shadows of many casters at once (issue 17): one projection pass over every
caster's vertices, one boundary search, the outline loops chained and checked as arrays.

A caster takes this batched path when nothing of it needs clipping (it is wholly above
the ground and, for a point light, below the height where :func:`ground_shadow` would cut
it) and its outline comes out as simple counter-clockwise loops, the common case.  Every
other caster (a pinch, a crossing or a hole in its outline, an outline too long to
check, parts under the ground or near a point light's height, no faces) is handed to
:func:`addon.core.ground_shadow.ground_shadow` as before, so each caster's polygons are
the ones that function gives it (up to where each loop starts).
"""
from dataclasses import dataclass, field

import numpy as np

from .errors import DegenerateInputError, LightPlacementError, UmbraError
from .geometry import Light, Plane
from .ground_shadow import PolygonMesh, _check_grazing, _cut_to_hull, check_light, ground_shadow
from .polygon2d import sweep_pairs
from .projection import apply_homogeneous, shadow_matrix
from .silhouette import boundary_edges
from .tolerance import TOL, Tolerance


@dataclass
class GroundShadows:
    """What :func:`ground_shadows` built for ``k`` casters.

    ``mesh`` holds every caster's shadow polygons (world space, on the plane plus the
    lift), the faces of each caster together and in caster order; ``source`` ``(f,)
    int64`` is the caster index of each face.  Per caster: ``modes`` and ``reasons`` (as
    :class:`addon.core.ground_shadow.GroundShadow`'s), ``caster_faces`` ``(k,) int64`` and
    ``batched`` ``(k,) bool`` (False where the caster went through ``ground_shadow``).
    """

    mesh: PolygonMesh
    source: np.ndarray
    modes: list
    reasons: list
    caster_faces: np.ndarray
    batched: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))


def _named(err, name):
    """``err`` raised again with the caster's name in front (as per-caster loops do)."""
    return type(err)(f"{name}: {err}") if name else err


#: Casters of more triangles than this go through ``ground_shadow`` alone: beside their
#: size its per-caster cost is nothing, and the batched pass would only be done twice
#: where such an outline pinches (a dense sphere at 3M triangles).  Same result either way.
ALONE_FACES = 50_000


def ground_shadows(parts, plane: Plane, light: Light, *, names=None, lift=0.0, horizon_limit_deg=2.0,
                   ground_hull=None, max_outline_edges=20000, alone_faces=ALONE_FACES, tol: Tolerance = TOL):
    """The ground shadows of several casters as one polygon mesh.

    Parameters
    ----------
    parts : list of (vertices (n_i, 3) float64, faces (m_i, 3) int64, face_edges (m_i, 3) int64 or None)
        Each caster's world mesh (see :func:`addon.core.ground_shadow.ground_shadow`).
    names : list of str, optional
        The casters' names, put in front of an error's message.
    alone_faces : int
        Casters of more triangles go through ``ground_shadow`` one by one (see ALONE_FACES).
    plane, light, lift, horizon_limit_deg, ground_hull, max_outline_edges, tol
        As for :func:`addon.core.ground_shadow.ground_shadow`.

    Returns
    -------
    GroundShadows

    Raises
    ------
    LightPlacementError, DegenerateInputError
        As ``ground_shadow`` raises them for a caster, its name in front.
    """
    k = len(parts)
    names = list(names) if names is not None else [""] * k
    n_all = np.array([len(p[1]) for p in parts], dtype=np.int64)
    modes, reasons = [""] * k, [""] * k
    # Casters with nothing to batch, or big enough to go alone, skip the batched pass.
    alone = np.array([len(p[0]) == 0 for p in parts], dtype=bool) | (n_all == 0) | (n_all > alone_faces)
    batch = np.flatnonzero(~alone)
    fast_mesh, fast_source = PolygonMesh(), np.zeros(0, dtype=np.int64)
    slow = alone.copy()
    empty_fast = np.zeros(k, dtype=bool)
    if len(batch):
        got = _batched([parts[i] for i in batch], [names[i] for i in batch], plane, light, lift,
                       horizon_limit_deg, ground_hull, max_outline_edges, tol)
        fast_mesh, source, slow_b, empty_b = got
        fast_source = batch[source]
        slow[batch[slow_b]] = True
        empty_fast[batch[empty_b]] = True
    for c in np.flatnonzero(empty_fast):
        modes[c], reasons[c] = "empty", "nothing of the caster faces the light between the light and the ground"
    meshes, sources = [fast_mesh], [fast_source]
    for c in np.flatnonzero(slow):
        try:
            shadow = ground_shadow(parts[c][0], parts[c][1], plane, light, face_edges=parts[c][2], lift=lift,
                                   horizon_limit_deg=horizon_limit_deg, ground_hull=ground_hull,
                                   max_outline_edges=max_outline_edges, tol=tol)
        except UmbraError as err:
            raise _named(err, names[c]) from err
        modes[c], reasons[c] = shadow.mode, shadow.reason
        meshes.append(shadow.mesh)
        sources.append(np.full(shadow.mesh.n_faces, c, dtype=np.int64))
    mesh, source = PolygonMesh.join(meshes), np.concatenate(sources)
    shown = np.bincount(source, minlength=k) > 0
    for c in np.flatnonzero(~slow & ~empty_fast):
        modes[c], reasons[c] = ("outline", "") if shown[c] else ("empty", "the shadow falls outside the ground")
    order = np.argsort(source, kind="stable")
    return GroundShadows(_faces_in_order(mesh, order), source[order], modes, reasons, n_all, ~slow)


def _batched(parts, names, plane, light, lift, horizon_limit_deg, ground_hull, max_outline_edges, tol):
    """The batched pass over ``parts`` (every one with faces): ``(mesh, source, slow,
    empty)``, ``slow`` marking the casters left to ``ground_shadow``."""
    k = len(parts)
    nv = np.array([len(p[0]) for p in parts], dtype=np.int64)
    nf = np.array([len(p[1]) for p in parts], dtype=np.int64)
    slow = np.zeros(k, dtype=bool)
    vertices = np.concatenate([np.asarray(p[0], dtype=np.float64).reshape(-1, 3) for p in parts])
    faces = np.concatenate([np.asarray(p[1], dtype=np.int64).reshape(-1, 3) for p in parts])
    v_owner = np.repeat(np.arange(k), nv)
    f_owner = np.repeat(np.arange(k), nf)
    bad = ~np.isfinite(vertices)
    wrong = (faces < 0) | (faces >= nv[f_owner][:, None])
    if bad.any() or wrong.any():
        bad, wrong = bad.any(axis=1), wrong.any(axis=1)
        first = min(int(v_owner[bad][0]) if bad.any() else k, int(f_owner[wrong][0]) if wrong.any() else k)
        what = "vertices that are not finite numbers" if bad.any() and v_owner[bad][0] == first else \
            "faces that point at missing vertices"
        raise _named(DegenerateInputError(f"The caster has {what}."), names[first])
    v_start = np.cumsum(nv) - nv
    faces = faces + v_start[f_owner][:, None]
    face_edges = None
    if all(p[2] is not None for p in parts):
        edges = [np.asarray(p[2], dtype=np.int64).reshape(-1, 3) for p in parts]
        width = np.array([int(e.max()) + 1 if len(e) else 0 for e in edges], dtype=np.int64)
        face_edges = np.concatenate(edges) + (np.cumsum(width) - width)[f_owner][:, None]

    # Each caster's size (its box diagonal), as ground_shadow's tolerances take it.
    scale = np.ones(k)
    full = nv > 0
    if full.any():
        starts = v_start[full]
        span = np.maximum.reduceat(vertices, starts) - np.minimum.reduceat(vertices, starts)
        scale[full] = np.maximum(np.linalg.norm(span, axis=1), 1e-30)
    _check_lights(plane, light, horizon_limit_deg, scale, slow, names, tol)

    # Casters with something to clip (under the plane; for a point light, near or above
    # its height) take the per-caster path, which clips.
    heights = plane.heights(vertices)
    clip = tol.clip * scale
    low = heights + clip[v_owner] < 0
    slow |= np.bincount(v_owner[low], minlength=k) > 0
    if light.kind == "POINT":
        slow |= _near_light_height(plane, light, vertices, heights, v_owner, nv, clip, ground_hull, k)

    fast = ~slow
    mesh, source, slow_more, empty = _outlines(vertices, faces, face_edges, v_owner, f_owner, fast, scale, plane,
                                               light, lift, horizon_limit_deg, ground_hull, max_outline_edges,
                                               names, tol)
    return mesh, source, slow | slow_more, empty


def _check_lights(plane, light, horizon_limit_deg, scale, slow, names, tol):
    """``check_light`` for every caster with faces: one test for a sun, the caster with
    the largest tolerance for a point light (the first to fail)."""
    if light.kind == "SUN":
        first = int(np.flatnonzero(~slow)[0]) if (~slow).any() else None
        if first is not None:
            try:
                check_light(plane, light, horizon_limit_deg, scale[first], tol)
            except UmbraError as err:
                raise _named(err, names[first]) from err
        return
    height = float(plane.heights(light.vector[None])[0])
    failing = np.flatnonzero(~slow & (height <= tol.clip * scale))
    if len(failing):
        try:
            check_light(plane, light, horizon_limit_deg, scale[failing[0]], tol)
        except UmbraError as err:
            raise _named(err, names[failing[0]]) from err


def _near_light_height(plane, light, vertices, heights, v_owner, nv, clip, ground_hull, k):
    """``(k,) bool``: casters that ``ground_shadow`` might clip below a point light's
    height.  Its ceiling is ``h_L (1 - r_c / R)`` (``_beyond_ground_cut``) with ``r_c``
    the distance from the light's foot to the caster's footprint; any footprint vertex is
    at least that far, so a caster wholly below ``h_L (1 - r_v / R)`` for its nearest
    vertex ``r_v`` is clipped by nothing (and cannot hold the light)."""
    light_height = float(plane.heights(light.vector[None])[0])
    ceiling = np.full(k, light_height)
    if ground_hull is not None and len(ground_hull) >= 3:
        foot = plane.to_2d(light.vector[None])[0]
        reach = float(np.linalg.norm(np.asarray(ground_hull) - foot, axis=1).max())
        r = np.linalg.norm(plane.to_2d(vertices) - foot, axis=1)
        nearest = np.full(k, np.inf)
        np.minimum.at(nearest, v_owner, r)
        ceiling = light_height * (1.0 - nearest / max(reach, 1e-300))
    top = np.full(k, -np.inf)
    np.maximum.at(top, v_owner, heights + clip[v_owner])
    return ~(top < ceiling) & (nv > 0)


def _outlines(vertices, faces, face_edges, v_owner, f_owner, fast, scale, plane, light, lift, horizon_limit_deg,
              ground_hull, max_edges, names, tol):
    """The outline polygons of the ``fast`` casters, cut to the ground and lifted.

    Returns ``(PolygonMesh of the plane's 2-D coordinates lifted into 3-D... , source
    (f,), slow (k,) bool: casters whose outline is not simple loops, empty (k,) bool:
    casters of which nothing faces the light)``.
    """
    k = len(fast)
    slow, empty = np.zeros(k, dtype=bool), np.zeros(k, dtype=bool)
    keep_f = fast[f_owner]
    origin, u, v = plane.basis()
    to_plane = np.array([np.append(u, -u @ origin), np.append(v, -v @ origin), [0.0, 0.0, 0.0, 1.0]])
    uvw = apply_homogeneous(to_plane @ shadow_matrix(plane, light), vertices[fast[v_owner]])
    coords = np.empty((len(vertices), 2))
    coords[fast[v_owner]] = uvw[:, :2] / uvw[:, 2:]
    f = faces[keep_f]
    owner = f_owner[keep_f]
    edges_in = None if face_edges is None else face_edges[keep_f]
    x, y = coords[:, 0], coords[:, 1]
    x0, y0 = x[f[:, 0]], y[f[:, 0]]
    area2 = (x[f[:, 1]] - x0) * (y[f[:, 2]] - y0) - (x[f[:, 2]] - x0) * (y[f[:, 1]] - y0)
    eps = tol.clip * scale
    eps2 = eps[owner] * eps[owner]
    # Open casters (a boundary of their own faces) block light with both sides.
    closed = np.ones(k, dtype=bool)
    own_boundary = boundary_edges(f, len(vertices), edges_in)
    closed[v_owner[own_boundary[:, 0]]] = False
    front = area2 > eps2
    back = (area2 < -eps2) & ~closed[owner]
    lit = np.concatenate([f[front], f[back][:, ::-1]])
    lit_owner = np.concatenate([owner[front], owner[back]])
    lit_edges = None if edges_in is None else np.concatenate([edges_in[front], edges_in[back][:, [1, 0, 2]]])
    has_lit = np.bincount(lit_owner, minlength=k) > 0
    empty = fast & ~has_lit
    if light.kind == "POINT" and len(lit):
        _grazing_casters(plane, light, vertices, lit, v_owner, horizon_limit_deg, names)
    edges = boundary_edges(lit, len(vertices), lit_edges)
    e_owner = v_owner[edges[:, 0]]
    slow |= np.bincount(e_owner, minlength=k) > max_edges
    # A vertex with other than one edge in and one out (a pinch, an open chain):
    # ground_shadow resolves or refuses it.
    out_deg = np.bincount(edges[:, 0], minlength=len(vertices))
    in_deg = np.bincount(edges[:, 1], minlength=len(vertices))
    odd = ((out_deg > 0) | (in_deg > 0)) & ((out_deg != 1) | (in_deg != 1))
    slow[v_owner[odd]] = True
    edges = edges[~slow[e_owner]]
    seq, loop, starts, sizes = _loops(edges, len(vertices))
    pts = coords[seq]
    l_owner = v_owner[seq[starts]] if len(starts) else np.zeros(0, np.int64)
    # drop_repeated_corners: a corner within eps of the one before it goes.
    l_eps = eps[l_owner]
    prev = np.where(np.arange(len(seq)) == starts[loop], starts[loop] + sizes[loop] - 1, np.arange(len(seq)) - 1) \
        if len(seq) else np.zeros(0, np.int64)
    step = np.linalg.norm(pts - pts[prev], axis=1) if len(seq) else np.zeros(0)
    keep = step > l_eps[loop] if len(seq) else np.zeros(0, bool)
    none_kept = np.bincount(loop[keep], minlength=len(starts)) == 0
    keep[starts[none_kept]] = True
    pts, loop = pts[keep], loop[keep]
    sizes = np.bincount(loop, minlength=len(starts))
    starts = np.cumsum(sizes) - sizes
    area = _loop_areas(pts, loop, starts, sizes)
    lo = np.minimum.reduceat(pts, starts) if len(starts) else np.zeros((0, 2))
    hi = np.maximum.reduceat(pts, starts) if len(starts) else np.zeros((0, 2))
    box = np.prod(hi - lo, axis=1)
    sliver = np.abs(area) <= tol.sliver_area * np.maximum(box, l_eps * l_eps)
    slow[l_owner[~sliver & (area < 0)]] = True  # a hole: ground_shadow draws the faces
    check = ~sliver & (area >= 0)
    simple = _loops_simple(pts, loop, starts, sizes, check, hi - lo, tol)
    slow[l_owner[check & ~simple]] = True
    shown = check & ~slow[l_owner]
    corner = shown[loop]
    mesh = PolygonMesh(np.column_stack([pts[corner], np.zeros(int(corner.sum()))]),
                       np.arange(int(corner.sum()), dtype=np.int64), sizes[shown])
    source = l_owner[shown]
    if ground_hull is not None:
        mesh, came_from = _cut_to_hull(mesh, np.asarray(ground_hull, dtype=np.float64), with_origin=True)
        mesh, source = mesh.compact(), source[came_from]
    mesh.vertices = plane.from_2d(mesh.vertices[:, :2], lift) if len(mesh.vertices) else np.zeros((0, 3))
    return mesh, source, slow & fast, empty & ~slow


def _grazing_casters(plane, light, vertices, lit, v_owner, horizon_limit_deg, names):
    """``_check_grazing`` for every caster's light-facing vertices at once: the first
    caster whose rays fall less than the limit angle raises, with its name."""
    used = np.zeros(len(vertices), dtype=bool)
    used[lit.reshape(-1)] = True
    ids = np.flatnonzero(used)
    drop = plane.heights(light.vector[None])[0] - plane.heights(vertices[ids])
    dist = np.linalg.norm(vertices[ids] - light.vector, axis=1)
    angle = np.degrees(np.arcsin(np.clip(drop / np.maximum(dist, 1e-300), -1.0, 1.0)))
    low = ids[angle < horizon_limit_deg]
    if len(low):
        c = int(v_owner[low].min())
        try:
            _check_grazing(plane, light, vertices[ids[v_owner[ids] == c]], horizon_limit_deg)
        except LightPlacementError as err:
            raise _named(err, names[c]) from err


def _loops(edges, n_vertices):
    """Closed loops of the directed ``edges`` ``(e, 2)``, every used vertex with one edge in
    and one out: ``(vertex sequence (e,), loop of each (e,), starts (l,), sizes (l,))``,
    each loop starting at its smallest vertex.  Worked out by doubling along the
    successor array, not a Python walk per vertex (thousands of casters' loops)."""
    if len(edges) == 0:
        z = np.zeros(0, dtype=np.int64)
        return z, z, z, z
    ids = edges[:, 0]
    position = np.full(n_vertices, -1, dtype=np.int64)
    position[ids] = np.arange(len(ids))
    succ = position[edges[:, 1]]  # index of the edge leaving where each edge ends
    label, s = ids.copy(), succ.copy()
    while True:
        new = np.minimum(label, label[s])
        if np.array_equal(new, label):
            break
        label, s = new, s[s]
    # Distances to the end of each loop, cut before its smallest vertex.
    end = ids[succ] == label
    nxt = np.where(end, np.arange(len(ids)), succ)
    dist = (~end).astype(np.int64)
    while not end[nxt].all():
        dist, nxt = dist + dist[nxt], nxt[nxt]
    order = np.lexsort((-dist, label))
    seq = ids[order]
    _, loop, sizes = np.unique(label[order], return_inverse=True, return_counts=True)
    loop = loop.reshape(-1).astype(np.int64)
    return seq, loop, (np.cumsum(sizes) - sizes).astype(np.int64), sizes.astype(np.int64)


def _loop_areas(pts, loop, starts, sizes):
    """Signed area ``(l,)`` of each loop of corners ``pts`` ``(c, 2)`` (0 below 3 corners)."""
    if len(starts) == 0:
        return np.zeros(0)
    at = np.arange(len(pts))
    nxt = np.where(at - starts[loop] == sizes[loop] - 1, starts[loop], at + 1)
    cross = pts[:, 0] * pts[nxt, 1] - pts[nxt, 0] * pts[:, 1]
    area = 0.5 * np.bincount(loop, weights=cross, minlength=len(starts))
    return np.where(sizes >= 3, area, 0.0)


def _loops_simple(pts, loop, starts, sizes, check, extent, tol):
    """``(l,) bool``: :func:`addon.core.polygon2d.is_simple` of every loop marked in
    ``check`` (others False), all loops in one sweep along x.

    The loops' x values are mapped to ``4 l + (x - x_min) / width`` for loop ``l``, an
    order-keeping map that keeps loops apart in one sorted array; pairs it makes equal
    where x differed are dropped by the exact test after.  ``extent`` ``(l, 2)``: each
    loop's box size.
    """
    n_loops = len(starts)
    result = check & (sizes >= 3)
    corner = result[loop]
    if not corner.any():
        return result
    at = np.flatnonzero(corner)
    lp = loop[at]
    first = starts[lp]
    k = sizes[lp]
    pos = at - first
    a, b = pts[at], pts[first + (pos + 1) % k]
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    scale = extent.max(axis=1) if n_loops else np.zeros(0)
    scale = np.where(scale > 0, scale, 1.0)
    eps = tol.clip * scale * scale
    x_min = np.full(n_loops, np.inf)
    np.minimum.at(x_min, lp, lo[:, 0])
    width = np.where(extent[:, 0] > 0, extent[:, 0], 1.0)
    key_lo = 4.0 * lp + (lo[:, 0] - x_min[lp]) / width[lp]
    key_hi = 4.0 * lp + (hi[:, 0] - x_min[lp]) / width[lp]
    order = np.lexsort((lo[:, 0], lp))
    xs = key_lo[order]
    ii, jj = sweep_pairs(order, np.searchsorted(xs, key_hi[order], side="right"))
    if len(ii) == 0:
        return result
    near = (lo[jj, 0] <= hi[ii, 0]) & (lo[ii, 1] <= hi[jj, 1]) & (lo[jj, 1] <= hi[ii, 1])
    gap = np.abs(pos[ii] - pos[jj])
    near &= (gap != 1) & (gap != k[ii] - 1)
    ii, jj = ii[near], jj[near]
    if len(ii) == 0:
        return result
    from .polygon2d import _cross
    e = eps[lp[ii]]
    d1, d2 = _cross(a[ii], b[ii], a[jj]), _cross(a[ii], b[ii], b[jj])
    d3, d4 = _cross(a[jj], b[jj], a[ii]), _cross(a[jj], b[jj], b[ii])
    apart_j = (np.abs(d1) > e) & (np.abs(d2) > e) & (np.sign(d1) == np.sign(d2))
    apart_i = (np.abs(d3) > e) & (np.abs(d4) > e) & (np.sign(d3) == np.sign(d4))
    meet = ~apart_j & ~apart_i
    result[np.unique(lp[ii[meet]])] = False
    return result


def _faces_in_order(mesh: PolygonMesh, order):
    """``mesh`` with its faces in ``order`` ``(f,)`` (corners and vertices kept)."""
    if mesh.n_faces == 0:
        return mesh
    starts = np.cumsum(mesh.sizes) - mesh.sizes
    sizes = mesh.sizes[order]
    corner = np.repeat(starts[order] - (np.cumsum(sizes) - sizes), sizes) + np.arange(int(sizes.sum()))
    return PolygonMesh(mesh.vertices, mesh.corners[corner], sizes)


def could_be_flat(parts, big=10_000, tol: Tolerance = TOL):
    """``(k,) bool``: False for the meshes ``parts`` ``[(vertices (n_i, 3), faces (m_i, 3))]``
    that :func:`addon.core.geometry.fit_plane` would refuse as not flat, True for the
    others (which still need that test), all meshes in one pass.  Meshes of more than
    ``big`` vertices are left True: the point is the per-mesh cost of many small ones.

    ``fit_plane`` accepts vertices whose best plane is within ``tol.planar * s`` of every
    one (``s`` their box diagonal), so their mean squared distance to it, the smallest
    eigenvalue of their covariance, is at most ``(tol.planar s)^2``; a mesh whose
    eigenvalue is four times that is not flat.  The covariance is taken about each
    mesh's own mean, so a small mesh far from the origin loses no precision.
    """
    k = len(parts)
    out = np.ones(k, dtype=bool)
    used = []
    for v, f in parts:
        if len(v) > big:
            # The ground search's own test costs one pass over a dense mesh anyway.
            used.append(np.zeros((0, 3)))
            continue
        f = np.asarray(f, dtype=np.int64).reshape(-1)
        mark = np.zeros(len(v), dtype=bool)
        mark[f] = True
        used.append(np.asarray(v, dtype=np.float64).reshape(-1, 3)[mark])
    n = np.array([len(u) for u in used], dtype=np.int64)
    full = np.flatnonzero(n >= 3)
    if not len(full):
        return out
    points = np.concatenate([used[i] for i in full])
    sizes = n[full]
    starts = np.cumsum(sizes) - sizes
    owner = np.repeat(np.arange(len(full)), sizes)
    mean = np.add.reduceat(points, starts) / sizes[:, None]
    d = points - mean[owner]
    cov = np.add.reduceat(d[:, :, None] * d[:, None, :], starts) / sizes[:, None, None]
    smallest = np.linalg.eigvalsh(cov)[:, 0]
    span = np.maximum.reduceat(points, starts) - np.minimum.reduceat(points, starts)
    scale = np.linalg.norm(span, axis=1)
    out[full] = smallest <= 4.0 * (tol.planar * scale) ** 2
    return out
