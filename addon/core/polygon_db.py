"""The shadow polygon database (lesson section 1.3.4; Atherton, Weiler and Greenberg):
every receiver polygon cut, exactly, into the fragments the light sees (the lit set L)
and the rest (the shadowed set U = P - L), reusable for any viewpoint.

The clipping happens in each receiver's own plane, against the shadows its candidate
shadowers throw on that plane: the same projection from the light as clipping in the
light's projection, since the map between the two planes keeps lines and containment.
"""
from dataclasses import dataclass

import numpy as np

from .angular import ShadowPairs
from .geometry import Light, Plane
from .polygon2d import (clip_half_plane, clip_to_convex, drop_repeated_corners, is_simple, signed_area,
                        split_by_linear, triangulate)
from .silhouette import boundary_edges, chain_loops
from .scanline import shadows_on_receiver_planes
from .tolerance import TOL, Tolerance


@dataclass
class Fragments:
    """Convex fragments of the receivers: ``polygons``, a list of ``(k, 3) float64`` corner
    arrays in world space, ``face`` ``(f,) int64`` the receiver each came from, and
    ``lit`` ``(f,) bool``."""

    polygons: list
    face: np.ndarray
    lit: np.ndarray

    def select(self, indices):
        """The fragments at ``indices`` ``(k,) int64``."""
        return Fragments([self.polygons[k] for k in indices], self.face[indices], self.lit[indices])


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
        if signed_area(poly) < 0 or not is_simple(poly, tol):
            return list(triangles)
        merged.extend(poly[t] for t in triangulate(poly, tol))
    return merged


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


def polygon_database(vertices, faces, light: Light, pairs: ShadowPairs, receivers=None, owners=None,
                     corner_normals=None, tol: Tolerance = TOL):
    """Lit and shadowed fragments of ``receivers`` (face indices; default all faces).

    Faces are two-sided: each is cut on the side the light is on, by the shadows of its
    candidate shadowers (``pairs``) on its plane.  With ``owners`` (the object of each
    face), a closed object shadows with its light-facing faces alone (its back faces'
    shadows lie under the front faces'), which keeps its shadow one layer deep and lets
    the shadows merge into an outline, and its faces turned wholly from the light are
    wholly shadowed without any clipping (a ray from them toward the light runs into the
    object and must leave it through a light-facing face).

    ``corner_normals`` ``(m, 3, 3)`` (the shading normals at each face's corners) model a
    smooth surface's terminator as a renderer shades it: where the shading normal turns
    from the light the fragment is shadowed, and where it still faces the light on a face
    near the terminator, the object's own nearby faces do not shadow it (Cycles lifts such
    points off the facets to the smooth surface for the shadow ray).
    Returns :class:`Fragments`.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    receivers = np.arange(len(faces)) if receivers is None else np.asarray(receivers, dtype=np.int64)
    tri = vertices[faces]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    facing = np.einsum("ij,ij->i", normals, light.directions_to_light(tri.mean(axis=1)))
    toward = normals * np.where(facing >= 0, 1.0, -1.0)[:, None]
    corner_to_light = light.directions_to_light(tri.reshape(-1, 3)).reshape(-1, 3, 3)
    whole_shadow = np.zeros(len(faces), dtype=bool)
    if owners is not None and len(faces):
        from .silhouette import is_closed
        closed = np.array([is_closed(faces[owners == o], len(vertices)) for o in range(int(owners.max()) + 1)])
        corner_facing = np.einsum("ij,ikj->ik", normals, corner_to_light)
        scale = np.linalg.norm(normals, axis=1)[:, None]
        whole_shadow = closed[owners] & np.all(corner_facing < -tol.facing * scale, axis=1)
    shading = None
    near_terminator = np.zeros(len(faces), dtype=bool)
    if corner_normals is not None and len(faces):
        shading = np.einsum("ikj,ikj->ik", np.asarray(corner_normals, dtype=np.float64), corner_to_light)
        near_terminator = np.any(shading > 0, axis=1) & (np.any(shading <= 0, axis=1) | (facing <= 0))
        whole_shadow &= ~near_terminator
        if owners is not None:
            whole_shadow |= closed[owners] & np.all(shading <= 0, axis=1) & (facing <= 0)
    cut = receivers[~whole_shadow[receivers]]
    a, b = pairs.pairs_of(cut)
    if owners is not None and len(a):
        keep = ~closed[owners[a]] | (facing[a] > 0)
        if shading is not None:
            # Near a smooth terminator, the own object's faces that touch it stand
            # for the facets Cycles' lifted shadow ray passes over.
            close = np.any(faces[a][:, :, None] == faces[b][:, None, :], axis=(1, 2))
            keep &= ~(near_terminator[b] & (owners[a] == owners[b]) & close)
        a, b = a[keep], b[keep]
    on_plane, pair = shadows_on_receiver_planes(vertices, faces, a, b, toward, light, tol)
    by_receiver = {}
    for k, p in enumerate(pair):
        by_receiver.setdefault(int(b[p]), []).append(k)
    polygons, owner, lit_flags = [], [], []
    for r in receivers:
        n = np.linalg.norm(toward[r])
        if n <= tol.zero:
            continue
        if whole_shadow[r]:
            polygons.append(tri[r].copy())
            owner.append(r)
            lit_flags.append(False)
            continue
        plane = Plane.from_point_normal(tri[r, 0], toward[r])
        base = plane.to_2d(tri[r])
        values = shading[r] if shading is not None else None
        if signed_area(base) < 0:
            base = base[::-1]
            values = values[::-1] if values is not None else None
        mine = by_receiver.get(int(r), [])
        shadows = bounded_shadows(plane.to_2d(on_plane[mine].reshape(-1, 3)).reshape(-1, 3, 2), base, tol)
        dark = []
        if near_terminator[r]:
            whole = base
            base, rest = split_by_linear(base, values)
            limit = tol.fragment_area * abs(signed_area(whole))
            if len(rest) < 3 or abs(signed_area(rest)) <= limit:
                base = whole  # a sliver beyond the terminator stays lit
            elif len(base) < 3 or abs(signed_area(base)) <= limit:
                base, dark = np.zeros((0, 2)), [whole]  # and a sliver before it shadowed
            else:
                dark = [rest]
        lit, shadowed = split_in_cells(base, shadows, tol) if len(base) >= 3 else ([], [])
        shadowed = shadowed + dark
        # Pieces run counter-clockwise seen from the light's side; turned round where the
        # face looks away from the light, each keeps its source face's winding (and so
        # its normal, and its front in a viewer that culls back faces).
        turn = slice(None, None, -1 if facing[r] < 0 else 1)
        for piece_list, flag in ((lit, True), (shadowed, False)):
            for piece in piece_list:
                polygons.append(plane.from_2d(piece[turn]))
                owner.append(r)
                lit_flags.append(flag)
    return Fragments(polygons, np.array(owner, dtype=np.int64), np.array(lit_flags, dtype=bool))
