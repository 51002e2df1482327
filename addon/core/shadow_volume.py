"""Shadow volumes (lesson section 1.3.2): the region a caster hides from the light, as a
closed, outward-facing mesh, and the +1/-1 count that tells which camera pixels lie in it.
"""
from dataclasses import dataclass
from typing import Optional

import numpy as np

from .errors import DegenerateInputError
from .geometry import Light, Plane, bounds, check_mesh, scene_scale, winding_number
from .raster import fragment_batches
from .silhouette import boundary_edges, facing_sign
from . import volume_kernels
from .tolerance import TOL, Tolerance
from .volume_kernels import gather_caps


@dataclass
class ShadowVolume:
    """A shadow volume.

    ``vertices`` ``(k, 4) float64`` homogeneous points (w = 0 for points at infinity);
    ``faces`` ``(f, 3) int64``, every face's normal pointing out of the volume: first the
    near cap (``n_cap`` faces, the caster's faces turned to the light), then the far cap
    (as many), then the sides.  ``path`` is ``'silhouette'`` for a closed caster (its
    light-facing faces and their silhouette) or ``'open'`` (an open or non-manifold caster:
    both sides of every face block light, and border edges are silhouettes of their own).
    ``far_plane``, when set, is the plane the far cap lies on; the scene is on its normal's
    side (see :func:`far_plane`).
    """

    vertices: np.ndarray
    faces: np.ndarray
    n_cap: int
    path: str
    silhouette_edges: int
    far_plane: Optional[Plane] = None
    #: ``(edge_verts (e, 2) int32, corner_edge (f, 3) int32)``: the mesh's edges, as the
    #: build knows them, for writing it (None: worked out on writing).
    edges: Optional[tuple] = None

    @property
    def empty(self):
        return len(self.faces) == 0

    def finite_vertices(self, reach):
        """Cartesian points ``(k, 3)``, points at infinity placed ``reach`` along their direction."""
        return finite_points(self.vertices, reach)


def finite_points(vertices, reach):
    """Cartesian points ``(k, 3)`` of homogeneous ``vertices`` ``(k, 4)``, points at
    infinity placed ``reach`` (a number, or ``(k, 1)``) along their direction."""
    w = vertices[:, 3:4]
    safe = np.where(w > 0, w, 1.0)
    return np.where(w > 0, vertices[:, :3] / safe, vertices[:, :3] * reach)


