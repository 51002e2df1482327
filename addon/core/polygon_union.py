"""Exact union, intersection and difference of polygon sets in the plane, for the
umbra and penumbra of many light samples (:func:`addon.core.soft.umbra_and_penumbra`).

A region is its boundary: an ``(k, 2, 2) float64`` array of directed edges (start, end),
the region on each edge's left (outlines counter-clockwise, holes clockwise).  Two
regions combine by cutting each one's edges where they cross the other's, keeping the
pieces whose two sides the operation tells apart (a point a hair to either side of the
piece's middle, located by a crossing count); many regions combine pairwise in a
balanced tree, so n shadows of bounded outline cost O(n log n), where cutting each
shadow by all earlier ones costs O(n^2).  :func:`trapezoids` turns a boundary into
convex, disjoint, counter-clockwise pieces.
"""
import numpy as np

from .tolerance import TOL, Tolerance

EMPTY = np.zeros((0, 2, 2))


def _candidates(lo, hi, query_lo, query_hi):
    """Pairs ``(q, e)`` of query intervals ``[query_lo, query_hi]`` and edge intervals
    ``[lo, hi]`` (x ranges) that overlap.  Edges go in classes of widths within a factor
    of four; in each, sorted by ``lo``, a query takes those starting in
    ``[query_lo - widest, query_hi]``, so a few long edges do not widen every window."""
    if len(lo) == 0 or len(query_lo) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    width = hi - lo
    top = float(width.max())
    level = np.floor(np.log2(np.maximum(width, top * 2.0 ** -30) / max(top, 1e-300)) / 2.0).astype(np.int64)
    qs, es = [], []
    for cls in np.unique(level):
        members = np.flatnonzero(level == cls)
        order = members[np.argsort(lo[members], kind="stable")]
        starts = lo[order]
        first = np.searchsorted(starts, query_lo - float(width[members].max()), side="left")
        last = np.searchsorted(starts, query_hi, side="right")
        count = np.maximum(last - first, 0)
        total = int(count.sum())
        if total == 0:
            continue
        qs.append(np.repeat(np.arange(len(query_lo)), count))
        es.append(order[np.repeat(first, count) + np.arange(total) - np.repeat(np.cumsum(count) - count, count)])
    if not qs:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    q, e = np.concatenate(qs), np.concatenate(es)
    keep = (lo[e] <= query_hi[q]) & (hi[e] >= query_lo[q])
    return q[keep], e[keep]


