"""The scan-line renderer's second pass (:mod:`addon.core.scanline`): each candidate
shadower's shadow projected from the light onto its receiver's plane, to the screen,
and scan-converted into the receiver's pixels.

The pairs come either from lists (:func:`cover_shadows`) or straight from the light-space
intervals (:func:`walk_shadows`: each shadower finds its receivers in a grid over the
receivers' intervals, and no pair is stored).  A receiver that many shadowers fall on (a
ground) has its plane's projection of every vertex worked out once
(:func:`vertex_screens`); a triangle whose three corners are wholly in front of the
plane, below a point light and in front of the camera's near plane then reads its
corners from there, with the same arithmetic and so the same bits as the polygon path.

The work splits into runs of pairs or of shadowers, each writing an image of its own
(OR-ed after): the output is the same for any number of threads.
"""
import numpy as np

from . import jit
from .angular import behind, cell_range


@jit.kernel
def _clip_polygon(src, k, signed, dst):
    """Sutherland-Hodgman: the part of the convex polygon ``src[:k]`` where the linear
    ``signed`` is non-negative (zero counts as inside) into ``dst``; its corner count.
    With every corner inside, ``dst`` gets ``src``'s corners unchanged, in order."""
    m = 0
    for i in range(k):
        j = (i + 1) % k
        si, sj = signed[i], signed[j]
        if si >= 0:
            for d in range(src.shape[1]):
                dst[m, d] = src[i, d]
            m += 1
        if (si >= 0) != (sj >= 0):
            t = si / (si - sj)
            for d in range(src.shape[1]):
                dst[m, d] = src[i, d] + t * (src[j, d] - src[i, d])
            m += 1
    return m


@jit.inline_kernel
def _height(x, y, z, nx, ny, nz, off):
    """Signed height of ``(x, y, z)`` over the plane ``n . p = off`` (unit ``n``)."""
    return x * nx + y * ny + z * nz - off


@jit.inline_kernel
def _to_clip(x, y, z, h, nx, ny, nz, lh, point, light, matrix, hom, i):
    """The point ``(x, y, z)`` at height ``h`` over the receiver's plane, projected from
    the light onto the plane (a point light at height ``lh`` over it) and then to clip
    space: ``hom[i]`` ``(4,)``."""
    if point:
        s = lh / max(lh - h, 1e-300)
        q0 = light[0] + (x - light[0]) * s
        q1 = light[1] + (y - light[1]) * s
        q2 = light[2] + (z - light[2]) * s
    else:
        along = h / max(nx * light[0] + ny * light[1] + nz * light[2], 1e-12)
        q0 = x - along * light[0]
        q1 = y - along * light[1]
        q2 = z - along * light[2]
    for r in range(4):
        hom[i, r] = q0 * matrix[r, 0] + q1 * matrix[r, 1] + q2 * matrix[r, 2] + matrix[r, 3]


@jit.inline_kernel
def _screen_x(hx, w, width):
    return (hx / w * 0.5 + 0.5) * width - 0.5


@jit.inline_kernel
def _screen_y(hy, w, height):
    return (0.5 - hy / w * 0.5) * height - 0.5


@jit.inline_kernel
def _crosses_a_row(sy, k):
    """Whether the polygon's ``sy[:k]`` span holds a row centre (``ceil(lo) <= ceil(hi) -
    1``): most shadows of a fine mesh on a ground hold none, and are left there before
    :func:`_scan_polygon` is called (it would find the same empty range of rows)."""
    y_lo, y_hi = sy[0], sy[0]
    for i in range(1, k):
        y_lo, y_hi = min(y_lo, sy[i]), max(y_hi, sy[i])
    return np.ceil(y_lo) <= np.ceil(y_hi) - 1