class VolumeScene:
    """What every caster's volume of one run needs to know of the scene, worked out once
    per run rather than once per caster (that was O(objects^2) on scenes of many
    objects): the scene's bounds, its farthest reach along the light, and its highest
    level along each candidate far-plane normal.  :meth:`reach` and :meth:`far_plane`
    give what :func:`scene_reach` and :func:`far_plane` give, bit for bit.

    Parameters
    ----------
    light : Light
    points : (n, 3) float64
        The scene (bounding-box corners do).
    normals : (j, 3) float64, optional
        More candidate far-plane normals (see :func:`far_plane`).
    """

    def __init__(self, light: Light, points, normals=(), tol: Tolerance = TOL):
        self.light, self.tol = light, tol
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        self.n_points = len(points)
        self.lo, self.hi = bounds(points) if len(points) else (None, None)
        self.size = scene_scale(points)
        along = -light.vector
        self.along_max = float((points @ along).max()) if len(points) and light.kind == "SUN" else 0.0
        self.farthest = float(np.linalg.norm(points - light.vector, axis=1).max(initial=0.0)) \
            if light.kind != "SUN" else 0.0
        axes = np.vstack([np.eye(3), np.asarray(normals, dtype=np.float64).reshape(-1, 3)]
                         + ([light.vector[None]] if light.kind == "SUN" else []))
        lengths = np.linalg.norm(axes, axis=1)
        axes = axes[lengths > tol.zero] / lengths[lengths > tol.zero, None]
        # Each row of ``away`` points from the light's side to a candidate plane's far side.
        self.away = np.vstack([axes, -axes])
        self.level = (self.away @ points.T).max(axis=1) if len(points) else None

    def reach(self, caster=None):
        """:func:`scene_reach` of the scene for ``caster`` ``(k, 3)`` (or for none)."""
        light, size = self.light, self.size
        if light.kind == "SUN":
            if caster is not None and self.n_points and len(caster):
                need = self.along_max - float(_along(np.asarray(caster, dtype=np.float64), -light.vector).min())
                return max(need, 0.0) + 0.01 * size + 1e-9
            return 1.1 * size + 1e-9
        return 1.1 * self.farthest + 0.1 * size + 1e-9

    def reaches(self, casters):
        """:meth:`reach` of each of ``casters`` (a list of ``(k, 3)``), the same numbers, in
        one pass over all their vertices."""
        light, size = self.light, self.size
        casters = [np.asarray(v, dtype=np.float64).reshape(-1, 3) for v in casters]
        out = np.full(len(casters), self.reach(), dtype=np.float64)
        if light.kind != "SUN" or not self.n_points:
            return [float(r) for r in out]
        sizes = np.array([len(v) for v in casters], dtype=np.int64)
        some = np.flatnonzero(sizes > 0)
        if len(some):
            depth = _along(np.concatenate([casters[k] for k in some]), -light.vector)
            need = self.along_max - np.minimum.reduceat(depth, np.cumsum(sizes[some]) - sizes[some])
            out[some] = np.maximum(need, 0.0) + 0.01 * size + 1e-9
        return [float(r) for r in out]

    def far_plane(self, caster, reach=None):
        """:func:`far_plane` of the scene for ``caster`` ``(k, 3)``: a Plane or None."""
        return self.far_planes([caster], None if reach is None else [reach])[0]

    def far_planes(self, casters, reaches=None):
        """:meth:`far_plane` of each of ``casters`` (a list of ``(k, 3)``, with ``reaches``
        their plain extrusions, or None), all in one pass over their vertices: per caster,
        it cost thousands of small numpy calls on scenes of thousands of objects."""
        light, tol = self.light, self.tol
        casters = [np.asarray(v, dtype=np.float64).reshape(-1, 3) for v in casters]
        out = [None] * len(casters)
        todo = [i for i, v in enumerate(casters) if len(v)]
        if not self.n_points or not todo:
            return out
        sizes = np.array([len(casters[i]) for i in todo], dtype=np.int64)
        starts = np.cumsum(sizes) - sizes
        owner = np.repeat(np.arange(len(todo)), sizes)
        # (3, N) and (a, N): every reduction runs along rows (numpy's down a (N, 3) array
        # is some twenty times slower), in segments, one per caster.
        columns = np.concatenate([casters[i] for i in todo]).T
        bottom = np.stack([np.minimum.reduceat(c, starts) for c in columns], axis=1)
        top = np.stack([np.maximum.reduceat(c, starts) for c in columns], axis=1)
        union = np.linalg.norm(np.maximum(self.hi, top) - np.minimum(self.lo, bottom), axis=1)
        margin = 0.01 * np.maximum(union, 1e-30)
        away = self.away
        along_away = away @ columns
        level = np.maximum(self.level[:, None], np.maximum.reduceat(along_away, starts, axis=1)) + margin
        reach = None if reaches is None else np.asarray([reaches[i] for i in todo], dtype=np.float64)
        if light.kind == "SUN":
            along = -light.vector @ away.T
            ok = np.broadcast_to((along >= _FAR_PLANE_COS)[:, None], level.shape)
            # Each vertex's height above each plane, summed per caster: its level times
            # its vertex count less the sum of its vertices' levels.
            depth = level * sizes - np.add.reduceat(along_away, starts, axis=1)
            cost = depth / np.where(along >= _FAR_PLANE_COS, along, 1.0)[:, None]
            baseline = None if reach is None else reach * sizes
        else:
            # (a, N): each vertex's height above each plane.
            depth = (level[:, :1] if len(todo) == 1 else np.repeat(level, sizes, axis=1)) - along_away
            ray = columns - light.vector[:, None]
            dist = np.sqrt(ray[0] * ray[0] + ray[1] * ray[1] + ray[2] * ray[2])
            along = away @ ray
            ahead = np.logical_and.reduceat(along >= _FAR_PLANE_COS * dist[None, :], starts, axis=1)
            apart = np.logical_and.reduceat(dist > tol.zero, starts)
            ok = ((light.vector @ away.T)[:, None] < level) & ahead & apart[None, :]
            cost = np.add.reduceat(depth / np.where(along > 0, along, 1.0) * dist[None, :], starts, axis=1)
            baseline = None if reach is None else \
                np.add.reduceat(np.maximum(reach[owner], 1.01 * dist) - dist, starts)
        cost = np.where(ok, cost, np.inf)
        best = np.argmin(cost, axis=0)
        for j, i in enumerate(todo):
            c = cost[best[j], j]
            if np.isfinite(c) and (baseline is None or c < baseline[j]):
                out[i] = Plane(-away[best[j]], -float(level[best[j], j]))
        return out


def _along(points, direction):
    """``points @ direction`` for ``(n, 3)`` points as two sums of three products, in the
    same order for one caster or many (a matrix-vector product's order is BLAS's)."""
    return points[:, 0] * direction[0] + points[:, 1] * direction[1] + points[:, 2] * direction[2]


def scene_reach(light: Light, points, caster=None):
    """A distance from the light (or, for a sun, along it) past every one of ``points``
    ``(n, 3)``.  With the ``caster``'s vertices ``(k, 3)``, a sun's reach is only as long
    as that caster needs: from its nearest vertex along the light to the farthest of
    ``points``, so its volume's sides stop where the scene does rather than a scene's
    width beyond (less to rasterize, the same count).  For many casters of one scene,
    :class:`VolumeScene` works the scene's part out once."""
    return VolumeScene(light, points).reach(caster)