def winding(points, edges):
    """Winding number ``(p,) int64`` of each point ``(p, 2)`` about the boundary
    ``edges``: how many times the boundary goes round it (1 inside a region, 0 outside).
    A ray up from each point counts the edges it crosses, those going -x as +1."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    out = np.zeros(len(points), dtype=np.int64)
    if len(edges) == 0 or len(points) == 0:
        return out
    x0, y0, x1, y1 = edges[:, 0, 0], edges[:, 0, 1], edges[:, 1, 0], edges[:, 1, 1]
    q, e = _candidates(np.minimum(x0, x1), np.maximum(x0, x1), points[:, 0], points[:, 0])
    px, py = points[q, 0], points[q, 1]
    ex0, ey0, ex1, ey1 = x0[e], y0[e], x1[e], y1[e]
    # Half-open in x, so a ray through a corner counts exactly one of its two edges.
    straddle = (ex0 <= px) != (ex1 <= px)
    dx = np.where(straddle, ex1 - ex0, 1.0)
    y_at = ey0 + (px - ex0) * (ey1 - ey0) / dx
    hit = straddle & (y_at > py)
    np.add.at(out, q[hit], np.where(ex1[hit] < ex0[hit], 1, -1))
    return out


def _split_points(a, b, eps):
    """Where the edges of ``a`` and ``b`` meet: ``(edge of a, t along it, point)`` and
    the same for ``b``, for crossings and for the ends of collinear overlaps; a point
    that is an edge's end is given exactly as that end, so both sides agree on it."""
    ax0, ax1 = a[:, 0, 0], a[:, 1, 0]
    bx0, bx1 = b[:, 0, 0], b[:, 1, 0]
    ia, ib = _candidates(np.minimum(bx0, bx1) - eps, np.maximum(bx0, bx1) + eps,
                         np.minimum(ax0, ax1), np.maximum(ax0, ax1))
    ay_lo, ay_hi = a[ia, :, 1].min(axis=1), a[ia, :, 1].max(axis=1)
    by_lo, by_hi = b[ib, :, 1].min(axis=1), b[ib, :, 1].max(axis=1)
    near = (ay_lo <= by_hi + eps) & (by_lo <= ay_hi + eps)
    ia, ib = ia[near], ib[near]
    p0, p1, q0, q1 = a[ia, 0], a[ia, 1], b[ib, 0], b[ib, 1]
    d, f, w = p1 - p0, q1 - q0, q0 - p0

    def cross(u, v):
        return u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
    denom = cross(d, f)
    len_d, len_f = np.linalg.norm(d, axis=1), np.linalg.norm(f, axis=1)
    parallel = np.abs(denom) <= 1e-12 * len_d * len_f
    safe = np.where(parallel, 1.0, denom)
    t, u = cross(w, f) / safe, cross(w, d) / safe
    ta, tb = eps / np.maximum(len_d, 1e-300), eps / np.maximum(len_f, 1e-300)
    meet = ~parallel & (t >= -ta) & (t <= 1 + ta) & (u >= -tb) & (u <= 1 + tb)
    point = p0 + np.clip(t, 0, 1)[:, None] * d
    for end, at in ((q0, np.abs(u) <= tb), (q1, np.abs(u - 1) <= tb), (p0, np.abs(t) <= ta), (p1, np.abs(t - 1) <= ta)):
        point = np.where(at[:, None], end, point)
    out_a = [(ia[meet], t[meet], point[meet])]
    out_b = [(ib[meet], u[meet], point[meet])]
    # Collinear overlaps: each edge cut at the other's ends that lie inside it.
    line = parallel & (np.abs(cross(w, d)) <= eps * np.maximum(len_d, 1e-300))
    dd, ff = np.maximum(len_d * len_d, 1e-300), np.maximum(len_f * len_f, 1e-300)
    for end in (q0, q1):
        s = np.einsum("ij,ij->i", end - p0, d) / dd
        inside = line & (s > ta) & (s < 1 - ta)
        out_a.append((ia[inside], s[inside], end[inside]))
    for end in (p0, p1):
        s = np.einsum("ij,ij->i", end - q0, f) / ff
        inside = line & (s > tb) & (s < 1 - tb)
        out_b.append((ib[inside], s[inside], end[inside]))
    return [tuple(np.concatenate(c) for c in zip(*out)) for out in (out_a, out_b)]


def _cut(edges, where):
    """``edges`` cut at ``where`` = (edge, t, point): the pieces ``(j, 2, 2)``."""
    ids, t, points = where
    inner = (t > 0) & (t < 1)
    n = len(edges)
    node_edge = np.concatenate([np.arange(n), ids[inner], np.arange(n)])
    node_t = np.concatenate([np.zeros(n), t[inner], np.ones(n)])
    node_p = np.concatenate([edges[:, 0], points[inner], edges[:, 1]])
    order = np.lexsort((node_t, node_edge))
    node_edge, node_p = node_edge[order], node_p[order]
    same = node_edge[1:] == node_edge[:-1]
    pieces = np.stack([node_p[:-1][same], node_p[1:][same]], axis=1)
    return pieces[np.any(pieces[:, 0] != pieces[:, 1], axis=1)]


def _sides(pieces, other, eps):
    """Whether the region of boundary ``other`` holds the points a hair left and right
    of each piece's middle: ``(left, right)`` bools ``(j,)``."""
    mid = pieces.mean(axis=1)
    d = pieces[:, 1] - pieces[:, 0]
    normal = np.column_stack([-d[:, 1], d[:, 0]]) / np.linalg.norm(d, axis=1)[:, None]
    inside = winding(np.concatenate([mid + eps * normal, mid - eps * normal]), other) > 0
    return inside[:len(pieces)], inside[len(pieces):]


def _key(edges):
    return [tuple(e) for e in edges.reshape(-1, 4)]


