"""The polygon database's cut, compiled: every unit's convex base polygon split by its
convex shadows, one unit after another in one compiled loop (issue 14).

The rule is ``polygon_db.split_by_shadows``'s, step for step and with the same
expressions as :mod:`addon.core.batch_clip`'s whole-array rounds: each shadow in turn
cuts every lit piece it meets into the part inside it (shadowed) and up to one convex
part outside each of its edges (lit), a sliver outside an edge staying with the shadow.
The rounds paid one set of array steps per shadow of the busiest unit (205 on the
bunny, most of them over a handful of pieces); here the cost is the pieces' corners.
"""
import numpy as np

from . import jit


def split_all(base, base_count, shadows, s_first, edge_real, limit):
    """Lit and shadowed pieces of every unit.

    Parameters
    ----------
    base : (u, k, 2) float64, base_count : (u,) int64
        Each unit's counter-clockwise convex polygon (fewer than 3 corners: no unit).
    shadows : (t, j, 2) float64
        Counter-clockwise convex shadows, sorted by unit, each unit's in the order it
        applies them.
    s_first : (u + 1,) int64
        Where each unit's shadows start in ``shadows``.
    edge_real : (t, j) bool
        Which shadow edges have a length (a padded triangle's repeated corner has none).
    limit : (u,) float64
        Area under which a piece is a sliver.

    Returns
    -------
    (points (c, 2), count (p,), unit (p,), lit (p,) bool)
        The pieces' corners polygon after polygon, unit by unit.
    """
    base = np.ascontiguousarray(base, dtype=np.float64)
    shadows = np.ascontiguousarray(shadows, dtype=np.float64).reshape(-1, shadows.shape[1] if len(shadows) else 3, 2)
    capacity = max(16, 2 * base.shape[1] + 2 * shadows.shape[1])
    while True:
        out = _split_all(base, np.asarray(base_count, dtype=np.int64), shadows, np.asarray(s_first, dtype=np.int64),
                         np.ascontiguousarray(edge_real, dtype=np.bool_), np.asarray(limit, dtype=np.float64),
                         capacity)
        points, count, unit, lit, n_points, n_pieces, fits = out
        if fits:
            return points[:n_points], count[:n_pieces], unit[:n_pieces], lit[:n_pieces]
        capacity *= 2  # a piece outgrew the corner rows: again with wider ones


@jit.kernel
def _area(p, n):
    if n < 3:
        return 0.0
    total = 0.0
    for i in range(n):
        k = i + 1 if i + 1 < n else 0
        total += p[i, 0] * p[k, 1] - p[k, 0] * p[i, 1]
    return 0.5 * total


@jit.kernel
def _half(src, n, ax, ay, bx, by, dst):
    """The part of ``src[:n]`` left of the line ``a -> b`` into ``dst``: its corner count,
    or -1 when ``dst`` has no room."""
    m = 0
    cap = dst.shape[0]
    for i in range(n):
        k = i + 1 if i + 1 < n else 0
        si = (bx - ax) * (src[i, 1] - ay) - (by - ay) * (src[i, 0] - ax)
        sk = (bx - ax) * (src[k, 1] - ay) - (by - ay) * (src[k, 0] - ax)
        keep_i, keep_k = si >= 0, sk >= 0
        if keep_i:
            if m >= cap:
                return -1
            dst[m, 0], dst[m, 1] = src[i, 0], src[i, 1]
            m += 1
        if keep_i != keep_k:
            if m >= cap:
                return -1
            t = si / (si - sk)
            dst[m, 0] = src[i, 0] + t * (src[k, 0] - src[i, 0])
            dst[m, 1] = src[i, 1] + t * (src[k, 1] - src[i, 1])
            m += 1
    return m


@jit.kernel
def _grow_pool(pool, count, need):
    if need <= pool.shape[0]:
        return pool, count
    size = max(need, 2 * pool.shape[0])
    bigger = np.empty((size, pool.shape[1], 2))
    bigger[:pool.shape[0]] = pool
    more = np.empty(size, dtype=np.int64)
    more[:count.shape[0]] = count
    return bigger, more