#: A cut-off plane is only taken when the light meets it at no less than this cosine,
#: so that no extrusion runs out nearly parallel to it.
_FAR_PLANE_COS = 0.1


def far_plane(light: Light, points, caster, normals=(), reach=None, tol: Tolerance = TOL):
    """The plane a caster's volume can stop at: every one of ``points`` on its light side
    (a margin of 1% of the scene's size), and the caster's shortest total extrusion to it.

    A volume cut off by such a plane holds every scene point its infinite volume holds,
    so the count is the same, but its sides stop at the ground under the caster instead
    of running on to the far end of the scene: far fewer fragments to count.  Candidate
    normals are the world axes, the light's direction (a sun) and ``normals`` (for
    example a tilted ground's).  For many casters of one scene, :class:`VolumeScene`
    works the scene's part out once.

    Parameters
    ----------
    light : Light
    points : (n, 3) float64
        The scene (bounding-box corners do).
    caster : (k, 3) float64
        The caster's vertices (kept on the plane's light side too).
    normals : (j, 3) float64, optional
        More candidate normals, either sign.
    reach : float, optional
        The plain extrusion (:func:`scene_reach`) to beat: with it, None is returned
        when no plane gives a shorter total.

    Returns
    -------
    Plane or None
        Its normal points to the light's side.  None when no candidate has the caster's
        every extrusion meet the plane ahead of it (a point light among the casters).
    """
    return VolumeScene(light, points, normals, tol).far_plane(caster, reach)


def flat_boxes(boxes, tol: Tolerance = TOL):
    """``(b,) bool``: which of the bounding boxes ``(b, 8, 3)`` are flat (see
    :func:`box_normals`), for all boxes of a scene at once."""
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 8, 3)
    out = np.zeros(len(boxes), dtype=bool)
    finite = np.all(np.isfinite(boxes), axis=(1, 2))
    if finite.any():
        centred = boxes[finite] - boxes[finite].mean(axis=1, keepdims=True)
        # As box_normals calls it, so both judge a box alike.
        _, sv, _ = np.linalg.svd(centred, full_matrices=False)
        out[finite] = sv[:, 2] <= tol.planar * np.maximum(sv[:, 0], tol.zero)
    return out


def box_normals(boxes, tol: Tolerance = TOL):
    """The normals of the flat ones among bounding boxes ``(b, 8, 3)`` (a ground, a wall),
    ``(f, 3)``: candidates for :func:`far_plane`."""
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 8, 3)
    # A box of NaN or infinite corners is no plane (and would stop the SVD).
    boxes = boxes[np.all(np.isfinite(boxes), axis=(1, 2))]
    if not len(boxes):
        return np.zeros((0, 3))
    centred = boxes - boxes.mean(axis=1, keepdims=True)
    _, sv, vt = np.linalg.svd(centred, full_matrices=False)
    flat = sv[:, 2] <= tol.planar * np.maximum(sv[:, 0], tol.zero)
    return vt[flat, 2]


def shadow_volume(vertices, faces, light: Light, *, reach, infinite=False, face_edges=None,
                  far: Optional[Plane] = None, tol: Tolerance = TOL):
    """Build the shadow volume of one caster.

    Parameters
    ----------
    vertices : (n, 3) float64
        The caster's vertices, world space.
    faces : (m, 3) int64
    light : Light
    reach : float
        How far the volume extends: for a point light, the distance from the light of
        its far cap; for a sun, the length of the extrusion.  :func:`scene_reach` gives
        one that covers a scene.
    infinite : bool
        Extrude to infinity in homogeneous coordinates instead (w = 0).
    face_edges : (m, 3) int64, optional
        Edge ids of the faces' sides (see :func:`addon.core.silhouette.boundary_edges`).
    far : Plane, optional
        Stop the (finite) volume at this plane instead of at ``reach``: every caster
        vertex is extruded until it meets it (see :func:`far_plane`).

    Returns
    -------
    ShadowVolume
        Closed (every edge met once in each direction), with finite coordinates.
    """
    return shadow_volumes([(vertices, faces, face_edges)], light, reach=[reach], infinite=infinite, far=[far],
                          tol=tol)[0]


