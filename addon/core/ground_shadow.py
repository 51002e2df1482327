"""Ground-plane shadows (lesson section 1.2): casters projected onto a plane through
the homogeneous shadow matrix, outline first, faces only where the outline will not do.
"""
from dataclasses import dataclass, field

import numpy as np

from .clip import clip_triangles
from .errors import DegenerateInputError, LightPlacementError
from .geometry import Light, Plane, check_mesh, scene_scale, winding_number
from .polygon2d import _cross, clip_to_convex, drop_repeated_corners, is_simple, signed_area
from .ground_kernels import (box, boundary_without, edge_ids, face_sides, indices_within, is_closed, lit_boundary,
                             narrow_faces)
from .projection import divided, shadow_matrix
from .silhouette import chain_loops
from .tolerance import TOL, Tolerance


@dataclass
class PolygonMesh:
    """A polygon mesh in flat arrays, the layout Blender's ``foreach_set`` takes.

    ``vertices`` ``(k, 3) float64``; ``corners`` ``(c,) int64`` vertex index of each
    face corner, face after face; ``sizes`` ``(f,) int64`` corners per face.
    """

    vertices: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    corners: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    sizes: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    @property
    def n_faces(self):
        return len(self.sizes)

    def triangles(self):
        """Fan triangulation ``(t, 3) int64``; exact for the convex and star-shaped faces
        this module emits only when checked by the caller.  Use for tests and previews."""
        tris = []
        start = 0
        for size in self.sizes:
            c = self.corners[start:start + size]
            tris.extend((c[0], c[i], c[i + 1]) for i in range(1, size - 1))
            start += size
        return np.array(tris, dtype=np.int64).reshape(-1, 3)

    def compact(self):
        """The same mesh without vertices that no face uses."""
        used, corners = np.unique(self.corners, return_inverse=True)
        return PolygonMesh(self.vertices[used], corners.reshape(-1).astype(np.int64), self.sizes)

    @staticmethod
    def join(parts):
        vertices, corners, sizes, offset = [], [], [], 0
        for p in parts:
            vertices.append(p.vertices)
            corners.append(p.corners + offset)
            sizes.append(p.sizes)
            offset += len(p.vertices)
        if not parts:
            return PolygonMesh()
        return PolygonMesh(np.concatenate(vertices), np.concatenate(corners), np.concatenate(sizes))


@dataclass
class GroundShadow:
    """What :func:`ground_shadow` built.

    ``mode`` is ``'outline'`` (one polygon per outline loop), ``'faces'`` (the projected
    light-facing triangles) or ``'empty'`` (nothing of the caster is between the light
    and the plane); ``reason`` says why outline mode was not used.
    """

    mesh: PolygonMesh
    mode: str
    caster_faces: int
    reason: str = ""
    clipped_faces: int = 0
    closed: bool = True


def shadow_lift(offset, points, tol: Tolerance = TOL):
    """The height a ground shadow floats at: ``offset``, but no more than the tolerance's
    ``lift`` share of the extent of ``points`` ``(n, 3)`` (the scene)."""
    return float(min(max(offset, 0.0), tol.lift * scene_scale(points)))


def sun_elevation_deg(plane: Plane, light: Light):
    """Angle of a sun above the plane's horizon, in degrees (negative below it)."""
    return float(np.degrees(np.arcsin(np.clip(plane.normal @ light.vector, -1.0, 1.0))))


def check_light(plane: Plane, light: Light, horizon_limit_deg, scale, tol: Tolerance = TOL):
    """Raise :class:`LightPlacementError` where the plane cannot receive a shadow from the light."""
    if light.kind == "SUN":
        elevation = sun_elevation_deg(plane, light)
        if elevation <= np.degrees(tol.facing):
            raise LightPlacementError(
                f"The sun is {'below' if elevation < 0 else 'on'} the ground's horizon "
                f"(elevation {elevation:.2f}°), so the ground's lit side gets no light and no shadow."
            )
        if elevation < horizon_limit_deg:
            raise LightPlacementError(
                f"The sun is only {elevation:.2f}° above the ground's horizon, below the "
                f"{horizon_limit_deg:g}° limit: its shadows would stretch almost to infinity. "
                "Raise the sun or lower the horizon limit."
            )
    else:
        height = float(plane.heights(light.vector[None])[0])
        if height <= tol.clip * scale:
            raise LightPlacementError(
                f"The light is {'below' if height < 0 else 'on'} the ground plane "
                f"(height {height:.3g}), so it casts no shadow onto the ground's lit side."
            )


