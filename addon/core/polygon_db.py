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
from .polygon2d import clip_half_plane, clip_to_convex, drop_repeated_corners, is_simple, signed_area, triangulate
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
        Convex, counter-clockwise, disjoint, covering the receiver; pieces thinner than
        ``tol.sliver_area`` of the receiver's area are dropped.
    """
    total = abs(signed_area(receiver))
    limit = tol.sliver_area * max(total, 1e-300) * 1e3
    lit, shadowed = [receiver], []
    for s in shadows:
        s = np.asarray(s, dtype=np.float64)
        area = signed_area(s)
        if abs(area) <= limit:
            continue
        if area < 0:
            s = s[::-1]
        remaining = []
        for piece in lit:
            inside = clip_to_convex(piece, s)
            if len(inside) < 3 or signed_area(inside) <= limit:
                remaining.append(piece)
                continue
            shadowed.append(inside)
            # What is left is the piece outside each edge of s in turn, inside the earlier ones.
            rest = piece
            for i in range(3):
                a, b = s[i], s[(i + 1) % 3]
                outside = clip_half_plane(rest, b, a)
                if len(outside) >= 3 and signed_area(outside) > limit:
                    remaining.append(outside)
                rest = clip_half_plane(rest, a, b)
                if len(rest) < 3:
                    break
        lit = remaining
    return lit, shadowed


def merge_shadows(triangles, tol: Tolerance = TOL):
    """Shadow triangles ``(k, 3, 2)`` on one plane merged into fewer triangles covering the
    same union: the boundary of the counter-clockwise triangles taken as a 2-chain, chained
    into loops (as the ground-plane method does), each simple loop triangulated.  Where the
    outline is not a set of simple counter-clockwise loops the triangles stay as they are.

    Returns a list of ``(3, 2)`` triangles.
    """
    if len(triangles) < 3:
        return list(triangles)
    area = (triangles[:, 1, 0] - triangles[:, 0, 0]) * (triangles[:, 2, 1] - triangles[:, 0, 1]) \
        - (triangles[:, 2, 0] - triangles[:, 0, 0]) * (triangles[:, 1, 1] - triangles[:, 0, 1])
    triangles = np.where((area < 0)[:, None, None], triangles[:, ::-1], triangles)
    scale = float(np.ptp(triangles.reshape(-1, 2), axis=0).max()) or 1.0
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


def polygon_database(vertices, faces, light: Light, pairs: ShadowPairs, receivers=None, owners=None,
                     tol: Tolerance = TOL):
    """Lit and shadowed fragments of ``receivers`` (face indices; default all faces).

    Faces are two-sided: each is cut on the side the light is on, by the shadows of its
    candidate shadowers (``pairs``) on its plane.  With ``owners`` (the object of each
    face), a closed object shadows with its light-facing faces alone (its back faces'
    shadows lie under the front faces'), which keeps its shadow one layer deep and lets
    the shadows merge into an outline.  Returns :class:`Fragments`.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    receivers = np.arange(len(faces)) if receivers is None else np.asarray(receivers, dtype=np.int64)
    tri = vertices[faces]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    to_light = light.directions_to_light(tri.mean(axis=1))
    toward = normals * np.where(np.einsum("ij,ij->i", normals, to_light) >= 0, 1.0, -1.0)[:, None]
    counts = pairs.start[receivers + 1] - pairs.start[receivers]
    b = np.repeat(receivers, counts)
    a = pairs.shadowers[np.concatenate([np.arange(pairs.start[r], pairs.start[r + 1]) for r in receivers])
                        .astype(np.int64)] if len(receivers) else np.zeros(0, np.int64)
    if owners is not None and len(a):
        from .silhouette import is_closed
        closed = np.array([is_closed(faces[owners == o], len(vertices)) for o in range(int(owners.max()) + 1)])
        front = np.einsum("ij,ij->i", normals, to_light) > 0
        keep = ~closed[owners[a]] | front[a]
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
        plane = Plane.from_point_normal(tri[r, 0], toward[r])
        base = plane.to_2d(tri[r])
        if signed_area(base) < 0:
            base = base[::-1]
        shadows = merge_shadows(np.array([plane.to_2d(on_plane[k]) for k in by_receiver.get(int(r), [])])
                                .reshape(-1, 3, 2), tol)
        lit, shadowed = split_by_shadows(base, shadows, tol)
        for piece_list, flag in ((lit, True), (shadowed, False)):
            for piece in piece_list:
                polygons.append(plane.from_2d(piece))
                owner.append(r)
                lit_flags.append(flag)
    return Fragments(polygons, np.array(owner, dtype=np.int64), np.array(lit_flags, dtype=bool))
