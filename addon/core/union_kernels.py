"""The compiled loops of the union of each receiver's shadows
(:mod:`addon.core.batch_union`), one unit (receiver) at a time, each unit's work in
cache: its 2-chain (corners welded, edges run both ways cancelled) and its slabs (cut at
every corner and every crossing, the spans of positive winding in each).  The same
expressions as the whole-array numpy steps they replaced (issue 14), so the same pieces
bit for bit; a unit's results never depend on another's, so on the thread count neither.
"""
import numpy as np

from . import jit


#: Below this many keys an insertion sort beats numba's merge sort.
_SMALL_SORT = 24


@jit.kernel
def _point_order(hs, xs, ys):
    """The order ``(d,)`` of points by hash ``hs``, then x, then y."""
    n = len(hs)
    if n > _SMALL_SORT:
        order = np.argsort(hs, kind="mergesort")
    else:
        order = np.arange(n)
    # Insertion sort by (hash, x, y): all of a small set, or the runs of one hash after
    # the merge sort (rare and short).
    i = 0
    while i < n:
        j = i + 1
        if n > _SMALL_SORT:
            while j < n and hs[order[j]] == hs[order[i]]:
                j += 1
        else:
            j = n
        for a in range(i + 1, j):
            o = order[a]
            b = a - 1
            while b >= i:
                p = order[b]
                if hs[p] > hs[o] or (hs[p] == hs[o] and (xs[p] > xs[o] or (xs[p] == xs[o] and ys[p] > ys[o]))):
                    order[b + 1] = p
                    b -= 1
                else:
                    break
            order[b + 1] = o
        i = j
    return order


@jit.kernel
def _slots(n):
    """A hash table's slot count for ``n`` keys: a power of two, at most half full."""
    size = 16
    while size < 2 * n:
        size *= 2
    return size