def shadow_volumes(casters, light: Light, *, reach, infinite=False, far=None, tol: Tolerance = TOL):
    """The shadow volumes of many casters in one pass over all their faces: what
    :func:`shadow_volume` gives for each, without its per-call cost once per caster (most
    of the time on a scene of thousands of small objects).

    Parameters
    ----------
    casters : list of (vertices (n, 3), faces (m, 3), face_edges (m, 3) or None)
    light : Light
    reach : (c,) float64
        Each caster's reach (see :func:`shadow_volume`).
    infinite : bool
    far : list of (Plane or None), optional
        Each caster's far plane.

    Returns
    -------
    list of ShadowVolume
        One per caster, in order.
    """
    c = len(casters)
    far = [None] * c if far is None or infinite else list(far)
    reach = np.asarray(reach, dtype=np.float64).reshape(-1)
    if len(reach) != c or not np.all(np.isfinite(reach)) or np.any(reach <= 0):
        raise DegenerateInputError("The shadow volume's reach must be a positive distance.")
    parts = [check_mesh(v, f, "caster") for v, f, _ in casters] if c == 1 else _checked_casters(casters)
    nv = np.array([len(v) for v, _ in parts], dtype=np.int64)
    nf = np.array([len(f) for _, f in parts], dtype=np.int64)
    v_start, f_start = np.cumsum(nv) - nv, np.cumsum(nf) - nf
    vertices = np.concatenate([v for v, _ in parts]) if c else np.zeros((0, 3))
    if c == 1:
        # (Copied where the caster's own faces would be turned in place, below.)
        faces = parts[0][1]
    else:
        faces = np.concatenate([f for _, f in parts]) if c else np.zeros((0, 3), np.int64)
        faces += np.repeat(v_start, nf)[:, None]
    v_owner, f_owner = np.repeat(np.arange(c), nv), np.repeat(np.arange(c), nf)
    # Edge ids, kept apart per caster: Blender's where given, else from the vertex pairs
    # (every caster's at once: per caster, a few numpy calls each were most of the time
    # on scenes of thousands).
    given = np.array([e is not None for _, _, e in casters], dtype=bool)
    plain = np.repeat(~given, nf)
    ids, next_id = np.empty((len(faces), 3), dtype=np.int64), 0
    with_ids = np.flatnonzero(given & (nf > 0))
    if c == 1 and len(with_ids):
        ids = np.asarray(casters[0][2], dtype=np.int64).reshape(-1, 3)  # (read-only below)
    elif len(with_ids):
        given_ids = np.concatenate([np.asarray(casters[k][2], dtype=np.int64).reshape(-1, 3) for k in with_ids])
        sizes = nf[with_ids]
        span = np.maximum.reduceat(given_ids.max(axis=1), np.cumsum(sizes) - sizes) + 1
        shift = np.cumsum(span) - span
        ids[~plain] = given_ids + np.repeat(shift, sizes)[:, None]
        next_id = int(shift[-1] + span[-1])
    if plain.any():
        f = faces[plain]
        start, end = f.reshape(-1), np.roll(f, -1, axis=1).reshape(-1)
        key = np.minimum(start, end) * np.int64(len(vertices)) + np.maximum(start, end)
        ids[plain] = np.unique(key, return_inverse=True)[1].reshape(-1, 3) + next_id
    keep = np.ones(len(faces), dtype=bool)
    if light.kind == "POINT" and len(vertices):
        # Faces that touch the light itself have no direction to be extruded along.
        lo = np.minimum.reduceat(vertices, v_start[nv > 0], axis=0)
        hi = np.maximum.reduceat(vertices, v_start[nv > 0], axis=0)
        scale = np.ones(c)
        scale[nv > 0] = np.maximum(np.linalg.norm(hi - lo, axis=1), 1e-30)
        at_light = np.linalg.norm(vertices - light.vector, axis=1) <= tol.clip * scale[v_owner]
        keep &= ~np.any(at_light[faces], axis=1)
    # Closed: every kept face, and every edge met as often one way as the other.
    open_edges = volume_kernels.open_edge_counts(faces, ids, f_owner, c)
    dropped = np.bincount(f_owner[~keep], minlength=c)
    closed = (open_edges == 0) & (dropped == 0)
    if light.kind == "POINT":
        inside = closed & (nf > 0)
        if inside.any():
            # Only a caster whose box holds the light can hold it (and have it wind).
            lo = np.minimum.reduceat(vertices, v_start[nv > 0], axis=0)
            hi = np.maximum.reduceat(vertices, v_start[nv > 0], axis=0)
            slack = 1e-6 * np.maximum(np.linalg.norm(hi - lo, axis=1), 1e-30)[:, None]
            held = np.zeros(c, dtype=bool)
            held[nv > 0] = np.all((light.vector >= lo - slack) & (light.vector <= hi + slack), axis=1)
            inside &= held
        for k in np.flatnonzero(inside):
            sl = slice(f_start[k], f_start[k] + nf[k])
            if winding_number(vertices, faces[sl], light.vector) > 0.5:
                # A point light inside a closed caster sees only the backs of its faces,
                # and no face would be a cap.  Turned inside out, the caster is a closed
                # surface whose faces all look at the light: its volume (the caster to
                # its far cap) is everything outside the caster, which is what the light
                # cannot reach.
                faces, ids = faces.copy(), ids.copy()
                faces[sl] = faces[sl][:, ::-1]
                ids[sl] = ids[sl][:, [1, 0, 2]]
    facing = facing_sign(vertices, faces, light, tol)
    facing[~keep] = 0
    front = facing > 0
    back = (facing < 0) & ~closed[f_owner]
    # Each caster's caps: its light-facing faces, then (open casters) the others turned round.
    which = np.concatenate([np.flatnonzero(front), np.flatnonzero(back)])
    group = np.concatenate([np.zeros(int(front.sum()), np.int64), np.ones(int(back.sum()), np.int64)])
    if c > 1:
        # (One caster's are in that order already: front faces, then back, each ascending.)
        order = np.lexsort((which, group, f_owner[which]))
        which, group = which[order], group[order]
    turn = group == 1
    caps, cap_ids = gather_caps(faces, ids, which, turn)
    cap_owner = f_owner[which]
    rim, rim_ids = boundary_edges(caps, len(vertices), cap_ids, return_ids=True)
    used = np.zeros(len(vertices), dtype=bool)
    used[caps.reshape(-1)] = True
    index = np.cumsum(used) - 1
    near = vertices[used]
    near_owner = v_owner[used]
    k_of = np.bincount(near_owner, minlength=c)
    near_start = np.cumsum(k_of) - k_of
    has_far = np.array([p is not None and not infinite for p in far], dtype=bool).reshape(-1)
    normals = np.array([p.normal if h else np.zeros(3) for p, h in zip(far, has_far)]).reshape(-1, 3)
    offsets = np.array([p.offset if h else 0.0 for p, h in zip(far, has_far)]).reshape(-1)
    far_points = volume_kernels.far_points(near, near_owner, has_far, normals, offsets, reach,
                                           np.asarray(light.vector, dtype=np.float64), light.kind == "SUN",
                                           bool(infinite))
    rim_owner = v_owner[rim[:, 0]] if len(rim) else np.zeros(0, np.int64)
    # boundary_edges lists forward edges, then backward ones: each caster's, in order.
    by_owner = np.argsort(rim_owner, kind="stable")
    rim, rim_ids, rim_owner = rim[by_owner], rim_ids[by_owner], rim_owner[by_owner]
    cap_bounds = np.searchsorted(cap_owner, np.arange(c + 1))
    rim_bounds = np.searchsorted(rim_owner, np.arange(c + 1))
    # Every caster's volume at once, laid out caster after caster: its near vertices then
    # their far points; its near cap, far cap, then the two triangles of each side.
    m_of, r_of = np.diff(cap_bounds), np.diff(rim_bounds)
    local = index[caps] - near_start[cap_owner][:, None]
    rim_first = near_start[rim_owner]
    a, b = index[rim[:, 0]] - rim_first, index[rim[:, 1]] - rim_first
    edge_verts, corner_edge, edge_bounds = volume_kernels.volume_edges_many(
        local, cap_ids, a, b, rim_ids, k_of, cap_bounds, rim_bounds)
    homogeneous = np.empty((2 * len(near), 4))
    face_start = 2 * cap_bounds[:-1] + 2 * rim_bounds[:-1]
    out = np.empty((2 * len(caps) + 2 * len(rim), 3), dtype=np.int64)
    # The near cap faces the light as the caster's faces do; the far cap is turned
    # round; the side on edge a->b is the quad (b, a, a', b'), whose normal points away
    # from the cap's interior.
    if c == 1:
        # One caster's rows are one block each: slices, not index arrays (which cost
        # more than the volume's own passes on a million faces).
        n, m, r = len(near), len(caps), len(rim)
        blocks = [(slice(0, n), slice(n, 2 * n)), (slice(0, m), slice(m, 2 * m)),
                  (slice(2 * m, 2 * m + r), slice(2 * m + r, 2 * m + 2 * r))]
        shift = (np.int64(n),) * 3
    else:
        rows = np.arange(len(near)) + near_start[near_owner]
        caps_at = face_start[cap_owner] + np.arange(len(caps)) - cap_bounds[cap_owner]
        rims_at = face_start[rim_owner] + 2 * m_of[rim_owner] + np.arange(len(rim)) - rim_bounds[rim_owner]
        blocks = [(rows, rows + k_of[near_owner]), (caps_at, caps_at + m_of[cap_owner]),
                  (rims_at, rims_at + r_of[rim_owner])]
        shift = (k_of[near_owner], k_of[cap_owner][:, None], k_of[rim_owner])
    (near_rows, far_rows), (cap_rows, far_cap_rows), (side_rows, other_side_rows) = blocks
    homogeneous[near_rows, :3] = near
    homogeneous[near_rows, 3] = 1.0
    homogeneous[far_rows] = far_points
    out[cap_rows] = local
    out[far_cap_rows] = local[:, ::-1] + shift[1]
    n_rim = shift[2]
    out[side_rows] = np.column_stack([b, a, a + n_rim])
    out[other_side_rows] = np.column_stack([b, a + n_rim, b + n_rim])
    volumes = []
    for k in range(c):
        path = "silhouette" if closed[k] else "open"
        m, r, n = int(m_of[k]), int(r_of[k]), int(k_of[k])
        if m == 0:
            volumes.append(ShadowVolume(np.zeros((0, 4)), np.zeros((0, 3), np.int64), 0, path, 0))
            continue
        h0, f0 = 2 * int(near_start[k]), int(face_start[k])
        edges = (edge_verts[edge_bounds[k]:edge_bounds[k + 1]], corner_edge[f0:f0 + 2 * m + 2 * r])
        volumes.append(ShadowVolume(homogeneous[h0:h0 + 2 * n], out[f0:f0 + 2 * m + 2 * r], m, path, r,
                                    far[k] if has_far[k] else None, edges))
    return volumes