def _check_grazing(plane, light, points, horizon_limit_deg):
    """Point light: the rays to every caster point must fall at least the limit angle."""
    if len(points) == 0:
        return
    drop = plane.heights(light.vector[None])[0] - plane.heights(points)
    dist = np.linalg.norm(points - light.vector, axis=1)
    angle = np.degrees(np.arcsin(np.clip(drop / np.maximum(dist, 1e-300), -1.0, 1.0)))
    worst = float(angle.min())
    if worst < horizon_limit_deg:
        raise LightPlacementError(
            f"The light's rays reach part of the caster only {worst:.2f}° below the light's "
            f"horizon, under the {horizon_limit_deg:g}° limit: that part's shadow would stretch "
            "almost to infinity. Raise the light above the caster or lower the horizon limit."
        )


def _beyond_ground_cut(plane, light, vertices, ground_hull, light_height):
    """How far below a point light's height caster parts only throw shadow past the ground.

    A point at height h and at horizontal distance r from the light's foot on the plane
    lands at distance r h_L / (h_L - h) from it.  Every part of the caster is at least
    r_c from the foot (the distance to the convex hull of its footprint), and the ground
    lies within R of it; so whatever is higher than h_L (1 - r_c / R) lands past the
    ground and can be cut away, instead of being refused as grazing.  0 when nothing can
    be cut (no ground outline, or the caster surrounds the light's foot).
    """
    from .ground_kernels import convex_hull
    from .polygon2d import points_in_polygon
    if ground_hull is None or len(ground_hull) < 3:
        return 0.0
    foot = plane.to_2d(light.vector[None])[0]
    reach = float(np.linalg.norm(np.asarray(ground_hull) - foot, axis=1).max())
    footprint = convex_hull(plane.to_2d(vertices))
    if len(footprint) >= 3 and points_in_polygon(foot[None], footprint)[0]:
        return 0.0
    # A flat footprint (a wall seen from above) has a hull of one segment or one point.
    a, b = footprint, np.roll(footprint, -1, axis=0)
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", foot - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300), 0, 1)
    nearest = float(np.linalg.norm(a + t[:, None] * ab - foot, axis=1).min())
    if nearest >= reach:
        return light_height
    return light_height * nearest / reach


