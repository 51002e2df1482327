"""Compiled passes of the shadow-volume build (addon.core.shadow_volume.shadow_volumes):
each replaces several numpy steps over every cap face or cap vertex (gathers, boolean
scatters, temporaries) with one loop and the same arithmetic."""
import math

import numpy as np

from .jit import kernel


@kernel
def gather_caps(faces, ids, which, turn):
    """``faces[which]`` and ``ids[which]`` ``(w, 3)``, rows where ``turn`` is set turned
    round: corners (2, 1, 0), and their edge ids (1, 0, 2) so that each still names the
    edge from its corner to the next."""
    w = len(which)
    caps = np.empty((w, 3), np.int64)
    cap_ids = np.empty((w, 3), np.int64)
    for r in range(w):
        f = which[r]
        if turn[r]:
            caps[r, 0], caps[r, 1], caps[r, 2] = faces[f, 2], faces[f, 1], faces[f, 0]
            cap_ids[r, 0], cap_ids[r, 1], cap_ids[r, 2] = ids[f, 1], ids[f, 0], ids[f, 2]
        else:
            caps[r, 0], caps[r, 1], caps[r, 2] = faces[f, 0], faces[f, 1], faces[f, 2]
            cap_ids[r, 0], cap_ids[r, 1], cap_ids[r, 2] = ids[f, 0], ids[f, 1], ids[f, 2]
    return caps, cap_ids


@kernel
def far_points(near, owner, has_plane, normals, offsets, reach, light_vector, sun, infinite):
    """The far point ``(k, 4)`` (homogeneous) of every near point ``(k, 3)``: moved away
    from the light onto its caster's far plane (``has_plane[owner]``, ``normals``,
    ``offsets``), else by the caster's ``reach``, else (``infinite``) to infinity."""
    k = len(near)
    out = np.empty((k, 4))
    lx, ly, lz = light_vector[0], light_vector[1], light_vector[2]
    for i in range(k):
        o = owner[i]
        x, y, z = near[i, 0], near[i, 1], near[i, 2]
        if sun:
            rx, ry, rz = -lx, -ly, -lz
        else:
            rx, ry, rz = x - lx, y - ly, z - lz
        if has_plane[o]:
            nx, ny, nz = normals[o, 0], normals[o, 1], normals[o, 2]
            height = x * nx + y * ny + z * nz - offsets[o]
            # far_plane keeps the light at a real angle to the plane: never ~0 here.
            t = max(height, 0.0) / max(-(rx * nx + ry * ny + rz * nz), 1e-300)
            out[i, 0], out[i, 1], out[i, 2], out[i, 3] = x + rx * t, y + ry * t, z + rz * t, 1.0
        elif infinite:
            out[i, 0], out[i, 1], out[i, 2], out[i, 3] = rx, ry, rz, 0.0
        elif sun:
            d = reach[o]
            out[i, 0], out[i, 1], out[i, 2], out[i, 3] = x + rx * d, y + ry * d, z + rz * d, 1.0
        else:
            dist = math.sqrt(rx * rx + ry * ry + rz * rz)
            # Every far point is ``reach`` from the light, or a little past its near point.
            scale = max(reach[o], dist * 1.01) / max(dist, 1e-300)
            out[i, 0], out[i, 1], out[i, 2], out[i, 3] = lx + rx * scale, ly + ry * scale, lz + rz * scale, 1.0
    return out


@kernel
def open_edge_counts(faces, ids, face_owner, n_casters):
    """How many edges of each caster ``(c,)`` are not met as often in one direction as in
    the other (borders, and edges of faces wound the wrong way): 0 for a closed caster.
    ``ids`` ``(m, 3)`` name each face side's edge (ids of different casters apart)."""
    n_ids = 0
    for f in range(len(ids)):
        for j in range(3):
            n_ids = max(n_ids, ids[f, j] + 1)
    net = np.zeros(n_ids, np.int64)
    owner = np.zeros(n_ids, np.int64)
    for f in range(len(faces)):
        for j in range(3):
            e = ids[f, j]
            net[e] += 1 if faces[f, j] < faces[f, (j + 1) % 3] else -1
            owner[e] = face_owner[f]
    out = np.zeros(n_casters, np.int64)
    for e in range(n_ids):
        if net[e] != 0:
            out[owner[e]] += 1
    return out


