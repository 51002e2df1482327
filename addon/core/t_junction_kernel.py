"""The T-junction search of :mod:`addon.core.fragment_mesh`, compiled (issues 14, 17).

Each fragment edge is tested against the candidate vertices its source triangle lists
within the edge's range along the triangle's longest axis.  On a ground cut into tens of
thousands of fragments that range holds a strip of the ground's vertices for every
edge: the whole-array version expanded every (edge, candidate) pair into arrays of
points (tens of millions on 2,000 objects, 80 % of the fragment meshes' time); here the
pairs are visited in place, with the same expressions, and only the hits are written.
"""
import numpy as np

from . import jit


def vertices_on_edges(points, u, v, reach, lo, count, cand_vert):
    """The candidate vertices inside each edge.

    Parameters
    ----------
    points : (n, 3) float64
        The fragment mesh's vertices.
    u, v : (e,) int64
        Each edge's start and end vertex.
    reach : (e,) float64
        How far from the edge (and from its ends) a vertex counts as on it.
    lo, count : (e,) int64
        The run ``cand_vert[lo:lo + count]`` of each edge's candidates.
    cand_vert : (k,) int64
        Candidate vertices, each edge's run together.

    Returns
    -------
    (edge (h,) int64, t (h,) float64, vertex (h,) int64)
        Each vertex inside an edge, ``t`` of the way along it, in edge order.
    """
    args = (np.ascontiguousarray(points, dtype=np.float64), np.ascontiguousarray(u, dtype=np.int64),
            np.ascontiguousarray(v, dtype=np.int64), np.ascontiguousarray(reach, dtype=np.float64),
            np.ascontiguousarray(lo, dtype=np.int64), np.ascontiguousarray(count, dtype=np.int64),
            np.ascontiguousarray(cand_vert, dtype=np.int64))
    hits = _scan(*args, np.zeros(0, np.int64), np.zeros(0), np.zeros(0, np.int64), False)
    edge, t, vertex = np.empty(hits, np.int64), np.empty(hits), np.empty(hits, np.int64)
    _scan(*args, edge, t, vertex, True)
    return edge, t, vertex


@jit.kernel
def _scan(points, u, v, reach, lo, count, cand_vert, out_edge, out_t, out_vertex, write):
    found = 0
    for e in range(len(u)):
        a, b = u[e], v[e]
        ux, uy, uz = points[a, 0], points[a, 1], points[a, 2]
        dx, dy, dz = points[b, 0] - ux, points[b, 1] - uy, points[b, 2] - uz
        length2 = max(dx * dx + dy * dy + dz * dz, 1e-300)
        length = np.sqrt(length2)
        near = reach[e]
        for k in range(lo[e], lo[e] + count[e]):
            w = cand_vert[k]
            if w == a or w == b:
                continue
            px, py, pz = points[w, 0] - ux, points[w, 1] - uy, points[w, 2] - uz
            t = (px * dx + py * dy + pz * dz) / length2
            ox, oy, oz = px - t * dx, py - t * dy, pz - t * dz
            if t * length > near and (1.0 - t) * length > near and ox * ox + oy * oy + oz * oz <= near * near:
                if write:
                    out_edge[found] = e
                    out_t[found] = t
                    out_vertex[found] = w
                found += 1
    return found