@jit.kernel
def _scan_polygon(sx, sy, k, a, box, target, face_map, out, image):
    """Scan-convert the screen polygon ``sx[:k]``, ``sy[:k]`` (convex) into the pixels of
    ``out[image]`` (``out`` ``(2, h, w) bool``) where ``face_map`` shows ``target``, within
    receiver ``a``'s ``box``; half-open in y and x, as the edge table."""
    y_lo, y_hi = sy[0], sy[0]
    for i in range(1, k):
        y_lo, y_hi = min(y_lo, sy[i]), max(y_hi, sy[i])
    r_lo = int(max(np.ceil(y_lo), box[0, a]))
    r_hi = int(min(np.ceil(y_hi) - 1, box[1, a]))
    for y in range(r_lo, r_hi + 1):
        xl, xr = np.inf, -np.inf
        for i in range(k):
            j = (i + 1) % k
            if sy[i] <= sy[j]:
                ya, yb, xa, xb = sy[i], sy[j], sx[i], sx[j]
            else:
                ya, yb, xa, xb = sy[j], sy[i], sx[j], sx[i]
            # Half-open in y, as the edge table: rows ceil(ya) to ceil(yb) - 1.
            if np.ceil(ya) <= y and y <= np.ceil(yb) - 1:
                x = xa + (y - ya) * ((xb - xa) / (yb - ya))
                xl, xr = min(xl, x), max(xr, x)
        if xl > xr:
            continue
        c0 = int(max(np.ceil(xl), box[2, a]))
        c1 = int(min(np.ceil(xr) - 1, box[3, a]))
        for col in range(c0, c1 + 1):
            if face_map[y, col] == target:
                out[image, y, col] = True


@jit.kernel
def _scan_pair(vertices, faces, b, a, image, normal, offset, light_height, box, receiver_face, point, light, matrix,
               eps, zero, face_map, out, poly, spare, signed, hom, hom2, sx, sy):
    """The shadow of face ``b`` on receiver ``a`` (a slot: its plane ``normal[a] . x =
    offset[a]``, unit normal turned to the light): the part of ``b`` between the plane
    and the light (and, for a point light, below its height ``light_height[a]`` over
    the plane) projected from the light onto the plane, then to the screen, cut by the
    near plane, and scan-converted into the receiver's pixels (``face_map ==
    receiver_face[a]``, within its ``box``) of ``out[image]`` ``(2, h, w) bool``.  Points
    within ``eps`` of the planes count as on them.  The other arguments are scratch
    room.  Returns 1 when a projection was made, else 0."""
    height, width = face_map.shape
    nx, ny, nz, off, lh = normal[a, 0], normal[a, 1], normal[a, 2], offset[a], light_height[a]
    for k in range(3):
        v = faces[b, k]
        poly[k, 0], poly[k, 1], poly[k, 2] = vertices[v, 0], vertices[v, 1], vertices[v, 2]
        signed[k] = _height(poly[k, 0], poly[k, 1], poly[k, 2], nx, ny, nz, off) - eps
    k = _clip_polygon(poly, 3, signed, spare)
    if k < 3:
        return 0
    if point:
        for i in range(k):
            signed[i] = lh - _height(spare[i, 0], spare[i, 1], spare[i, 2], nx, ny, nz, off) - eps
        k = _clip_polygon(spare, k, signed, poly)
        if k < 3:
            return 0
        for i in range(k):
            spare[i, 0], spare[i, 1], spare[i, 2] = poly[i, 0], poly[i, 1], poly[i, 2]
    # Onto the receiver's plane, from the light.
    for i in range(k):
        h = _height(spare[i, 0], spare[i, 1], spare[i, 2], nx, ny, nz, off)
        _to_clip(spare[i, 0], spare[i, 1], spare[i, 2], h, nx, ny, nz, lh, point, light, matrix, hom, i)
        signed[i] = hom[i, 2] + hom[i, 3]
    k = _clip_polygon(hom, k, signed, hom2)
    if k < 3:
        return 0
    for i in range(k):
        w = hom2[i, 3]
        if not w > zero:
            return 0
        sx[i] = _screen_x(hom2[i, 0], w, width)
        sy[i] = _screen_y(hom2[i, 1], w, height)
    if _crosses_a_row(sy, k):
        _scan_polygon(sx, sy, k, a, box, receiver_face[a], face_map, out, image)
    return 1


