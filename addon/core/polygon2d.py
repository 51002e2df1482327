"""Planar polygon helpers: area, simplicity, convex hulls and convex clipping.

Polygons are ``(k, 2) float64`` arrays of corners in order, not repeating the first.
"""
import numpy as np

from .tolerance import TOL, Tolerance


def signed_area(poly):
    """Signed area of ``poly`` ``(k, 2)``; positive when counter-clockwise."""
    if len(poly) < 3:
        return 0.0
    # Slices, not np.roll: this runs for every fragment, where roll's overhead dominates.
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(x[:-1] @ y[1:] - x[1:] @ y[:-1] + x[-1] * y[0] - x[0] * y[-1])


def _cross(o, a, b):
    return (a[..., 0] - o[..., 0]) * (b[..., 1] - o[..., 1]) - (a[..., 1] - o[..., 1]) * (b[..., 0] - o[..., 0])


def drop_repeated_corners(poly, eps):
    """Remove corners closer than ``eps`` to the previous kept corner (cyclically), ``(k', 2)``."""
    if len(poly) < 2:
        return poly
    step = np.linalg.norm(poly - np.roll(poly, 1, axis=0), axis=1)
    keep = step > eps
    if not keep.any():
        return poly[:1]
    return poly[keep]


def is_simple(poly, tol: Tolerance = TOL):
    """True when the closed polyline ``poly`` ``(k, 2)`` has no two non-adjacent edges that touch.

    Touching and collinear overlaps count as intersections, so a True answer is safe to
    fill as one polygon.  A sweep along x pairs only the edges whose x-ranges overlap:
    about O(k log k) for outlines, whose edges rarely share an x-range with many others.
    """
    k = len(poly)
    if k < 3:
        return False
    scale = float(np.ptp(poly, axis=0).max()) or 1.0
    eps = tol.clip * scale * scale
    a, b = poly, np.roll(poly, -1, axis=0)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    order = np.argsort(lo[:, 0], kind="stable")
    xmin = lo[order, 0]
    # For the i-th edge in x order, the candidates are the next ones starting before it ends.
    ii, jj = sweep_pairs(order, np.searchsorted(xmin, hi[order, 0], side="right"))
    if len(ii) == 0:
        return True
    near = (lo[ii, 1] <= hi[jj, 1]) & (lo[jj, 1] <= hi[ii, 1])
    gap = np.abs(ii - jj)
    near &= (gap != 1) & (gap != k - 1)
    ii, jj = ii[near], jj[near]
    if len(ii) == 0:
        return True
    d1 = _cross(a[ii], b[ii], a[jj])
    d2 = _cross(a[ii], b[ii], b[jj])
    d3 = _cross(a[jj], b[jj], a[ii])
    d4 = _cross(a[jj], b[jj], b[ii])
    # Two segments meet unless one lies strictly on one side of the other's line.
    apart_j = (np.abs(d1) > eps) & (np.abs(d2) > eps) & (np.sign(d1) == np.sign(d2))
    apart_i = (np.abs(d3) > eps) & (np.abs(d4) > eps) & (np.sign(d3) == np.sign(d4))
    return not np.any(~apart_j & ~apart_i)


def sweep_pairs(order, stop):
    """The candidate pairs of a sweep: items ``order`` ``(k,)`` sorted by where they
    start, ``stop`` ``(k,)`` for each (in that order) how far the sorted list reaches
    before it ends; every item is paired with each later one before its stop.

    Returns ``(ii, jj)``, both ``(p,) int64`` indices into what ``order`` sorts."""
    k = len(order)
    count = np.maximum(np.asarray(stop) - np.arange(k) - 1, 0)
    total = int(count.sum())
    first = np.repeat(np.arange(k), count)
    within = np.arange(total) - np.repeat(np.cumsum(count) - count, count)
    return order[first], order[first + 1 + within]


def convex_hull(points):
    """Counter-clockwise convex hull ``(h, 2)`` of ``points`` ``(n, 2)`` (Andrew's monotone chain)."""
    pts = np.unique(np.asarray(points, dtype=np.float64), axis=0)
    if len(pts) > 64:
        # Akl-Toussaint: points inside the quadrilateral of the extremes cannot be on the hull.
        ext = pts[[pts[:, 0].argmin(), pts[:, 1].argmin(), pts[:, 0].argmax(), pts[:, 1].argmax()]]
        inside = np.ones(len(pts), dtype=bool)
        for i in range(4):
            inside &= _cross(ext[i], ext[(i + 1) % 4], pts) > 0
        pts = pts[~inside]
    if len(pts) < 3:
        return pts

    def half(seq):
        out = []
        for p in seq:
            while len(out) >= 2 and _cross(out[-2], out[-1], p) <= 0:
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(pts[::-1])
    return np.array(lower[:-1] + upper[:-1])


