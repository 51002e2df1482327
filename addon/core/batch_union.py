"""The union of each receiver's shadow triangles as a few convex pieces, for every
receiver at once: the polygon database's shadow merge as whole-array numpy steps.

Each receiver's triangles, all turned counter-clockwise, are a 2-chain whose winding
number at a point is how many of them cover it; the union is where it is above zero.
Edges run both ways by two triangles side by side cancel (the chain's boundary is what
is left: outlines, folds, borders), and the rest are cut into vertical slabs at every
corner and every crossing, so that within a slab no two edges cross and the edges
sorted by height bound spans of constant winding.  A span of the union runs from an
edge where the winding rises from zero to the next where it falls to zero; the same two
edges over neighbouring slabs make one convex trapezoid.  This needs no simple loops (a
mesh's folded shadow, an open scan's front and back layers over each other, crossings
of one part's outline with another's are all the same case) and no triangulation: its
cost is a few sorts of the boundary edges, whatever the number of receivers.
"""
import numpy as np

from . import jit, union_kernels
from .tolerance import TOL, Tolerance


def keyed_searchsorted(b_key, b_x, q_key, q_x, side="left"):
    """Where the queries ``(q_key, q_x)`` go among boundaries sorted by ``(b_key, b_x)``:
    the index ``(q,) int64`` that ``np.searchsorted`` would give on the pairs ordered by
    key, then x (exactly: one merged sort, no scaled keys)."""
    n, q = len(b_key), len(q_key)
    if q == 0:
        return np.zeros(0, dtype=np.int64)
    # With side "left" a query goes before a boundary equal to it, with "right" after.
    q_tie, b_tie = (0, 1) if side == "left" else (1, 0)
    key = np.concatenate([b_key, q_key])
    x = np.concatenate([b_x, q_x])
    tie = np.concatenate([np.full(n, b_tie), np.full(q, q_tie)])
    order = np.lexsort((tie, x, key))
    is_boundary = order < n
    before = np.cumsum(is_boundary) - is_boundary
    out = np.empty(q, dtype=np.int64)
    out[order[~is_boundary] - n] = before[~is_boundary]
    return out


def _point_hash(points, unit):
    """``(p,) uint64``: a hash of each point's bits and unit (multiply and fold)."""
    bits = points.view(np.uint64).reshape(-1, 2)
    h = bits[:, 0] * np.uint64(0x9E3779B97F4A7C15)
    h ^= h >> np.uint64(31)
    h += bits[:, 1] * np.uint64(0xC2B2AE3D27D4EB4F)
    h ^= h >> np.uint64(29)
    h += unit.view(np.uint64) * np.uint64(0x165667B19E3779F9)
    h ^= h >> np.uint64(32)
    return h


def boundary_chain(triangles, unit):
    """The boundary of each unit's counter-clockwise ``triangles`` ``(t, 3, 2)`` as a
    2-chain: directed edges ``(e, 2, 2)`` and their unit ``(e,)``, a pair run both ways
    cancelled, one run the same way twice kept twice.

    Corners are welded where the unit and both coordinates are equal (corners projected
    from one caster vertex).  Unit by unit, in one compiled loop over the units (each in
    cache: a sort of the bunny's 4 M corners was 0.7 s, the three-key lexsort before it
    5 s): the unit's corners are welded in a small hash table, its distinct points
    numbered in the order of a 64-bit hash of their bits (ties by x, then y, so a
    collision can never weld two points), its edges' runs summed in a second table and
    the edges left sorted by their ends' numbers.  The edges come unit after unit, each
    unit's in that order (lower end, then higher): what the union's pieces depend on,
    the same for any thread count."""
    triangles = np.ascontiguousarray(triangles, dtype=np.float64).reshape(-1, 3, 2) + 0.0  # -0.0 is 0.0
    unit = np.asarray(unit, dtype=np.int64)
    if len(unit) and np.any(unit[1:] < unit[:-1]):
        order = np.argsort(unit, kind="stable")
        triangles, unit = triangles[order], unit[order]
    h = np.ascontiguousarray(_point_hash(triangles.reshape(-1, 2), np.repeat(unit, 3)), dtype=np.uint64)
    first = np.r_[0, np.flatnonzero(unit[1:] != unit[:-1]) + 1, len(unit)].astype(np.int64)
    jit.set_threads()
    edges, count = union_kernels.unit_chains(triangles, h, first)
    slot = np.arange(3 * len(unit)) - np.repeat(3 * first[:-1], 3 * np.diff(first))
    kept = slot < np.repeat(count, 3 * np.diff(first))
    return edges[kept], np.repeat(unit, 3)[kept]


