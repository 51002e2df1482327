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
    h = hull.shape[1]
    for i in range(h):
        points, count = half_plane(points, count, hull[:, i], hull[:, (i + 1) % h])
    return points, count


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
        Disjoint pieces covering each unit.  Round r applies every unit's r-th shadow to
        all of that unit's current lit pieces in one set of array steps, so the work in
        Python is one round per shadow of the unit with the most, not one per pair.
    """
    n_units = len(base_count)
    limit = fragment_area * np.maximum(np.abs(areas(base, base_count)), 1e-300)
    shadows = np.asarray(shadows, dtype=np.float64)
    shadows = shadows.reshape((-1,) + (shadows.shape[1:] if shadows.ndim == 3 else (3, 2)))
    j = shadows.shape[1]
    shadow_unit = np.asarray(shadow_unit, dtype=np.int64)
    s_area = areas(shadows, np.full(len(shadows), j, dtype=np.int64))
    keep = np.abs(s_area) > limit[shadow_unit]
    shadows = np.where((s_area < 0)[:, None, None], shadows[:, ::-1], shadows)[keep]
    shadow_unit = shadow_unit[keep]
    # An edge of no length (a padded triangle's) neither keeps a piece out nor cuts one.
    edge_real = np.any(shadows[:, (np.arange(j) + 1) % j] != shadows, axis=2)
    order = np.argsort(shadow_unit, kind="stable")
    shadows, shadow_unit = shadows[order], shadow_unit[order]
    first = np.searchsorted(shadow_unit, np.arange(n_units))
    rank = np.arange(len(shadow_unit)) - first[shadow_unit]
    by_rank = np.argsort(rank, kind="stable")
    rank_start = np.searchsorted(rank[by_rank], np.arange(int(rank.max(initial=-1)) + 2))

    alive = base_count >= 3
    pts, cnt, unit = base[alive], base_count[alive], np.flatnonzero(alive)
    lo, hi = _boxes(pts, cnt)
    shadow_count = np.bincount(shadow_unit, minlength=n_units)
    dark, dark_unit, done = [], [], []
    s_of_unit = np.full(n_units, -1, dtype=np.int64)
    for r in range(len(rank_start) - 1):
        # Pieces of units with no shadow left are final: out of the rounds' arrays.
        over = shadow_count[unit] <= r
        if over.any():
            done.append((flatten(pts[over], cnt[over]), cnt[over], unit[over]))
            pts, cnt, unit, lo, hi = pts[~over], cnt[~over], unit[~over], lo[~over], hi[~over]
            # One piece of many corners must not widen every later round's arrays.
            pts = pts[:, :max(3, int(cnt.max(initial=0)))]
        now = by_rank[rank_start[r]:rank_start[r + 1]]
        s_of_unit[shadow_unit[now]] = now
        s_idx = s_of_unit[unit]
        s_of_unit[shadow_unit[now]] = -1
        cand = np.flatnonzero(s_idx >= 0)
        if not len(cand):
            continue
        s_id = s_idx[cand]
        s = shadows[s_id]
        near = np.all(hi[cand] > s.min(axis=1), axis=1) & np.all(lo[cand] < s.max(axis=1), axis=1)
        cand, s, s_id = cand[near], s[near], s_id[near]
        if not len(cand):
            continue
        # A piece wholly outside one of the shadow's edges is untouched.
        edge_a, edge_b = s, s[:, (np.arange(j) + 1) % j]
        edge_n = np.stack([edge_b[..., 1] - edge_a[..., 1], edge_a[..., 0] - edge_b[..., 0]], axis=2)
        edge_c = np.einsum("ced,ced->ce", edge_n, edge_a)
        values = np.einsum("ckd,ced->cke", pts[cand], edge_n) - edge_c[:, None, :]
        outside = (np.all((values >= 0) | ~_valid(cnt[cand], pts)[:, :, None], axis=1) & edge_real[s_id]).any(axis=1)
        cand, s, s_id = cand[~outside], s[~outside], s_id[~outside]
        if not len(cand):
            continue
        inside, inside_cnt = to_convex(pts[cand], cnt[cand], s)
        cut = (inside_cnt >= 3) & (areas(inside, inside_cnt) > limit[unit[cand]])
        cand, s, s_id = cand[cut], s[cut], s_id[cut]
        if not len(cand):
            continue
        rest, rest_cnt, rest_unit = pts[cand], cnt[cand], unit[cand]
        added = []
        # The lit part is outside each edge in turn, inside the earlier ones; a sliver
        # outside an edge is not cut off but stays with the shadow.
        for i in range(j):
            a, b = s[:, i], s[:, (i + 1) % j]
            out, out_cnt = half_plane(rest, rest_cnt, b, a)
            good = edge_real[s_id, i] & (out_cnt >= 3) & (areas(out, out_cnt) > limit[rest_unit])
            added.append((out[good], out_cnt[good], rest_unit[good]))
            inner, inner_cnt = half_plane(rest, rest_cnt, a, b)
            k = max(rest.shape[1], inner.shape[1])
            rest = np.where(good[:, None, None], pad(inner, k), pad(rest, k))
            rest_cnt = np.where(good, inner_cnt, rest_cnt)
        dark.append((flatten(rest, rest_cnt), rest_cnt))
        dark_unit.append(rest_unit)
        kept = np.ones(len(cnt), dtype=bool)
        kept[cand] = False
        add_pts, add_cnt = concat([(p, c) for p, c, _ in added])
        add_lo, add_hi = _boxes(add_pts, add_cnt)
        pts, cnt = concat([(pts[kept], cnt[kept]), (add_pts, add_cnt)])
        unit = np.concatenate([unit[kept]] + [u for _, _, u in added])
        lo, hi = np.concatenate([lo[kept], add_lo]), np.concatenate([hi[kept], add_hi])
    done.append((flatten(pts, cnt), cnt, unit))
    pts = np.concatenate([p for p, _, _ in done]).reshape(-1, 2)
    cnt = np.concatenate([c for _, c, _ in done]).astype(np.int64)
    unit = np.concatenate([u for _, _, u in done]).astype(np.int64)
    dark_pts = np.concatenate([p for p, _ in dark]).reshape(-1, 2) if dark else np.zeros((0, 2))
    dark_cnt = np.concatenate([c for _, c in dark]).astype(np.int64) if dark else np.zeros(0, np.int64)
    dark_unit = np.concatenate(dark_unit).astype(np.int64) if dark_unit else np.zeros(0, dtype=np.int64)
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
