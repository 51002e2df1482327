"""Convex polygons clipped many at a time: the polygon database's 2-D work as whole-array
numpy steps over every (piece, shadow) pair of a round, instead of one Python call per pair.

A batch of polygons is ``points`` ``(n, k, 2) float64`` (each row's corners in order,
padded with zeros past its count) and ``count`` ``(n,) int64``.  Each step computes what
:mod:`addon.core.polygon2d`'s one-polygon functions compute, with the same expressions,
so a batch gives the pieces the sequential code gives.
"""
import numpy as np


def empty(k=3):
    """A batch of no polygons, ``((0, k, 2), (0,))``."""
    return np.zeros((0, k, 2)), np.zeros(0, dtype=np.int64)


def from_list(polygons):
    """The batch of a list of ``(k_i, 2)`` polygons."""
    if not len(polygons):
        return empty()
    count = np.array([len(p) for p in polygons], dtype=np.int64)
    points = np.zeros((len(polygons), max(3, int(count.max())), 2))
    for i, p in enumerate(polygons):
        points[i, :len(p)] = p
    return points, count


def to_list(points, count):
    """The list of ``(count[i], 2)`` polygons of a batch."""
    return [points[i, :c].copy() for i, c in enumerate(count)]


def _next(count, k):
    """Index ``(n, k)`` of each corner's successor within its polygon."""
    return (np.arange(k)[None, :] + 1) % np.maximum(count, 1)[:, None]


def areas(points, count):
    """Signed areas ``(n,)`` (positive counter-clockwise); 0 for fewer than 3 corners."""
    n, k = count.shape[0], points.shape[1]
    if n == 0:
        return np.zeros(0)
    rows = np.arange(n)[:, None]
    nxt = points[rows, _next(count, k)]
    valid = np.arange(k)[None, :] < count[:, None]
    cross = points[:, :, 0] * nxt[:, :, 1] - nxt[:, :, 0] * points[:, :, 1]
    return np.where(count >= 3, 0.5 * np.where(valid, cross, 0.0).sum(axis=1), 0.0)


def full_areas(points):
    """Signed areas ``(n,)`` of polygons ``(n, k, 2)`` that use all ``k`` corners (a
    repeated corner adds nothing): :func:`areas` without its gathers, for the millions
    of shadows of a scan."""
    x, y = points[:, :, 0], points[:, :, 1]
    nx, ny = np.roll(x, -1, axis=1), np.roll(y, -1, axis=1)
    return np.where(points.shape[1] >= 3, 0.5 * (x * ny - nx * y).sum(axis=1), 0.0)


def _compact(slots, mask):
    """Rows of ``slots`` ``(n, s, 2)`` keeping the entries ``mask`` ``(n, s)``, in order."""
    count = mask.sum(axis=1).astype(np.int64)
    k = max(3, int(count.max(initial=0)))
    out = np.zeros((len(slots), k, 2))
    row, col = np.nonzero(mask)
    position = np.cumsum(mask, axis=1)[row, col] - 1
    out[row, position] = slots[row, col]
    return out, count


def _split_values(points, count, side, keep):
    """The part of each polygon whose corners are ``keep`` ``(n, k) bool``, from the values
    ``side`` ``(n, k)`` of a function linear along the edges, cut where ``keep`` changes."""
    n, k = count.shape[0], points.shape[1]
    if n == 0:
        return points, count
    rows = np.arange(n)[:, None]
    nxt = _next(count, k)
    valid = np.arange(k)[None, :] < count[:, None]
    keep = keep & valid
    side_n = side[rows, nxt]
    crosses = valid & (keep != keep[rows, nxt])
    denom = np.where(crosses, side - side_n, 1.0)
    cut = points + (side / denom)[:, :, None] * (points[rows, nxt] - points)
    slots = np.empty((n, 2 * k, 2))
    slots[:, 0::2], slots[:, 1::2] = points, cut
    mask = np.empty((n, 2 * k), dtype=bool)
    mask[:, 0::2], mask[:, 1::2] = keep, crosses
    return _compact(slots, mask)