def ground_shadow(vertices, faces, plane: Plane, light: Light, *, face_edges=None, lift=0.0,
                  horizon_limit_deg=2.0, ground_hull=None, max_outline_edges=20000,
                  tol: Tolerance = TOL):
    """The shadow that a caster throws on a plane, as a polygon mesh on that plane.

    Parameters
    ----------
    vertices : (n, 3) float64
        The caster's vertices in world space.
    faces : (m, 3) int64
        Its triangles.
    face_edges : (m, 3) int64, optional
        Edge ids of the faces' sides (see :func:`addon.core.silhouette.boundary_edges`);
        they make the outline search linear in the number of faces.
    plane : Plane
        The receiving plane; its normal points to the side that receives light.
    light : Light
    lift : float
        Distance the shadow is raised along the plane's normal (against z-fighting).
    horizon_limit_deg : float
        Lights closer than this to the horizon are refused with a clear error.
    ground_hull : (h, 2) float64, optional
        Counter-clockwise convex outline of the ground in the plane's 2-D coordinates
        (:meth:`Plane.to_2d`); the shadow is cut to it so it never hangs past the ground.
    max_outline_edges : int
        Outlines longer than this are not tested for self-intersection; faces are used.

    Returns
    -------
    GroundShadow
        Its mesh's vertices are finite, on the plane (plus ``lift``), and every face is
        counter-clockwise about the plane normal.

    Raises
    ------
    LightPlacementError
        The light is behind or on the plane, within ``horizon_limit_deg`` of its horizon
        (sun), or grazes the caster within that angle (point light).
    DegenerateInputError
        The caster's arrays are not a valid mesh.
    """
    vertices, faces, scale = _checked(vertices, faces)
    n_faces = len(faces)
    # A closed caster (its faces a 2-cycle, no boundary) is crossed by every ray as often
    # from the front as from the back, so its light-facing faces alone make the whole
    # shadow.  An open caster (a single quad, Suzanne) blocks light with both sides.
    if face_edges is None:
        face_edges = edge_ids(faces, len(vertices))
    closed = is_closed(faces, face_edges)
    check_light(plane, light, horizon_limit_deg, scale, tol)
    # Outside the caster's box the winding number is 0: no sum over every face is needed.
    if light.kind == "POINT" and closed and _within_box(light.vector, vertices, scale, tol) \
            and winding_number(vertices, faces, light.vector) > 0.5:
        raise LightPlacementError("The light is inside this closed caster, so everything outside it is in "
                                  "shadow, which ground-plane shadows cannot show: move the light out, or use "
                                  "the shadow volumes, the shadow map or the scan-line method.")

    # Clip away what is under the plane and, for a point light, what is at or above the
    # light's height: projecting those parts would make "anti-shadows".
    heights = plane.heights(vertices)
    keep_above = heights + tol.clip * scale
    outside = keep_above < 0
    if light.kind == "POINT":
        light_height = float(plane.heights(light.vector[None])[0])
        ceiling = light_height - _beyond_ground_cut(plane, light, vertices, ground_hull, light_height)
        outside |= ceiling - heights - tol.clip * scale < 0
    n_clipped = 0
    if outside.any():
        n_clipped = int(np.count_nonzero(outside[faces[:, 0]] | outside[faces[:, 1]] | outside[faces[:, 2]]))
        vertices, faces, _ = clip_triangles(vertices, faces, keep_above)
        if light.kind == "POINT":
            below_light = ceiling - plane.heights(vertices) - tol.clip * scale
            vertices, faces, _ = clip_triangles(vertices, faces, below_light)
        # New triangles along the cut have no edge ids of the caller's: sort instead.
        face_edges = edge_ids(faces, len(vertices))

    # Project every vertex: after clipping each has w > 0, so its shadow is finite.  The
    # plane's 2-D frame is folded into the shadow matrix, so one pass gives (x, y).
    origin, u, v = plane.basis()
    to_plane = np.array([np.append(u, -u @ origin), np.append(v, -v @ origin), [0.0, 0.0, 0.0, 1.0]])
    coords = divided(to_plane @ shadow_matrix(plane, light), vertices)
    # A face turns to the light exactly when its shadow is counter-clockwise about the
    # plane's normal (both projections keep the orientation of faces that see the
    # light), so the sign of the projected area tells front from back, and edge-on faces
    # are those whose shadow has no area.  An open caster's back faces count too, turned
    # round, so every face projects counter-clockwise.
    eps = tol.clip * scale
    side = face_sides(faces, coords, eps * eps, not closed)
    if not side.any():
        return GroundShadow(PolygonMesh(), "empty", n_faces, "nothing of the caster faces the light "
                            "between the light and the ground", n_clipped, closed)
    if light.kind == "POINT":
        used = np.zeros(len(vertices), dtype=bool)
        used[faces[side != 0].reshape(-1)] = True
        _check_grazing(plane, light, vertices[used], horizon_limit_deg)

    edges, ids = lit_boundary(faces, face_edges, side, return_ids=True)
    mesh, reason = _outline_mesh(edges, coords, max_outline_edges, eps, tol)
    if mesh is None and reason in (_PINCH, _CROSSES):
        mesh = _outline_without_slivers(faces, face_edges, side, (edges, ids), coords, vertices, max_outline_edges,
                                        eps, tol)
        reason = reason if mesh is None else ""
    mode = "outline"
    if mesh is None:
        mode = "faces"
        mesh = _face_mesh(np.concatenate([faces[side > 0], faces[side < 0][:, ::-1]]), coords, eps)
    if ground_hull is not None:
        mesh = _cut_to_hull(mesh, np.asarray(ground_hull, dtype=np.float64)).compact()
    mesh.vertices = plane.from_2d(mesh.vertices[:, :2], lift) if len(mesh.vertices) else np.zeros((0, 3))
    if mesh.n_faces == 0:
        mode = "empty"
        reason = "the shadow falls outside the ground"
    return GroundShadow(mesh, mode, n_faces, reason, n_clipped, closed)


