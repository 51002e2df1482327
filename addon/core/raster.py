"""A z-buffer rasterizer in numpy: depth and face id per pixel centre.

It takes clip-space coordinates, so the same code renders the scene camera's view
(Blender's ``calc_matrix_camera`` times the inverse camera matrix) and, in the shadow
methods, a light's view (an orthographic or perspective matrix of our own).
Conventions: OpenGL clip space (visible when ``-w <= z <= w``), pixel ``(row, col)``
has its centre at ``col + 0.5`` from the left and ``row + 0.5`` from the top.
"""
from dataclasses import dataclass

import numpy as np

from .tolerance import TOL, Tolerance

#: Candidate pixels evaluated at once; bounds the rasterizer's working memory.
_BATCH = 1 << 22
#: Triangles whose pixel box is wider than 2**_BIG_LEVEL are drawn one at a time.
_BIG_LEVEL = 5


@dataclass
class Raster:
    """A rasterized view.

    ``depth`` ``(h, w) float64``: NDC depth in [-1, 1] of the nearest surface, 1.0 where
    empty.  ``face`` ``(h, w) int64``: index of the nearest face, -1 where empty.
    """

    depth: np.ndarray
    face: np.ndarray

    @property
    def covered(self):
        """``(h, w) bool``: pixels that show some face."""
        return self.face >= 0


def to_clip(matrix, points):
    """Clip-space coordinates ``(n, 4)`` of world ``points`` ``(n, 3)`` under ``matrix`` ``(4, 4)``."""
    from .projection import apply_homogeneous
    return apply_homogeneous(matrix, points)


def clip_near(clip, faces):
    """Cut triangles by the near plane ``z + w >= 0`` in clip space.

    Parameters
    ----------
    clip : (n, 4) float64
    faces : (m, 3) int64

    Returns
    -------
    tri : (t, 3, 4) float64
        Clip-space corners of the triangles in front of the near plane.
    face : (t,) int64
        The input face each one came from.
    """
    d = clip[:, 2] + clip[:, 3]
    inside = d >= 0
    count = inside[faces].sum(axis=1)
    whole = np.flatnonzero(count == 3)
    out_tris = [clip[faces[whole]]]
    out_face = [whole]
    cut = np.flatnonzero((count == 1) | (count == 2))
    if len(cut):
        tri = faces[cut]
        alone = np.where(count[cut, None] == 1, inside[tri], ~inside[tri])
        shift = np.argmax(alone, axis=1)
        tri = np.take_along_axis(tri, (np.arange(3)[None, :] + shift[:, None]) % 3, axis=1)
        a, b, c = clip[tri[:, 0]], clip[tri[:, 1]], clip[tri[:, 2]]
        da, db, dc = d[tri[:, 0]], d[tri[:, 1]], d[tri[:, 2]]
        p_ab = a + (da / (da - db))[:, None] * (b - a)
        p_ac = a + (da / (da - dc))[:, None] * (c - a)
        one = count[cut] == 1
        two = ~one
        out_tris += [np.stack([a, p_ab, p_ac], 1)[one], np.stack([p_ab, b, c], 1)[two],
                     np.stack([p_ab, c, p_ac], 1)[two]]
        out_face += [cut[one], cut[two], cut[two]]
    return np.concatenate(out_tris), np.concatenate(out_face)


def rasterize(clip, faces, width, height, tol: Tolerance = TOL):
    """Nearest face and its depth at every pixel centre.

    Parameters
    ----------
    clip : (n, 4) float64
        Clip-space vertices (see :func:`to_clip`).
    faces : (m, 3) int64
        Triangles; both sides are drawn, as Blender renders them.
    width, height : int
        Image size in pixels.

    Returns
    -------
    Raster
        ``depth`` and ``face``, each ``(height, width)``.
    """
    zbuf = np.full(width * height, np.inf)
    fbuf = np.full(width * height, -1, dtype=np.int64)
    for pix, z, face, _ in fragment_batches(clip, faces, width, height, tol=tol):
        np.minimum.at(zbuf, pix, z)
        win = z <= zbuf[pix]
        fbuf[pix[win]] = face[win]
    zbuf[fbuf < 0] = 1.0
    return Raster(zbuf.reshape(height, width), fbuf.reshape(height, width))