def _checked_casters(casters):
    """:func:`addon.core.geometry.check_mesh` of every caster, its tests made once over
    all of them (per caster they were most of the time on scenes of thousands)."""
    parts = [(np.ascontiguousarray(v, dtype=np.float64).reshape(-1, 3),
              np.ascontiguousarray(f, dtype=np.int64).reshape(-1, 3)) for v, f, _ in casters]
    if parts and not np.isfinite(np.concatenate([v for v, _ in parts])).all():
        raise DegenerateInputError("The caster has vertices that are not finite numbers.")
    with_faces = [k for k, (_, f) in enumerate(parts) if len(f)]
    if with_faces:
        faces = np.concatenate([parts[k][1] for k in with_faces])
        sizes = np.array([len(parts[k][1]) for k in with_faces])
        starts = np.cumsum(sizes) - sizes
        low = np.minimum.reduceat(np.minimum(np.minimum(faces[:, 0], faces[:, 1]), faces[:, 2]), starts)
        high = np.maximum.reduceat(np.maximum(np.maximum(faces[:, 0], faces[:, 1]), faces[:, 2]), starts)
        if np.any(low < 0) or np.any(high >= np.array([len(parts[k][0]) for k in with_faces])):
            raise DegenerateInputError("The caster has faces that point at missing vertices.")
    return parts


