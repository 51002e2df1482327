"""The edges of a polygon mesh, from its corners, for writing it to Blender in bulk.

Blender derives a new mesh's edges itself (``Mesh.update(calc_edges=True)``), which on
the hundreds of thousands of faces of a shadow volume costs more than writing the rest
of the mesh.  The same edges come out of one pass over the corners here, and are written as the
``.edge_verts`` and ``.corner_edge`` attributes in one copy each.
"""
import numpy as np

from .jit import kernel


@kernel
def _chain_edges(corners, face_start, n_vertices):
    """Edge index (int32) of the edge from every corner to the next of its face (faces
    ``face_start[f]:face_start[f + 1]``), and the edges' vertex pairs (int32), lower
    vertex first, in order of first appearance.

    One pass over the corners: each vertex heads a chain of the edges whose lower vertex
    it is (a handful on any mesh), which is searched for the corner's edge before a new
    one is made.  The chains stay in the cache where a hash table's probes would not."""
    m = len(corners)
    head = np.full(n_vertices, -1, np.int64)
    # An edge's upper vertex and the next edge of its chain, side by side: one read a step.
    node = np.empty((m, 2), np.int64)
    pairs = np.empty((m, 2), np.int32)
    corner_edge = np.empty(m, np.int32)
    n_edges = 0
    for f in range(len(face_start) - 1):
        first, last = face_start[f], face_start[f + 1] - 1
        for i in range(first, last + 1):
            a = corners[i]
            b = corners[i + 1] if i < last else corners[first]
            if a == b:
                # A corner repeated in a row has no edge: leave it to Blender.
                return corner_edge[:0], pairs[:0]
            if a > b:
                a, b = b, a
            e = head[a]
            while e >= 0 and node[e, 0] != b:
                e = node[e, 1]
            if e < 0:
                e = n_edges
                pairs[e, 0] = a
                pairs[e, 1] = b
                node[e, 0] = b
                node[e, 1] = head[a]
                head[a] = e
                n_edges += 1
            corner_edge[i] = e
    return corner_edge, pairs[:n_edges].copy()


def corner_edges(corners, sizes, n_vertices):
    """Blender's edges of a polygon mesh: each corner's edge runs to the next corner of
    its face, and every vertex pair is one edge however many faces share it.

    Parameters
    ----------
    corners : (c,) int64
        Every face's vertex indices, face after face.
    sizes : (m,) int64
        Corners per face (each at least 3), summing to ``c``.
    n_vertices : int

    Returns
    -------
    edge_verts : (e, 2) int32
        The edges' two vertices, the lower index first.
    corner_edge : (c,) int32
        The edge from each corner to the next one of its face.

    Both are empty (while ``corners`` is not) when a face meets one vertex twice in a
    row: such a face has a corner without an edge, which only Blender's own edge
    calculation and validation deal with.
    """
    corners = np.ascontiguousarray(corners).reshape(-1)
    sizes = np.asarray(sizes, dtype=np.int64).reshape(-1)
    if len(corners) == 0:
        return np.zeros((0, 2), np.int32), np.zeros(0, np.int32)
    face_start = np.zeros(len(sizes) + 1, np.int64)
    np.cumsum(sizes, out=face_start[1:])
    corner_edge, pairs = _chain_edges(corners, face_start, np.int64(max(int(n_vertices), 1)))
    return pairs, corner_edge
