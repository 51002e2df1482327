"""Scan-line shadows (lesson section 1.3.1; Appel, Bouknight and Kelley): a scan-line
renderer that walks the image row by row with an edge table and an active edge list,
finds the visible polygon's spans along each row, and cuts from each span the segments
its candidate shadowers (from :mod:`addon.core.angular`) shadow: each shadower's shadow
projected onto the span's polygon's plane, then onto the screen, then into the row.
"""
from dataclasses import dataclass

import numpy as np

from . import jit
from . import scanline_kernels as kernels
from . import scanline_shadows as shadows
from .angular import IndexedPairs, ShadowPairs, angular_bounds, interval_grid, light_space_index
from .clip import clip_triangles
from .geometry import Light
from .projection import apply_homogeneous
from .raster import _screen_vertices
from .tolerance import TOL, Tolerance


@dataclass
class ScanlineImage:
    """``shadow`` ``(h, w) bool`` (shadows cast by other objects, or by any face when no owners
    were given); ``shaded`` ``(h, w) float64`` (Lambert with the light, shadowed and unlit
    parts at the ambient level, 0 where empty); ``face`` ``(h, w) int64`` (-1 where empty);
    ``shadow_triangles``, how many shadow projections were built; ``shadow_own`` ``(h, w)
    bool``, shadows a face's own object casts on it; ``pairs``, the candidate pairs of
    the ``seen`` faces (those the image shows)."""

    shadow: np.ndarray
    shaded: np.ndarray
    face: np.ndarray
    shadow_triangles: int
    shadow_own: np.ndarray = None
    pairs: int = 0
    seen: int = 0