@kernel
def volume_edges(local, cap_ids, a, b, rim_ids, n):
    """The edges of one caster's volume as written to Blender, from what the build knows
    (no search): its near cap's edges are the caster's (``cap_ids``), the far cap's their
    copies, and each side adds an edge up from each rim vertex and one diagonal per rim
    edge.  ``local`` ``(m, 3)``: the near cap's faces; ``a``, ``b``, ``rim_ids`` ``(r,)``:
    the rim edges and their ids; ``n``: near vertices (vertex v's far copy is v + n).

    Returns ``(edge_verts (e, 2) int32, corner_edge (2m + 2r, 3) int32)`` for the faces in
    :func:`addon.core.shadow_volume.shadow_volumes`' order: near cap, far cap, then the
    sides (b, a, a + n) and (b, a + n, b + n)."""
    m, r = len(local), len(a)
    low, high = 0, -1
    if m:
        low, high = cap_ids[0, 0], cap_ids[0, 0]
        for f in range(m):
            for j in range(3):
                low, high = min(low, cap_ids[f, j]), max(high, cap_ids[f, j])
    span = high - low + 1
    rank = np.full(span, -1, np.int32)
    pairs = np.empty((3 * m, 2), np.int32)
    near_edge = np.empty((m, 3), np.int32)
    n_e = 0
    for f in range(m):
        for j in range(3):
            e = cap_ids[f, j] - low
            if rank[e] < 0:
                rank[e] = n_e
                pairs[n_e, 0], pairs[n_e, 1] = local[f, j], local[f, (j + 1) % 3]
                n_e += 1
            near_edge[f, j] = rank[e]
    up = np.full(n, -1, np.int32)
    rim_vertices = np.empty(2 * r, np.int32)
    n_v = 0
    for i in range(r):
        for v in (a[i], b[i]):
            if up[v] < 0:
                up[v] = n_v
                rim_vertices[n_v] = v
                n_v += 1
    # A rim edge met twice (an open caster's silhouette) is two sides with one diagonal.
    diagonal_of = np.full(span, -1, np.int32)
    diagonal = np.empty((r, 2), np.int32)
    n_d = 0
    for i in range(r):
        e = rim_ids[i] - low
        if diagonal_of[e] < 0:
            diagonal_of[e] = n_d
            diagonal[n_d, 0], diagonal[n_d, 1] = b[i], a[i] + n
            n_d += 1
    edge_verts = np.empty((2 * n_e + n_v + n_d, 2), np.int32)
    for e in range(n_e):
        edge_verts[e, 0], edge_verts[e, 1] = pairs[e, 0], pairs[e, 1]
        edge_verts[n_e + e, 0], edge_verts[n_e + e, 1] = pairs[e, 0] + n, pairs[e, 1] + n
    for k in range(n_v):
        edge_verts[2 * n_e + k, 0], edge_verts[2 * n_e + k, 1] = rim_vertices[k], rim_vertices[k] + n
    for k in range(n_d):
        edge_verts[2 * n_e + n_v + k, 0], edge_verts[2 * n_e + n_v + k, 1] = diagonal[k, 0], diagonal[k, 1]
    corner_edge = np.empty((2 * m + 2 * r, 3), np.int32)
    for f in range(m):
        corner_edge[f, 0], corner_edge[f, 1], corner_edge[f, 2] = near_edge[f, 0], near_edge[f, 1], near_edge[f, 2]
        # The far cap's faces are turned round: corners (2, 1, 0).
        g = m + f
        corner_edge[g, 0] = n_e + near_edge[f, 1]
        corner_edge[g, 1] = n_e + near_edge[f, 0]
        corner_edge[g, 2] = n_e + near_edge[f, 2]
    for i in range(r):
        e = rim_ids[i] - low
        d = 2 * n_e + n_v + diagonal_of[e]
        s = 2 * m + i
        corner_edge[s, 0], corner_edge[s, 1], corner_edge[s, 2] = rank[e], 2 * n_e + up[a[i]], d
        s = 2 * m + r + i
        corner_edge[s, 0], corner_edge[s, 1], corner_edge[s, 2] = d, n_e + rank[e], 2 * n_e + up[b[i]]
    return edge_verts, corner_edge


@kernel
def volume_edges_many(local, cap_ids, a, b, rim_ids, n, cap_bounds, rim_bounds):
    """:func:`volume_edges` of every caster in one call: caster ``k``'s caps are rows
    ``cap_bounds[k]:cap_bounds[k + 1]`` of ``local`` and ``cap_ids``, its rim edges rows
    ``rim_bounds[k]:rim_bounds[k + 1]`` of ``a``, ``b`` and ``rim_ids``, its near vertices
    ``n[k]``.  Returns ``(edge_verts (E, 2) int32, corner_edge (F, 3) int32, edge_bounds
    (c + 1,) int64)``: each caster's edges (rows ``edge_bounds[k]:edge_bounds[k + 1]``) and
    face edges (rows ``2 cap_bounds[k] + 2 rim_bounds[k]`` on), as its own call gives them."""
    c = len(n)
    most = 0
    for k in range(c):
        m, r = cap_bounds[k + 1] - cap_bounds[k], rim_bounds[k + 1] - rim_bounds[k]
        most += 6 * m + 3 * r
    edge_verts = np.empty((most, 2), np.int32)
    corner_edge = np.empty((2 * len(local) + 2 * len(a), 3), np.int32)
    edge_bounds = np.zeros(c + 1, np.int64)
    e0 = 0
    for k in range(c):
        c0, c1, r0, r1 = cap_bounds[k], cap_bounds[k + 1], rim_bounds[k], rim_bounds[k + 1]
        if c1 == c0:
            edge_bounds[k + 1] = e0
            continue
        ev, ce = volume_edges(local[c0:c1], cap_ids[c0:c1], a[r0:r1], b[r0:r1], rim_ids[r0:r1], n[k])
        edge_verts[e0:e0 + len(ev)] = ev
        f0 = 2 * c0 + 2 * r0
        corner_edge[f0:f0 + len(ce)] = ce
        e0 += len(ev)
        edge_bounds[k + 1] = e0
    return edge_verts[:e0], corner_edge, edge_bounds
