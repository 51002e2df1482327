"""Scan-line shadows (lesson section 1.3.1; Appel, Bouknight and Kelley): a scan-line
renderer that walks the image row by row with an edge table and an active edge list,
finds the visible polygon's spans along each row, and cuts from each span the segments
its candidate shadowers (from :mod:`addon.core.angular`) shadow: each shadower's shadow
projected onto the span's polygon's plane, then onto the screen, then into the row.
"""
from dataclasses import dataclass

import numpy as np

from .angular import ShadowPairs
from .clip import clip_triangles
from .geometry import Light
from .projection import apply_homogeneous
from .raster import _screen_vertices, clip_near
from .tolerance import TOL, Tolerance


@dataclass
class ScanlineImage:
    """``shadow`` ``(h, w) bool`` (shadows cast by other objects, or by any face when no owners
    were given); ``shaded`` ``(h, w) float64`` (Lambert with the light, shadowed and unlit
    parts at the ambient level, 0 where empty); ``face`` ``(h, w) int64`` (-1 where empty);
    ``shadow_triangles``, how many shadow projections were built; ``shadow_own`` ``(h, w)
    bool``, shadows a face's own object casts on it."""

    shadow: np.ndarray
    shaded: np.ndarray
    face: np.ndarray
    shadow_triangles: int
    shadow_own: np.ndarray = None


def _edge_table(sx, sy, n_tri):
    """Every triangle's three edges walked from their upper end: ``(tri, ya, yb, xa, slope)``,
    sorted by the first row each edge crosses (the edge table)."""
    i = np.array([0, 1, 2])
    j = np.array([1, 2, 0])
    tri = np.repeat(np.arange(n_tri), 3)
    y0, y1 = sy[i].T.reshape(-1), sy[j].T.reshape(-1)
    x0, x1 = sx[i].T.reshape(-1), sx[j].T.reshape(-1)
    down = y0 <= y1
    ya, yb = np.where(down, y0, y1), np.where(down, y1, y0)
    xa, xb = np.where(down, x0, x1), np.where(down, x1, x0)
    with np.errstate(divide="ignore", invalid="ignore"):
        slope = np.where(yb > ya, (xb - xa) / (yb - ya), 0.0)
    first = np.ceil(ya)
    last = np.ceil(yb) - 1  # half-open in y: rows ya <= y < yb
    keep = last >= first
    order = np.argsort(first[keep], kind="stable")
    sel = np.flatnonzero(keep)[order]
    return tri[sel], ya[sel], xa[sel], slope[sel], first[sel].astype(np.int64), last[sel].astype(np.int64)


def _row_spans(active, tri, ya, xa, slope, y):
    """Spans ``(tri, x_left, x_right)`` of the triangles the active edges cross at row ``y``."""
    x = xa[active] + (y - ya[active]) * slope[active]
    t = tri[active]
    order = np.lexsort((x, t))
    t, x = t[order], x[order]
    # The half-open rule gives every triangle on the row exactly two crossings.
    return t[0::2], x[0::2], x[1::2]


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
        For each face, the faces that may shadow it.
    owners : (m,) int64, optional
        The object of each face: a face's own object's shadows come apart in
        ``shadow_own``, for the caller's shadow-terminator handling.
    drawn : (m,) bool, optional
        The faces the camera sees (default all); the others still shadow, through ``pairs``.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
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
    live = np.flatnonzero(ok)
    et_tri, et_ya, et_xa, et_slope, et_first, et_last = _edge_table(sx[:, live], sy[:, live], len(live))
    et_tri = live[et_tri]

    # Pass 1, visibility: the active edge list walks down the rows; along each row the
    # spans of the active triangles are z-tested at the pixel centres they cover.
    next_edge = 0
    active = np.zeros(0, dtype=np.int64)
    last_row = min(height - 1, int(et_last.max(initial=-1)))
    for y in range(max(0, int(et_first.min(initial=0))), last_row + 1):
        # The edge table is sorted by first row: the edges that join at this row are the
        # next run of it.
        start, next_edge = next_edge, int(np.searchsorted(et_first, y, side="right"))
        active = np.concatenate([active, np.arange(start, next_edge)])
        # Edges leave the list after their last row (edges that began above the image
        # may have ended before its first row).
        active = active[et_last[active] >= y]
        if len(active) == 0:
            if next_edge >= len(et_first):
                break
            continue
        t, xl, xr = _row_spans(active, et_tri, et_ya, et_xa, et_slope, y)
        c0 = np.maximum(np.ceil(xl), 0).astype(np.int64)
        c1 = np.minimum(np.ceil(xr) - 1, width - 1).astype(np.int64)
        n = np.maximum(c1 - c0 + 1, 0)
        if n.sum() == 0:
            continue
        frag = np.repeat(np.arange(len(t)), n)
        col = c0[frag] + (np.arange(len(frag)) - np.repeat(np.cumsum(n) - n, n))
        tt = t[frag]
        z = sz[0, tt] + gx[tt] * (col - sx[0, tt]) + gy[tt] * (y - sy[0, tt])
        inside = (z >= -1.0) & (z <= 1.0)
        col, tt, z = col[inside], tt[inside], z[inside]
        row_z = np.full(width, np.inf)
        np.minimum.at(row_z, col, z)
        win = z <= row_z[col]
        face_map[y, col[win]] = face_id[tt[win]]

    # Pass 2, shadows: for each visible face, its candidate shadowers' shadows on its
    # plane, projected to the screen, scan-converted into the rows of its spans.
    seen = np.unique(face_map[face_map >= 0])
    tri_v = vertices[faces]
    normals = np.cross(tri_v[:, 1] - tri_v[:, 0], tri_v[:, 2] - tri_v[:, 0])
    n_len = np.linalg.norm(normals, axis=1)
    to_light_c = light.directions_to_light(tri_v.mean(axis=1))
    # Two-sided faces: the side the camera sees is the one lit or not.
    sided = normals * _eye_side(cam_matrix, tri_v.mean(axis=1), normals)[:, None]
    facing_light = np.einsum("ij,ij->i", sided, to_light_c) > tol.facing * np.maximum(n_len, tol.zero)
    # Every visible face gets its shadows, those turned away from the light too (smooth
    # shading may light them): on the plane with its normal turned to the light.
    toward = normals * np.where(np.einsum("ij,ij->i", normals, to_light_c) >= 0, 1.0, -1.0)[:, None]
    receivers = seen[n_len[seen] > tol.zero]
    a, b = pairs.pairs_of(receivers)
    shadow_tris, pair_of = _shadows_on_planes(vertices, faces, a, b, toward, light, cam_matrix,
                                              width, height, tol)
    shadow_own = np.zeros_like(shadow)
    if len(shadow_tris):
        same = np.zeros(len(pair_of), dtype=bool) if owners is None else owners[a[pair_of]] == owners[b[pair_of]]
        shadow |= _cover_rows(shadow_tris[~same], b[pair_of[~same]], face_map, width, height)
        shadow_own |= _cover_rows(shadow_tris[same], b[pair_of[same]], face_map, width, height)
    lit_value = np.clip(np.abs(np.einsum("ij,ij->i", normals, to_light_c)) / np.maximum(n_len, 1e-300), 0, 1)
    visible = face_map >= 0
    f = np.maximum(face_map, 0)
    lit = visible & ~shadow & ~shadow_own & facing_light[f]
    shaded[visible] = ambient
    shaded[lit] = ambient + (1 - ambient) * lit_value[f[lit]]
    return ScanlineImage(shadow & visible, shaded, face_map, len(shadow_tris), shadow_own & visible)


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