@jit.kernel
def _split_all(base, base_count, shadows, s_first, edge_real, limit, cap):
    n_units, j = base.shape[0], shadows.shape[1]
    pool, pool_n = np.empty((64, cap, 2)), np.empty(64, dtype=np.int64)
    nxt, nxt_n = np.empty((64, cap, 2)), np.empty(64, dtype=np.int64)
    work_a, work_b, rest, piece_out = (np.empty((cap, 2)), np.empty((cap, 2)), np.empty((cap, 2)),
                                       np.empty((cap, 2)))
    points, count = np.empty((1024, 2)), np.empty(256, dtype=np.int64)
    unit, lit = np.empty(256, dtype=np.int64), np.empty(256, dtype=np.bool_)
    n_points, n_pieces = 0, 0
    for u in range(n_units):
        if base_count[u] < 3:
            continue
        if base_count[u] > cap:
            return points, count, unit, lit, 0, 0, False
        for c in range(base_count[u]):
            pool[0, c, 0], pool[0, c, 1] = base[u, c, 0], base[u, c, 1]
        pool_n[0] = base_count[u]
        live = 1
        for s in range(s_first[u], s_first[u + 1]):
            smin_x, smin_y, smax_x, smax_y = np.inf, np.inf, -np.inf, -np.inf
            for e in range(j):
                smin_x, smax_x = min(smin_x, shadows[s, e, 0]), max(smax_x, shadows[s, e, 0])
                smin_y, smax_y = min(smin_y, shadows[s, e, 1]), max(smax_y, shadows[s, e, 1])
            kept = 0
            for p in range(live):
                n = pool_n[p]
                nxt, nxt_n = _grow_pool(nxt, nxt_n, kept + j + 1)
                lo_x, lo_y, hi_x, hi_y = np.inf, np.inf, -np.inf, -np.inf
                for c in range(n):
                    lo_x, hi_x = min(lo_x, pool[p, c, 0]), max(hi_x, pool[p, c, 0])
                    lo_y, hi_y = min(lo_y, pool[p, c, 1]), max(hi_y, pool[p, c, 1])
                touches = hi_x > smin_x and hi_y > smin_y and lo_x < smax_x and lo_y < smax_y
                if touches:
                    # Wholly outside one of the shadow's edges: untouched.
                    for e in range(j):
                        if not edge_real[s, e]:
                            continue
                        ax, ay = shadows[s, e, 0], shadows[s, e, 1]
                        f = e + 1 if e + 1 < j else 0
                        bx, by = shadows[s, f, 0], shadows[s, f, 1]
                        nx, ny = by - ay, ax - bx
                        offset = nx * ax + ny * ay
                        out = True
                        for c in range(n):
                            if nx * pool[p, c, 0] + ny * pool[p, c, 1] - offset < 0:
                                out = False
                                break
                        if out:
                            touches = False
                            break
                if touches:
                    m = n
                    for c in range(n):
                        work_a[c, 0], work_a[c, 1] = pool[p, c, 0], pool[p, c, 1]
                    for e in range(j):
                        f = e + 1 if e + 1 < j else 0
                        m = _half(work_a, m, shadows[s, e, 0], shadows[s, e, 1], shadows[s, f, 0], shadows[s, f, 1],
                                  work_b)
                        if m < 0:
                            return points, count, unit, lit, 0, 0, False
                        work_a, work_b = work_b, work_a
                    touches = m >= 3 and _area(work_a, m) > limit[u]
                if not touches:
                    for c in range(n):
                        nxt[kept, c, 0], nxt[kept, c, 1] = pool[p, c, 0], pool[p, c, 1]
                    nxt_n[kept] = n
                    kept += 1
                    continue
                r = n
                for c in range(n):
                    rest[c, 0], rest[c, 1] = pool[p, c, 0], pool[p, c, 1]
                for e in range(j):
                    f = e + 1 if e + 1 < j else 0
                    ax, ay, bx, by = shadows[s, e, 0], shadows[s, e, 1], shadows[s, f, 0], shadows[s, f, 1]
                    m = _half(rest, r, bx, by, ax, ay, piece_out)
                    if m < 0:
                        return points, count, unit, lit, 0, 0, False
                    if edge_real[s, e] and m >= 3 and _area(piece_out, m) > limit[u]:
                        for c in range(m):
                            nxt[kept, c, 0], nxt[kept, c, 1] = piece_out[c, 0], piece_out[c, 1]
                        nxt_n[kept] = m
                        kept += 1
                        r = _half(rest, r, ax, ay, bx, by, work_b)
                        if r < 0:
                            return points, count, unit, lit, 0, 0, False
                        for c in range(r):
                            rest[c, 0], rest[c, 1] = work_b[c, 0], work_b[c, 1]
                points, count, unit, lit, n_points, n_pieces = _emit(points, count, unit, lit, n_points, n_pieces,
                                                                     rest, r, u, False)
            pool, nxt = nxt, pool
            pool_n, nxt_n = nxt_n, pool_n
            live = kept
        for p in range(live):
            points, count, unit, lit, n_points, n_pieces = _emit(points, count, unit, lit, n_points, n_pieces,
                                                                 pool[p], pool_n[p], u, True)
    return points, count, unit, lit, n_points, n_pieces, True