def fragment_batches(clip, faces, width, height, far_clip=True, tol: Tolerance = TOL):
    """Every pixel centre that every triangle covers, in batches.

    Parameters
    ----------
    clip : (n, 4) float64
        Clip-space vertices; points at infinity (w = 0) are allowed.
    faces : (m, 3) int64
    width, height : int
    far_clip : bool
        Drop fragments beyond the far plane (NDC z > 1).  Counting passes that must see
        geometry at infinity turn it off.

    Yields
    ------
    pix : (k,) int64
        Pixel index ``row * width + col``.
    z : (k,) float64
        NDC depth of the fragment.
    face : (k,) int64
        The input face.
    front : (k,) bool
        True where the face is counter-clockwise on screen (OpenGL's front face).
    """
    clip = np.asarray(clip, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if len(faces) == 0:
        return
    screen = _screen_vertices(clip, faces, width, height, tol)
    if screen is None:
        return
    vx, vy, vz, faces, face_id = screen

    # Most triangles of a dense mesh hold no pixel centre at all: drop them on x alone,
    # before anything else of them is gathered.
    f0, f1, f2 = faces[:, 0], faces[:, 1], faces[:, 2]
    x0, x1, x2 = vx[f0], vx[f1], vx[f2]
    col0 = np.ceil(np.minimum(np.minimum(x0, x1), x2))
    col1 = np.floor(np.maximum(np.maximum(x0, x1), x2))
    keep = np.flatnonzero((col0 <= col1) & (col1 >= 0) & (col0 <= width - 1))
    faces, face_id, col0, col1 = faces[keep], face_id[keep], col0[keep], col1[keep]
    sx = np.stack([x0[keep], x1[keep], x2[keep]])
    sy = vy[faces.T]
    row0 = np.ceil(sy.min(axis=0))
    row1 = np.floor(sy.max(axis=0))
    area = (sx[1] - sx[0]) * (sy[2] - sy[0]) - (sx[2] - sx[0]) * (sy[1] - sy[0])
    live = (row0 <= row1) & (row1 >= 0) & (row0 <= height - 1) & (np.abs(area) > tol.zero)
    keep = np.flatnonzero(live)
    if len(keep) == 0:
        return
    sx, sy, area, face_id = sx[:, keep], sy[:, keep], area[keep], face_id[keep]
    sz = vz[faces[keep].T]
    col0 = np.clip(col0[keep], 0, width - 1).astype(np.int64)
    col1 = np.clip(col1[keep], 0, width - 1).astype(np.int64)
    row0 = np.clip(row0[keep], 0, height - 1).astype(np.int64)
    row1 = np.clip(row1[keep], 0, height - 1).astype(np.int64)
    span = np.maximum(col1 - col0 + 1, row1 - row0 + 1)
    # Pixel rows grow downwards, so a counter-clockwise face in NDC has negative area here.
    front = area < 0
    z_max = 1.0 if far_clip else np.inf

    # Small triangles are grouped by the power of two that bounds their pixel box, so each
    # group is tested against a fixed grid of candidate pixels in one vectorised step;
    # large ones are drawn one by one over their own box.
    level = np.ceil(np.log2(span)).astype(np.int64)
    box = (col0, col1, row0, row1)
    for t in np.flatnonzero(level > _BIG_LEVEL):
        pix, z = _cover_big(t, sx, sy, sz, area, box, width, z_max, tol)
        yield pix, z, np.full(len(pix), face_id[t]), np.full(len(pix), front[t])
    for lv in np.unique(level[level <= _BIG_LEVEL]):
        side = 1 << int(lv)
        ids = np.flatnonzero(level == lv)
        offsets = np.arange(side * side)
        dx, dy = offsets % side, offsets // side
        per_batch = max(1, _BATCH // (side * side))
        for start in range(0, len(ids), per_batch):
            t = ids[start:start + per_batch]
            pix, z, tt = _cover_group(t, dx, dy, sx, sy, sz, area, box, width, z_max, tol)
            yield pix, z, face_id[tt], front[tt]


def _screen_vertices(clip, faces, width, height, tol):
    """Screen positions of the vertices, with faces cut by the near plane.

    Returns ``(vx, vy, vz, faces, face_id)``: pixel x and y (pixel centres on integers)
    and NDC z of each vertex ``(n',)``, triangles ``(t, 3)`` indexing them, and the input
    face of each triangle ``(t,)``; or None when nothing is in front of the near plane.
    Faces across the near plane are cut in clip space and their pieces get vertices of
    their own, appended after the input's.
    """
    w = clip[:, 3]
    front = (clip[:, 2] + w >= 0) & (w > tol.zero)
    whole = front[faces[:, 0]] & front[faces[:, 1]] & front[faces[:, 2]]
    face_id = np.arange(len(faces))
    if not whole.all():
        tri, sub = clip_near(clip, faces[~whole])
        ok = np.all(tri[:, :, 3] > tol.zero, axis=1)
        tri, sub = tri[ok], sub[ok]
        first = len(clip)
        clip = np.concatenate([clip, tri.reshape(-1, 4)])
        front = np.concatenate([front, np.ones(3 * len(tri), dtype=bool)])
        new_faces = first + np.arange(3 * len(tri)).reshape(-1, 3)
        face_id = np.concatenate([face_id[whole], np.flatnonzero(~whole)[sub]])
        faces = np.concatenate([faces[whole], new_faces])
        w = clip[:, 3]
    if len(faces) == 0:
        return None
    safe_w = np.where(front, w, 1.0)
    vx = (clip[:, 0] / safe_w * 0.5 + 0.5) * width - 0.5
    vy = (0.5 - clip[:, 1] / safe_w * 0.5) * height - 0.5
    vz = clip[:, 2] / safe_w
    return vx, vy, vz, faces, face_id


def _cover_group(t, dx, dy, sx, sy, sz, area, box, width, z_max, tol):
    col0, col1, row0, row1 = box
    cols = col0[t, None] + dx[None, :]
    rows = row0[t, None] + dy[None, :]
    inbox = (cols <= col1[t, None]) & (rows <= row1[t, None])
    ti, ci = np.nonzero(inbox)
    tt = t[ti]
    px = cols[ti, ci].astype(np.float64)
    py = rows[ti, ci].astype(np.float64)
    x0, x1, x2 = sx[0, tt], sx[1, tt], sx[2, tt]
    y0, y1, y2 = sy[0, tt], sy[1, tt], sy[2, tt]
    a = area[tt]
    # Barycentric weights from the edge functions; inclusive edges (tolerance scaled by
    # the area) so that a pixel centre on a shared edge is covered by at least one face.
    b0 = ((x1 - px) * (y2 - py) - (x2 - px) * (y1 - py)) / a
    b1 = ((x2 - px) * (y0 - py) - (x0 - px) * (y2 - py)) / a
    b2 = 1.0 - b0 - b1
    e = tol.raster_edge
    inside = (b0 >= -e) & (b1 >= -e) & (b2 >= -e)
    z = b0 * sz[0, tt] + b1 * sz[1, tt] + b2 * sz[2, tt]
    inside &= (z >= -1.0) & (z <= z_max)
    pix = (rows[ti, ci] * width + cols[ti, ci])[inside]
    return pix, z[inside], tt[inside]


def _cover_big(t, sx, sy, sz, area, box, width, z_max, tol):
    """One large triangle over its pixel box: edge functions and depth are affine in the
    pixel position, so each is an outer sum of a column term and a row term."""
    col0, col1, row0, row1 = (b[t] for b in box)
    xs = np.arange(col0, col1 + 1, dtype=np.float64)
    ys = np.arange(row0, row1 + 1, dtype=np.float64)[:, None]
    x, y, z, a = sx[:, t], sy[:, t], sz[:, t], area[t]
    inside = np.ones((len(ys), len(xs)), dtype=bool)
    bary = []
    for i, j in ((1, 2), (2, 0)):
        # Weight of corner k = (3 - i - j): the edge function of edge (i, j) over the area.
        b = ((x[i] - xs) * (y[j] - ys) - (x[j] - xs) * (y[i] - ys)) / a
        bary.append(b)
        inside &= b >= -tol.raster_edge
    b2 = 1.0 - bary[0] - bary[1]
    inside &= b2 >= -tol.raster_edge
    depth = bary[0] * z[0] + bary[1] * z[1] + b2 * z[2]
    inside &= (depth >= -1.0) & (depth <= z_max)
    rr, cc = np.nonzero(inside)
    return (rr + row0) * width + (cc + col0), depth[rr, cc]