def half_plane(points, count, a, b):
    """The part of each polygon left of its directed line ``a[i] -> b[i]`` ``(n, 2)``
    (one Sutherland-Hodgman step each, as ``polygon2d.clip_half_plane``)."""
    if len(count) == 0:
        return points, count
    ax, ay = a[:, 0:1], a[:, 1:2]
    side = (b[:, 0:1] - ax) * (points[:, :, 1] - ay) - (b[:, 1:2] - ay) * (points[:, :, 0] - ax)
    return _split_values(points, count, side, side >= 0)


def split_linear(points, count, values):
    """Each polygon cut where a function linear along its edges, ``values`` ``(n, k)`` at
    its corners, changes sign: ``(positive batch, rest batch)``, as
    ``polygon2d.split_by_linear``."""
    return (_split_values(points, count, values, values > 0),
            _split_values(points, count, values, ~(values > 0)))


def to_convex(points, count, hull):
    """The part of each polygon inside its counter-clockwise convex ``hull`` ``(n, h, 2)``
    (all of ``h`` corners), as ``polygon2d.clip_to_convex``."""
    from .split_kernel import clip_convex
    # Compiled: the half-plane steps' whole-array gathers were seconds on a scan's huge
    # shadows and quadtree cells.
    return clip_convex(points, count, hull)


def pad(points, k):
    """``points`` with room for ``k`` corners per row (or as many as they hold)."""
    if points.shape[1] >= k:
        return points
    out = np.zeros((len(points), k, 2))
    out[:, :points.shape[1]] = points
    return out


def concat(batches):
    """One batch of the batches ``[(points, count), ...]``, in order."""
    batches = [b for b in batches if len(b[1])]
    if not batches:
        return empty()
    k = max(b[0].shape[1] for b in batches)
    return np.concatenate([pad(b[0], k) for b in batches]), np.concatenate([b[1] for b in batches])


def reverse(points, count):
    """Each polygon's corners in the opposite order."""
    k = points.shape[1]
    idx = np.clip(count[:, None] - 1 - np.arange(k)[None, :], 0, k - 1)
    out = points[np.arange(len(count))[:, None], idx]
    out[np.arange(k)[None, :] >= count[:, None]] = 0.0
    return out


def drop_repeated(points, count, eps):
    """Corners closer than ``eps`` ``(n,)`` to the previous one (cyclically) removed, as
    ``polygon2d.drop_repeated_corners``; a polygon of no kept corner keeps its first."""
    n, k = count.shape[0], points.shape[1]
    if n == 0:
        return points, count
    prev = (np.arange(k)[None, :] - 1) % np.maximum(count, 1)[:, None]
    step = np.linalg.norm(points - points[np.arange(n)[:, None], prev], axis=2)
    valid = np.arange(k)[None, :] < count[:, None]
    keep = valid & (step > eps[:, None])
    none = ~keep.any(axis=1) & (count > 0)
    keep[none, 0] = True
    return _compact(points, keep)


def pad_corners(polygons, k):
    """Convex polygons ``(n, j, 2)`` with ``k >= j`` corners each, the last corner repeated:
    the same polygons, whose repeated corners make edges of no length."""
    polygons = np.asarray(polygons, dtype=np.float64)
    j = polygons.shape[1]
    if j >= k:
        return polygons
    return np.concatenate([polygons, np.repeat(polygons[:, -1:], k - j, axis=1)], axis=1)


def triangle_areas(t):
    """Signed areas ``(t,)`` of triangles ``(t, 3, 2)``."""
    return 0.5 * ((t[:, 1, 0] - t[:, 0, 0]) * (t[:, 2, 1] - t[:, 0, 1])
                  - (t[:, 2, 0] - t[:, 0, 0]) * (t[:, 1, 1] - t[:, 0, 1]))


