"""The polygon database's shadows arranged for the batched cut: each receiver's plane
frame, its shadow triangles in that frame (cut down where enormous; settled, or merged
into their union's convex pieces, from their 2-chain: :mod:`addon.core.batch_union`), and
the quadtree cells a receiver under many shadows is cut in."""
import numpy as np

from . import batch_clip as bc
from .batch_union import boundary_chain, chain_meets, chain_pieces, chain_winding, counter_clockwise

#: A receiver with more shadow triangles than this is cut cell by cell (see split_in_cells).
CELL_SHADOWS = 48
#: A receiver with at least this many shadow triangles may have them merged into their
#: union's pieces (fewer, larger shadows cut it into fewer fragments); below it, the
#: merge would cost more than it saves.
MERGE_SHADOWS = 32
#: A receiver with at least this many shadow triangles is first tested for lying wholly
#: inside their union or wholly outside it (:func:`_merged`), and then not cut at all.
SETTLE_SHADOWS = 2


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
    """The shadow triangles ``flat`` ``(t, 3, 2)`` on receivers ``unit`` ``(t,)`` made ready
    for the cut, for all receivers at once: those of enormous extent cut to a box round
    their receiver; the others, on a receiver under
    :data:`SETTLE_SHADOWS` or more, settled or merged by :func:`_merged`.  Returns
    ``(shadows (t', 4, 2), unit (t',))``, convex and counter-clockwise (a triangle's last
    corner repeated), in receiver order."""
    valid = np.arange(base.shape[1])[None, :] < base_count[:, None]
    lo = np.where(valid[:, :, None], base, np.inf).min(axis=1)
    hi = np.where(valid[:, :, None], base, -np.inf).max(axis=1)
    size = (hi - lo).max(axis=1)
    size = np.where(size > 0, size, 1.0)
    # Column by column: reductions over the short middle axis were seconds on a scan.
    extent = np.maximum(np.maximum(flat[:, 0], flat[:, 1]), flat[:, 2]) - np.minimum(np.minimum(flat[:, 0], flat[:, 1]),
                                                                                     flat[:, 2])
    huge = np.maximum(extent[:, 0], extent[:, 1]) > 4.0 * size[unit]
    parts, part_unit, part_phase = [], [], []
    small = np.flatnonzero(~huge)
    order = small[np.argsort(unit[small], kind="stable")]
    counts = np.bincount(unit[order], minlength=len(base_count))
    many = counts[unit[order]] >= SETTLE_SHADOWS
    parts.append(bc.pad_corners(flat[order[~many]], 4))
    part_unit.append(unit[order[~many]])
    part_phase.append(np.zeros(int((~many).sum()), dtype=np.int64))
    pieces, piece_unit = _merged(flat[order[many]], unit[order[many]], base, base_count, lo, hi, size, tol)
    parts.append(pieces)
    part_unit.append(piece_unit)
    part_phase.append(np.zeros(len(piece_unit), dtype=np.int64))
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
            parts.append(bc.pad_corners(np.stack([piece[fan, 0], piece[fan, i], piece[fan, i + 1]], axis=1), 4))
            part_unit.append(r[fan])
            part_phase.append(np.ones(int(fan.sum()), dtype=np.int64))
    triangles = np.concatenate(parts).reshape(-1, 4, 2)
    units, phase = np.concatenate(part_unit), np.concatenate(part_phase)
    order = np.lexsort((phase, units))
    return triangles[order], units[order]


#: A receiver's shadows are merged into their union's pieces when their 2-chain keeps at
#: most this share of their edges (the rest cancel in pairs, as a mesh's shadow keeps
#: its outline): a ground under a model (Spot: 3%, the bunny: 4%).  Shadows of many
#: layers crossing each other (an open scan's self-shadows: 33%) cut into about as many
#: pieces as they are triangles, and the union would cost more than it saves.
MERGE_EDGES = 0.25


