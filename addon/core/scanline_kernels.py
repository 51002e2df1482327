"""The compiled loops of the scan-line renderer's first pass (:mod:`addon.core.scanline`):
the receivers' planes, the edge table and the row-by-row walk of the active edge list
(the shadows' scan conversion is in :mod:`addon.core.scanline_shadows`).

The walk splits into bands of rows, each pixel written by one band only, so the output
is the same for any number of threads.
"""
import numpy as np

from . import jit


@jit.parallel_kernel
def face_planes(vertices, faces, light, point):
    """Each face's plane with its unit normal turned to the light (the side of the
    light seen from its centre; a sun's ``light`` is the direction to it): ``(normal
    (m, 3), offset (m,))`` with ``normal . x = offset`` on the plane."""
    m = len(faces)
    normal = np.empty((m, 3))
    offset = np.empty(m)
    for f in jit.prange(m):
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        u0, u1, u2 = vertices[b, 0] - vertices[a, 0], vertices[b, 1] - vertices[a, 1], vertices[b, 2] - vertices[a, 2]
        w0, w1, w2 = vertices[c, 0] - vertices[a, 0], vertices[c, 1] - vertices[a, 1], vertices[c, 2] - vertices[a, 2]
        n0 = u1 * w2 - u2 * w1
        n1 = u2 * w0 - u0 * w2
        n2 = u0 * w1 - u1 * w0
        d0, d1, d2 = light[0], light[1], light[2]
        if point:
            d0 = light[0] - (vertices[a, 0] + vertices[b, 0] + vertices[c, 0]) / 3.0
            d1 = light[1] - (vertices[a, 1] + vertices[b, 1] + vertices[c, 1]) / 3.0
            d2 = light[2] - (vertices[a, 2] + vertices[b, 2] + vertices[c, 2]) / 3.0
        length = np.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
        s = (1.0 if n0 * d0 + n1 * d1 + n2 * d2 >= 0 else -1.0) / max(length, 1e-300)
        normal[f, 0], normal[f, 1], normal[f, 2] = n0 * s, n1 * s, n2 * s
        offset[f] = normal[f, 0] * vertices[a, 0] + normal[f, 1] * vertices[a, 1] + normal[f, 2] * vertices[a, 2]
    return normal, offset


@jit.kernel
def edge_table(sx, sy, live, height):
    """Every edge of the triangles ``live`` (screen corners ``sx``, ``sy`` ``(3, t)``),
    walked from its upper end and half-open in y (rows ``ya <= y < yb``), bucketed by
    the first image row it crosses (rows above the image count as row 0); edges that
    cross no row of the image are left out.

    Returns ``(row_start (height + 1,), tri, ya, xa, slope, last)``: the edges of bucket
    ``y`` are ``row_start[y]:row_start[y + 1]``.
    """
    n = len(live)
    e_tri = np.empty(3 * n, dtype=np.int64)
    e_ya = np.empty(3 * n)
    e_xa = np.empty(3 * n)
    e_slope = np.empty(3 * n)
    e_first = np.empty(3 * n, dtype=np.int64)
    e_last = np.empty(3 * n, dtype=np.int64)
    count = np.zeros(height + 1, dtype=np.int64)
    k = 0
    for q in range(n):
        t = live[q]
        for i in range(3):
            j = (i + 1) % 3
            y0, y1, x0, x1 = sy[i, t], sy[j, t], sx[i, t], sx[j, t]
            if y0 <= y1:
                ya, yb, xa, xb = y0, y1, x0, x1
            else:
                ya, yb, xa, xb = y1, y0, x1, x0
            first = np.ceil(ya)
            last = np.ceil(yb) - 1
            if last < first or last < 0 or first >= height:
                continue
            e_tri[k] = t
            e_ya[k] = ya
            e_xa[k] = xa
            e_slope[k] = (xb - xa) / (yb - ya) if yb > ya else 0.0
            e_first[k] = max(int(first), 0)
            e_last[k] = int(last)
            count[e_first[k] + 1] += 1
            k += 1
    row_start = np.cumsum(count)
    at = row_start.copy()
    order = np.empty(k, dtype=np.int64)
    for e in range(k):
        order[at[e_first[e]]] = e
        at[e_first[e]] += 1
    return row_start, e_tri[order], e_ya[order], e_xa[order], e_slope[order], e_last[order]