def clip_half_plane(poly, a, b):
    """The part of ``poly`` ``(k, 2)`` left of the directed line a -> b (one Sutherland-
    Hodgman step), ``(k', 2)``."""
    ax, ay = float(a[0]), float(a[1])
    side = (float(b[0]) - ax) * (poly[:, 1] - ay) - (float(b[1]) - ay) * (poly[:, 0] - ax)
    keep = side >= 0
    if keep.all() or not keep.any():
        return poly if keep.all() else poly[:0]
    nxt = np.concatenate((poly[1:], poly[:1]))
    side_n = np.concatenate((side[1:], side[:1]))
    crosses = keep != (side_n >= 0)
    denom = np.where(crosses, side - side_n, 1.0)
    cut = poly + (side / denom)[:, None] * (nxt - poly)
    slots = np.empty((2 * len(poly), 2))
    slots[0::2], slots[1::2] = poly, cut
    mask = np.empty(2 * len(poly), dtype=bool)
    mask[0::2], mask[1::2] = keep, crosses
    return slots[mask]


def clip_to_convex(poly, hull):
    """Sutherland-Hodgman: the part of ``poly`` ``(k, 2)`` inside the CCW convex ``hull`` ``(h, 2)``.

    Returns ``(k', 2)``, empty when nothing is inside.  A concave ``poly`` may come back
    with zero-width bridges along the hull's edges; its area is still right.
    """
    out = np.asarray(poly, dtype=np.float64)
    for i in range(len(hull)):
        if len(out) == 0:
            break
        out = clip_half_plane(out, hull[i], hull[(i + 1) % len(hull)])
    return out


def triangulate(poly, tol: Tolerance = TOL):
    """Ear-clipping triangulation of a simple counter-clockwise polygon ``(k, 2)``:
    ``(k - 2, 3) int64`` corner indices.  O(k^2), for outlines of modest size."""
    idx = list(range(len(poly)))
    out = []
    scale = float(np.ptp(poly, axis=0).max()) or 1.0
    eps = tol.clip * scale * scale
    guard = 0
    while len(idx) > 3 and guard < 4 * len(poly) * len(poly):
        guard += 1
        n = len(idx)
        for k in range(n):
            i0, i1, i2 = idx[(k - 1) % n], idx[k], idx[(k + 1) % n]
            a, b, c = poly[i0], poly[i1], poly[i2]
            if _cross(a, b, c) <= eps:
                continue  # reflex or flat corner: not an ear
            others = np.array([j for j in idx if j not in (i0, i1, i2)], dtype=np.int64)
            if len(others):
                q = poly[others]
                # Closed: a vertex on the diagonal c-a blocks the ear too (the outline
                # would run through it), except one at a corner of the ear itself.
                inside = (_cross(a, b, q) >= -eps) & (_cross(b, c, q) >= -eps) & (_cross(c, a, q) >= -eps)
                at_corner = np.zeros(len(q), dtype=bool)
                for corner in (a, b, c):
                    at_corner |= np.abs(q - corner).max(axis=1) <= tol.clip * scale
                if np.any(inside & ~at_corner):
                    continue
            out.append((i0, i1, i2))
            del idx[k]
            break
        else:
            break  # no ear found (degenerate outline): stop, what remains is left out
    if len(idx) == 3:
        out.append(tuple(idx))
    return np.array(out, dtype=np.int64).reshape(-1, 3)


def points_in_polygon(points, poly):
    """Even-odd inside test of ``points`` ``(n, 2)`` against ``poly`` ``(k, 2)``; ``(n,) bool``."""
    x, y = points[:, 0:1], points[:, 1:2]
    a, b = poly[None, :, :], np.roll(poly, -1, axis=0)[None, :, :]
    ay, by = a[..., 1], b[..., 1]
    crosses = (ay > y) != (by > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xint = a[..., 0] + (y - ay) * (b[..., 0] - a[..., 0]) / (by - ay)
    return (np.sum(crosses & (x < xint), axis=1) % 2) == 1


def split_by_linear(poly, values):
    """Cut ``poly`` ``(k, 2)`` where a function linear along its edges, ``values`` ``(k,)``
    at its corners, changes sign: ``(positive (j, 2), rest (j', 2))``, either empty."""
    nxt = np.roll(poly, -1, axis=0)
    v_n = np.roll(values, -1)
    crosses = (values > 0) != (v_n > 0)
    t = np.where(crosses, values / np.where(crosses, values - v_n, 1.0), 0.0)
    cut = poly + t[:, None] * (nxt - poly)
    pos, neg = [], []
    for i in range(len(poly)):
        (pos if values[i] > 0 else neg).append(poly[i])
        if crosses[i]:
            pos.append(cut[i])
            neg.append(cut[i])
    return np.array(pos).reshape(-1, 2), np.array(neg).reshape(-1, 2)