def shadows_nothing(vertices, light: Light, others, box=None, tol: Tolerance = TOL):
    """True when a flat caster's volume can hold no point of the scene but its own.

    A flat caster (a ground, a wall) shadows only what lies on the far side of its plane
    from the light.  When every one of ``others`` ``(k, 3)`` (the other objects' bounding
    boxes) is on the light's side, its volume would be modelled for nothing.

    Parameters
    ----------
    vertices : (n, 3) float64
    light : Light
    others : (k, 3) float64
    box : (8, 3) float64, optional
        The caster's bounding-box corners: a box that is not flat (any solid) settles it
        at once.  A flat mesh modelled tilted in its own space then keeps its volume,
        which holds nothing: a little wasted work, never a wrong count.
    """
    from .geometry import flat_plane
    if box is not None and not len(box_normals(box, tol)):
        return False
    plane = flat_plane(vertices, tol)
    if plane is None:
        return False
    size = scene_scale(np.vstack([vertices, others])) if len(others) else scene_scale(vertices)
    if light.kind == "SUN":
        side = float(plane.normal @ light.vector)
    else:
        side = float(plane.heights(light.vector[None])[0])
    if abs(side) <= tol.clip * size:
        return False
    heights = plane.heights(others) * np.sign(side) if len(others) else np.zeros(0)
    return bool(np.all(heights >= -tol.planar * size))


def near_plane_corners(camera_matrix, tol: Tolerance = TOL):
    """World corners ``(4, 3)`` of the view's near plane (where every camera ray segment
    starts), or None for a matrix that has none (singular, or corners at infinity)."""
    from .projection import inverse
    corners = np.array([[x, y, -1.0, 1.0] for x in (-1, 1) for y in (-1, 1)])
    try:
        world = corners @ inverse(np.asarray(camera_matrix, dtype=np.float64)).T
    except np.linalg.LinAlgError:
        return None
    if np.any(np.abs(world[:, 3]) <= tol.zero):
        return None
    return world[:, :3] / world[:, 3:]


def far_cap_hidden(volume: ShadowVolume, camera_matrix, tol: Tolerance = TOL, near=False):
    """True when the camera sees no point of the volume's far cap in front of a scene
    point: the cap lies on its far plane, and the near plane of the view (where every
    camera ray segment starts) is on the scene's side of it, so no segment from there to
    a scene point reaches the plane.  z-pass can then leave the far cap out.  ``near``:
    :func:`near_plane_corners` of the matrix, when the caller has them already."""
    if volume.far_plane is None:
        return False
    if near is False:
        near = near_plane_corners(camera_matrix, tol)
    if near is None:
        return False
    return bool(np.all(volume.far_plane.heights(near) > 0))