@jit.kernel
def _unit_chain(tri, h, t0, t1, edges):
    """One unit's chain (triangles ``t0`` to ``t1``), written into ``edges`` from row
    ``3 t0`` on; returns how many edges."""
    c0, n = 3 * t0, 3 * (t1 - t0)
    size = _slots(n)
    mask = size - 1
    table = np.full(size, -1, dtype=np.int64)
    local = np.empty(n, dtype=np.int64)
    rep = np.empty(n, dtype=np.int64)
    d = 0
    for i in range(n):
        x, y = tri[t0 + i // 3, i % 3, 0], tri[t0 + i // 3, i % 3, 1]
        s = np.int64(h[c0 + i] >> np.uint64(40)) & mask
        while True:
            r = table[s]
            if r < 0:
                table[s] = d
                rep[d] = i
                local[i] = d
                d += 1
                break
            j = rep[r]
            if tri[t0 + j // 3, j % 3, 0] == x and tri[t0 + j // 3, j % 3, 1] == y:
                local[i] = r
                break
            s = (s + 1) & mask
    hs = np.empty(d, dtype=np.uint64)
    xs = np.empty(d)
    ys = np.empty(d)
    for r in range(d):
        j = rep[r]
        hs[r] = h[c0 + j]
        xs[r], ys[r] = tri[t0 + j // 3, j % 3, 0], tri[t0 + j // 3, j % 3, 1]
    order = _point_order(hs, xs, ys)
    rank = np.empty(d, dtype=np.int64)
    for a in range(d):
        rank[order[a]] = a
    # The edges' net runs, in a table keyed by their two ends' ranks.
    e_size = _slots(n)
    e_mask = e_size - 1
    e_key = np.full(e_size, -1, dtype=np.int64)
    e_net = np.zeros(e_size, dtype=np.int64)
    used = np.empty(n, dtype=np.int64)
    n_used = 0
    for i in range(n):
        a = rank[local[i]]
        b = rank[local[i + 1 if i % 3 < 2 else i - 2]]
        if a == b:
            continue
        key = min(a, b) * d + max(a, b)
        s = np.int64((np.uint64(key) * np.uint64(0x9E3779B97F4A7C15)) >> np.uint64(40)) & e_mask
        while e_key[s] >= 0 and e_key[s] != key:
            s = (s + 1) & e_mask
        if e_key[s] < 0:
            e_key[s] = key
            used[n_used] = s
            n_used += 1
        e_net[s] += 1 if a < b else -1
    left = np.empty(n_used, dtype=np.int64)
    m = 0
    for i in range(n_used):
        if e_net[used[i]] != 0:
            left[m] = used[i]
            m += 1
    keys = np.empty(m, dtype=np.int64)
    for i in range(m):
        keys[i] = e_key[left[i]]
    by_key = _stable_order(keys)  # distinct keys: any stable order is their order
    out = c0
    for i in range(m):
        s = left[by_key[i]]
        key, net = e_key[s], e_net[s]
        low, high = order[key // d], order[key % d]
        p, q = (low, high) if net > 0 else (high, low)
        for _ in range(abs(net)):
            edges[out, 0, 0], edges[out, 0, 1] = xs[p], ys[p]
            edges[out, 1, 0], edges[out, 1, 1] = xs[q], ys[q]
            out += 1
    return out - c0


@jit.parallel_kernel
def unit_chains(tri, h, first):
    """Each unit's chain (:func:`_unit_chain`): ``(edges (3 t, 2, 2), count (g,))``, unit
    ``g``'s ``count[g]`` edges from row 3 x its first triangle on."""
    n_units = len(first) - 1
    edges = np.empty((3 * tri.shape[0], 2, 2))
    count = np.zeros(n_units, dtype=np.int64)
    for g in jit.prange(n_units):
        count[g] = _unit_chain(tri, h, first[g], first[g + 1], edges)
    return edges, count


# --- The union's slabs ----------------------------------------------------------------

@jit.kernel
def _dedup(xs, eps):
    """Sorted ``xs`` with each value within ``eps`` of the one before it left out (a run of
    close values keeps its first), as ``batch_union._boundaries`` does."""
    xs = xs[np.argsort(xs, kind="mergesort")]
    keep = np.empty(len(xs), dtype=np.bool_)
    n = 0
    for i in range(len(xs)):
        keep[i] = i == 0 or xs[i] - xs[i - 1] > eps
        if keep[i]:
            n += 1
    out = np.empty(n)
    n = 0
    for i in range(len(xs)):
        if keep[i]:
            out[n] = xs[i]
            n += 1
    return out


@jit.kernel
def _y_at(x0, y0, x1, y1, x):
    """An edge's height at ``x``, clipped to its ends, its ends' own heights there (as
    ``batch_union._y_at``, expression for expression)."""
    lo, hi = min(x0, x1), max(x0, x1)
    x = min(max(x, lo), hi)
    y = y0 + (x - x0) * (y1 - y0) / (x1 - x0 if x1 != x0 else 1.0)
    return y0 if x == x0 else (y1 if x == x1 else y)


@jit.kernel
def _stable_order(keys):
    """A stable order ``(n,)`` of ``keys`` (equal keys keep their order)."""
    n = len(keys)
    if n > _SMALL_SORT:
        return np.argsort(keys, kind="mergesort")
    order = np.arange(n)
    for a in range(1, n):
        o = order[a]
        b = a - 1
        while b >= 0 and keys[order[b]] > keys[o]:
            order[b + 1] = order[b]
            b -= 1
        order[b + 1] = o
    return order


@jit.kernel
def _slab_incidences(edges, e0, e1, bx, eps):
    """The unit's (edge, slab) incidences (edges ``e0`` to ``e1``, boundaries ``bx``)
    sorted by slab, then by height (left plus right), ties in edge order: ``(edge,
    yl, yr, slab start (len(bx),))``; slab ``g`` lies between ``bx[g]`` and ``bx[g + 1]``."""
    nb = len(bx)
    first = np.empty(e1 - e0, dtype=np.int64)
    count = np.empty(e1 - e0, dtype=np.int64)
    per_slab = np.zeros(nb + 1, dtype=np.int64)
    for i in range(e1 - e0):
        x0, x1 = edges[e0 + i, 0, 0], edges[e0 + i, 1, 0]
        lo, hi = min(x0, x1), max(x0, x1)
        f = np.searchsorted(bx, lo - eps, side="left")
        last = np.searchsorted(bx, hi + eps, side="right") - 1
        first[i] = f
        count[i] = max(last - f, 0)
        for g in range(f, f + count[i]):
            per_slab[g + 1] += 1
    for g in range(nb):
        per_slab[g + 1] += per_slab[g]
    n = per_slab[nb]
    inc = np.empty(n, dtype=np.int64)
    fill = per_slab[:nb].copy()
    for i in range(e1 - e0):
        for g in range(first[i], first[i] + count[i]):
            inc[fill[g]] = i
            fill[g] += 1
    yl = np.empty(n)
    yr = np.empty(n)
    key = np.empty(n)
    for g in range(nb - 1):
        for k in range(per_slab[g], per_slab[g + 1]):
            i = e0 + inc[k]
            yl[k] = _y_at(edges[i, 0, 0], edges[i, 0, 1], edges[i, 1, 0], edges[i, 1, 1], bx[g])
            yr[k] = _y_at(edges[i, 0, 0], edges[i, 0, 1], edges[i, 1, 0], edges[i, 1, 1], bx[g + 1])
            key[k] = yl[k] + yr[k]
        a, b = per_slab[g], per_slab[g + 1]
        if b - a > 1:
            order = _stable_order(key[a:b]) + a
            inc[a:b] = inc[order]
            yl[a:b] = yl[order]
            yr[a:b] = yr[order]
    return inc, yl, yr, per_slab


@jit.kernel
def _unit_spans(edges, e0, e1, eps):
    """One unit's spans of the union: ``(bottom edge, top edge, slab, slab's left x, its
    right x)`` for each span from an edge where the winding rises from zero to the next
    where it falls to zero, slab by slab, the slabs cut at every corner and at every
    crossing until none holds one (as ``batch_union.chain_pieces`` did for all units
    in whole-array rounds)."""
    xs = np.empty(2 * (e1 - e0))
    for i in range(e1 - e0):
        xs[2 * i], xs[2 * i + 1] = edges[e0 + i, 0, 0], edges[e0 + i, 1, 0]
    bx = _dedup(xs, eps)
    while True:
        inc, yl, yr, start = _slab_incidences(edges, e0, e1, bx, eps)
        at = np.empty(len(inc))
        n_at = 0
        for g in range(len(bx) - 1):
            for k in range(start[g], start[g + 1] - 1):
                d_l, d_r = yl[k + 1] - yl[k], yr[k + 1] - yr[k]
                if d_l < -eps or d_r < -eps:
                    t = d_l / (d_l - d_r)
                    t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
                    at[n_at] = bx[g] + (bx[g + 1] - bx[g]) * t
                    n_at += 1
        if n_at == 0:
            break
        more = _dedup(np.concatenate((bx, at[:n_at])), eps)
        grew = len(more) != len(bx)
        bx = more
        if not grew:
            # Crossings within eps of a slab's side: no slab left to cut.
            inc, yl, yr, start = _slab_incidences(edges, e0, e1, bx, eps)
            break
    n_sp = 0
    bot = np.empty(len(inc), dtype=np.int64)
    top = np.empty(len(inc), dtype=np.int64)
    slab = np.empty(len(inc), dtype=np.int64)
    for g in range(len(bx) - 1):
        winding = 0
        low = -1
        for k in range(start[g], start[g + 1]):
            i = e0 + inc[k]
            up = 1 if edges[i, 1, 0] > edges[i, 0, 0] else -1
            before, winding = winding, winding + up
            if before <= 0 < winding:
                low = i
            elif before > 0 >= winding:
                if low >= 0:
                    bot[n_sp], top[n_sp], slab[n_sp] = low, i, g
                    n_sp += 1
                low = -1
    left = np.empty(n_sp)
    right = np.empty(n_sp)
    for k in range(n_sp):
        left[k], right[k] = bx[slab[k]], bx[slab[k] + 1]
    return bot[:n_sp], top[:n_sp], slab[:n_sp], left, right


@jit.kernel
def union_spans(edges, first, eps):
    """:func:`_unit_spans` of every unit, edges ``first[g]`` to ``first[g + 1]`` being unit
    ``g``'s, its ``eps[g]``: ``(bottom (s,), top (s,), slab (s,), left (s,), right (s,))``,
    edges numbered over all units, slabs within their unit's."""
    parts = []
    total = 0
    for g in range(len(first) - 1):
        part = _unit_spans(edges, first[g], first[g + 1], eps[g])
        parts.append(part)
        total += len(part[0])
    bot = np.empty(total, dtype=np.int64)
    top = np.empty(total, dtype=np.int64)
    slab = np.empty(total, dtype=np.int64)
    left = np.empty(total)
    right = np.empty(total)
    at = 0
    for part in parts:
        n = len(part[0])
        bot[at:at + n], top[at:at + n], slab[at:at + n] = part[0], part[1], part[2]
        left[at:at + n], right[at:at + n] = part[3], part[4]
        at += n
    return bot, top, slab, left, right
