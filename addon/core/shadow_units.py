"""The polygon database's shadows arranged for the batched cut: each receiver's plane
frame, its shadow triangles in that frame (cut down where enormous, merged into their
outline where many), and the quadtree cells a receiver under many shadows is cut in."""
import numpy as np

from . import batch_clip as bc
from .polygon2d import drop_repeated_corners, is_simple, signed_area, triangulate
from .silhouette import boundary_edges, chain_loops
from .tolerance import TOL, Tolerance

#: A receiver with more shadow triangles than this is cut cell by cell (see split_in_cells).
CELL_SHADOWS = 48


def merge_shadows(triangles, tol: Tolerance = TOL, scale=None):
    """Shadow triangles ``(k, 3, 2)`` on one plane merged into fewer triangles covering the
    same union: the boundary of the counter-clockwise triangles taken as a 2-chain, chained
    into loops (as the ground-plane method does), each simple loop triangulated.  Where the
    outline is not a set of simple counter-clockwise loops the triangles stay as they are.

    ``scale`` is the size of the receiver: corners closer than its clip tolerance are one.
    (Not the shadows' own size: a shadower almost level with a point light throws a shadow
    of enormous extent, which must not make the receiver's corners merge.)

    Returns a list of ``(3, 2)`` triangles.
    """
    if len(triangles) < 3:
        return list(triangles)
    area = (triangles[:, 1, 0] - triangles[:, 0, 0]) * (triangles[:, 2, 1] - triangles[:, 0, 1]) \
        - (triangles[:, 2, 0] - triangles[:, 0, 0]) * (triangles[:, 1, 1] - triangles[:, 0, 1])
    triangles = np.where((area < 0)[:, None, None], triangles[:, ::-1], triangles)
    if scale is None:
        scale = float(np.ptp(triangles.reshape(-1, 2), axis=0).max())
    scale = scale or 1.0
    # Corners computed from the same caster vertex coincide bit for bit; weld them.
    points, inverse = np.unique(triangles.reshape(-1, 2), axis=0, return_inverse=True)
    faces = inverse.reshape(-1, 3)
    faces = faces[(faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])]
    loops = chain_loops(boundary_edges(faces, len(points)), len(points))
    if loops is None:
        return list(triangles)
    merged = []
    for loop in loops:
        poly = drop_repeated_corners(points[loop], tol.clip * scale)
        if len(poly) < 3:
            continue
        if signed_area(poly) < 0:
            return list(triangles)
        if _convex(poly):
            # A convex outline (a ball's shadow) is its own fan; no ears to search for.
            merged.extend(np.stack([np.repeat(poly[:1], len(poly) - 2, axis=0), poly[1:-1], poly[2:]], axis=1))
            continue
        if not is_simple(poly, tol):
            return list(triangles)
        merged.extend(poly[t] for t in triangulate(poly, tol))
    return merged


def _convex(poly):
    """True when the closed polyline ``poly`` ``(k, 2)`` turns left (or goes straight) at
    every corner and once round in all: a convex, simple polygon."""
    edge = np.roll(poly, -1, axis=0) - poly
    following = np.roll(edge, -1, axis=0)
    cross = edge[:, 0] * following[:, 1] - edge[:, 1] * following[:, 0]
    dot = np.einsum("ij,ij->i", edge, following)
    turn = np.arctan2(cross, dot)
    return bool(np.all(turn >= 0.0) and abs(turn.sum() - 2.0 * np.pi) < 1e-6)


#: A receiver with at least this many shadow triangles has them merged into their
#: outline first (fewer, larger shadows cut it into fewer fragments); below it, the
#: merge would cost more than it saves.
MERGE_SHADOWS = 32


def plane_frames(toward, points):
    """Each receiver's plane frame, as ``geometry.Plane`` builds it, for all at once:
    ``(origin (r, 3), u (r, 3), v (r, 3))`` from normals ``toward`` ``(r, 3)`` and a point
    of each plane ``points`` ``(r, 3)``."""
    n = toward / np.linalg.norm(toward, axis=1, keepdims=True)
    offset = np.einsum("ij,ij->i", n, points)
    nx, ny, nz = n[:, 0], n[:, 1], n[:, 2]
    zero = np.zeros_like(nx)
    u = np.where((np.abs(nx) < 0.9)[:, None], np.stack([zero, -nz, ny], 1), np.stack([nz, zero, -nx], 1))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = np.stack([ny * u[:, 2] - nz * u[:, 1], nz * u[:, 0] - nx * u[:, 2], nx * u[:, 1] - ny * u[:, 0]], 1)
    return n * offset[:, None], u, v