@jit.parallel_kernel
def vertex_screens(vertices, slots, normal, offset, light_height, point, light, matrix, eps, zero, width, height):
    """For each receiver slot of ``slots`` ``(s,)``, every vertex ``(n, 3)`` projected as
    :func:`_scan_pair` projects a corner: ``(n, s, 2)`` screen ``(x, y)``, NaN where the
    vertex is not wholly inside every clip of the polygon path (in front of the plane by
    ``eps``, below a point light by ``eps``, in front of the near plane, ``w > zero``): a
    triangle with three corners that are not NaN is projected to exactly these three
    points.  A vertex's receivers sit side by side, so a triangle reads its corners for
    every such receiver from three places."""
    s, n = len(slots), len(vertices)
    screens = np.full((n, s, 2), np.nan)
    for v in jit.prange(n):
        hom = np.empty((1, 4))
        x, y, z = vertices[v, 0], vertices[v, 1], vertices[v, 2]
        for q in range(s):
            a = slots[q]
            nx, ny, nz, off, lh = normal[a, 0], normal[a, 1], normal[a, 2], offset[a], light_height[a]
            h = _height(x, y, z, nx, ny, nz, off)
            if not h - eps >= 0:
                continue
            if point and not lh - h - eps >= 0:
                continue
            _to_clip(x, y, z, h, nx, ny, nz, lh, point, light, matrix, hom, 0)
            w = hom[0, 3]
            if not (hom[0, 2] + hom[0, 3] >= 0 and w > zero):
                continue
            sx, sy = _screen_x(hom[0, 0], w, width), _screen_y(hom[0, 1], w, height)
            # A NaN here (overflow) leaves the triangle to the polygon path, which meets it too.
            if sx == sx and sy == sy:
                screens[v, q, 0], screens[v, q, 1] = sx, sy
    return screens


@jit.inline_kernel
def _shadow(vertices, faces, b, a, image, normal, offset, light_height, box, receiver_face, point, light, matrix,
            eps, zero, face_map, out, cache_of, screens, poly, spare, signed, hom, hom2, sx, sy):
    """:func:`_scan_pair`, reading the corners from :func:`vertex_screens` where receiver
    ``a`` has them (``cache_of[a] >= 0``) and none of the three is NaN."""
    q = cache_of[a]
    if q >= 0:
        f0, f1, f2 = faces[b, 0], faces[b, 1], faces[b, 2]
        sx[0], sy[0] = screens[f0, q, 0], screens[f0, q, 1]
        sx[1], sy[1] = screens[f1, q, 0], screens[f1, q, 1]
        sx[2], sy[2] = screens[f2, q, 0], screens[f2, q, 1]
        if sx[0] == sx[0] and sx[1] == sx[1] and sx[2] == sx[2]:
            if _crosses_a_row(sy, 3):
                _scan_polygon(sx, sy, 3, a, box, receiver_face[a], face_map, out, image)
            return 1
    return _scan_pair(vertices, faces, b, a, image, normal, offset, light_height, box, receiver_face, point, light,
                      matrix, eps, zero, face_map, out, poly, spare, signed, hom, hom2, sx, sy)


