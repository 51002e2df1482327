"""The shadow polygon database (lesson section 1.3.4; Atherton, Weiler and Greenberg):
every receiver polygon cut, exactly, into the fragments the light sees (the lit set L)
and the rest (the shadowed set U = P - L), reusable for any viewpoint.

The clipping happens in each receiver's own plane, against the shadows its candidate
shadowers throw on that plane: the same projection from the light as clipping in the
light's projection, since the map between the two planes keeps lines and containment.
"""
from dataclasses import dataclass

import numpy as np

from . import batch_clip as bc
from .angular import ShadowPairs
from .closed_objects import closed_objects
from .geometry import Light, Plane
from .polygon2d import (clip_half_plane, clip_to_convex, drop_repeated_corners, is_simple, signed_area,
                        split_by_linear, triangulate)
from .silhouette import boundary_edges, chain_loops
from .scanline import shadows_on_receiver_planes
from .tolerance import TOL, Tolerance


@dataclass
class Fragments:
    """Convex fragments of the receivers: ``points`` ``(c, 3) float64`` their corners in
    world space, fragment after fragment, ``sizes`` ``(f,) int64`` how many each has,
    ``face`` ``(f,) int64`` the receiver each came from, and ``lit`` ``(f,) bool``."""

    points: np.ndarray
    sizes: np.ndarray
    face: np.ndarray
    lit: np.ndarray

    @property
    def polygons(self):
        """The fragments as a list of ``(k, 3) float64`` corner arrays."""
        return np.split(self.points, np.cumsum(self.sizes)[:-1]) if len(self.sizes) else []

    def select(self, indices):
        """The fragments at ``indices`` ``(k,) int64``."""
        indices = np.asarray(indices, dtype=np.int64)
        starts = np.cumsum(self.sizes) - self.sizes
        sizes = self.sizes[indices]
        corner = np.repeat(starts[indices] - np.cumsum(sizes) + sizes, sizes) + np.arange(int(sizes.sum()))
        return Fragments(self.points[corner], sizes, self.face[indices], self.lit[indices])


def split_by_shadows(receiver, shadows, tol: Tolerance = TOL):
    """Cut a convex polygon into lit and shadowed convex pieces.

    Parameters
    ----------
    receiver : (k, 2) float64
        A counter-clockwise convex polygon.
    shadows : list of (3, 2) float64
        Shadow triangles on its plane, in the same 2-D frame.

    Returns
    -------
    lit, shadowed : list of (j, 2) float64
        Convex, counter-clockwise, disjoint, covering the receiver.  No piece has less
        than ``tol.fragment_area`` of the receiver's area: such a sliver is merged into
        the piece beside it (a shadow sliver into the lit piece round it, a lit sliver
        into the shadow), so the pieces still cover the receiver without a crack.
    """
    total = abs(signed_area(receiver))
    limit = tol.fragment_area * max(total, 1e-300)
    lit, shadowed = [receiver], []
    # The lit pieces' boxes, kept beside them, so that each shadow skips the pieces it
    # cannot touch in one array test instead of one per piece.
    boxes = np.array([[receiver.min(axis=0), receiver.max(axis=0)]])
    for s in shadows:
        s = np.asarray(s, dtype=np.float64)
        area = signed_area(s)
        if abs(area) <= limit:
            continue
        if area < 0:
            s = s[::-1]
        lo, hi = s.min(axis=0), s.max(axis=0)
        near = np.flatnonzero(np.all(boxes[:, 1] > lo, axis=1) & np.all(boxes[:, 0] < hi, axis=1))
        if not len(near):
            continue
        # Each edge's outward test as a line equation, to reject pieces wholly outside one.
        edge_a, edge_b = s, s[[1, 2, 0]]
        edge_n = np.stack([edge_b[:, 1] - edge_a[:, 1], edge_a[:, 0] - edge_b[:, 0]], axis=1)
        edge_c = np.einsum("ij,ij->i", edge_n, edge_a)
        keep = np.ones(len(lit), dtype=bool)
        added = []
        for k in near:
            piece = lit[k]
            if np.any(np.all(piece @ edge_n.T - edge_c >= 0, axis=0)):
                continue
            inside = clip_to_convex(piece, s)
            if len(inside) < 3 or signed_area(inside) <= limit:
                continue  # a sliver of shadow stays with the lit piece round it
            keep[k] = False
            # What is lit is the piece outside each edge of s in turn, inside the earlier
            # ones; a sliver outside an edge is not cut off but stays with the shadow.
            rest = piece
            for i in range(3):
                a, b = s[i], s[(i + 1) % 3]
                outside = clip_half_plane(rest, b, a)
                if len(outside) >= 3 and signed_area(outside) > limit:
                    added.append(outside)
                    rest = clip_half_plane(rest, a, b)
            shadowed.append(rest)
        if keep.all():
            continue
        lit = [p for p, kept in zip(lit, keep) if kept] + added
        new_boxes = np.array([[p.min(axis=0), p.max(axis=0)] for p in added]).reshape(-1, 2, 2)
        boxes = np.concatenate([boxes[keep], new_boxes])
    if shadowed and not lit:
        # Wholly shadowed, though cut along the shadows' own edges (a merged outline's
        # triangulation): one piece, not dozens.
        return [], [receiver]
    return lit, shadowed