@jit.parallel_kernel
def visibility(row_start, e_tri, e_ya, e_xa, e_slope, e_last, sx0, sy0, sz0, gx, gy, face_id, width, height,
               n_bands, face_map):
    """Pass 1: the active edge list walks down the rows; each active triangle's two
    crossings give its span, z-tested at the pixel centres it covers.  The nearest wins;
    at the very same depth the later triangle does (as in the z-buffer).  Writes
    ``face_map`` ``(height, width)`` (``face_id`` of the winner)."""
    n_tri = len(sx0)
    rows = (height + n_bands - 1) // n_bands
    for band in jit.prange(n_bands):
        r0 = band * rows
        r1 = min(height, r0 + rows)
        if r0 >= r1:
            continue
        # Room for every edge that can be active in the band.
        room = 0
        for e in range(row_start[r1]):
            if e_last[e] >= r0:
                room += 1
        active = np.empty(room, dtype=np.int64)
        n_act = 0
        for e in range(row_start[r0 + 1]):
            if e_last[e] >= r0:
                active[n_act] = e
                n_act += 1
        stamp = np.full(n_tri, -1, dtype=np.int64)
        x_first = np.empty(n_tri)
        row_z = np.empty(width)
        row_t = np.empty(width, dtype=np.int64)
        for y in range(r0, r1):
            if y > r0:
                for e in range(row_start[y], row_start[y + 1]):
                    active[n_act] = e
                    n_act += 1
            kept = 0
            for q in range(n_act):
                e = active[q]
                if e_last[e] >= y:
                    active[kept] = e
                    kept += 1
            n_act = kept
            if n_act == 0:
                continue
            row_z[:] = np.inf
            row_t[:] = -1
            for q in range(n_act):
                e = active[q]
                t = e_tri[e]
                x = e_xa[e] + (y - e_ya[e]) * e_slope[e]
                if stamp[t] != y:
                    stamp[t] = y
                    x_first[t] = x
                    continue
                xl, xr = min(x_first[t], x), max(x_first[t], x)
                c0 = int(max(np.ceil(xl), 0.0))
                c1 = int(min(np.ceil(xr) - 1, width - 1.0))
                for col in range(c0, c1 + 1):
                    z = sz0[t] + gx[t] * (col - sx0[t]) + gy[t] * (y - sy0[t])
                    if z >= -1.0 and z <= 1.0 and (z < row_z[col] or (z == row_z[col] and t > row_t[col])):
                        row_z[col] = z
                        row_t[col] = t
            for col in range(width):
                if row_t[col] >= 0:
                    face_map[y, col] = face_id[row_t[col]]


@jit.kernel
def face_boxes(face_map, slot, n):
    """Rows and columns ``(4, n)`` (first row, last row, first column, last column) where
    each receiver ``slot[face]`` (-1: not a receiver) is visible."""
    box = np.empty((4, n), dtype=np.int64)
    box[0, :] = face_map.shape[0]
    box[1, :] = -1
    box[2, :] = face_map.shape[1]
    box[3, :] = -1
    for y in range(face_map.shape[0]):
        for x in range(face_map.shape[1]):
            f = face_map[y, x]
            if f >= 0 and slot[f] >= 0:
                s = slot[f]
                box[0, s] = min(box[0, s], y)
                box[1, s] = max(box[1, s], y)
                box[2, s] = min(box[2, s], x)
                box[3, s] = max(box[3, s], x)
    return box