def _within_box(point, vertices, scale, tol):
    """Whether ``point`` ``(3,)`` is in the box of ``vertices`` ``(n, 3)``, grown by the
    clip tolerance (a light on the box is tested by the winding number, as inside)."""
    lo, hi, _ = box(vertices)
    grow = tol.clip * scale
    return bool(np.all(point >= lo - grow) and np.all(point <= hi + grow))


def _checked(vertices, faces):
    """``geometry.check_mesh`` of the caster and its ``scene_scale``, in two passes over
    the arrays instead of six: ``(vertices, faces, scale)``."""
    vertices = np.ascontiguousarray(vertices, dtype=np.float64).reshape(-1, 3)
    faces = np.ascontiguousarray(faces, dtype=np.int64).reshape(-1, 3)
    if len(vertices) == 0:
        return check_mesh(vertices, faces, "caster") + (1.0,)
    lo, hi, finite = box(vertices)
    if not finite:
        raise DegenerateInputError("The caster has vertices that are not finite numbers.")
    if not indices_within(faces, len(vertices)):
        raise DegenerateInputError("The caster has faces that point at missing vertices.")
    return vertices, faces, max(float(np.linalg.norm(hi - lo)), 1e-30)


_PINCH = "the outline pinches (non-manifold or open caster)"
_CROSSES = "the projected outline crosses itself"


def _outline_without_slivers(faces, face_edges, side, boundary, coords, vertices, max_edges, eps, tol):
    """The outline of the light-facing faces (``side`` != 0, see ``ground_kernels``) less
    those whose shadow is narrower than float32 can hold where the shadow is written, or
    None.

    Near a dense smooth caster's terminator, faces seen almost edge-on have shadows
    thinner than the rounding of the caster's own float32 vertices, which turns some of
    them the wrong way: the outline then folds over itself at that scale, or pinches
    where it cannot be untangled.  Such a shadow is narrower than one float32 step of
    the mesh it would be written to (``mesh_write.clean_polygons`` drops faces that
    thin as having no area), so leaving those faces out changes no written shadow.
    One more linear pass over the faces; the new ``boundary`` (the light-facing faces'
    ``(edges, ids)``) less the narrow faces' sides costs those faces only.
    """
    lo, hi, _ = box(vertices)
    reach = max(float(np.abs(coords).max(initial=0.0)), float(max(np.abs(lo).max(), np.abs(hi).max())))
    floor = 8.0 * float(np.finfo(np.float32).eps) * reach
    narrow = narrow_faces(faces, side, coords, floor)
    if not narrow.any():
        return None
    edges = boundary_without(*boundary, faces, face_edges, side, narrow)
    mesh, _ = _outline_mesh(edges, coords, max_edges, eps, tol)
    return mesh