#: A receiver with more shadow triangles than this is cut cell by cell (see split_in_cells).
CELL_SHADOWS = 48


def split_in_cells(receiver, shadows, tol: Tolerance = TOL):
    """:func:`split_by_shadows`, in a grid of cells when the shadows are many.

    Cutting a piece by each shadow in turn costs (shadows x pieces); a receiver under an
    open caster's unmerged shadow (hundreds of overlapping triangles) would take seconds.
    Cut into k x k convex cells first, each cell meets only the shadows over it, so the
    work falls by about k^2.  The cells' pieces together are the same L and U, with cuts
    along the grid lines too (the mesh's T-junction repair keeps those closed).
    """
    if len(shadows) <= CELL_SHADOWS:
        return split_by_shadows(receiver, shadows, tol)
    shadows = [np.asarray(t, dtype=np.float64) for t in shadows]
    k = int(min(16, np.ceil(np.sqrt(len(shadows) / CELL_SHADOWS * 4))))
    lo, hi = receiver.min(axis=0), receiver.max(axis=0)
    xs, ys = np.linspace(lo[0], hi[0], k + 1), np.linspace(lo[1], hi[1], k + 1)
    boxes = np.array([[t.min(axis=0), t.max(axis=0)] for t in shadows])
    limit = tol.fragment_area * abs(signed_area(receiver))
    lit, shadowed = [], []
    for i in range(k):
        for j in range(k):
            cell = np.array([[xs[i], ys[j]], [xs[i + 1], ys[j]], [xs[i + 1], ys[j + 1]], [xs[i], ys[j + 1]]])
            piece = clip_to_convex(receiver, cell)
            if len(piece) < 3 or signed_area(piece) <= limit:
                continue
            p_lo, p_hi = piece.min(axis=0), piece.max(axis=0)
            over = np.flatnonzero(np.all(boxes[:, 0] < p_hi, axis=1) & np.all(boxes[:, 1] > p_lo, axis=1))
            a, b = split_by_shadows(piece, [shadows[m] for m in over], tol)
            lit += a
            shadowed += b
    return lit, shadowed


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


def bounded_shadows(triangles, receiver, tol: Tolerance = TOL):
    """Shadow triangles ``(k, 3, 2)`` on a receiver's plane, merged where that is safe.

    A shadower almost level with a point light throws a shadow of enormous extent; cut
    such triangles down to a box around the receiver ``(r, 2)`` first, since clipping
    against corners a billion units away loses the receiver's precision.  The cut ones
    stay out of the merge (their cut edges no longer cancel against their neighbours').

    Returns a list of ``(3, 2)`` triangles covering the same part of the receiver.
    """
    if not len(triangles):
        return []
    lo, hi = receiver.min(axis=0), receiver.max(axis=0)
    size = float((hi - lo).max()) or 1.0
    lo, hi = lo - size, hi + size
    extent = np.ptp(triangles, axis=1).max(axis=1)
    huge = extent > 4.0 * size
    out = merge_shadows(triangles[~huge], tol, size)
    box = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
    for t in triangles[huge]:
        if signed_area(t) < 0:
            t = t[::-1]
        piece = drop_repeated_corners(clip_to_convex(t, box), tol.clip * size)
        out.extend(np.array([piece[0], piece[i], piece[i + 1]]) for i in range(1, len(piece) - 1))
    return out