def needs_zfail(volume: ShadowVolume, camera_matrix, tol: Tolerance = TOL, clip=None):
    """True when z-pass could miscount: some of the volume lies at or behind the camera's
    near plane (the camera may be inside it, or the near plane cuts it).  ``clip``: the
    volume's vertices in clip space, when the caller has them already.

    If every vertex is in front of the near plane, so is the whole volume (it lies in the
    convex hull of its vertices), the eye is outside it and z-pass sees every entry.
    """
    if clip is None:
        clip = volume.vertices @ np.asarray(camera_matrix, dtype=np.float64).T
    return bool(np.any(clip[:, 2] + clip[:, 3] <= tol.zero))


#: How count_volumes counts a face: z-pass in front of the point, z-fail behind it, or
#: a z-fail near cap wherever it is.
_ZPASS, _ZFAIL, _NEAR_CAP = 0, 1, 2


def count_volumes(volumes, camera_matrix, depth, width, height, mode="auto", skip=None,
                  tol: Tolerance = TOL):
    """The +1/-1 count of shadow-volume faces at every camera pixel.

    Parameters
    ----------
    volumes : list of ShadowVolume
    camera_matrix : (4, 4) float64
        World to clip space.
    depth : (h, w) float64
        NDC depth of the visible surface (from :func:`addon.core.raster.rasterize`).
    mode : {'auto', 'zpass', 'zfail'}
        z-pass counts the faces between the eye and the visible point, +1 where the
        camera sees a face's outside (entering) and -1 where it sees its inside; z-fail
        counts those behind the point the other way round, which needs closed volumes
        but not the eye to be outside them.  'auto' takes z-pass for each volume that
        lies wholly in front of the near plane and z-fail for the others.
    skip : (h, w) int64, optional
        At each pixel, the index of the one volume that is not counted there, -1 for
        none: a smooth object's own volume, near its terminator, where its own shadow is
        found by a ray from the lifted point instead (see addon.masks).

    Returns
    -------
    count : (h, w) int64
        How many volumes hold each visible point; shadowed where positive.
    used : list of str
        The count each volume was given.
    """
    flat_depth = np.asarray(depth, dtype=np.float64).reshape(-1)
    matrix = np.asarray(camera_matrix, dtype=np.float64)
    skip = None if skip is None else np.asarray(skip, dtype=np.int64).reshape(-1)
    near = near_plane_corners(matrix, tol)
    # What needs_zfail and far_cap_hidden tell, for every volume at once: one product
    # and one segment reduction, not a few numpy calls per volume.
    live = [i for i, v in enumerate(volumes) if not v.empty]
    all_clips, zfail, hidden = np.zeros((0, 4)), {}, {}
    if live:
        sizes = np.array([len(volumes[i].vertices) for i in live], dtype=np.int64)
        starts = np.cumsum(sizes) - sizes
        all_clips = np.concatenate([volumes[i].vertices for i in live]) @ matrix.T
        lowest = np.minimum.reduceat(all_clips[:, 2] + all_clips[:, 3], starts)
        zfail = dict(zip(live, lowest <= tol.zero))
        planes = [i for i in live if volumes[i].far_plane is not None]
        if planes and near is not None:
            normals = np.array([volumes[i].far_plane.normal for i in planes])
            offsets = np.array([volumes[i].far_plane.offset for i in planes])
            hidden = dict(zip(planes, np.all(near @ normals.T - offsets > 0, axis=0)))
    used = ["none"] * len(volumes)
    for i in live:
        used[i] = mode if mode != "auto" else ("zfail" if zfail[i] else "zpass")
    count = np.zeros(width * height)
    parts = _counted_faces(volumes, live, used, hidden)
    if parts is not None:
        # Every volume's faces in one pass of the rasterizer; each face carries its
        # volume, how it is counted and how many times.
        faces, owner, kind, times = parts
        pixels, weights = [], []
        # (Every live volume's clip-space vertices, in order: all_clips.)
        for pix, z, face, front in fragment_batches(all_clips, faces, width, height,
                                                    far_clip=False, tol=tol):
            k = kind[face]
            behind = z >= flat_depth[pix] - tol.depth
            # z-pass: +1 entering in front of the point; z-fail: +1 leaving behind it (or
            # any near-cap face), so -1 for a front face there.
            counted = np.where(k == _ZPASS, ~behind, (k == _NEAR_CAP) | behind)
            if skip is not None:
                counted &= skip[pix] != owner[face]
            sign = np.where(front == (k == _ZPASS), 1.0, -1.0)
            pixels.append(pix[counted])
            weights.append((sign * times[face])[counted])
        if pixels:
            count = np.bincount(np.concatenate(pixels), weights=np.concatenate(weights), minlength=width * height)
    return np.rint(count).astype(np.int64).reshape(height, width), used



