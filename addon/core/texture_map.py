"""Two-part texture mapping (lesson section 1.4; Bier and Sloan): an S mapping from the
texture to a simple intermediate surface, and an O mapping from the object's surface to
that intermediate surface.

Conventions follow Cycles, so a baked UV layer shows a texture as Cycles' own projections
do.  For a point ``q`` on the unit intermediate surface, in that surface's own frame
(the coordinates Cycles' Image Texture node sees through Texture Coordinate > Object and
a Mapping of scale 0.5 and location 0.5):

* SPHERE, equirectangular: u = 0.5 - atan2(x, y) / 2 pi, v = 1 - acos(z / |q|) / pi.
* SPHERE, Mercator: the same u; v = 0.5 + ln tan(pi/4 + lat/2) / (2 ln tan(pi/4 + L/2)),
  the latitude clamped at +-L (``mercator_limit``), where Mercator diverges.
* CYLINDER (Cycles TUBE): u = (1 - atan2(x, y) / pi) / 2, v = (z + 1) / 2.
* PLANE (Cycles FLAT): u = (x + 1) / 2, v = (y + 1) / 2.
* BOX: Cycles' BOX projection with no blending: the face is the one Cycles picks, by the
  dominant axis of the shaded object's object-space normal (svm_node_tex_image_box),
  and picks the planar projection (x faces show (y, z), y faces (x, z), z faces (y, x)),
  u mirrored on the -x, +y and +z faces so that no face shows the texture backwards.
  Each face spans the whole texture.  With INTERMEDIATE (the box's own normal lines)
  the point goes along the picked face's axis: exactly Cycles' Box projection.  The
  bake picks one face per polygon, by its corners' mean normal (Cycles' pick at the
  polygon's centre), so each polygon is one planar projection its UVs hold exactly.
"""
from dataclasses import dataclass

import numpy as np

from .errors import DegenerateInputError, NonFiniteError, SingularTransformError
from .tolerance import TOL, Tolerance

S_MAPS = ("PLANE", "CYLINDER", "SPHERE", "BOX")
O_MAPS = ("REFLECTION", "NORMAL", "CENTROID", "INTERMEDIATE")


@dataclass(frozen=True)
class Surface:
    """An intermediate surface: ``kind`` in S_MAPS, ``matrix`` ``(4, 4)`` from its unit frame
    (unit sphere; cylinder of radius 1, z in [-1, 1]; cube [-1, 1]^3; plane z = 0 over
    [-1, 1]^2) to world space, or ``infinite`` (directions only, world axes)."""

    kind: str
    matrix: np.ndarray = None
    infinite: bool = False


def enclosing_surface(kind, local_vertices, object_matrix, factor=1.1):
    """The intermediate surface fitted around an object: its bounding sphere, cylinder (about
    the object's z axis) or box, in the object's own frame, times ``factor``; for PLANE,
    the plane just above the object (at its top, raised by ``factor - 1`` of its height),
    spanning its bounding rectangle times ``factor``, looking down on it.

    Parameters
    ----------
    kind : str
    local_vertices : (n, 3) float64
        The object's vertices in its own frame.
    object_matrix : (4, 4) float64
        The object's world matrix.
    """
    v = np.asarray(local_vertices, dtype=np.float64).reshape(-1, 3)
    if len(v) == 0:
        raise DegenerateInputError("The object has no vertices to fit a surface around.")
    if not (np.all(np.isfinite(v)) and np.all(np.isfinite(object_matrix))):
        raise NonFiniteError("The object has NaN or infinite coordinates: fix or delete those vertices.")
    lo, hi = v.min(axis=0), v.max(axis=0)
    centre = 0.5 * (lo + hi)
    d = v - centre
    size = max(float(np.linalg.norm(hi - lo)), 1e-12)
    if kind == "SPHERE":
        r = float(np.linalg.norm(d, axis=1).max())
        scale = np.full(3, r)
    elif kind == "CYLINDER":
        scale = np.array([float(np.hypot(d[:, 0], d[:, 1]).max())] * 2 + [float(np.abs(d[:, 2]).max())])
    else:  # BOX and PLANE: the half extents
        scale = 0.5 * (hi - lo)
    scale = np.maximum(scale * factor, 1e-6 * size)
    local = np.diag(np.append(scale, 1.0))
    local[:3, 3] = centre
    if kind == "PLANE":
        local[2, 2] = 1.0
        local[2, 3] = hi[2] + (factor - 1.0) * (hi[2] - lo[2])
    return Surface(kind, np.asarray(object_matrix, dtype=np.float64) @ local)