def _outline_mesh(edges, coords, max_edges, eps, tol):
    """One polygon per outline loop of the boundary ``edges`` ``(e, 2)`` of the
    light-facing faces, or (None, reason) where that would not be exact.

    The shadow is the set of plane points with a positive winding number of the
    projected outline (each light-facing face projects counter-clockwise).  When every
    loop is simple and counter-clockwise, that set is exactly the union of the loops'
    interiors, so the loops themselves are the shadow's polygons.
    """
    if len(edges) > max_edges:
        return None, f"the outline has {len(edges)} edges, more than {max_edges} to check"
    # The outline's own vertices, numbered in their order, so that chaining costs the
    # outline's size, not the caster's (the same loops: the order of edges and vertices
    # is kept).
    used, local = np.unique(edges, return_inverse=True)
    coords = coords[used]
    edges = local.reshape(-1, 2).astype(np.int64)
    # Parts of the outline that touch at a corner (a dense mesh's terminator meets itself
    # where faces turn to the light corner to corner) are loops of their own.
    loops = chain_loops(edges, len(used), coords)
    if loops is None:
        return None, _PINCH
    polys = []
    for loop in loops:
        poly = drop_repeated_corners(coords[loop], eps)
        area = signed_area(poly) if len(poly) >= 3 else 0.0
        if abs(area) <= tol.sliver_area * max(float(np.ptp(poly, axis=0).prod()), eps * eps):
            continue
        if area < 0:
            return None, "the outline has a hole (a loop turning clockwise)"
        if not is_simple(poly, tol):
            return None, _CROSSES
        polys.append(poly)
    if not polys:
        return PolygonMesh(np.zeros((0, 3)), np.zeros(0, np.int64), np.zeros(0, np.int64)), ""
    sizes = np.array([len(p) for p in polys], dtype=np.int64)
    pts = np.concatenate(polys)
    return PolygonMesh(np.column_stack([pts, np.zeros(len(pts))]), np.arange(len(pts), dtype=np.int64), sizes), ""


def _face_mesh(lit, coords, eps):
    """The projected light-facing triangles, sharing vertices, slivers dropped."""
    tri = coords[lit]
    area2 = _cross(tri[:, 0], tri[:, 1], tri[:, 2])
    keep = area2 > eps * eps
    lit = lit[keep]
    used, corners = np.unique(lit, return_inverse=True)
    pts = coords[used]
    return PolygonMesh(np.column_stack([pts, np.zeros(len(pts))]), corners.reshape(-1).astype(np.int64),
                       np.full(len(lit), 3, dtype=np.int64))


def _cut_to_hull(mesh: PolygonMesh, hull, with_origin=False):
    """Keep the part of each face inside the convex ``hull``: whole faces untouched,
    faces across the border clipped, faces outside dropped.  With ``with_origin``, also
    the input face ``(f',) int64`` each output face came from."""
    if len(hull) < 3 or mesh.n_faces == 0:
        return (mesh, np.arange(mesh.n_faces)) if with_origin else mesh
    pts = mesh.vertices[:, :2]
    side = np.stack([_cross(hull[i], hull[(i + 1) % len(hull)], pts) for i in range(len(hull))], axis=1)
    inside_v = np.all(side >= 0, axis=1)
    face_of_corner = np.repeat(np.arange(mesh.n_faces), mesh.sizes)
    all_in = np.bincount(face_of_corner, weights=~inside_v[mesh.corners], minlength=mesh.n_faces) == 0
    if all_in.all():
        return (mesh, np.arange(mesh.n_faces)) if with_origin else mesh
    # A face is wholly outside when all its corners are beyond one and the same hull edge.
    outside_edge = np.zeros(mesh.n_faces, dtype=bool)
    for i in range(len(hull)):
        beyond = side[mesh.corners, i] < 0
        outside_edge |= np.bincount(face_of_corner, weights=~beyond, minlength=mesh.n_faces) == 0
    starts = np.concatenate([[0], np.cumsum(mesh.sizes)[:-1]])
    keep_faces = np.flatnonzero(all_in)
    keep_corner = all_in[face_of_corner]
    kept = PolygonMesh(mesh.vertices, mesh.corners[keep_corner], mesh.sizes[keep_faces])
    parts, origin = [kept], [keep_faces]
    for f in np.flatnonzero(~all_in & ~outside_edge):
        poly = clip_to_convex(pts[mesh.corners[starts[f]:starts[f] + mesh.sizes[f]]], hull)
        if len(poly) >= 3 and signed_area(poly) > 0:
            parts.append(PolygonMesh(np.column_stack([poly, np.zeros(len(poly))]),
                                     np.arange(len(poly), dtype=np.int64), np.array([len(poly)])))
            origin.append(np.array([f]))
    joined = PolygonMesh.join(parts)
    return (joined, np.concatenate(origin).astype(np.int64)) if with_origin else joined