def _merged(triangles, unit, base, base_count, lo, hi, size, tol):
    """Shadow triangles ``(t, 3, 2)`` of receivers under many, merged: a receiver that no
    edge of its shadows' 2-chain enters is wholly in their union (one shadow, its box) or
    wholly out of it (none); the others' shadows become their union's convex pieces
    (:func:`addon.core.batch_union.chain_pieces`) where the chain is short, else stay as
    they are.  Returns ``(shadows (s, 4, 2), unit (s,))``."""
    triangles, unit = counter_clockwise(triangles, unit)
    edges, e_unit = boundary_chain(triangles, unit)
    n = len(base_count)
    meets = chain_meets(edges, e_unit, base, base_count, size, tol)
    under = np.zeros(n, dtype=bool)
    under[unit] = True
    valid = np.arange(base.shape[1])[None, :] < base_count[:, None]
    centre = np.where(valid[:, :, None], base, 0.0).sum(axis=1) / np.maximum(base_count, 1)[:, None]
    covered = under & ~meets & (chain_winding(centre, edges, e_unit) > 0)
    partial = under & meets
    short = np.bincount(e_unit, minlength=n) <= MERGE_EDGES * 3 * np.bincount(unit, minlength=n)
    merge = partial & short & (np.bincount(unit, minlength=n) >= MERGE_SHADOWS)
    pieces, piece_unit = chain_pieces(edges[merge[e_unit]], e_unit[merge[e_unit]], size, tol)
    kept = partial[unit] & ~merge[unit]
    dark = np.flatnonzero(covered)
    d_lo, d_hi = lo[dark] - size[dark, None], hi[dark] + size[dark, None]
    box = np.stack([d_lo, np.stack([d_hi[:, 0], d_lo[:, 1]], 1), d_hi, np.stack([d_lo[:, 0], d_hi[:, 1]], 1)], 1)
    shadows = np.concatenate([box, pieces, bc.pad_corners(triangles[kept], 4)])
    owner = np.concatenate([dark, piece_unit, unit[kept]])
    order = np.argsort(owner, kind="stable")
    return shadows[order], owner[order]


#: How often a cell under too many shadows is split in four, at most.
CELL_DEPTH = 7
#: A cell is split only when its four quarters together meet at most this many times
#: as many shadows as it does (each shadow, on average, in at most two of them).
CELL_SPREAD = 2.0


def _rect_and_shadows(lo, hi, shadows):
    """For pairs of rectangles ``lo``, ``hi`` ``(p, 2)`` and convex counter-clockwise
    shadows ``(p, j, 2)``: whether the shadow meets the rectangle's inside, and whether
    the rectangle lies wholly inside the shadow, ``((p,) bool, (p,) bool)``."""
    if not len(lo):
        return np.zeros(0, dtype=bool), np.zeros(0, dtype=bool)
    j = shadows.shape[1]
    # Loops over the few corners and edges, on (p,) columns: far quicker in numpy than
    # reductions over short middle axes.
    xs = (lo[:, 0], hi[:, 0], hi[:, 0], lo[:, 0])
    ys = (lo[:, 1], lo[:, 1], hi[:, 1], hi[:, 1])
    inside = np.ones(len(lo), dtype=bool)
    apart = np.zeros(len(lo), dtype=bool)
    s_lo, s_hi = shadows[:, 0].copy(), shadows[:, 0].copy()
    for e in range(j):
        ax, ay = shadows[:, e, 0], shadows[:, e, 1]
        bx, by = shadows[:, (e + 1) % j, 0], shadows[:, (e + 1) % j, 1]
        np.minimum(s_lo, shadows[:, e], out=s_lo)
        np.maximum(s_hi, shadows[:, e], out=s_hi)
        dx, dy = bx - ax, by - ay
        real = (dx != 0) | (dy != 0)
        out_all = real.copy()
        for x, y in zip(xs, ys):
            cross = dx * (y - ay) - dy * (x - ax)
            inside &= (cross >= 0) | ~real
            out_all &= cross <= 0
        apart |= out_all
    boxes = (hi[:, 0] > s_lo[:, 0]) & (hi[:, 1] > s_lo[:, 1]) & (lo[:, 0] < s_hi[:, 0]) & (lo[:, 1] < s_hi[:, 1])
    return boxes & ~apart, inside