def _counted_faces(volumes, live, used, hidden):
    """The faces :func:`count_volumes` rasterizes, every volume's at once: ``(faces (f, 3)
    int64 into the live volumes' vertices in order, owner (f,), kind (f,), times (f,)
    float64)``, or None for none; per volume, in order, its near cap where it is counted
    by z-fail, then its other faces (from the far cap where z-pass sees it, else from the
    sides), an open volume's repeated sides once each with their count.

    The near cap is the caster's own light-facing surface, which the camera sees (or sees
    something nearer than): it is never in front of the visible point.  So z-pass can
    leave it out and z-fail counts all of it, with no depth test to get wrong where the
    cap and the surface coincide.  Where no camera ray can reach the far cap before its
    scene point, z-pass leaves that out as well.  An open caster's volume has each
    terminator side twice (once from its light-facing faces, once from the others turned
    round): the same triangle, drawn once and counted as often as it occurs."""
    if not live:
        return None
    live = np.asarray(live, dtype=np.int64)
    n_v = np.array([len(volumes[i].vertices) for i in live], dtype=np.int64)
    n_f = np.array([len(volumes[i].faces) for i in live], dtype=np.int64)
    n_cap = np.array([volumes[i].n_cap for i in live], dtype=np.int64)
    z_fail = np.array([used[i] == "zfail" for i in live], dtype=bool)
    is_open = np.array([volumes[i].path == "open" for i in live], dtype=bool)
    skip_far = np.array([bool(hidden.get(i, False)) for i in live], dtype=bool) & ~z_fail
    first = np.where(skip_far, 2 * n_cap, n_cap)
    if len(live) == 1 and not is_open[0]:
        # One closed volume (one big caster): its own rows, by slices, the same order.
        f = volumes[live[0]].faces
        near = f[:n_cap[0]] if z_fail[0] else f[:0]
        rest = f[first[0]:]
        faces = np.concatenate([near, rest]) if len(near) else rest
        kind = np.full(len(faces), _ZFAIL if z_fail[0] else _ZPASS)
        kind[:len(near)] = _NEAR_CAP
        return faces, np.full(len(faces), live[0]), kind, np.ones(len(faces))
    faces = np.concatenate([volumes[i].faces for i in live]) + np.repeat(np.cumsum(n_v) - n_v, n_f)[:, None]
    vol = np.repeat(np.arange(len(live)), n_f)
    j = np.arange(len(faces)) - np.repeat(np.cumsum(n_f) - n_f, n_f)
    near_rows = np.flatnonzero(z_fail[vol] & (j < n_cap[vol]))
    rest = j >= first[vol]
    closed_rows = np.flatnonzero(rest & ~is_open[vol])
    open_rows = np.flatnonzero(rest & is_open[vol])
    rows, times = _unique_rows(faces[open_rows]) if len(open_rows) else (np.zeros((0, 3), np.int64), np.zeros(0))
    # Each unique row's volume: its vertices lie in that volume's range.
    open_vol = np.searchsorted(np.cumsum(n_v), rows[:, 0], side="right") if len(rows) else np.zeros(0, np.int64)
    all_faces = np.concatenate([faces[near_rows], faces[closed_rows], rows.astype(np.int64)])
    all_vol = np.concatenate([vol[near_rows], vol[closed_rows], open_vol])
    group = np.concatenate([np.zeros(len(near_rows), np.int64), np.ones(len(closed_rows) + len(rows), np.int64)])
    all_times = np.concatenate([np.ones(len(near_rows) + len(closed_rows)), np.asarray(times, dtype=np.float64)])
    order = np.argsort(all_vol * 2 + group, kind="stable")
    all_vol, group = all_vol[order], group[order]
    kind = np.where(group == 0, _NEAR_CAP, np.where(z_fail[all_vol], _ZFAIL, _ZPASS))
    return all_faces[order], live[all_vol], kind, all_times[order]


def _unique_rows(faces):
    """``np.unique(faces, axis=0, return_counts=True)`` for ``(f, 3)`` vertex indices: the
    same rows in the same (sorted) order, sorted as one int64 key each when the indices
    fit in 21 bits (a row sort is several times slower)."""
    if len(faces) == 0 or int(faces.max()) >= 1 << 21 or int(faces.min()) < 0:
        return np.unique(faces, axis=0, return_counts=True)
    f = faces.astype(np.int64)
    keys, counts = np.unique((f[:, 0] << 42) | (f[:, 1] << 21) | f[:, 2], return_counts=True)
    mask = (1 << 21) - 1
    return np.column_stack([keys >> 42, (keys >> 21) & mask, keys & mask]), counts