def s_map(kind, q, face_axis=None, projection="EQUIRECTANGULAR", mercator_limit_deg=85.0):
    """S mapping: (u, v) of points ``q`` ``(k, 3)`` on the unit intermediate surface.

    ``face_axis`` ``(k,) int64`` is, for BOX, the face each point is on: 0..5 for
    +x, -x, +y, -y, +z, -z.  Returns ``(k, 2) float64``; a point with no defined angle
    (on a sphere's or a cylinder's axis) gets u = 0, as in Cycles.
    """
    q = np.asarray(q, dtype=np.float64)
    x, y, z = q[:, 0], q[:, 1], q[:, 2]
    on_axis = (x == 0.0) & (y == 0.0)
    if kind == "SPHERE":
        r = np.linalg.norm(q, axis=1)
        u = np.where(on_axis, 0.0, 0.5 - np.arctan2(x, y) / (2 * np.pi))
        cos_polar = np.clip(np.divide(z, r, out=np.zeros_like(z), where=r > 0), -1.0, 1.0)
        if projection == "MERCATOR":
            limit = np.radians(mercator_limit_deg)
            lat = np.clip(np.arcsin(cos_polar), -limit, limit)
            v = 0.5 + np.log(np.tan(np.pi / 4 + lat / 2)) / (2 * np.log(np.tan(np.pi / 4 + limit / 2)))
        else:
            v = 1.0 - np.arccos(cos_polar) / np.pi
        v = np.where(r > 0, v, 0.0)
        u = np.where(r > 0, u, 0.0)
    elif kind == "CYLINDER":
        u = np.where(on_axis, 0.0, (1.0 - np.arctan2(x, y) / np.pi) / 2.0)
        v = np.where(on_axis, 0.0, (z + 1.0) / 2.0)
    elif kind == "PLANE":
        u, v = (x + 1.0) / 2.0, (y + 1.0) / 2.0
    elif kind == "BOX":
        c = (q + 1.0) / 2.0
        axis = np.zeros(len(q), dtype=np.int64) if face_axis is None else np.asarray(face_axis)
        # Cycles' node_tex_image_box: x faces show (y, z), y faces (x, z), z faces (y, x),
        # u mirrored on -x, +y and +z so that no face reads backwards.
        u = np.select([axis == 0, axis == 1, axis == 2, axis == 3, axis == 4],
                      [c[:, 1], 1.0 - c[:, 1], 1.0 - c[:, 0], c[:, 0], 1.0 - c[:, 1]], c[:, 1])
        v = np.select([axis < 4], [c[:, 2]], c[:, 0])
    else:
        raise DegenerateInputError(f"Unknown S mapping '{kind}'.")
    return np.column_stack([u, v])


def environment_u(u):
    """u for images made for Cycles' Environment Texture node, which mirrors u against the
    Image Texture node's SPHERE projection: u_env = 1 - u (modulo 1)."""
    return np.mod(1.0 - np.asarray(u), 1.0)