def combine(a, b, op, tol: Tolerance = TOL):
    """The boundary of ``op`` (``'union'``, ``'intersection'`` or ``'difference'``, a
    less b) of the regions bounded by ``a`` and ``b`` ``(k, 2, 2)``."""
    if len(a) == 0 or len(b) == 0:
        if op == "union":
            return b if len(a) == 0 else a
        return a if op == "difference" else EMPTY
    pts = np.concatenate([a.reshape(-1, 2), b.reshape(-1, 2)])
    eps = tol.clip * (float(np.ptp(pts, axis=0).max()) or 1.0)
    where_a, where_b = _split_points(a, b, eps)
    pa, pb = _cut(a, where_a), _cut(b, where_b)
    bl, br = _sides(pa, b, eps)
    al, ar = _sides(pb, a, eps)
    rule = {"union": lambda x, y: x | y, "intersection": lambda x, y: x & y, "difference": lambda x, y: x & ~y}[op]
    keep_a, flip_a = rule(True, bl) != rule(False, br), ~rule(True, bl)
    keep_b, flip_b = rule(al, True) != rule(ar, False), ~rule(al, True)
    kept_a = np.where(flip_a[:, None, None], pa[:, ::-1], pa)[keep_a]
    kept_b = np.where(flip_b[:, None, None], pb[:, ::-1], pb)[keep_b]
    # A stretch of boundary both share, the region on the same side: once, not twice.
    if len(kept_a) and len(kept_b):
        seen = set(_key(kept_a))
        kept_b = kept_b[np.array([k not in seen for k in _key(kept_b)], dtype=bool)]
    return np.concatenate([kept_a, kept_b])


def polygons_edges(polygons):
    """The directed edges ``(j, 2, 2)`` of simple polygons ``[(k, 2)]``, each turned
    counter-clockwise; none for a polygon of no area."""
    polygons = [np.asarray(p, dtype=np.float64) for p in polygons if len(p) >= 3]
    if not polygons:
        return EMPTY
    sizes = np.array([len(p) for p in polygons])
    pts = np.concatenate(polygons)
    start = np.repeat(np.cumsum(sizes) - sizes, sizes)
    local = np.arange(len(pts)) - start
    nxt = pts[start + (local + 1) % np.repeat(sizes, sizes)]
    area2 = np.add.reduceat(pts[:, 0] * nxt[:, 1] - nxt[:, 0] * pts[:, 1], np.cumsum(sizes) - sizes)
    sign = np.repeat(np.sign(area2), sizes)
    edges = np.where((sign < 0)[:, None, None], np.stack([nxt, pts], axis=1), np.stack([pts, nxt], axis=1))
    return edges[(sign != 0) & np.any(edges[:, 0] != edges[:, 1], axis=1)]


def cancel_pairs(edges):
    """``edges`` less every pair of the same segment run both ways (two faces side by
    side): each pair adds nothing to any point's winding number, so the region is the
    same, and a mesh's shadow keeps only its outline and its folds."""
    if len(edges) == 0:
        return edges
    flat = edges.reshape(-1, 4)
    swap = (flat[:, 0] > flat[:, 2]) | ((flat[:, 0] == flat[:, 2]) & (flat[:, 1] > flat[:, 3]))
    canon = np.where(swap[:, None], flat[:, [2, 3, 0, 1]], flat)
    rows, inverse = np.unique(canon, axis=0, return_inverse=True)
    net = np.bincount(inverse.ravel(), weights=np.where(swap, -1.0, 1.0), minlength=len(rows)).astype(np.int64)
    rows = np.where((net < 0)[:, None], rows[:, [2, 3, 0, 1]], rows)
    return np.repeat(rows, np.abs(net), axis=0).reshape(-1, 2, 2)


def union_of(polygons, tol: Tolerance = TOL):
    """The boundary of the union of simple polygons ``[(k, 2)]`` that may overlap (a
    sample's shadow as the caster's faces), in one step: every edge cut where it
    crosses any other, the pieces kept whose two sides differ in whether some polygon
    holds them.  Cheaper than pairwise unions for many small polygons, and its cost
    is the polygons' own, whatever the number of light samples."""
    edges = cancel_pairs(polygons_edges(polygons))
    if len(edges) == 0:
        return EMPTY
    if len(polygons) == 1:
        return edges
    eps = tol.clip * (float(np.ptp(edges.reshape(-1, 2), axis=0).max()) or 1.0)
    (ia, ta, pa), (ib, tb, pb) = _split_points(edges, edges, eps)
    pieces = _cut(edges, (np.r_[ia, ib], np.r_[ta, tb], np.concatenate([pa, pb])))
    left, right = _sides(pieces, edges, eps)
    kept = np.where(right[:, None, None], pieces[:, ::-1], pieces)[left != right]
    return np.unique(kept.reshape(-1, 4), axis=0).reshape(-1, 2, 2)