#: Bytes the build holds at its peak per candidate pair and per triangle (measured on
#: the scale grid and the scans with tracemalloc; see docs/polygon-database.md).
BYTES_PER_PAIR = 1200
BYTES_PER_TRIANGLE = 6000


def estimated_bytes(n_triangles, n_pairs):
    """The build's peak memory, estimated before it starts, from the scene's triangles
    and the light-space index's candidate pairs."""
    return BYTES_PER_PAIR * int(n_pairs) + BYTES_PER_TRIANGLE * int(n_triangles)


#: A receiver with at least this many shadow triangles has them merged into their
#: outline first (fewer, larger shadows cut it into fewer fragments); below it, the
#: merge would cost more than it saves.
MERGE_SHADOWS = 32


def _frames(toward, points):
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


def _to_2d(frames, which, points):
    """``points`` ``(t, j, 3)`` in the frames ``which`` ``(t,)``: ``(t, j, 2)``."""
    origin, u, v = (f[which][:, None, :] for f in frames)
    d = points - origin
    return np.stack([np.einsum("tjk,tjk->tj", d, np.broadcast_to(u, d.shape)),
                     np.einsum("tjk,tjk->tj", d, np.broadcast_to(v, d.shape))], axis=2)


def _receiver_shadows(flat, unit, base, base_count, tol):
    """The shadow triangles ``flat`` ``(t, 3, 2)`` on receivers ``unit`` ``(t,)``, as
    :func:`bounded_shadows` leaves them, for all receivers: those of enormous extent cut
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


def _cells(base, base_count, shadows, shadow_unit, tol):
    """Units for the batch split: each receiver with more than :data:`CELL_SHADOWS`
    shadows cut into convex cells of a quadtree over its box, split where more than
    that many shadows' boxes meet a cell (up to :data:`CELL_DEPTH` times), each cell
    meeting only the shadows over it, so a piece is cut by a few dozen shadows rather
    than by every shadow of a ground (see :func:`split_in_cells`; the grid's cuts are
    closed again by the mesh's T-junction repair).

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
        for _ in range(CELL_DEPTH):
            split = np.bincount(pair_cell, minlength=len(lo)) > CELL_SHADOWS
            if not split.any():
                break
            stay = np.flatnonzero(~split)
            parent = np.flatnonzero(split)
            mid = 0.5 * (lo[parent] + hi[parent])
            new_lo, new_hi, new_receiver = [lo[stay]], [hi[stay]], [receiver[stay]]
            index = np.full(len(lo), -1, dtype=np.int64)
            index[stay] = np.arange(len(stay))
            moved_shadow, moved_cell = [pair_shadow[~split[pair_cell]]], [index[pair_cell[~split[pair_cell]]]]
            child_index = np.full(len(lo), -1, dtype=np.int64)
            child_index[parent] = np.arange(len(parent))
            inner = split[pair_cell]
            p_shadow, p_parent = pair_shadow[inner], child_index[pair_cell[inner]]
            first = len(stay)
            for q in range(4):
                right, top = q & 1, q >> 1
                c_lo = np.stack([np.where(right, mid[:, 0], lo[parent, 0]),
                                 np.where(top, mid[:, 1], lo[parent, 1])], axis=1)
                c_hi = np.stack([np.where(right, hi[parent, 0], mid[:, 0]),
                                 np.where(top, hi[parent, 1], mid[:, 1])], axis=1)
                new_lo.append(c_lo)
                new_hi.append(c_hi)
                new_receiver.append(receiver[parent])
                meets = np.all(s_lo[p_shadow] < c_hi[p_parent], axis=1) & np.all(s_hi[p_shadow] > c_lo[p_parent],
                                                                                   axis=1)
                moved_shadow.append(p_shadow[meets])
                moved_cell.append(first + q * len(parent) + p_parent[meets])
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
    return (points, count, np.concatenate(unit_receiver), np.concatenate(out_shadows).reshape(-1, 3, 2),
            np.concatenate(out_unit))


def polygon_database(vertices, faces, light: Light, pairs: ShadowPairs, receivers=None, owners=None,
                     corner_normals=None, tol: Tolerance = TOL, progress=None):
    """Lit and shadowed fragments of ``receivers`` (face indices; default all faces).

    Faces are two-sided: each is cut on the side the light is on, by the shadows of its
    candidate shadowers (``pairs``) on its plane.  With ``owners`` (the object of each
    face), a closed object the light is outside of shadows with the faces turned to the
    light alone (its back faces' shadows lie under the front faces'), which keeps its
    shadow one layer deep and lets the shadows merge into an outline, and its faces
    turned wholly from the light are wholly shadowed without any clipping (a ray from
    them toward the light runs into the object and must leave it through a light-facing
    face).  Turned to or from the light means out of the object, whatever the winding
    (:mod:`addon.core.closed_objects`); a light inside a closed object, or on its
    surface, takes the open path, where both sides of every face block.

    ``corner_normals`` ``(m, 3, 3)`` (the shading normals at each face's corners) model a
    smooth surface's terminator as a renderer shades it: where the shading normal turns
    from the light the fragment is shadowed, and where it still faces the light on a face
    near the terminator, the object's own nearby faces do not shadow it (Cycles lifts such
    points off the facets to the smooth surface for the shadow ray).

    The cutting runs for every receiver at once (:func:`batch_clip.split_units`); a
    receiver under many shadows is cut in cells.  ``progress(stage, fraction)``, when
    given, hears how far the build is.  Returns :class:`Fragments`.
    """
    report = progress or (lambda stage, fraction: None)
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    receivers = np.arange(len(faces)) if receivers is None else np.asarray(receivers, dtype=np.int64)
    tri = vertices[faces]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    winding = np.einsum("ij,ij->i", normals, light.directions_to_light(tri.mean(axis=1)))
    toward = normals * np.where(winding >= 0, 1.0, -1.0)[:, None]
    corner_to_light = light.directions_to_light(tri.reshape(-1, 3)).reshape(-1, 3, 3)
    closed_face = np.zeros(len(faces), dtype=bool)
    outward = np.ones(len(faces))
    if owners is not None and len(faces):
        owners = np.asarray(owners, dtype=np.int64)
        closed, out = closed_objects(vertices, faces, owners, light, tol)
        closed_face, outward = closed[owners], out[owners]
    # Facing the light means facing it out of the object, for a closed one.
    facing = winding * outward
    corner_facing = np.einsum("ij,ikj->ik", normals, corner_to_light) * outward[:, None]
    scale = np.linalg.norm(normals, axis=1)[:, None]
    whole_shadow = closed_face & np.all(corner_facing < -tol.facing * scale, axis=1)
    shading = None
    near_terminator = np.zeros(len(faces), dtype=bool)
    if corner_normals is not None and len(faces):
        shading = np.einsum("ikj,ikj->ik", np.asarray(corner_normals, dtype=np.float64), corner_to_light)
        shading = shading * outward[:, None]
        near_terminator = np.any(shading > 0, axis=1) & (np.any(shading <= 0, axis=1) | (facing <= 0))
        whole_shadow &= ~near_terminator
        whole_shadow |= closed_face & np.all(shading <= 0, axis=1) & (facing <= 0)
    receivers = receivers[np.linalg.norm(toward[receivers], axis=1) > tol.zero]
    dark_faces = receivers[whole_shadow[receivers]]
    cut = receivers[~whole_shadow[receivers]]
    a, b = pairs.pairs_of(cut)
    if owners is not None and len(a):
        keep = ~closed_face[a] | (facing[a] > 0)
        if shading is not None:
            # Near a smooth terminator, the own object's faces that touch it stand
            # for the facets Cycles' lifted shadow ray passes over.
            close = np.any(faces[a][:, :, None] == faces[b][:, None, :], axis=(1, 2))
            keep &= ~(near_terminator[b] & (owners[a] == owners[b]) & close)
        a, b = a[keep], b[keep]
    report("shadows", 0.1)
    on_plane, pair = shadows_on_receiver_planes(vertices, faces, a, b, toward, light, tol)
    report("shadows", 0.3)
    frames = _frames(toward[cut], tri[cut, 0])
    base = _to_2d(frames, np.arange(len(cut)), tri[cut])
    values = shading[cut] if shading is not None else np.zeros((len(cut), 3))
    turned = bc.triangle_areas(base) < 0
    base = np.where(turned[:, None, None], base[:, ::-1], base)
    values = np.where(turned[:, None], values[:, ::-1], values)
    base_count = np.full(len(cut), 3, dtype=np.int64)
    position = np.full(len(faces), -1, dtype=np.int64)
    position[cut] = np.arange(len(cut))
    unit = position[b[pair]]
    flat = _to_2d(frames, unit, on_plane) if len(unit) else np.zeros((0, 3, 2))
    # A smooth face near the terminator: what its shading normals turn from the light is
    # shadowed before any shadow is cut.
    dark_pts, dark_cnt, dark_unit = [np.zeros((0, 3, 2))], [np.zeros(0, np.int64)], [np.zeros(0, np.int64)]
    term = np.flatnonzero(near_terminator[cut])
    if len(term):
        (pos, pos_cnt), (rest, rest_cnt) = bc.split_linear(base[term], base_count[term], values[term])
        limit = tol.fragment_area * np.abs(bc.triangle_areas(base[term]))
        no_rest = (rest_cnt < 3) | (np.abs(bc.areas(rest, rest_cnt)) <= limit)
        no_pos = ~no_rest & ((pos_cnt < 3) | (np.abs(bc.areas(pos, pos_cnt)) <= limit))
        split = ~no_rest & ~no_pos
        dark_pts += [base[term[no_pos]], rest[split]]
        dark_cnt += [base_count[term[no_pos]], rest_cnt[split]]
        dark_unit += [term[no_pos], term[split]]
        k = max(3, pos.shape[1])
        base = bc.pad(base, k)
        base[term[split]] = bc.pad(pos[split], k)
        base_count = base_count.copy()
        base_count[term[split]] = pos_cnt[split]
        base_count[term[no_pos]] = 0
    alive = base_count >= 3
    flat, unit = flat[alive[unit]], unit[alive[unit]]
    if len(flat):
        shadows, shadow_receiver = _receiver_shadows(flat, unit, base, base_count, tol)
    else:
        shadows, shadow_receiver = np.zeros((0, 3, 2)), np.zeros(0, np.int64)
    report("cut", 0.4)
    u_pts, u_cnt, u_receiver, u_shadows, u_shadow_unit = _cells(base, np.where(alive, base_count, 0), shadows,
                                                                shadow_receiver, tol)
    (lit_pts, lit_cnt, lit_unit), (sh_pts, sh_cnt, sh_unit) = bc.split_units(
        u_pts, u_cnt, u_shadows, u_shadow_unit, tol.fragment_area)
    report("fragments", 0.9)
    groups = [(lit_pts, lit_cnt, u_receiver[lit_unit], True), (sh_pts, sh_cnt, u_receiver[sh_unit], False)]
    groups += [(bc.flatten(p, c), c, u, False) for p, c, u in zip(dark_pts, dark_cnt, dark_unit)]
    points, sizes, face, lit = [], [], [], []
    for flat_pts, cnt, where, flag in groups:
        if not len(cnt):
            continue
        # Pieces run counter-clockwise seen from the light's side; turned round where the
        # face looks away from the light, each keeps its source face's winding (and so
        # its normal, and its front in a viewer that culls back faces).
        piece = np.repeat(np.arange(len(cnt)), cnt)
        starts = np.cumsum(cnt) - cnt
        j = np.arange(len(piece)) - starts[piece]
        back = winding[cut[where]] < 0
        flat_pts = flat_pts[starts[piece] + np.where(back[piece], cnt[piece] - 1 - j, j)]
        origin, u, v = (f[where[piece]] for f in frames)
        points.append(origin + flat_pts[:, :1] * u + flat_pts[:, 1:2] * v)
        sizes.append(cnt)
        face.append(cut[where])
        lit.append(np.full(len(cnt), flag))
    points.append(tri[dark_faces].reshape(-1, 3))
    sizes.append(np.full(len(dark_faces), 3, dtype=np.int64))
    face.append(dark_faces)
    lit.append(np.zeros(len(dark_faces), dtype=bool))
    return Fragments(np.concatenate(points).reshape(-1, 3), np.concatenate(sizes).astype(np.int64),
                     np.concatenate(face).astype(np.int64), np.concatenate(lit).astype(bool))