def scanline_pairs(vertices, faces, light: Light, owners=None, casts=None, tol: Tolerance = TOL):
    """The light-centred preprocessing (:mod:`addon.core.angular`): for each face, the
    faces that may shadow it, as a light-space index that lists them for the faces
    asked for (a view asks for those it shows).

    Besides the overlap of their (theta, psi) bounds, a shadower must reach in front of
    the receiver's plane by more than half the clipping distance the renderer cuts with
    (what lies nearer the plane or behind it shadows nothing there; on a smooth closed
    mesh the neighbours of a face lit by the light lie there), and its object must cast
    shadows.

    Parameters
    ----------
    vertices : (n, 3) float64
    faces : (m, 3) int64
    owners : (m,) int64, optional
        The object of each face.
    casts : (o,) bool, optional
        Whether each object casts shadows at all (Cycles' shadow ray visibility).

    Returns
    -------
    IndexedPairs
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    bounds = angular_bounds(vertices, faces, light, tol)
    if len(faces) < 2:
        return IndexedPairs(light_space_index(bounds))
    unit, offset = kernels.face_planes(vertices, faces, np.asarray(light.vector, dtype=np.float64),
                                       light.kind == "POINT")
    scale = max(float(np.ptp(vertices, axis=0).max()), 1e-12)
    casters = None
    if casts is not None and owners is not None and not np.all(casts):
        casters = np.asarray(casts, dtype=bool)[np.asarray(owners, dtype=np.int64)]
    return IndexedPairs(light_space_index(bounds, planes=(unit, offset, vertices, faces, 0.5 * tol.clip * scale),
                                          casters=casters))


def scanline_render(cam_matrix, vertices, faces, width, height, light: Light, pairs: ShadowPairs,
                    owners=None, ambient=0.2, drawn=None, tol: Tolerance = TOL):
    """Render the scene row by row with its shadows.

    Parameters
    ----------
    cam_matrix : (4, 4) float64
        World to clip space.
    vertices : (n, 3) float64
    faces : (m, 3) int64
    light : Light
    pairs : ShadowPairs
        For each face, the faces that may shadow it (only the lists of the faces seen
        are read).
    owners : (m,) int64, optional
        The object of each face: a face's own object's shadows come apart in
        ``shadow_own``, for the caller's shadow-terminator handling.
    drawn : (m,) bool, optional
        The faces the camera sees (default all); the others still shadow, through ``pairs``.
    """
    vertices = np.ascontiguousarray(vertices, dtype=np.float64)
    faces = np.ascontiguousarray(faces, dtype=np.int64)
    face_map = np.full((height, width), -1, dtype=np.int64)
    shadow = np.zeros((height, width), dtype=bool)
    shaded = np.zeros((height, width))
    if len(faces) == 0:
        return ScanlineImage(shadow, shaded, face_map, 0, shadow.copy())
    clip = apply_homogeneous(cam_matrix, vertices)
    screen = _screen_vertices(clip, faces, width, height, tol)
    if screen is None:
        return ScanlineImage(shadow, shaded, face_map, 0, shadow.copy())
    vx, vy, vz, tris, face_id = screen
    sx, sy, sz = vx[tris.T], vy[tris.T], vz[tris.T]
    area = (sx[1] - sx[0]) * (sy[2] - sy[0]) - (sx[2] - sx[0]) * (sy[1] - sy[0])
    ok = np.abs(area) > tol.zero
    if drawn is not None:
        ok &= np.asarray(drawn, dtype=bool)[face_id]
    safe = np.where(ok, area, 1.0)
    gx = ((sz[1] - sz[0]) * (sy[2] - sy[0]) - (sz[2] - sz[0]) * (sy[1] - sy[0])) / safe
    gy = ((sx[1] - sx[0]) * (sz[2] - sz[0]) - (sx[2] - sx[0]) * (sz[1] - sz[0])) / safe
    # Edge-on triangles (no area on screen) have no spans: they stay out of the table.
    table = kernels.edge_table(sx, sy, np.flatnonzero(ok), height)
    # Pass 1, visibility: the active edge list walks down the rows; along each row the
    # spans of the active triangles are z-tested at the pixel centres they cover.
    threads = jit.set_threads()
    bands = int(min(height, 1 if threads == 1 else 4 * threads))
    kernels.visibility(*table, np.ascontiguousarray(sx[0]), np.ascontiguousarray(sy[0]), np.ascontiguousarray(sz[0]),
                       gx, gy, np.ascontiguousarray(face_id, dtype=np.int64), width, height, bands, face_map)

    # Pass 2, shadows: for each visible face, its candidate shadowers' shadows on its
    # plane, projected to the screen, scan-converted into the rows of its spans.
    seen = np.unique(face_map[face_map >= 0])
    tri_v = vertices[faces[seen]]
    normals = np.cross(tri_v[:, 1] - tri_v[:, 0], tri_v[:, 2] - tri_v[:, 0])
    n_len = np.linalg.norm(normals, axis=1)
    to_light_c = light.directions_to_light(tri_v.mean(axis=1))
    # Two-sided faces: the side the camera sees is the one lit or not.
    sided = normals * _eye_side(cam_matrix, tri_v.mean(axis=1), normals)[:, None]
    facing_light = np.zeros(len(faces), dtype=bool)
    facing_light[seen] = np.einsum("ij,ij->i", sided, to_light_c) > tol.facing * np.maximum(n_len, tol.zero)
    # Every visible face gets its shadows, those turned away from the light too (smooth
    # shading may light them): on the plane with its normal turned to the light.
    toward = normals * np.where(np.einsum("ij,ij->i", normals, to_light_c) >= 0, 1.0, -1.0)[:, None]
    has_plane = n_len > tol.zero
    receivers = seen[has_plane]
    shadow_own = np.zeros_like(shadow)
    scale = max(float(np.ptp(vertices, axis=0).max()), 1e-12)
    built, listed = _cover(vertices, faces, pairs, receivers, toward[has_plane], owners, light, cam_matrix, face_map,
                           shadow, shadow_own, scale, tol)
    lit_value = np.zeros(len(faces))
    lit_value[seen] = np.clip(np.abs(np.einsum("ij,ij->i", normals, to_light_c)) / np.maximum(n_len, 1e-300), 0, 1)
    visible = face_map >= 0
    f = np.maximum(face_map, 0)
    lit = visible & ~shadow & ~shadow_own & facing_light[f]
    shaded[visible] = ambient
    shaded[lit] = ambient + (1 - ambient) * lit_value[f[lit]]
    return ScanlineImage(shadow & visible, shaded, face_map, built, shadow_own & visible, listed, len(seen))


def _cover(vertices, faces, pairs, receivers, toward, owners, light, cam_matrix, face_map, shadow, shadow_own, scale,
           tol):
    """Scan-convert the shadows of every pair whose receiver is one of ``receivers``
    ``(r,)`` (with ``toward`` ``(r, 3)``, their normals turned to the light) into
    ``shadow`` (other objects' shadows) and ``shadow_own`` (their own object's), both
    ``(h, w) bool``, in place; returns how many shadow projections were built and how
    many pairs were listed.

    From a light-space index the pairs are never listed: each shadower finds its
    receivers in a grid over the receivers' intervals and is projected onto each at once
    (:func:`shadows.walk_shadows`); from lists (:class:`ShadowPairs`) the pairs are read."""
    if len(receivers) == 0:
        return 0, 0
    slot_of = np.full(len(faces), -1, dtype=np.int64)
    slot_of[receivers] = np.arange(len(receivers))
    normal = toward / np.maximum(np.linalg.norm(toward, axis=1, keepdims=True), 1e-300)
    offset = np.einsum("ij,ij->i", normal, vertices[faces[receivers, 0]])
    point = light.kind == "POINT"
    light_height = normal @ light.vector - offset if point else np.zeros(len(receivers))
    box = kernels.face_boxes(face_map, slot_of, len(receivers))
    threads = jit.set_threads()
    plane = (normal, offset, light_height, box, receivers, point, np.asarray(light.vector, dtype=np.float64),
             np.ascontiguousarray(cam_matrix, dtype=np.float64), tol.clip * scale, tol.zero, face_map)
    if isinstance(pairs, IndexedPairs) and pairs._all is None:
        if pairs.index.intervals is None:
            return 0, 0
        out, built, listed = _walk(pairs.index, vertices, faces, owners, slot_of, plane, threads)
    else:
        out, built, listed = _listed(pairs, vertices, faces, owners, slot_of, plane, threads)
    np.any(out[:, 0], axis=0, out=shadow)
    np.any(out[:, 1], axis=0, out=shadow_own)
    return built, listed


def _walk(index, vertices, faces, owners, slot_of, plane, threads):
    """:func:`_cover` from a light-space index: ``(images (runs, 2, h, w), built, listed)``."""
    normal, offset, light_height, _, receivers, point, light_vector, matrix, eps, zero, face_map = plane
    height, width = face_map.shape
    iv = index.intervals
    ox, oy, cell, nx, ny, cell_start, entry, bigs, smalls = interval_grid(iv, iv.of(receivers), index.max_cells)

    def table(sel):
        # Each receiver interval's bounds and far side in one row, with its slot.
        return np.column_stack([iv.lo[sel], iv.hi[sel], iv.plo[sel], iv.phi[sel], iv.far[iv.ids[sel]]]), \
            slot_of[iv.ids[sel]]
    grid = (ox, oy, cell, nx, ny, cell_start, *table(entry), *table(bigs), *table(smalls))
    # The receivers every shadower is tested against (a ground) get their plane's
    # projection of every vertex once, as long as that fits in 256 MB.
    cached = np.unique(slot_of[iv.ids[bigs]])[:max(1, (1 << 28) // (16 * max(len(vertices), 1)))]
    cache_of = np.full(len(receivers), -1, dtype=np.int64)
    cache_of[cached] = np.arange(len(cached))
    screens = shadows.vertex_screens(vertices, cached, normal, offset, light_height, point, light_vector, matrix, eps,
                                     zero, width, height)
    # A few runs per thread, each with an image of its own (at most 256 MB of them).
    chunks = int(max(1, min(4 * threads, len(faces) // 4096 + 1, (1 << 28) // (2 * height * width))))
    out = np.zeros((chunks, 2, height, width), dtype=bool)
    built, listed = np.zeros(chunks, dtype=np.int64), np.zeros(chunks, dtype=np.int64)
    own_of = np.zeros(0, dtype=np.int64) if owners is None else np.ascontiguousarray(owners, dtype=np.int64)
    shadows.walk_shadows(*iv.args(), *grid, slot_of, own_of, vertices, faces, *plane, cache_of, screens, chunks, out,
                         built, listed)
    return out, int(built.sum()), int(listed.sum())


def _listed(pairs, vertices, faces, owners, slot_of, plane, threads):
    """:func:`_cover` from listed pairs: ``(images (runs, 2, h, w), built, listed)``."""
    receivers, face_map = plane[4], plane[-1]
    b, a = pairs.pairs_of(receivers)
    chunks = int(min(max(len(b) // 4096, 1), 2 * threads))
    out = np.zeros((chunks, 2) + face_map.shape, dtype=bool)
    built = np.zeros(chunks, dtype=np.int64)
    if len(b):
        same = np.zeros(len(a), dtype=bool) if owners is None else owners[a] == owners[b]
        shadows.cover_shadows(vertices, faces, b, slot_of[a], same, *plane, chunks, out, built)
    return out, int(built.sum()), len(b)


def _eye_side(cam_matrix, points, normals):
    """+1 where a face's normal points to the camera's side, -1 where away."""
    m = np.asarray(cam_matrix, dtype=np.float64)
    if np.allclose(m[3, :3], 0.0):
        # Orthographic: the view direction is the world direction that clip z grows along.
        forward = np.linalg.solve(m[:3, :3], np.array([0.0, 0.0, 1.0]))
        return np.where(normals @ forward < 0, 1.0, -1.0)
    # Perspective: the eye is where clip x, y and w all vanish.
    eye = np.linalg.solve(m[[0, 1, 3], :3], -m[[0, 1, 3], 3])
    return np.where(np.einsum("ij,ij->i", normals, eye - points) > 0, 1.0, -1.0)


def shadows_on_receiver_planes(vertices, faces, shadower, receiver, toward, light: Light, tol: Tolerance = TOL):
    """The shadow of face ``shadower[p]`` on the plane of face ``receiver[p]``, for every pair.

    Parameters
    ----------
    vertices : (n, 3) float64
    faces : (m, 3) int64
    shadower, receiver : (p,) int64
    toward : (m, 3) float64
        Each face's normal, turned to the side the light is on.

    Returns
    -------
    on_plane : (t, 3, 3) float64
        Shadow triangles on the receivers' planes (the parts of each shadower between the
        plane and the light, projected from the light with the homogeneous shadow matrix).
    pair : (t,) int64
        The pair each triangle belongs to.
    """
    if len(shadower) == 0:
        return np.zeros((0, 3, 3)), np.zeros(0, dtype=np.int64)
    rv = vertices[faces[receiver, 0]]
    normal = toward[receiver] / np.maximum(np.linalg.norm(toward[receiver], axis=1, keepdims=True), 1e-300)
    offset = np.einsum("ij,ij->i", normal, rv)
    scale = max(float(np.ptp(vertices, axis=0).max()), 1e-12)
    eps = tol.clip * scale
    corners = vertices[faces[shadower]]  # (p, 3, 3): every pair gets its own copy
    pair = np.arange(len(shadower))

    def clip_pairs(corners, pair, signed_of):
        v = corners.reshape(-1, 3)
        owner = np.repeat(pair, 3)
        vv, ff, parent = clip_triangles(v, np.arange(len(v)).reshape(-1, 3), signed_of(v, owner))
        return vv[ff], pair[parent]

    # Only what lies between the receiver's plane and the light shadows it.
    corners, pair = clip_pairs(corners, pair, lambda v, o: np.einsum("ij,ij->i", v, normal[o]) - offset[o] - eps)
    light_height = None
    if light.kind == "POINT":
        light_height = light.vector @ normal.T - offset

        def below_light(v, o):
            return light_height[o] - (np.einsum("ij,ij->i", v, normal[o]) - offset[o]) - eps
        corners, pair = clip_pairs(corners, pair, below_light)
    if len(corners) == 0:
        return np.zeros((0, 3, 3)), np.zeros(0, dtype=np.int64)
    n = normal[pair][:, None, :]
    h = np.einsum("kij,kij->ki", corners, np.broadcast_to(n, corners.shape)) - offset[pair][:, None]
    if light.kind == "SUN":
        along = h / np.maximum(np.einsum("kij,j->ki", n, light.vector), 1e-12)
        on_plane = corners - along[:, :, None] * light.vector
    else:
        hl = light_height[pair][:, None]
        on_plane = light.vector + (corners - light.vector) * (hl / np.maximum(hl - h, 1e-300))[:, :, None]
    return on_plane, pair