def _shadows_on_planes(vertices, faces, shadower, receiver, sided, light, cam_matrix, width, height, tol):
    """Screen triangles ``(k, 3, 2)`` of the shadow of face ``shadower[p]`` on the plane of
    face ``receiver[p]`` for every pair p, with the pair of each ``(k,)``."""
    on_plane, pair = shadows_on_receiver_planes(vertices, faces, shadower, receiver, sided, light, tol)
    if len(on_plane) == 0:
        return np.zeros((0, 3, 2)), np.zeros(0, dtype=np.int64)
    clip = apply_homogeneous(cam_matrix, on_plane.reshape(-1, 3))
    tri, sub = clip_near(clip, np.arange(len(clip)).reshape(-1, 3))
    w = tri[:, :, 3]
    keep = np.all(w > tol.zero, axis=1)
    tri, w, sub = tri[keep], w[keep], sub[keep]
    sx = (tri[:, :, 0] / w * 0.5 + 0.5) * width - 0.5
    sy = (0.5 - tri[:, :, 1] / w * 0.5) * height - 0.5
    return np.stack([sx, sy], axis=2), pair[sub]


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


def _cover_rows(tris, owner, face_map, width, height):
    """Pixels ``(h, w) bool`` inside one of the screen triangles ``tris`` ``(k, 3, 2)`` whose
    ``owner`` face is the face visible there: the shadowed segments of the spans.  Each
    triangle is only walked over the rows and columns where its owner is visible."""
    shadow = np.zeros((height, width), dtype=bool)
    if len(tris) == 0:
        return shadow
    rows_v, cols_v = np.nonzero(face_map >= 0)
    faces_v = face_map[rows_v, cols_v]
    n_faces = int(max(faces_v.max(initial=0), owner.max(initial=0))) + 1
    rmin = np.full(n_faces, height)
    rmax = np.full(n_faces, -1)
    cmin = np.full(n_faces, width)
    cmax = np.full(n_faces, -1)
    np.minimum.at(rmin, faces_v, rows_v)
    np.maximum.at(rmax, faces_v, rows_v)
    np.minimum.at(cmin, faces_v, cols_v)
    np.maximum.at(cmax, faces_v, cols_v)
    sx, sy = tris[:, :, 0].T, tris[:, :, 1].T
    et_tri, et_ya, et_xa, et_slope, et_first, et_last = _edge_table(sx, sy, len(tris))
    o = owner[et_tri]
    lo = np.maximum(np.clip(et_first, 0, height), rmin[o])
    hi = np.minimum(np.clip(et_last + 1, 0, height), rmax[o] + 1)
    count = np.maximum(hi - lo, 0)
    edge = np.repeat(np.arange(len(et_tri)), count)
    y = lo[edge] + (np.arange(len(edge)) - np.repeat(np.cumsum(count) - count, count))
    x = et_xa[edge] + (y - et_ya[edge]) * et_slope[edge]
    t = et_tri[edge]
    order = np.lexsort((x, y, t))
    t, y, x = t[order], y[order], x[order]
    # Two crossings per (triangle, row): the shadow's segment on that row.
    t, y, xl, xr = t[0::2], y[0::2], x[0::2], x[1::2]
    c0 = np.maximum(np.ceil(xl), cmin[owner[t]]).astype(np.int64)
    c1 = np.minimum(np.ceil(xr) - 1, cmax[owner[t]]).astype(np.int64)
    n = np.maximum(c1 - c0 + 1, 0)
    frag = np.repeat(np.arange(len(t)), n)
    col = c0[frag] + (np.arange(len(frag)) - np.repeat(np.cumsum(n) - n, n))
    row = y[frag]
    mine = face_map[row, col] == owner[t[frag]]
    shadow[row[mine], col[mine]] = True
    return shadow