def in_frames(frames, which, points):
    """``points`` ``(t, j, 3)`` in the frames ``which`` ``(t,)``: ``(t, j, 2)``."""
    origin, u, v = (f[which][:, None, :] for f in frames)
    d = points - origin
    return np.stack([np.einsum("tjk,tjk->tj", d, np.broadcast_to(u, d.shape)),
                     np.einsum("tjk,tjk->tj", d, np.broadcast_to(v, d.shape))], axis=2)


def receiver_shadows(flat, unit, base, base_count, tol):
    """The shadow triangles ``flat`` ``(t, 3, 2)`` on receivers ``unit`` ``(t,)``, as
    ``polygon_db.bounded_shadows`` leaves them, for all receivers: those of enormous extent cut
    to a box round their receiver, the others merged into outlines where a receiver has
    many.  Returns ``(triangles (t', 3, 2), unit (t',))`` in each receiver's order."""
    valid = np.arange(base.shape[1])[None, :] < base_count[:, None]
    lo = np.where(valid[:, :, None], base, np.inf).min(axis=1)
    hi = np.where(valid[:, :, None], base, -np.inf).max(axis=1)
    size = (hi - lo).max(axis=1)
    size = np.where(size > 0, size, 1.0)
    huge = np.ptp(flat, axis=1).max(axis=1) > 4.0 * size[unit]
    parts, part_unit, part_phase = [], [], []
    small = np.flatnonzero(~huge)
    order = small[np.argsort(unit[small], kind="stable")]
    counts = np.bincount(unit[order], minlength=len(base_count))
    many = counts[unit[order]] >= MERGE_SHADOWS
    parts.append(flat[order[~many]])
    part_unit.append(unit[order[~many]])
    part_phase.append(np.zeros(int((~many).sum()), dtype=np.int64))
    merging = order[many]
    for r in np.unique(unit[merging]):
        merged = merge_shadows(flat[merging[unit[merging] == r]], tol, float(size[r]))
        if merged:
            parts.append(np.array(merged, dtype=np.float64).reshape(-1, 3, 2))
            part_unit.append(np.full(len(merged), r, dtype=np.int64))
            part_phase.append(np.zeros(len(merged), dtype=np.int64))
    big = np.flatnonzero(huge)
    if len(big):
        r = unit[big]
        t = flat[big]
        t = np.where((bc.triangle_areas(t) < 0)[:, None, None], t[:, ::-1], t)
        blo, bhi = lo[r] - size[r, None], hi[r] + size[r, None]
        box = np.stack([blo, np.stack([bhi[:, 0], blo[:, 1]], 1), bhi, np.stack([blo[:, 0], bhi[:, 1]], 1)], 1)
        piece, count = bc.to_convex(t, np.full(len(t), 3, dtype=np.int64), box)
        piece, count = bc.drop_repeated(piece, count, tol.clip * size[r])
        for i in range(1, piece.shape[1] - 1):
            fan = count > i + 1
            parts.append(np.stack([piece[fan, 0], piece[fan, i], piece[fan, i + 1]], axis=1))
            part_unit.append(r[fan])
            part_phase.append(np.ones(int(fan.sum()), dtype=np.int64))
    triangles = np.concatenate(parts).reshape(-1, 3, 2)
    units, phase = np.concatenate(part_unit), np.concatenate(part_phase)
    order = np.lexsort((phase, units))
    return triangles[order], units[order]


#: How often a cell under too many shadows is split in four, at most.
CELL_DEPTH = 7


