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
from .shadow_units import CELL_SHADOWS, cell_units, in_frames, plane_frames, receiver_shadows
from .geometry import Light
from .plane_shadows import shadows_in_frames
from .polygon2d import clip_half_plane, clip_to_convex, signed_area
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


#: Bytes the build holds at its peak per candidate pair and per triangle, fitted on the
#: process's peak over its start through the build, the mesh writes and two views
#: (issue 14, docs/polygon-database.md): the bunny (69k triangles, 1.76 M pairs) 1.07 GB
#: measured, 1.27 GB estimated; a 200k sphere over a plane (5.4 M pairs) 0.96 GB
#: measured, 3.75 GB estimated (its closed caster's back faces cast nothing, which the
#: pairs do not know).  The first calibration (1200 and 6000, on Spot alone) refused the
#: 200k sphere at the default 4 GB with an estimate of 7.7 GB.
BYTES_PER_PAIR = 250
BYTES_PER_TRIANGLE = 12000


def estimated_bytes(n_triangles, n_pairs):
    """The build's peak memory, estimated before it starts, from the scene's triangles
    and the light-space index's candidate pairs."""
    return BYTES_PER_PAIR * int(n_pairs) + BYTES_PER_TRIANGLE * int(n_triangles)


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
    frames = plane_frames(toward[cut], tri[cut, 0])
    base = in_frames(frames, np.arange(len(cut)), tri[cut])
    values = shading[cut] if shading is not None else np.zeros((len(cut), 3))
    turned = bc.triangle_areas(base) < 0
    base = np.where(turned[:, None, None], base[:, ::-1], base)
    values = np.where(turned[:, None], values[:, ::-1], values)
    base_count = np.full(len(cut), 3, dtype=np.int64)
    position = np.full(len(faces), -1, dtype=np.int64)
    position[cut] = np.arange(len(cut))
    flat, pair = shadows_in_frames(vertices, faces, a, b, toward, light, frames, position[b], tol)
    unit = position[b[pair]]
    report("shadows", 0.3)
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
        shadows, shadow_receiver = receiver_shadows(flat, unit, base, base_count, tol)
    else:
        shadows, shadow_receiver = np.zeros((0, 4, 2)), np.zeros(0, np.int64)
    report("cut", 0.4)
    u_pts, u_cnt, u_receiver, u_shadows, u_shadow_unit = cell_units(base, np.where(alive, base_count, 0), shadows,
                                                                shadow_receiver, tol)
    # Each unit's largest shadows first: what they cover leaves the rounds' lit pieces
    # early, so the smaller ones after them meet fewer pieces (and cut fewer fragments).
    by_size = np.lexsort((-np.abs(bc.full_areas(u_shadows)), u_shadow_unit))
    u_shadows, u_shadow_unit = u_shadows[by_size], u_shadow_unit[by_size]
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
