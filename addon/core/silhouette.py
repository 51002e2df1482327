"""Which faces see the light, and the outline (silhouette and border) of those faces."""
import numpy as np

from . import jit
from .geometry import Light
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
    (m,) int8
        +1 where the face's normal points towards the light by more than ``tol.facing``
        (cosine), -1 where it points away by as much, 0 otherwise: faces edge-on to the
        light project to no area, so leaving them out changes no shadow.
    """
    vertices = np.ascontiguousarray(vertices, dtype=np.float64)
    faces = np.ascontiguousarray(faces, dtype=np.int64)
    out = np.empty(len(faces), dtype=np.int8)
    jit.set_threads()
    _facing(vertices, faces, light.kind == "SUN", np.asarray(light.vector, dtype=np.float64),
            tol.facing * tol.facing, tol.zero, out)
    return out


@jit.parallel_kernel
def _facing(vertices, faces, sun, light, facing2, zero, out):
    """facing_sign's loop: one face at a time, with numpy's arithmetic written out (the
    cross product as np.cross forms it), so no (m, 3) temporaries are made."""
    for i in jit.prange(len(faces)):
        i0, i1, i2 = faces[i, 0], faces[i, 1], faces[i, 2]
        ax, ay, az = vertices[i0, 0], vertices[i0, 1], vertices[i0, 2]
        ux, uy, uz = vertices[i1, 0] - ax, vertices[i1, 1] - ay, vertices[i1, 2] - az
        wx, wy, wz = vertices[i2, 0] - ax, vertices[i2, 1] - ay, vertices[i2, 2] - az
        nx, ny, nz = uy * wz - uz * wy, uz * wx - ux * wz, ux * wy - uy * wx
        if sun:
            cos = nx * light[0] + ny * light[1] + nz * light[2]
            scale = nx * nx + ny * ny + nz * nz
        else:
            lx = light[0] - (ax + vertices[i1, 0] + vertices[i2, 0]) / 3.0
            ly = light[1] - (ay + vertices[i1, 1] + vertices[i2, 1]) / 3.0
            lz = light[2] - (az + vertices[i1, 2] + vertices[i2, 2]) / 3.0
            cos = nx * lx + ny * ly + nz * lz
            scale = (nx * nx + ny * ny + nz * nz) * (lx * lx + ly * ly + lz * lz)
        # Compare squares, cos^2 > facing^2 |n|^2 |l|^2, to avoid square roots over every face.
        if cos * cos > facing2 * max(scale, zero):
            out[i] = 1 if cos > 0 else (-1 if cos < 0 else 0)
        else:
            out[i] = 0


def boundary_edges(faces, n_vertices, face_edges=None, return_ids=False):
    """Directed boundary of the faces taken as a 2-chain.

    Each face contributes its three directed edges; an edge met once in each direction
    cancels.  What is left is the silhouette (edges between light-facing and other
    faces) together with the mesh's own borders, with each face's orientation, and with
    an edge repeated where more faces than two meet it (non-manifold edges).

    Parameters
    ----------
    faces : (m, 3) int64
    n_vertices : int
    face_edges : (m, 3) int64, optional
        An id of the undirected edge from corner i to corner i + 1 of each face, when
        the caller knows the mesh's edges (Blender does).  Saves a sort: O(m) instead
        of O(m log m).

    return_ids : bool
        With ``face_edges``: also give each boundary edge's id.

    Returns
    -------
    (e, 2) int64
        Directed edges ``(from, to)``; with ``return_ids``, and their ids ``(e,) int64``.
    """
    if face_edges is not None:
        ids = np.ascontiguousarray(face_edges, dtype=np.int64).reshape(-1, 3)
        edges, edge_ids = _boundary_by_ids(np.ascontiguousarray(faces, dtype=np.int64), ids,
                                           int(ids.max()) + 1 if len(ids) else 0)
        return (edges, edge_ids) if return_ids else edges
    start = faces.reshape(-1)
    end = np.column_stack([faces[:, 1], faces[:, 2], faces[:, 0]]).reshape(-1)
    forward_sign = start < end
    lo = np.where(forward_sign, start, end)
    hi = np.where(forward_sign, end, start)
    if face_edges is None:
        _, inverse = np.unique(lo * np.int64(n_vertices) + hi, return_inverse=True)
    else:
        inverse = np.asarray(face_edges, dtype=np.int64).reshape(-1)
    n_ids = int(inverse.max()) + 1 if len(inverse) else 0
    net = np.bincount(inverse, weights=np.where(forward_sign, 1.0, -1.0), minlength=n_ids)
    net = np.rint(net).astype(np.int64)
    open_ids = np.flatnonzero(net)
    if len(open_ids) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    # Any half-edge of an id gives its two vertices; the last one written will do.
    representative = np.empty(n_ids, dtype=np.int64)
    representative[inverse] = np.arange(len(inverse))
    rep = representative[open_ids]
    ulo, uhi, mult = lo[rep], hi[rep], net[open_ids]
    forward = np.repeat(np.stack([ulo, uhi], axis=1), np.maximum(mult, 0), axis=0)
    backward = np.repeat(np.stack([uhi, ulo], axis=1), np.maximum(-mult, 0), axis=0)
    return np.concatenate([forward, backward])


@jit.kernel
def _boundary_by_ids(faces, ids, n_ids):
    """:func:`boundary_edges` given edge ids, in one pass and in the same order: the
    edges left forward (lower vertex first) by ascending id, each as often as it is
    left over, then those left backward."""
    net = np.zeros(n_ids, np.int64)
    lo = np.empty(n_ids, np.int64)
    hi = np.empty(n_ids, np.int64)
    for f in range(len(faces)):
        for j in range(3):
            a, b = faces[f, j], faces[f, (j + 1) % 3]
            e = ids[f, j]
            if a < b:
                net[e] += 1
                lo[e], hi[e] = a, b
            else:
                net[e] -= 1
                lo[e], hi[e] = b, a
    n_forward, n_backward = 0, 0
    for e in range(n_ids):
        if net[e] > 0:
            n_forward += net[e]
        elif net[e] < 0:
            n_backward -= net[e]
    out = np.empty((n_forward + n_backward, 2), np.int64)
    out_ids = np.empty(n_forward + n_backward, np.int64)
    k, q = 0, n_forward
    for e in range(n_ids):
        for _ in range(net[e]):
            out[k, 0], out[k, 1] = lo[e], hi[e]
            out_ids[k] = e
            k += 1
        for _ in range(-net[e]):
            out[q, 0], out[q, 1] = hi[e], lo[e]
            out_ids[q] = e
            q += 1
    return out, out_ids


def is_closed(faces, n_vertices, face_edges=None):
    """True when the faces ``(m, 3)`` form a 2-cycle: every edge is met as often in one
    direction as in the other (a closed, consistently oriented surface)."""
    if face_edges is None:
        return len(boundary_edges(faces, n_vertices)) == 0
    f0, f1, f2 = faces[:, 0], faces[:, 1], faces[:, 2]
    forward = np.column_stack([f0 < f1, f1 < f2, f2 < f0]).reshape(-1)
    weights = forward.astype(np.float64) * 2.0 - 1.0
    net = np.bincount(np.asarray(face_edges).reshape(-1), weights=weights)
    return not np.any(np.abs(net) > 0.5)


def chain_loops(edges, n_vertices, coords=None):
    """Chain directed edges ``(e, 2)`` into closed loops of vertex indices.

    Returns a list of ``(k,) int64`` arrays, or None when some vertex has other than
    one incoming and one outgoing edge (a pinch or an open chain), where loops are not
    well defined.  Given ``coords`` ``(n, 2)``, the edges' vertices in a plane where the
    edges' region lies on their left (a counter-clockwise outline), a pinch (a vertex
    with as many edges in as out, more than one of each: two parts of the region that
    touch at a corner) is resolved instead: each edge in goes on along the edge out
    that bounds the same corner of the region, the first one clockwise from it, so
    that each loop goes round one part and none crosses itself there.  None still
    where that is not well defined (an open chain, edges of no length in the plane).
    """
    if len(edges) == 0:
        return []
    out_degree = np.bincount(edges[:, 0], minlength=n_vertices)
    in_degree = np.bincount(edges[:, 1], minlength=n_vertices)
    used = (out_degree > 0) | (in_degree > 0)
    if np.any(out_degree[used] != 1) or np.any(in_degree[used] != 1):
        if coords is None or np.any(out_degree != in_degree):
            return None
        following = _pinch_successors(edges, out_degree, coords)
        return None if following is None else _edge_loops(edges, following)
    # One edge leaves each vertex: each edge goes on along the one leaving its end.
    leaving = np.empty(n_vertices, dtype=np.int64)
    leaving[edges[:, 0]] = np.arange(len(edges))
    return _edge_loops(edges, leaving[edges[:, 1]])


def _pinch_successors(edges, out_degree, coords):
    """``(e,) int64``: the edge that follows each edge (see :func:`chain_loops`), or None."""
    order = np.argsort(edges[:, 0], kind="stable")
    first = np.concatenate([[0], np.cumsum(out_degree)])
    following = order[first[edges[:, 1]]]  # the one edge out, where there is one
    pinch = np.flatnonzero(out_degree[edges[:, 1]] > 1)
    coords = np.asarray(coords, dtype=np.float64)
    two_pi = 2.0 * np.pi
    for v in np.unique(edges[pinch, 1]):
        ins = pinch[edges[pinch, 1] == v]
        outs = order[first[v]:first[v + 1]]
        d_in, d_out = coords[edges[ins, 0]] - coords[v], coords[edges[outs, 1]] - coords[v]
        if not (np.all(np.any(d_in != 0, axis=1)) and np.all(np.any(d_out != 0, axis=1))):
            return None
        a_in, a_out = np.arctan2(d_in[:, 1], d_in[:, 0]), np.arctan2(d_out[:, 1], d_out[:, 0])
        turn = np.mod(a_in[:, None] - a_out[None, :], two_pi)
        if np.any(turn == 0.0):
            return None  # an edge in along an edge out: which corner is which is not defined
        pick = np.argmin(turn, axis=1)
        if len(np.unique(pick)) != len(pick):
            return None
        following[ins] = outs[pick]
    return following


def _edge_loops(edges, following):
    """Loops of vertex indices from each edge's successor ``following`` ``(e,)``."""
    seen = np.zeros(len(edges), dtype=bool)
    loops = []
    for start in range(len(edges)):
        if seen[start]:
            continue
        loop = []
        e = start
        while not seen[e]:
            seen[e] = True
            loop.append(edges[e, 0])
            e = following[e]
        if e != start:
            return None
        loops.append(np.array(loop, dtype=np.int64))
    return loops