@jit.kernel
def _emit(points, count, unit, lit, n_points, n_pieces, poly, n, u, is_lit):
    if n_points + n > points.shape[0]:
        bigger = np.empty((max(2 * points.shape[0], n_points + n), 2))
        bigger[:n_points] = points[:n_points]
        points = bigger
    if n_pieces + 1 > count.shape[0]:
        size = 2 * count.shape[0]
        c2, u2, l2 = np.empty(size, dtype=np.int64), np.empty(size, dtype=np.int64), np.empty(size, dtype=np.bool_)
        c2[:n_pieces], u2[:n_pieces], l2[:n_pieces] = count[:n_pieces], unit[:n_pieces], lit[:n_pieces]
        count, unit, lit = c2, u2, l2
    for c in range(n):
        points[n_points + c, 0], points[n_points + c, 1] = poly[c, 0], poly[c, 1]
    count[n_pieces], unit[n_pieces], lit[n_pieces] = n, u, is_lit
    return points, count, unit, lit, n_points + n, n_pieces + 1


def clip_convex(points, count, hull):
    """The part of each polygon ``points`` ``(n, k, 2)`` (``count`` ``(n,)`` corners)
    inside its counter-clockwise convex ``hull`` ``(n, h, 2)``, all ``h`` corners: one
    half-plane step per hull edge, as ``batch_clip.to_convex`` and with its expressions,
    in one compiled loop.  Returns ``(points (n, k', 2), count (n,))``, zero-padded."""
    points = np.ascontiguousarray(points, dtype=np.float64)
    hull = np.ascontiguousarray(hull, dtype=np.float64)
    count = np.asarray(count, dtype=np.int64)
    width = max(3, points.shape[1] + 2 * hull.shape[1])  # at most two corners more per step
    out = np.zeros((len(count), width, 2))
    n_out = np.zeros(len(count), dtype=np.int64)
    _clip_convex(points, count, hull, out, n_out)
    k = max(3, int(n_out.max(initial=0)))
    return out[:, :k], n_out


@jit.kernel
def _clip_convex(points, count, hull, out, n_out):
    h = hull.shape[1]
    a = np.empty((out.shape[1], 2))
    b = np.empty((out.shape[1], 2))
    for i in range(len(count)):
        m = count[i]
        for c in range(m):
            a[c, 0], a[c, 1] = points[i, c, 0], points[i, c, 1]
        for e in range(h):
            f = e + 1 if e + 1 < h else 0
            m = _half(a, m, hull[i, e, 0], hull[i, e, 1], hull[i, f, 0], hull[i, f, 1], b)
            a, b = b, a
        for c in range(m):
            out[i, c, 0], out[i, c, 1] = a[c, 0], a[c, 1]
        n_out[i] = m