def cell_units(base, base_count, shadows, shadow_unit, tol):
    """Units for the batch split: each receiver with more than :data:`CELL_SHADOWS`
    shadows cut into convex cells of a quadtree over its box, split where more than
    that many shadows' boxes meet a cell (up to :data:`CELL_DEPTH` times), each cell
    meeting only the shadows over it, so a piece is cut by a few dozen shadows rather
    than by every shadow of a ground (see :func:`split_in_cells`; the grid's cuts are
    closed again by the mesh's T-junction repair).  A cell is split only where that
    lowers the work (see the loop): not where its shadows reach across it.

    Returns ``(points, count, receiver of each unit, shadows, unit of each shadow)``.
    """
    counts = np.bincount(shadow_unit, minlength=len(base_count))
    heavy = counts > CELL_SHADOWS
    keep = ~heavy[shadow_unit]
    ids = np.flatnonzero(~heavy)
    renumber = np.full(len(base_count), -1, dtype=np.int64)
    renumber[ids] = np.arange(len(ids))
    units, unit_receiver = [(base[ids], base_count[ids])], [ids]
    out_shadows, out_unit = [shadows[keep]], [renumber[shadow_unit[keep]]]
    cells_of = np.flatnonzero(heavy)
    if len(cells_of):
        lo, hi = bc._boxes(base[cells_of], base_count[cells_of])
        receiver = cells_of
        slot = np.full(len(base_count), -1, dtype=np.int64)
        slot[cells_of] = np.arange(len(cells_of))
        pair_shadow = np.flatnonzero(~keep)
        pair_cell = slot[shadow_unit[pair_shadow]]
        s_lo, s_hi = shadows.min(axis=1), shadows.max(axis=1)
        final = np.zeros(len(lo), dtype=bool)
        depth = 0
        while depth < CELL_DEPTH:
            count = np.bincount(pair_cell, minlength=len(lo))
            split = (count > CELL_SHADOWS) & ~final
            if not split.any():
                break
            parent = np.flatnonzero(split)
            mid = 0.5 * (lo[parent] + hi[parent])
            child_index = np.full(len(lo), -1, dtype=np.int64)
            child_index[parent] = np.arange(len(parent))
            inner = split[pair_cell]
            p_shadow, p_parent = pair_shadow[inner], child_index[pair_cell[inner]]
            quadrants = []
            for q in range(4):
                right, top = q & 1, q >> 1
                c_lo = np.stack([np.where(right, mid[:, 0], lo[parent, 0]),
                                 np.where(top, mid[:, 1], lo[parent, 1])], axis=1)
                c_hi = np.stack([np.where(right, hi[parent, 0], mid[:, 0]),
                                 np.where(top, hi[parent, 1], mid[:, 1])], axis=1)
                meets = np.all(s_lo[p_shadow] < c_hi[p_parent], axis=1) & np.all(s_hi[p_shadow] > c_lo[p_parent],
                                                                                   axis=1)
                quadrants.append((c_lo, c_hi, meets))
            # A split pays only where the children's work (shadows x shadows, as a cut
            # goes) is less than the cell's: shadows that reach across the cell (long
            # slivers, the overlapping shadows of a text's letters on their own walls)
            # follow it into every child, and splitting those cells again and again
            # multiplied the pairs by up to four at each level, to gigabytes.  Such a
            # cell is cut as it is.
            work = sum(np.bincount(p_parent[m], minlength=len(parent)) ** 2 for _, _, m in quadrants)
            pays = work < count[parent] ** 2
            if not pays.all():
                final[parent[~pays]] = True
                continue
            stay = np.flatnonzero(~split)
            new_lo, new_hi, new_receiver = [lo[stay]], [hi[stay]], [receiver[stay]]
            index = np.full(len(lo), -1, dtype=np.int64)
            index[stay] = np.arange(len(stay))
            moved_shadow, moved_cell = [pair_shadow[~split[pair_cell]]], [index[pair_cell[~split[pair_cell]]]]
            first = len(stay)
            for q, (c_lo, c_hi, meets) in enumerate(quadrants):
                new_lo.append(c_lo)
                new_hi.append(c_hi)
                new_receiver.append(receiver[parent])
                moved_shadow.append(p_shadow[meets])
                moved_cell.append(first + q * len(parent) + p_parent[meets])
            lo, hi, receiver = np.concatenate(new_lo), np.concatenate(new_hi), np.concatenate(new_receiver)
            pair_shadow, pair_cell = np.concatenate(moved_shadow), np.concatenate(moved_cell)
            final = np.concatenate([final[stay], np.zeros(4 * len(parent), dtype=bool)])
            depth += 1
        rect = np.stack([lo, np.stack([hi[:, 0], lo[:, 1]], 1), hi, np.stack([lo[:, 0], hi[:, 1]], 1)], axis=1)
        piece, count = bc.to_convex(base[receiver], base_count[receiver], rect)
        limits = tol.fragment_area * np.abs(bc.areas(base[receiver], base_count[receiver]))
        good = (count >= 3) & (bc.areas(piece, count) > limits)
        number = np.full(len(good), -1, dtype=np.int64)
        number[good] = len(ids) + np.arange(int(good.sum()))
        units.append((piece[good], count[good]))
        unit_receiver.append(receiver[good])
        order = np.lexsort((pair_shadow, pair_cell))
        pair_shadow, pair_cell = pair_shadow[order], pair_cell[order]
        live = good[pair_cell]
        out_shadows.append(shadows[pair_shadow[live]])
        out_unit.append(number[pair_cell[live]])
    points, count = bc.concat(units)
    return (points, count, np.concatenate(unit_receiver), np.concatenate(out_shadows).reshape(-1, 3, 2),
            np.concatenate(out_unit))
