"""Cycles' shadow-terminator offset, so that Umbra's masks treat smooth-shaded surfaces
near their terminator as Cycles renders them.

A low-poly smooth surface is lit, by its interpolated normal, a little past the point
where its flat triangles turn away from the light; those triangles would shadow
themselves there.  Cycles moves the shadow ray's origin off the triangle onto a parabolic
approximation of the smooth surface (Hanika, "Hacking the shadow terminator", Ray
Tracing Gems II), blended in near grazing angles by the object's
``shadow_terminator_geometry_offset`` (0.1 by default).
"""
import numpy as np

from .tolerance import TOL, Tolerance


def terminator_offset(points, corners, corner_normals, to_light, cutoff=0.1):
    """The lifted shadow-ray origins Cycles uses, and how much each was lifted.

    Parameters
    ----------
    points : (k, 3) float64
        Shading points, world space.
    corners : (k, 3, 3) float64
        The vertices of each point's triangle.
    corner_normals : (k, 3, 3) float64
        Their unit normals.
    to_light : (k, 3) float64
        Unit directions from the points to the light.
    cutoff : float
        The object's shadow-terminator geometry offset; 0 turns the offset off.

    Returns
    -------
    lifted : (k, 3) float64
    amount : (k,) float64
        0 where Cycles leaves the point alone, up to 1.
    """
    a, b, c = corners[:, 0], corners[:, 1], corners[:, 2]
    ng = np.cross(b - a, c - a)
    area = np.einsum("ij,ij->i", ng, ng)
    safe = np.maximum(area, 1e-300)
    w1 = np.einsum("ij,ij->i", np.cross(points - a, c - a), ng) / safe
    w2 = np.einsum("ij,ij->i", np.cross(b - a, points - a), ng) / safe
    w = np.stack([1.0 - w1 - w2, w1, w2], axis=1)
    n = np.einsum("ki,kij->kj", w, corner_normals)
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    ng /= np.sqrt(safe)[:, None]
    # Face the geometric normal the way the shading normal faces.
    ng = np.where((np.einsum("ij,ij->i", ng, n) < 0)[:, None], -ng, ng)
    nl = np.einsum("ij,ij->i", n, to_light)
    ngl = np.einsum("ij,ij->i", ng, to_light)
    if cutoff <= 0:
        return points.copy(), np.zeros(len(points))
    amount = np.where(nl < cutoff, np.clip(2.0 - (ngl + nl) / cutoff, 0.0, 1.0),
                      np.clip(1.0 - ngl / cutoff, 0.0, 1.0))
    amount = np.where((nl > 0) & (area > 0), amount, 0.0)
    # Each corner's tangent plane pushes the point out (never in); the blend of the three
    # is a parabolic patch through the triangle's corners with the corners' normals.
    d = points[:, None, :] - corners
    push = np.minimum(np.einsum("kij,kij->ki", d, corner_normals), 0.0)
    offset = -np.einsum("ki,ki,kij->kj", w, push, corner_normals)
    return points + amount[:, None] * offset, amount