def _y_at(edges, lo, hi, e, x):
    """Height of edges ``e`` at ``x``, the ends' own heights at their own x."""
    x0, y0 = edges[e, 0, 0], edges[e, 0, 1]
    x1, y1 = edges[e, 1, 0], edges[e, 1, 1]
    x = np.clip(x, lo[e], hi[e])
    y = y0 + (x - x0) * (y1 - y0) / np.where(x1 != x0, x1 - x0, 1.0)
    return np.where(x == x0, y0, np.where(x == x1, y1, y))


def union_pieces(triangles, unit, scale, tol: Tolerance = TOL):
    """The union of each unit's shadow triangles as disjoint convex pieces.

    Parameters
    ----------
    triangles : (t, 3, 2) float64
        Triangles, either winding.
    unit : (t,) int64
        The unit (receiver) each lies on; units are independent.
    scale : (u,) float64
        Each unit's size: x positions closer than ``tol.clip`` of it are one, and pieces
        under ``tol.sliver_area`` of its square are left out.

    Returns
    -------
    points : (p, 4, 2) float64
        Counter-clockwise convex pieces, a triangle's last corner repeated.
    unit : (p,) int64
        The unit of each, in unit order.
    """
    triangles = np.asarray(triangles, dtype=np.float64).reshape(-1, 3, 2)
    unit = np.asarray(unit, dtype=np.int64)
    scale = np.asarray(scale, dtype=np.float64)
    if not len(triangles):
        return np.zeros((0, 4, 2)), np.zeros(0, dtype=np.int64)
    triangles, unit = counter_clockwise(triangles, unit)
    return chain_pieces(*boundary_chain(triangles, unit), scale, tol)


def counter_clockwise(triangles, unit):
    """``triangles`` ``(t, 3, 2)`` turned counter-clockwise, those of no area left out,
    and the ``unit`` of each."""
    t = triangles
    area = (t[:, 1, 0] - t[:, 0, 0]) * (t[:, 2, 1] - t[:, 0, 1]) - (t[:, 2, 0] - t[:, 0, 0]) * (t[:, 1, 1] - t[:, 0, 1])
    return np.where((area < 0)[:, None, None], t[:, ::-1], t)[area != 0], unit[area != 0]


def chain_pieces(edges, e_unit, scale, tol: Tolerance = TOL):
    """:func:`union_pieces` from the units' 2-chains (:func:`boundary_chain`).

    Each unit's slabs, cut at every corner and at every crossing until no slab holds one,
    and the spans of positive winding in each, come from one compiled loop over the
    units (:func:`addon.core.union_kernels.union_spans`: the whole-array rounds it
    replaced sorted every (edge, slab) incidence of all units once per round, seconds on
    the bunny's ground); the same two edges over neighbouring slabs then make one piece."""
    if not len(edges):
        return np.zeros((0, 4, 2)), np.zeros(0, dtype=np.int64)
    eps = tol.clip * scale
    e_unit = np.asarray(e_unit, dtype=np.int64)
    if np.any(e_unit[1:] < e_unit[:-1]):
        by_unit = np.argsort(e_unit, kind="stable")
        edges, e_unit = edges[by_unit], e_unit[by_unit]
    edges = np.ascontiguousarray(edges, dtype=np.float64)
    first = np.r_[0, np.flatnonzero(e_unit[1:] != e_unit[:-1]) + 1, len(e_unit)].astype(np.int64)
    bot, top, s, xl, xr = union_kernels.union_spans(edges, first, np.ascontiguousarray(eps[e_unit[first[:-1]]]))
    # Slabs are numbered within their unit, and so is their order within one (bot, top).
    order = np.lexsort((s, top, bot))
    bot, top, s = bot[order], top[order], s[order]
    new = np.r_[True, (bot[1:] != bot[:-1]) | (top[1:] != top[:-1]) | (s[1:] != s[:-1] + 1)]
    g0 = np.flatnonzero(new)
    g1 = np.r_[g0[1:] - 1, len(s) - 1]
    bot, top = bot[g0], top[g0]
    left, right = xl[order][g0], xr[order][g1]
    x0, x1 = edges[:, 0, 0], edges[:, 1, 0]
    lo, hi = np.minimum(x0, x1), np.maximum(x0, x1)
    quad = np.stack([np.stack([left, _y_at(edges, lo, hi, bot, left)], 1),
                     np.stack([right, _y_at(edges, lo, hi, bot, right)], 1),
                     np.stack([right, _y_at(edges, lo, hi, top, right)], 1),
                     np.stack([left, _y_at(edges, lo, hi, top, left)], 1)], axis=1)
    p_unit = e_unit[bot]
    p_eps = eps[p_unit]
    # Where the two edges meet at a side, its two corners there are one.
    keep = np.stack([np.ones(len(quad), bool), np.ones(len(quad), bool),
                     np.abs(quad[:, 2, 1] - quad[:, 1, 1]) > p_eps, np.abs(quad[:, 3, 1] - quad[:, 0, 1]) > p_eps], 1)
    count = keep.sum(axis=1)
    slot = np.minimum(np.cumsum(keep, axis=1) - 1, 3)
    rows = np.arange(len(quad))[:, None]
    # Kept corners in order, the last kept one repeated into the unused slots.
    src = np.zeros((len(quad), 4), dtype=np.int64)
    src[np.repeat(np.arange(len(quad)), 4)[keep.ravel()], slot[keep]] = np.nonzero(keep)[1]
    fill = np.arange(4)[None, :] >= count[:, None]
    src = np.where(fill, src[rows, np.maximum(count - 1, 0)[:, None]], src)
    out = quad[rows, src]
    nxt = np.roll(out, -1, axis=1)
    area2 = np.sum(out[:, :, 0] * nxt[:, :, 1] - nxt[:, :, 0] * out[:, :, 1], axis=1)
    good = (count >= 3) & (0.5 * area2 > tol.sliver_area * scale[p_unit] ** 2)
    out, p_unit = out[good], p_unit[good]
    order = np.argsort(p_unit, kind="stable")
    return out[order], p_unit[order]


