"""Which faces see the light, and the outline (silhouette and border) of those faces."""
import numpy as np

from .geometry import Light, face_normals
from .tolerance import TOL, Tolerance


def facing_sign(vertices, faces, light: Light, tol: Tolerance = TOL):
    """How each face turns to the light: +1 front, -1 back, 0 edge-on or zero-area.

    Parameters
    ----------
    vertices : (n, 3) float64
    faces : (m, 3) int64
    light : Light

    Returns
    -------
    (m,) int64
        +1 where the face's normal points towards the light by more than ``tol.facing``
        (cosine), -1 where it points away by as much, 0 otherwise: faces edge-on to the
        light project to no area, so leaving them out changes no shadow.
    """
    normals = face_normals(vertices, faces)
    length = np.linalg.norm(normals, axis=1)
    centroids = vertices[faces].mean(axis=1)
    to_light = light.directions_to_light(centroids)
    cos = np.einsum("ij,ij->i", normals, to_light)
    limit = tol.facing * np.maximum(length, tol.zero)
    return np.where(cos > limit, 1, np.where(cos < -limit, -1, 0)).astype(np.int64)


def boundary_edges(faces, n_vertices):
    """Directed boundary of the faces taken as a 2-chain.

    Each face contributes its three directed edges; an edge met once in each direction
    cancels.  What is left is the silhouette (edges between light-facing and other
    faces) together with the mesh's own borders, with each face's orientation, and with
    an edge repeated where more faces than two meet it (non-manifold edges).

    Parameters
    ----------
    faces : (m, 3) int64
    n_vertices : int

    Returns
    -------
    (e, 2) int64
        Directed edges ``(from, to)``.
    """
    half = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    lo, hi = half.min(axis=1), half.max(axis=1)
    sign = np.where(half[:, 0] < half[:, 1], 1, -1)
    key = lo * np.int64(n_vertices) + hi
    unique_key, inverse = np.unique(key, return_inverse=True)
    net = np.bincount(inverse, weights=sign, minlength=len(unique_key)).astype(np.int64)
    ulo, uhi = unique_key // n_vertices, unique_key % n_vertices
    forward = np.repeat(np.stack([ulo, uhi], axis=1), np.maximum(net, 0), axis=0)
    backward = np.repeat(np.stack([uhi, ulo], axis=1), np.maximum(-net, 0), axis=0)
    return np.concatenate([forward, backward])


def chain_loops(edges, n_vertices):
    """Chain directed edges ``(e, 2)`` into closed loops of vertex indices.

    Returns a list of ``(k,) int64`` arrays, or None when some vertex has other than
    one incoming and one outgoing edge (a pinch or an open chain), where loops are not
    well defined.
    """
    if len(edges) == 0:
        return []
    out_degree = np.bincount(edges[:, 0], minlength=n_vertices)
    in_degree = np.bincount(edges[:, 1], minlength=n_vertices)
    used = (out_degree > 0) | (in_degree > 0)
    if np.any(out_degree[used] != 1) or np.any(in_degree[used] != 1):
        return None
    successor = np.full(n_vertices, -1, dtype=np.int64)
    successor[edges[:, 0]] = edges[:, 1]
    seen = np.zeros(n_vertices, dtype=bool)
    loops = []
    for start in edges[:, 0]:
        if seen[start]:
            continue
        loop = []
        v = start
        while not seen[v]:
            seen[v] = True
            loop.append(v)
            v = successor[v]
        loops.append(np.array(loop, dtype=np.int64))
    return loops