def _candidate_pairs(origins, to_light, light_distance, vertices, faces, cells=48):
    """``(point, face)`` index pairs ``(p,) int64`` each: a superset of the pairs whose
    ray can meet the face.  Rays and faces are seen along the rays: orthographically when
    they are parallel (a sun), from the light otherwise (its gnomonic view round the
    mean direction); a ray meets a face only if its point's image falls in the face's
    image box, so points and face boxes are binned in a grid of ``cells`` squared."""
    from .geometry import Plane
    d0 = to_light[0]
    parallel = np.allclose(to_light, d0, atol=1e-12)
    axis = d0 if parallel else -to_light.mean(axis=0)
    if np.linalg.norm(axis) <= 1e-12:
        return None
    _, u, v = Plane.from_point_normal(np.zeros(3), axis).basis()
    tri = vertices[faces]
    if parallel:
        pts = np.stack([origins @ u, origins @ v], axis=1)
        img = np.stack([tri @ u, tri @ v], axis=2)
        wild = np.zeros(len(faces), dtype=bool)
    else:
        # All rays end at the light: see everything from it, round the mean direction.
        if not np.all(np.isfinite(light_distance)):
            return None
        light = origins[0] + to_light[0] * light_distance[0]
        axis = axis / np.linalg.norm(axis)
        rel = origins - light
        depth = rel @ axis
        size = float(np.abs(rel).max()) + 1e-300
        if np.any(depth <= 1e-6 * size):
            return None  # points beside or behind the light: no one view holds them
        pts = np.stack([rel @ u, rel @ v], axis=1) / depth[:, None]
        trel = tri - light
        tdepth = trel @ axis
        wild = np.any(tdepth <= 1e-6 * size, axis=1)
        safe = np.where(wild[:, None], 1.0, tdepth)
        img = np.stack([trel @ u, trel @ v], axis=2) / safe[:, :, None]
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    span = np.maximum(hi - lo, 1e-300)
    box_lo, box_hi = img.min(axis=1), img.max(axis=1)
    keep = ~(np.any(box_hi < lo, axis=1) | np.any(box_lo > hi, axis=1)) & ~wild
    face_ids = np.flatnonzero(keep)
    c0 = np.clip(((box_lo[face_ids] - lo) / span * cells).astype(np.int64), 0, cells - 1)
    c1 = np.clip(((box_hi[face_ids] - lo) / span * cells).astype(np.int64), 0, cells - 1)
    nx, ny = c1[:, 0] - c0[:, 0] + 1, c1[:, 1] - c0[:, 1] + 1
    n = nx * ny
    f_rep = np.repeat(np.arange(len(face_ids)), n)
    k = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)
    cell = (c0[f_rep, 0] + k % nx[f_rep]) * cells + c0[f_rep, 1] + k // nx[f_rep]
    order = np.argsort(cell, kind="stable")
    cell, f_rep = cell[order], face_ids[f_rep[order]]
    pc = np.clip(((pts - lo) / span * cells).astype(np.int64), 0, cells - 1)
    p_cell = pc[:, 0] * cells + pc[:, 1]
    start = np.searchsorted(cell, p_cell, side="left")
    count = np.searchsorted(cell, p_cell, side="right") - start
    point = np.repeat(np.arange(len(origins)), count)
    pick = np.repeat(start - np.cumsum(count) + count, count) + np.arange(count.sum())
    point, face = point, f_rep[pick]
    # Faces that reach behind the light's view go with every point.
    odd = np.flatnonzero(wild)
    if len(odd):
        point = np.concatenate([point, np.repeat(np.arange(len(origins)), len(odd))])
        face = np.concatenate([face, np.tile(odd, len(origins))])
    return point, face


def occluded(origins, to_light, light_distance, vertices, faces, tol: Tolerance = TOL, chunk=1 << 21):
    """Whether the segments from ``origins`` ``(k, 3)`` towards the light (unit directions
    ``to_light`` ``(k, 3)``, lengths ``light_distance`` ``(k,)``, inf for a sun) cross any
    of ``faces`` ``(m, 3)``.  Moller-Trumbore, both sides, on the candidate pairs (see
    :func:`_candidate_pairs`) in chunks of ``chunk`` pairs."""
    hit = np.zeros(len(origins), dtype=bool)
    if len(origins) == 0 or len(faces) == 0:
        return hit
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    # About one point per cell: a finer grid than that costs more to fill than it saves.
    cells = int(np.clip(np.sqrt(len(origins)), 8, 48))
    pairs = _candidate_pairs(origins, to_light, light_distance, vertices, faces, cells) \
        if len(origins) * len(faces) > 4096 else None
    if pairs is None:
        point = np.repeat(np.arange(len(origins)), len(faces))
        face = np.tile(np.arange(len(faces)), len(origins))
    else:
        point, face = pairs
    scale = float(np.abs(vertices).max()) + 1.0
    for s in range(0, len(point), chunk):
        pi, fi = point[s:s + chunk], face[s:s + chunk]
        v0 = vertices[faces[fi, 0]]
        e1, e2 = vertices[faces[fi, 1]] - v0, vertices[faces[fi, 2]] - v0
        d, o = to_light[pi], origins[pi]
        p = np.cross(d, e2)
        det = np.einsum("ij,ij->i", p, e1)
        ok = np.abs(det) > 1e-14 * scale * scale
        inv = 1.0 / np.where(ok, det, 1.0)
        t_vec = o - v0
        u = np.einsum("ij,ij->i", t_vec, p) * inv
        q = np.cross(t_vec, e1)
        v = np.einsum("ij,ij->i", d, q) * inv
        t = np.einsum("ij,ij->i", q, e2) * inv
        inside = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > tol.clip * scale) & (t < light_distance[pi])
        hit[pi[inside]] = True
    return hit