@jit.parallel_kernel
def cover_shadows(vertices, faces, shadower, slot, own, normal, offset, light_height, box, receiver_face, point,
                  light, matrix, eps, zero, face_map, chunks, out, built):
    """Pass 2 for listed pairs: for each pair ``p`` (face ``shadower[p]`` over receiver
    ``slot[p]``), its shadow scan-converted (:func:`_scan_pair`) into ``out[c, own[p]]``
    ``(chunks, 2, h, w) bool``.  Pairs are split into ``chunks`` runs, each writing its
    own images; ``built[c]``: the projections made."""
    n = len(shadower)
    size = (n + chunks - 1) // chunks
    for c in jit.prange(chunks):
        built[c] = _cover_run(vertices, faces, shadower, slot, own, normal, offset, light_height, box, receiver_face,
                              point, light, matrix, eps, zero, face_map, c * size, min((c + 1) * size, n), out[c])


@jit.kernel
def _cover_run(vertices, faces, shadower, slot, own, normal, offset, light_height, box, receiver_face, point, light,
               matrix, eps, zero, face_map, first, last, out):
    """:func:`cover_shadows` for the pairs ``first:last`` into ``out`` ``(2, h, w)``."""
    poly, spare, signed = np.empty((8, 3)), np.empty((8, 3)), np.empty(8)
    hom, hom2, sx, sy = np.empty((8, 4)), np.empty((8, 4)), np.empty(8), np.empty(8)
    made = 0
    for p in range(first, last):
        made += _scan_pair(vertices, faces, shadower[p], slot[p], 1 if own[p] else 0, normal, offset, light_height,
                           box, receiver_face, point, light, matrix, eps, zero, face_map, out, poly, spare, signed,
                           hom, hom2, sx, sy)
    return made


@jit.parallel_kernel
def walk_shadows(lo, hi, plo, phi, ids, by_poly, poly_start, near, far, pl_normal, pl_offset, corners, corner_of,
                 margin, casters, ox, oy, cell, nx, ny, cell_start, cell_tab, cell_slot, big_tab, big_slot, small_tab,
                 small_slot, slot_of, owners, vertices, faces, normal, offset, light_height, box, receiver_face, point,
                 light, matrix, eps, zero, face_map, cache_of, screens, chunks, out, built, listed):
    """Pass 2 straight from the light-space intervals (``lo`` ... ``casters``, see
    :class:`addon.core.angular.Intervals`): every polygon ``b`` (a shadower) looks up,
    in the grid over the receivers' intervals (``ox`` ... ``cell_start``, see
    :func:`addon.core.angular.interval_grid`), the receivers whose intervals overlap one
    of its own, and for each pair that the light-space index would list (``b`` not the
    receiver, ``near[b]`` below the receiver's far, ``casters[b]``, not behind the
    receiver's plane) scan-converts its shadow at once (:func:`_shadow`): no pair is
    stored.  The grid's entries, its large intervals and its small ones each come as a
    table ``(k, 5)`` of ``(lo, hi, plo, phi, far)`` and the receiver slot of each
    ``(k,)``, so that a cell is read in one sweep.  ``slot_of`` ``(m,)`` is each face's
    receiver slot (-1: none), ``owners`` ``(m,)`` the faces' objects (empty: none; a
    face's own object's shadows go to ``out[c, 1]``); ``cache_of`` and ``screens`` as :func:`_shadow` reads
    them.

    Shadowers are split into ``chunks`` runs, each with its own images ``out[c]``
    ``(chunks, 2, h, w) bool`` (OR-ed after, so the output does not depend on the
    threads) and its marks (one per receiver: the last shadower that met it);
    ``built[c]``, ``listed[c]``: the projections made and the pairs listed."""
    m = len(poly_start) - 1
    size = (m + chunks - 1) // chunks
    for c in jit.prange(chunks):
        built[c], listed[c] = _walk_run(lo, hi, plo, phi, by_poly, poly_start, near, pl_normal, pl_offset, corners,
                                        corner_of, margin, casters, ox, oy, cell, nx, ny, cell_start, cell_tab,
                                        cell_slot, big_tab, big_slot, small_tab, small_slot, slot_of, owners, vertices,
                                        faces, normal, offset, light_height, box, receiver_face, point, light, matrix,
                                        eps, zero, face_map, cache_of, screens, c * size, min((c + 1) * size, m),
                                        out[c])


