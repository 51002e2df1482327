"""The polygon database's shadows on its receivers' planes, in each receiver's 2-D frame,
for every candidate pair in one compiled pass (issue 14).

The steps and expressions are those of :func:`addon.core.scanline.shadows_on_receiver_planes`
(the part of each shadower between the receiver's plane and the light, by
:func:`addon.core.clip.clip_triangles`' rule, projected from the light onto the plane)
followed by :func:`addon.core.shadow_units.in_frames`, so the triangles are the same bit
for bit and in the same order (the tests compare the two): the whole-array version wrote
each pair's corners out four times over (4 M corners on the bunny, 3 s); here each pair's
work stays in registers and only its 2-D triangles are written.
"""
import numpy as np

from . import jit
from .geometry import Light
from .tolerance import TOL, Tolerance


def shadows_in_frames(vertices, faces, shadower, receiver, toward, light: Light, frames, frame_of,
                      tol: Tolerance = TOL):
    """The shadow of face ``shadower[p]`` on the plane of face ``receiver[p]``, in the 2-D
    frame ``frame_of[p]`` of ``frames`` (``(origin, u, v)``, each ``(r, 3)``,
    :func:`addon.core.shadow_units.plane_frames`), for every pair.

    Returns ``(flat (t, 3, 2) float64, pair (t,) int64)``: each pair's triangles between
    the plane and the light (none, one or two), clipped and ordered as
    ``scanline.shadows_on_receiver_planes`` orders them.
    """
    shadower = np.asarray(shadower, dtype=np.int64)
    if len(shadower) == 0:
        return np.zeros((0, 3, 2)), np.zeros(0, dtype=np.int64)
    receiver = np.asarray(receiver, dtype=np.int64)
    # The planes as the numpy version writes them (norm, dot and matrix product alike).
    rv = vertices[faces[receiver, 0]]
    normal = toward[receiver] / np.maximum(np.linalg.norm(toward[receiver], axis=1, keepdims=True), 1e-300)
    offset = np.einsum("ij,ij->i", normal, rv)
    scale = max(float(np.ptp(vertices, axis=0).max()), 1e-12)
    eps = tol.clip * scale
    point = light.kind == "POINT"
    light_height = (light.vector @ normal.T - offset) if point else np.zeros(len(shadower))
    origin, u, v = (np.ascontiguousarray(f, dtype=np.float64) for f in frames)
    flat, pair = _shadows(np.ascontiguousarray(vertices, dtype=np.float64), np.ascontiguousarray(faces, dtype=np.int64),
                          shadower, np.ascontiguousarray(normal), offset, light_height, eps,
                          np.ascontiguousarray(light.vector, dtype=np.float64), point, origin, u, v,
                          np.asarray(frame_of, dtype=np.int64))
    return flat, pair


@jit.kernel
def _dot(a0, a1, a2, b0, b1, b2):
    """A 3-vector dot product summed as numpy's einsum sums three terms (its two-lane
    loop: the first and third, then the second), so the results are its bit for bit."""
    return (a0 * b0 + a2 * b2) + a1 * b1


@jit.kernel
def _clip(tri, owner, normal, offset, light_height, eps, below_light):
    """``clip.clip_triangles`` on a soup of triangles ``(t, 3, 3)`` (no corner shared):
    the part above each owner's plane by ``eps`` (or, ``below_light``, below the light by
    it), as whole triangles first, then one-inside triangles, then the two halves of the
    two-inside quads, each group in input order.  Returns ``(tri', owner')``."""
    t = tri.shape[0]
    s = np.empty((t, 3))
    cnt = np.empty(t, dtype=np.int64)
    n_whole, n_one, n_two = 0, 0, 0
    for i in range(t):
        o = owner[i]
        c = 0
        for k in range(3):
            h = _dot(tri[i, k, 0], tri[i, k, 1], tri[i, k, 2], normal[o, 0], normal[o, 1], normal[o, 2])
            value = (light_height[o] - (h - offset[o]) - eps) if below_light else (h - offset[o] - eps)
            s[i, k] = value
            if value >= 0:
                c += 1
        cnt[i] = c
        if c == 3:
            n_whole += 1
        elif c == 1:
            n_one += 1
        elif c == 2:
            n_two += 1
    out = np.empty((n_whole + n_one + 2 * n_two, 3, 3))
    out_owner = np.empty(n_whole + n_one + 2 * n_two, dtype=np.int64)
    w, one, qa, qb = 0, n_whole, n_whole + n_one, n_whole + n_one + n_two
    p_ab = np.empty(3)
    p_ac = np.empty(3)
    for i in range(t):
        c = cnt[i]
        if c == 0:
            continue
        if c == 3:
            out[w] = tri[i]
            out_owner[w] = owner[i]
            w += 1
            continue
        # The corner alone on its side first (inside for one in, outside for two in).
        a = 0
        for k in range(3):
            if (s[i, k] >= 0) == (c == 1):
                a = k
                break
        b, cc = (a + 1) % 3, (a + 2) % 3
        for (x, y, p) in ((a, b, p_ab), (a, cc, p_ac)):
            lo, hi = min(x, y), max(x, y)
            f = s[i, lo] / (s[i, lo] - s[i, hi])
            for d in range(3):
                p[d] = tri[i, lo, d] + f * (tri[i, hi, d] - tri[i, lo, d])
        if c == 1:
            out[one, 0], out[one, 1], out[one, 2] = tri[i, a], p_ab, p_ac
            out_owner[one] = owner[i]
            one += 1
        else:
            out[qa, 0], out[qa, 1], out[qa, 2] = p_ab, tri[i, b], tri[i, cc]
            out[qb, 0], out[qb, 1], out[qb, 2] = p_ab, tri[i, cc], p_ac
            out_owner[qa] = owner[i]
            out_owner[qb] = owner[i]
            qa += 1
            qb += 1
    return out, out_owner


@jit.kernel
def _shadows(vertices, faces, shadower, normal, offset, light_height, eps, light, point, origin, u, v, frame_of):
    p = len(shadower)
    tri = np.empty((p, 3, 3))
    for i in range(p):
        for k in range(3):
            for d in range(3):
                tri[i, k, d] = vertices[faces[shadower[i], k], d]
    tri, pair = _clip(tri, np.arange(p), normal, offset, light_height, eps, False)
    if point:
        tri, pair = _clip(tri, pair, normal, offset, light_height, eps, True)
    t = tri.shape[0]
    flat = np.empty((t, 3, 2))
    for i in range(t):
        o = pair[i]
        n0, n1, n2 = normal[o, 0], normal[o, 1], normal[o, 2]
        g = frame_of[o]
        for k in range(3):
            x, y, z = tri[i, k, 0], tri[i, k, 1], tri[i, k, 2]
            h = _dot(x, y, z, n0, n1, n2) - offset[o]
            if point:
                hl = light_height[o]
                f = hl / max(hl - h, 1e-300)
                x, y, z = light[0] + (x - light[0]) * f, light[1] + (y - light[1]) * f, light[2] + (z - light[2]) * f
            else:
                along = h / max(_dot(n0, n1, n2, light[0], light[1], light[2]), 1e-12)
                x, y, z = x - along * light[0], y - along * light[1], z - along * light[2]
            dx, dy, dz = x - origin[g, 0], y - origin[g, 1], z - origin[g, 2]
            flat[i, k, 0] = _dot(dx, dy, dz, u[g, 0], u[g, 1], u[g, 2])
            flat[i, k, 1] = _dot(dx, dy, dz, v[g, 0], v[g, 1], v[g, 2])
    return flat, pair