def o_map(kind, surface: Surface, points, normals, centroid, eye=None, tol: Tolerance = TOL, normal_frame=None,
          box_normals=None):
    """O mapping: where each object point lands on the intermediate surface.

    Parameters
    ----------
    kind : str
        REFLECTION (the view ray from ``eye`` mirrored about the normal), NORMAL (the
        normal), CENTROID (the line from ``centroid`` through the point), INTERMEDIATE
        (the intermediate surface's normal line through the point).
    surface : Surface
    points, normals : (k, 3) float64
        World-space surface points and their normals (any length).
    centroid : (3,) float64
    eye : (3,) float64
        The camera's position, for REFLECTION.
    normal_frame : (4, 4) float64
        For BOX: the world matrix of the object whose own-frame normal picks each point's
        face, as Cycles' Box projection picks it (by the shaded object's object-space
        normal, whatever frame the coordinates come from).  Default: the surface's frame
        (world axes for an infinite surface, which always uses them).
    box_normals : (k, 3) float64
        For BOX: the normals that pick the face, if not ``normals`` (the bake gives each
        corner its polygon's mean normal, so that a polygon is one planar projection).

    Returns
    -------
    q : (k, 3) float64
        Points on the unit surface in its own frame (for an infinite surface: unit
        directions in world axes).
    face_axis : (k,) int64
        The box face each point is on (see :func:`s_map`); 0 for other surfaces.
    missed : (k,) bool
        Points whose line misses the finite surface (or is undefined: a zero normal, a
        point at the centroid); they get the documented fallback, the nearest point on
        the surface to the line's origin, radially.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    n = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(n)) and np.all(np.isfinite(centroid))):
        raise NonFiniteError("The mesh has NaN or infinite coordinates (or normals): fix or delete those "
                             "vertices before baking.")
    n_len = np.linalg.norm(n, axis=1, keepdims=True)
    n_hat = np.divide(n, n_len, out=np.zeros_like(n), where=n_len > tol.zero)
    c = np.asarray(centroid, dtype=np.float64)
    undefined = np.zeros(len(p), dtype=bool)
    pick = n_hat if box_normals is None else np.asarray(box_normals, dtype=np.float64).reshape(-1, 3)
    frame = np.eye(4) if surface.infinite else (surface.matrix if normal_frame is None else normal_frame)
    if kind == "NORMAL":
        origin, direction = p, n_hat
        undefined |= n_len[:, 0] <= tol.zero
    elif kind == "REFLECTION":
        if eye is None:
            raise DegenerateInputError("Reflection mapping needs a camera position.")
        view = p - np.asarray(eye, dtype=np.float64)
        view /= np.maximum(np.linalg.norm(view, axis=1, keepdims=True), 1e-300)
        origin = p
        direction = view - 2.0 * np.einsum("ij,ij->i", view, n_hat)[:, None] * n_hat
        undefined |= n_len[:, 0] <= tol.zero
    elif kind == "CENTROID":
        origin, direction = np.broadcast_to(c, p.shape), p - c
        undefined |= np.einsum("ij,ij->i", direction, direction) <= (tol.zero * max(1.0, float(np.abs(c).max()))) ** 2
    elif kind == "INTERMEDIATE":
        if surface.kind == "BOX" and not surface.infinite:
            return _box_planar(surface, p, pick, frame)
        q, _, missed = _intermediate(surface, p, c, tol)
        return q, _face_by_normal(pick, q, frame), missed
    else:
        raise DegenerateInputError(f"Unknown O mapping '{kind}'.")

    if surface.infinite:
        d = np.where(undefined[:, None], p - c, direction)
        length = np.linalg.norm(d, axis=1, keepdims=True)
        fallback = length[:, 0] <= tol.zero
        d = np.where(fallback[:, None], [0.0, 1.0, 0.0], d / np.maximum(length, 1e-300))
        return d, _face_by_normal(pick, d, frame), undefined | fallback
    inv = _inverse(surface.matrix)
    o_local = origin @ inv[:3, :3].T + inv[:3, 3]
    d_local = direction @ inv[:3, :3].T
    q, missed = _exit_point(surface.kind, o_local, d_local, tol)
    missed |= undefined
    return q, _face_by_normal(pick, q, frame), missed


def _box_planar(surface, p, n_hat, frame):
    """INTERMEDIATE on a box: Cycles' Box projection itself.  The face is the one the
    normal picks (:func:`_face_by_normal`), and the point goes straight along that
    face's axis onto it, so the face's two coordinates are the point's own (a box's
    normal lines are its axes).  Picking the face by the point's position instead, as
    the surface's nearest face, read a snapped 0 or 1 wherever the two disagreed."""
    inv = _inverse(surface.matrix)
    o = p @ inv[:3, :3].T + inv[:3, 3]
    missed = np.any(np.abs(o) > 1.0, axis=1)
    face = _face_by_normal(n_hat, o, frame)
    q = np.clip(o, -1.0, 1.0)
    rows = np.arange(len(o))
    q[rows, face // 2] = np.where(face % 2 == 0, 1.0, -1.0)
    return q, face, missed


def _inverse(matrix, tol: Tolerance = TOL):
    """The inverse of a surface's frame ``(4, 4)``; SingularTransformError for a frame with
    a zero axis (an object scaled to zero along one), which no point can be mapped into."""
    matrix = np.asarray(matrix, dtype=np.float64)
    linear = matrix[:3, :3]
    if not np.all(np.isfinite(matrix)) or \
            abs(np.linalg.det(linear)) <= tol.zero * np.prod(np.linalg.norm(linear, axis=0)):
        raise SingularTransformError("The intermediate surface's frame is flat or not finite (its object has "
                                     "zero scale on an axis, or the mesh has no extent along one): give it a "
                                     "non-zero scale on every axis, or pick another surface.")
    return np.linalg.inv(matrix)


def _intermediate(surface, p, centroid, tol):
    """The intermediate surface's own normal line through each point."""
    if surface.infinite:
        # A sphere at infinity: its normal lines all pass through the object, so the
        # direction from the centroid stands for them.
        d = p - centroid
        length = np.linalg.norm(d, axis=1, keepdims=True)
        missed = length[:, 0] <= tol.zero
        d = np.where(missed[:, None], [0.0, 1.0, 0.0], d / np.maximum(length, 1e-300))
        return d, _box_face(d), missed
    inv = _inverse(surface.matrix)
    o = p @ inv[:3, :3].T + inv[:3, 3]
    kind = surface.kind
    missed = np.zeros(len(o), dtype=bool)
    if kind == "SPHERE":
        r = np.linalg.norm(o, axis=1, keepdims=True)
        missed = r[:, 0] <= tol.zero
        q = np.where(missed[:, None], [0.0, 1.0, 0.0], o / np.maximum(r, 1e-300))
    elif kind == "CYLINDER":
        r = np.hypot(o[:, 0], o[:, 1])[:, None]
        missed = (r[:, 0] <= tol.zero) | (np.abs(o[:, 2]) > 1.0)
        # A point on the axis stays on it (0, 0, z): a pole, whose u corner_uvs takes
        # from its face, not a made-up direction.
        xy = np.where(r > tol.axis, o[:, :2] / np.maximum(r, 1e-300), [0.0, 0.0])
        q = np.column_stack([xy, np.clip(o[:, 2], -1.0, 1.0)])
    elif kind == "BOX":
        axis = np.argmax(np.abs(o), axis=1)
        q = np.clip(o, -1.0, 1.0)
        rows = np.arange(len(o))
        q[rows, axis] = np.where(o[rows, axis] >= 0, 1.0, -1.0)
        missed = np.any(np.abs(o) > 1.0, axis=1)
    else:  # PLANE
        q = np.column_stack([np.clip(o[:, 0], -1, 1), np.clip(o[:, 1], -1, 1), np.zeros(len(o))])
        missed = (np.abs(o[:, 0]) > 1) | (np.abs(o[:, 1]) > 1)
    return q, _box_face(q), missed


def _exit_point(kind, o, d, tol):
    """Where the line ``o + t d`` leaves the unit surface (largest t > 0), with fallbacks."""
    k = len(o)
    t = np.full(k, np.nan)
    if kind == "SPHERE":
        a = np.einsum("ij,ij->i", d, d)
        b = np.einsum("ij,ij->i", o, d)
        cc = np.einsum("ij,ij->i", o, o) - 1.0
        disc = b * b - a * cc
        ok = (a > tol.zero) & (disc >= 0)
        root = (-b + np.sqrt(np.where(ok, disc, 0.0))) / np.where(ok, a, 1.0)
        t = np.where(ok & (root > 0), root, np.nan)
    elif kind == "CYLINDER":
        a = d[:, 0] ** 2 + d[:, 1] ** 2
        b = o[:, 0] * d[:, 0] + o[:, 1] * d[:, 1]
        cc = o[:, 0] ** 2 + o[:, 1] ** 2 - 1.0
        disc = b * b - a * cc
        ok = (a > tol.zero) & (disc >= 0)
        root = (-b + np.sqrt(np.where(ok, disc, 0.0))) / np.where(ok, a, 1.0)
        t = np.where(ok & (root > 0), root, np.nan)
    elif kind == "BOX":
        with np.errstate(divide="ignore", invalid="ignore"):
            bound = np.where(d > 0, 1.0, -1.0)
            ts = np.where(np.abs(d) > tol.zero, (bound - o) / d, np.inf)
        root = ts.min(axis=1)
        t = np.where(np.isfinite(root) & (root > 0), root, np.nan)
    else:  # PLANE
        ok = np.abs(d[:, 2]) > tol.zero
        root = -o[:, 2] / np.where(ok, d[:, 2], 1.0)
        t = np.where(ok & (root > 0), root, np.nan)
    hit = np.isfinite(t)
    q = o + np.where(hit, t, 0.0)[:, None] * d
    missed = ~hit
    if kind == "CYLINDER":
        missed |= hit & (np.abs(q[:, 2]) > 1.0 + tol.clip)
    elif kind == "PLANE":
        missed |= hit & ((np.abs(q[:, 0]) > 1.0 + tol.clip) | (np.abs(q[:, 1]) > 1.0 + tol.clip))
    if missed.any():
        # Fallback for a miss: the nearest point of the surface to the line's origin.
        fallback, _, _ = _intermediate(Surface(kind, np.eye(4)), o[missed], np.zeros(3), tol)
        q[missed] = fallback
    if kind == "BOX":
        q = np.clip(q, -1.0, 1.0)
    return q, missed


def _face_by_normal(normals, q, matrix):
    """The box face (see :func:`s_map`) each point shows: by its surface normal in the
    frame of ``matrix``, on Cycles' rule for a Box projection without blending
    (:func:`cycles_box_face`), where there is a normal; by the point's own direction
    where there is none (a zero normal)."""
    n = normals @ np.asarray(matrix, dtype=np.float64)[:3, :3]  # normals go by the transpose
    has = np.einsum("ij,ij->i", n, n) > 0
    return np.where(has, cycles_box_face(n), _box_face(q))


def cycles_box_face(n):
    """0..5 (+x, -x, +y, -y, +z, -z) for directions ``n`` ``(k, 3)``, as Cycles'
    svm_node_tex_image_box picks a face at blend 0: the axis whose |component| is
    strictly the largest; on a tie, x ("no valid choice, fall back to one side").  The
    side is the component's sign (x: negative below 0; y and z: positive above 0)."""
    ax, ay, az = np.abs(n[:, 0]), np.abs(n[:, 1]), np.abs(n[:, 2])
    axis = np.where((ay > ax) & (ay > az), 1, np.where((az > ax) & (az > ay), 2, 0))
    comp = np.take_along_axis(n, axis[:, None], axis=1)[:, 0]
    negative = np.where(axis == 0, comp < 0, ~(comp > 0))
    return axis * 2 + negative.astype(np.int64)


def _box_face(q):
    """0..5 for the +x, -x, +y, -y, +z, -z face nearest each point's direction."""
    ax, ay, az = np.abs(q[:, 0]), np.abs(q[:, 1]), np.abs(q[:, 2])
    axis = np.where((ax >= ay) & (ax >= az), 0, np.where(ay >= az, 1, 2))
    negative = np.take_along_axis(q, axis[:, None], axis=1)[:, 0] < 0
    return axis * 2 + negative.astype(np.int64)


def corner_uvs(kind, q, face_axis, face_start, projection="EQUIRECTANGULAR",
               mercator_limit_deg=85.0, tol: Tolerance = TOL):
    """Per-corner UVs with seams and poles handled as Blender's own sphere projection does.

    Parameters
    ----------
    q : (c, 3) float64
        Each corner's point on the unit surface (from :func:`o_map`), face after face.
    face_axis : (c,) int64
    face_start : (f,) int64
        Index of each face's first corner (faces are contiguous runs of corners).

    Returns
    -------
    (c, 2) float64
        A face that straddles the u wrap gets continuous u (its low corners shifted by
        one), and a corner on the axis (a pole) takes the mean u of its face's other
        corners, so no face is smeared across the texture or pinched to a point
        (on the axis: within ``tol.axis`` of it; a cylinder's axis corner keeps its
        height as v).
    """
    uv = s_map(kind, q, face_axis, projection, mercator_limit_deg)
    if kind not in ("SPHERE", "CYLINDER") or len(q) == 0:
        return uv
    face_start = np.asarray(face_start, dtype=np.int64)
    sizes = np.diff(np.append(face_start, len(q)))
    corner_face = np.repeat(np.arange(len(face_start)), sizes)
    u, v = uv[:, 0], uv[:, 1]
    rxy = np.hypot(q[:, 0], q[:, 1])
    # q lies on a unit surface, so the tolerance is relative to 1 (or to |q|, for
    # the few fallbacks inside it).
    pole = rxy <= tol.axis * np.maximum(np.linalg.norm(q, axis=1), 1.0)
    if kind == "CYLINDER":
        # A tube's axis point keeps its height; only its angle is undefined.
        v = np.where(pole, (np.clip(q[:, 2], -1.0, 1.0) + 1.0) / 2.0, v)
    # Faces are runs of corners, so per-face extremes are reductions over those runs.
    lo = np.minimum.reduceat(np.where(pole, np.inf, u), face_start)
    hi = np.maximum.reduceat(np.where(pole, -np.inf, u), face_start)
    wraps = (hi - lo) > 0.5
    u = np.where(~pole & wraps[corner_face] & (u < 0.5), u + 1.0, u)
    if pole.any():
        total = np.add.reduceat(np.where(pole, 0.0, u), face_start)
        count = np.add.reduceat((~pole).astype(np.float64), face_start)
        mean = np.divide(total, count, out=np.zeros(len(face_start)), where=count > 0)
        u = np.where(pole, mean[corner_face], u)
    return np.column_stack([u, v])