@jit.inline_kernel
def _meets(tab, k, lo_j, hi_j, plo_j, phi_j, near_b):
    """Row ``k`` of a receiver table overlaps the interval ``j`` and goes farther from
    the light than the shadower comes near."""
    return tab[k, 0] <= hi_j and lo_j <= tab[k, 1] and tab[k, 2] <= phi_j and plo_j <= tab[k, 3] \
        and near_b < tab[k, 4]


@jit.kernel
def _walk_run(lo, hi, plo, phi, by_poly, poly_start, near, pl_normal, pl_offset, corners, corner_of, margin, casters,
              ox, oy, cell, nx, ny, cell_start, cell_tab, cell_slot, big_tab, big_slot, small_tab, small_slot, slot_of,
              owners, vertices, faces, normal, offset, light_height, box, receiver_face, point, light, matrix, eps,
              zero, face_map, cache_of, screens, first, last, out):
    """:func:`walk_shadows` for the shadowers ``first:last`` into ``out`` ``(2, h, w)``:
    ``(projections made, pairs listed)``."""
    poly, spare, signed = np.empty((8, 3)), np.empty((8, 3)), np.empty(8)
    hom, hom2, sx, sy = np.empty((8, 4)), np.empty((8, 4)), np.empty(8), np.empty(8)
    mark = np.full(len(receiver_face), -1, dtype=np.int64)
    hits = np.empty(len(receiver_face), dtype=np.int64)
    n_big, n_small = len(big_slot), len(small_slot)
    with_owners = len(owners) > 0
    made = 0
    pairs = 0
    for b in range(first, last):
        if not casters[b]:
            continue
        near_b = near[b]
        itself = slot_of[b]
        n_hit = 0
        for t in range(poly_start[b], poly_start[b + 1]):
            j = by_poly[t]
            lo_j, hi_j, plo_j, phi_j = lo[j], hi[j], plo[j], phi[j]
            # The large receivers (a ground) against every shadower.
            for k in range(n_big):
                a = big_slot[k]
                if _meets(big_tab, k, lo_j, hi_j, plo_j, phi_j, near_b) and a != itself and mark[a] != b:
                    mark[a] = b
                    hits[n_hit] = a
                    n_hit += 1
            x0, x1 = cell_range(lo_j, hi_j, ox, cell, nx)
            y0, y1 = cell_range(plo_j, phi_j, oy, cell, ny)
            if (x1 - x0 + 1) * (y1 - y0 + 1) > n_small:
                # Its cells outnumber the small receivers: each of them directly.
                for k in range(n_small):
                    a = small_slot[k]
                    if _meets(small_tab, k, lo_j, hi_j, plo_j, phi_j, near_b) and a != itself and mark[a] != b:
                        mark[a] = b
                        hits[n_hit] = a
                        n_hit += 1
                continue
            for gx in range(x0, x1 + 1):
                for gy in range(y0, y1 + 1):
                    g = gx * ny + gy
                    for k in range(cell_start[g], cell_start[g + 1]):
                        a = cell_slot[k]
                        if _meets(cell_tab, k, lo_j, hi_j, plo_j, phi_j, near_b) and a != itself and mark[a] != b:
                            mark[a] = b
                            hits[n_hit] = a
                            n_hit += 1
        for h in range(n_hit):
            a = hits[h]
            r = receiver_face[a]
            if behind(corners, corner_of, b, pl_normal, pl_offset, margin, r):
                continue
            pairs += 1
            image = 1 if with_owners and owners[b] == owners[r] else 0
            made += _shadow(vertices, faces, b, a, image, normal, offset, light_height, box, receiver_face, point,
                            light, matrix, eps, zero, face_map, out, cache_of, screens, poly, spare, signed, hom,
                            hom2, sx, sy)
    return made, pairs
