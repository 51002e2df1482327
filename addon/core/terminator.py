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
    return points + amount[:, None] * smooth_surface_offset(points, corners, corner_normals, w, ng), amount


def smooth_surface_offset(points, corners, corner_normals, weights, ng):
    """The lift Cycles gives a shadow ray's origin at full amount (``kernel/light/sample.h``,
    ``shadow_ray_smooth_surface_offset``): the interpolated normal times a height, the
    parabolic estimate through the corners' normals, bounded by the corners' tangent
    planes (its local linear envelope).

    ``points`` ``(k, 3)`` on triangles ``corners`` ``(k, 3, 3)`` with unit corner normals
    ``(k, 3, 3)``, barycentric ``weights`` ``(k, 3)`` and the unit geometric normal ``ng``
    ``(k, 3)``.
    Returns ``(k, 3)``.
    """
    V, N = corners, corner_normals
    u, v = weights[:, 0], weights[:, 1]

    def dot(x, y):
        return np.einsum("ij,ij->i", x, y)
    a = dot(N[:, 2] - N[:, 0], V[:, 0] - V[:, 2])
    b = dot(N[:, 2] - N[:, 1], V[:, 1] - V[:, 2])
    c = dot(N[:, 1] - N[:, 0], V[:, 1] - V[:, 0])
    h = a * u * (u - 1) + (a + b + c) * u * v + b * v * (v - 1)
    # Cycles leaves the interpolated normal unnormalized: its length scales the lift.
    n = np.einsum("ki,kij->kj", weights, N)
    outward = dot(n, ng) > 0
    s = np.where(outward, 1.0, -1.0)
    heights = []
    for i in range(3):
        j, k = (i + 1) % 3, (i + 2) % 3
        # Outward: how far the other corners rise along this corner's normal; inward, how
        # far they fall.
        reach = np.maximum(np.maximum(s * dot(V[:, j] - V[:, i], N[:, i]), s * dot(V[:, k] - V[:, i], N[:, i])), 0)
        heights.append(np.maximum(s * dot(V[:, i] - points, N[:, i]) + reach, 0.0))
    envelope = np.minimum(np.minimum(heights[0], heights[1]), heights[2])
    h = np.where(outward, np.maximum(envelope, h * 0.5), np.minimum(-envelope, h * 0.5))
    return n * h[:, None]


def occluded(origins, to_light, light_distance, vertices, faces, tol: Tolerance = TOL, scale=None,
             ray_owner=None, face_owner=None):
    """Whether the segments from ``origins`` ``(k, 3)`` towards the light (unit directions
    ``to_light`` ``(k, 3)``, lengths ``light_distance`` ``(k,)``, inf for a sun) cross any
    of ``faces`` ``(m, 3)``, both sides: :func:`addon.core.ray_query.occluded`, whose cost
    grows with the rays plus the triangles, with no cap.  ``scale``: the geometry's size
    for the tolerances (default ``max |vertices| + 1``); ``ray_owner``/``face_owner``: test
    each ray against its own owner's faces only (every object's self-shadows in one call)."""
    from .ray_query import occluded as query
    return query(origins, to_light, light_distance, vertices, faces, tol, scale, ray_owner, face_owner)
