"""Clipping triangle meshes against half-spaces, with shared vertices along the cut."""
import numpy as np


def clip_triangles(vertices, faces, signed):
    """Keep the part of each triangle where a linear function is non-negative.

    Parameters
    ----------
    vertices : (n, 3) float64
    faces : (m, 3) int64
    signed : (n,) float64
        The function's value at each vertex (for example a height above a plane).
        Values of exactly zero count as inside.

    Returns
    -------
    vertices : (n + k, 3) float64
        The input vertices followed by one new vertex per cut edge.  A cut edge shared by
        two triangles gives one vertex, so the clipped mesh stays connected along the cut.
    faces : (m', 3) int64
        Triangles with the input's orientation.
    parent : (m',) int64
        Index of the input face each output triangle came from.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    signed = np.asarray(signed, dtype=np.float64)
    inside = signed >= 0
    if inside.all():
        return vertices, faces, np.arange(len(faces))
    count = inside[faces].sum(axis=1)
    whole = np.flatnonzero(count == 3)
    if len(whole) == len(faces):
        return vertices, faces, np.arange(len(faces))

    cut = np.flatnonzero((count == 1) | (count == 2))
    tri = faces[cut]
    # Rotate each cut triangle (keeping its orientation) so that the vertex alone on its
    # side comes first: inside for one-in triangles, outside for two-in triangles.
    alone = np.where(count[cut, None] == 1, inside[tri], ~inside[tri])
    shift = np.argmax(alone, axis=1)
    cols = (np.arange(3)[None, :] + shift[:, None]) % 3
    tri = np.take_along_axis(tri, cols, axis=1)
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]

    # One new vertex per undirected cut edge, computed from the edge's lower index so
    # that both triangles sharing the edge produce bit-identical points.
    edges = np.concatenate([np.stack([a, b], 1), np.stack([a, c], 1)])
    lo, hi = edges.min(axis=1), edges.max(axis=1)
    key = lo * len(vertices) + hi
    unique_key, inverse = np.unique(key, return_inverse=True)
    ulo, uhi = unique_key // len(vertices), unique_key % len(vertices)
    s_lo, s_hi = signed[ulo], signed[uhi]
    t = s_lo / (s_lo - s_hi)
    new_points = vertices[ulo] + t[:, None] * (vertices[uhi] - vertices[ulo])
    new_ids = len(vertices) + inverse
    p_ab, p_ac = new_ids[: len(cut)], new_ids[len(cut):]

    one_in = count[cut] == 1
    # One inside vertex: the triangle (a, p_ab, p_ac).
    tri_one = np.stack([a, p_ab, p_ac], axis=1)[one_in]
    # Two inside vertices: the quad (p_ab, b, c, p_ac) as two triangles.
    two = ~one_in
    quad_a = np.stack([p_ab, b, c], axis=1)[two]
    quad_b = np.stack([p_ab, c, p_ac], axis=1)[two]

    out_faces = np.concatenate([faces[whole], tri_one, quad_a, quad_b])
    parent = np.concatenate([whole, cut[one_in], cut[two], cut[two]])
    return np.concatenate([vertices, new_points]), out_faces, parent