def combine_all(regions, op, tol: Tolerance = TOL):
    """Union or intersection of many boundaries, pairwise in a balanced tree."""
    regions = list(regions)
    if not regions:
        return EMPTY
    while len(regions) > 1:
        if op == "intersection" and any(len(r) == 0 for r in regions):
            return EMPTY
        paired = [combine(regions[i], regions[i + 1], op, tol) for i in range(0, len(regions) - 1, 2)]
        regions = paired + ([regions[-1]] if len(regions) % 2 else [])
    return regions[0]


def trapezoids(edges, tol: Tolerance = TOL):
    """The region of boundary ``edges`` as convex, disjoint, counter-clockwise pieces
    ``[(j, 2)]``: cut into vertical slabs at every corner, each slab's span between an
    edge and the next one up is inside where the edges below go round it; spans of
    neighbouring slabs between the same two edges are one piece.  Pieces of no area
    are left out."""
    if len(edges) == 0:
        return []
    scale = float(np.ptp(edges.reshape(-1, 2), axis=0).max()) or 1.0
    eps = tol.clip * scale
    xs = np.unique(edges[:, :, 0])
    xs = xs[np.concatenate([[True], np.diff(xs) > eps])]
    x0, x1 = edges[:, 0, 0], edges[:, 1, 0]
    lo, hi = np.minimum(x0, x1), np.maximum(x0, x1)
    first = np.searchsorted(xs, lo - eps, side="left")
    last = np.searchsorted(xs, hi + eps, side="right") - 1
    count = np.maximum(last - first, 0)
    e = np.repeat(np.arange(len(edges)), count)
    slab = np.repeat(first, count) + np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count)
    if len(e) == 0:
        return []
    xl, xr = xs[slab], xs[slab + 1]
    dx = x1[e] - x0[e]
    y0, dy = edges[e, 0, 1], edges[e, 1, 1] - edges[e, 0, 1]

    def y_at(x):
        return y0 + (np.clip(x, lo[e], hi[e]) - x0[e]) * dy / dx
    yl, yr = y_at(xl), y_at(xr)
    order = np.lexsort((yl + yr, slab))
    e, slab, yl, yr, up = e[order], slab[order], yl[order], yr[order], np.where(dx[order] > 0, 1, -1)
    # The edges below a span, going +x (the region above them) as +1: inside when > 0.
    total = np.cumsum(up)
    start = np.r_[0, np.flatnonzero(np.diff(slab)) + 1]
    below = total - np.repeat(total[start] - up[start], np.diff(np.r_[start, len(slab)]))
    span = (slab[:-1] == slab[1:]) & (below[:-1] > 0)
    lower, upper = np.flatnonzero(span), np.flatnonzero(span) + 1
    # Neighbouring slabs' spans between the same two edges: one piece.
    bot, top, s = e[lower], e[upper], slab[lower]
    order = np.lexsort((s, top, bot))
    bot, top, s = bot[order], top[order], s[order]
    new = np.r_[True, (bot[1:] != bot[:-1]) | (top[1:] != top[:-1]) | (s[1:] != s[:-1] + 1)]
    group_first = np.flatnonzero(new)
    group_last = np.r_[group_first[1:] - 1, len(s) - 1]
    pieces = []
    for g0, g1 in zip(group_first, group_last):
        left, right = xs[s[g0]], xs[s[g1] + 1]
        b, t = int(bot[g0]), int(top[g0])
        quad = np.array([[left, _y(edges[b], left)], [right, _y(edges[b], right)],
                         [right, _y(edges[t], right)], [left, _y(edges[t], left)]])
        # Where the two edges meet at a slab's side, its two corners there are one.
        quad = quad[[True, True, abs(quad[2, 1] - quad[1, 1]) > eps, abs(quad[3, 1] - quad[0, 1]) > eps]]
        if len(quad) < 3:
            continue
        area = 0.5 * float(np.sum(quad[:, 0] * np.roll(quad[:, 1], -1) - np.roll(quad[:, 0], -1) * quad[:, 1]))
        if area > tol.sliver_area * scale * scale:
            pieces.append(quad)
    return pieces


def _y(edge, x):
    (ax, ay), (bx, by) = edge
    x = min(max(x, min(ax, bx)), max(ax, bx))
    return ay + (x - ax) * (by - ay) / (bx - ax)