def chain_meets(edges, e_unit, base, base_count, scale, tol: Tolerance = TOL):
    """Whether an edge of each unit's 2-chain ``(edges (e, 2, 2), e_unit (e,))`` enters
    the inside of the unit's convex counter-clockwise ``base`` ``(u, k, 2)`` polygon (by
    more than ``tol.clip`` of its ``scale``): ``(u,) bool``.  Where none does, the winding
    number is the same all over the polygon, so it is wholly in the union or wholly out.
    One compiled loop over the edges (whole-array steps over ``(e, k)`` were seconds on
    a scan's million edges)."""
    out = np.zeros(len(base_count), dtype=bool)
    if not len(edges):
        return out
    _meets(np.ascontiguousarray(edges, dtype=np.float64), np.asarray(e_unit, dtype=np.int64),
           np.ascontiguousarray(base, dtype=np.float64), np.asarray(base_count, dtype=np.int64),
           tol.clip * np.asarray(scale, dtype=np.float64), out)
    return out


@jit.kernel
def _meets(edges, e_unit, base, base_count, eps, out):
    for e in range(len(e_unit)):
        u = e_unit[e]
        if out[u]:
            continue
        n = base_count[u]
        t_lo, t_hi, flat_out = 0.0, 1.0, False
        for i in range(n):
            j = i + 1 if i + 1 < n else 0
            sx, sy = base[u, j, 0] - base[u, i, 0], base[u, j, 1] - base[u, i, 1]
            length = np.sqrt(sx * sx + sy * sy)
            if not length > 0:
                continue
            margin = eps[u] * length
            # Strictly inside this side by eps: the segment's part there is (t_lo, t_hi).
            g0 = sx * (edges[e, 0, 1] - base[u, i, 1]) - sy * (edges[e, 0, 0] - base[u, i, 0]) - margin
            g1 = sx * (edges[e, 1, 1] - base[u, i, 1]) - sy * (edges[e, 1, 0] - base[u, i, 0]) - margin
            if g1 == g0:
                if g0 <= 0:
                    flat_out = True
                continue
            t = -g0 / (g1 - g0)
            if g1 > g0:
                t_lo = max(t_lo, t)
            else:
                t_hi = min(t_hi, t)
        if t_lo < t_hi and not flat_out:
            out[u] = True


def chain_winding(points, edges, e_unit):
    """The winding number ``(u,) int64`` of each unit's 2-chain about its point ``points``
    ``(u, 2)``: a ray up from the point counts the edges it crosses, those going -x as +1
    (half-open in x, so a ray through a corner counts one of its two edges)."""
    p = points[e_unit]
    x0, y0, x1, y1 = edges[:, 0, 0], edges[:, 0, 1], edges[:, 1, 0], edges[:, 1, 1]
    straddle = (x0 <= p[:, 0]) != (x1 <= p[:, 0])
    y = y0 + (p[:, 0] - x0) * (y1 - y0) / np.where(straddle, x1 - x0, 1.0)
    hit = straddle & (y > p[:, 1])
    return np.bincount(e_unit[hit], weights=np.where(x1[hit] < x0[hit], 1, -1),
                       minlength=len(points)).astype(np.int64)