def split_units(base, base_count, shadows, shadow_unit, fragment_area):
    """Every unit's convex ``base`` polygon cut into lit and shadowed convex pieces by its
    shadow triangles, all units at once: ``polygon_db.split_by_shadows`` for a batch.

    Parameters
    ----------
    base : (u, k, 2) float64, base_count : (u,) int64
        One counter-clockwise convex polygon per unit (a receiver, or a cell of one).
    shadows : (t, j, 2) float64
        Convex shadows, in the order each unit applies them: triangles, or pieces of a
        merged outline with up to ``j`` corners, a repeated corner making an edge of no
        length (see :func:`pad_corners`).
    shadow_unit : (t,) int64
        The unit each shadow falls on.
    fragment_area : float
        Pieces below this fraction of their unit's area are slivers, merged into the
        piece beside them (see ``split_by_shadows``).

    Returns
    -------
    (lit points, lit count, lit unit), (shadowed points, shadowed count, shadowed unit)
        The points ``(c, 2)`` flat, polygon after polygon (see :func:`flatten`).
        Disjoint pieces covering each unit, unit by unit, cut in one compiled loop
        (:mod:`addon.core.split_kernel`), not one Python call per pair.
    """
    n_units = len(base_count)
    limit = fragment_area * np.maximum(np.abs(areas(base, base_count)), 1e-300)
    shadows = np.asarray(shadows, dtype=np.float64)
    shadows = shadows.reshape((-1,) + (shadows.shape[1:] if shadows.ndim == 3 else (3, 2)))
    j = shadows.shape[1]
    shadow_unit = np.asarray(shadow_unit, dtype=np.int64)
    s_area = full_areas(shadows)
    keep = np.abs(s_area) > limit[shadow_unit]
    shadows = np.where((s_area < 0)[:, None, None], shadows[:, ::-1], shadows)[keep]
    shadow_unit = shadow_unit[keep]
    # An edge of no length (a padded triangle's) neither keeps a piece out nor cuts one.
    edge_real = np.any(shadows[:, (np.arange(j) + 1) % j] != shadows, axis=2)
    order = np.argsort(shadow_unit, kind="stable")
    shadows, shadow_unit, edge_real = shadows[order], shadow_unit[order], edge_real[order]
    s_first = np.searchsorted(shadow_unit, np.arange(n_units + 1))
    from .split_kernel import split_all
    points, count, unit, lit = split_all(base, base_count, shadows, s_first, edge_real, limit)
    piece_of = np.repeat(lit, count)
    pts, cnt, unit_lit = points[piece_of], count[lit], unit[lit]
    dark_pts, dark_cnt, dark_unit = points[~piece_of], count[~lit], unit[~lit]
    unit = unit_lit
    # Wholly shadowed, though cut along the shadows' own edges: one piece, not dozens.
    whole = np.zeros(n_units, dtype=bool)
    whole[dark_unit] = True
    whole[unit] = False
    if whole.any():
        drop = whole[dark_unit]
        dark_pts = np.concatenate([dark_pts[~np.repeat(drop, dark_cnt)], flatten(base[whole], base_count[whole])])
        dark_cnt = np.concatenate([dark_cnt[~drop], base_count[whole]])
        dark_unit = np.concatenate([dark_unit[~drop], np.flatnonzero(whole)])
    return (pts, cnt, unit), (dark_pts, dark_cnt, dark_unit)


def flatten(points, count):
    """The corners ``(c, 2)`` of a batch, polygon after polygon (no padding)."""
    return points[_valid(count, points)]


def _valid(count, points):
    return np.arange(points.shape[1])[None, :] < count[:, None]


def _boxes(points, count):
    """Bounding boxes ``(lo (n, 2), hi (n, 2))`` of a batch."""
    valid = _valid(count, points)[:, :, None]
    return (np.where(valid, points, np.inf).min(axis=1, initial=np.inf),
            np.where(valid, points, -np.inf).max(axis=1, initial=-np.inf))