def cell_units(base, base_count, shadows, shadow_unit, tol):
    """Units for the batch split: each receiver with more than :data:`CELL_SHADOWS`
    shadows cut into convex cells of a quadtree over its box, split where more than
    that many shadows meet a cell (up to :data:`CELL_DEPTH` times) and its quarters
    part them (:data:`CELL_SPREAD`), each cell meeting only the shadows over it (no edge
    of either separating them), and a cell inside one of its shadows keeping that one
    alone, so a piece is cut by a few dozen shadows rather than by every shadow of a
    ground (see :func:`split_in_cells`; the grid's cuts are closed again by the mesh's
    T-junction repair).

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
        for _ in range(CELL_DEPTH + 1):
            # Only cells under many shadows are looked at again (the others are final).
            heavy_cell = np.bincount(pair_cell, minlength=len(lo)) > CELL_SHADOWS
            look = np.flatnonzero(heavy_cell[pair_cell])
            meets, inside = _rect_and_shadows(lo[pair_cell[look]], hi[pair_cell[look]], shadows[pair_shadow[look]])
            # A cell inside one of its shadows is wholly shadowed: that shadow alone says so.
            first_inside = np.full(len(lo), len(pair_cell), dtype=np.int64)
            np.minimum.at(first_inside, pair_cell[look[inside]], look[inside])
            whole = first_inside < len(pair_cell)
            keep_pair = np.ones(len(pair_cell), dtype=bool)
            keep_pair[look] = meets
            keep_pair &= ~whole[pair_cell] | (np.arange(len(pair_cell)) == first_inside[pair_cell])
            pair_shadow, pair_cell = pair_shadow[keep_pair], pair_cell[keep_pair]
            count = np.bincount(pair_cell, minlength=len(lo))
            look = np.flatnonzero(count[pair_cell] > CELL_SHADOWS)
            mid = 0.5 * (lo + hi)
            quarters = []
            for q in range(4):
                right, top = q & 1, q >> 1
                c_lo = np.stack([np.where(right, mid[:, 0], lo[:, 0]), np.where(top, mid[:, 1], lo[:, 1])], axis=1)
                c_hi = np.stack([np.where(right, hi[:, 0], mid[:, 0]), np.where(top, hi[:, 1], mid[:, 1])], axis=1)
                m = np.zeros(len(pair_cell), dtype=bool)
                m[look] = _rect_and_shadows(c_lo[pair_cell[look]], c_hi[pair_cell[look]], shadows[pair_shadow[look]])[0]
                quarters.append((c_lo, c_hi, m))
            # Split where that parts the shadows: shadows as large as the cell would each
            # go to every quarter, and a deeper quadtree would only multiply them.
            spread = sum(np.bincount(pair_cell[m], minlength=len(lo)) for _, _, m in quarters)
            split = (count > CELL_SHADOWS) & (spread <= CELL_SPREAD * count)
            if not split.any() or _ == CELL_DEPTH:
                break
            stay = np.flatnonzero(~split)
            parent = np.flatnonzero(split)
            new_lo, new_hi, new_receiver = [lo[stay]], [hi[stay]], [receiver[stay]]
            index = np.full(len(lo), -1, dtype=np.int64)
            index[stay] = np.arange(len(stay))
            child_index = np.full(len(lo), -1, dtype=np.int64)
            child_index[parent] = np.arange(len(parent))
            staying = ~split[pair_cell]
            moved_shadow, moved_cell = [pair_shadow[staying]], [index[pair_cell[staying]]]
            first = len(stay)
            for q, (c_lo, c_hi, m) in enumerate(quarters):
                new_lo.append(c_lo[parent])
                new_hi.append(c_hi[parent])
                new_receiver.append(receiver[parent])
                m = m & ~staying
                moved_shadow.append(pair_shadow[m])
                moved_cell.append(first + q * len(parent) + child_index[pair_cell[m]])
            lo, hi, receiver = np.concatenate(new_lo), np.concatenate(new_hi), np.concatenate(new_receiver)
            pair_shadow, pair_cell = np.concatenate(moved_shadow), np.concatenate(moved_cell)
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
    return (points, count, np.concatenate(unit_receiver), np.concatenate(out_shadows).reshape((-1,) + shadows.shape[1:]),
            np.concatenate(out_unit))
