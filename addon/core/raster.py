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
    points = np.asarray(points, dtype=np.float64)
    return points @ matrix[:, :3].T + matrix[:, 3]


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
    clip = np.asarray(clip, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    n_pix = width * height
    zbuf = np.full(n_pix, np.inf)
    fbuf = np.full(n_pix, -1, dtype=np.int64)
    if len(faces) == 0:
        return Raster(np.ones((height, width)), fbuf.reshape(height, width))

    cols = _screen_columns(clip, faces, width, height, tol)
    if cols is None:
        return Raster(np.ones((height, width)), fbuf.reshape(height, width))
    sx, sy, sz, face_id = cols

    col0 = np.ceil(np.minimum(np.minimum(sx[0], sx[1]), sx[2]))
    col1 = np.floor(np.maximum(np.maximum(sx[0], sx[1]), sx[2]))
    # Most triangles of a dense mesh hold no pixel centre at all; drop them on x alone
    # before any other work is done on them.
    keep = np.flatnonzero((col0 <= col1) & (col1 >= 0) & (col0 <= width - 1))
    sx, sy, sz = sx[:, keep], sy[:, keep], sz[:, keep]
    col0, col1, face_id = col0[keep], col1[keep], face_id[keep]
    row0 = np.ceil(np.minimum(np.minimum(sy[0], sy[1]), sy[2]))
    row1 = np.floor(np.maximum(np.maximum(sy[0], sy[1]), sy[2]))
    area = (sx[1] - sx[0]) * (sy[2] - sy[0]) - (sx[2] - sx[0]) * (sy[1] - sy[0])
    live = (row0 <= row1) & (row1 >= 0) & (row0 <= height - 1) & (np.abs(area) > tol.zero)
    keep = np.flatnonzero(live)
    if len(keep) == 0:
        return Raster(np.ones((height, width)), fbuf.reshape(height, width))
    sx, sy, sz, area, face_id = sx[:, keep], sy[:, keep], sz[:, keep], area[keep], face_id[keep]
    col0 = np.clip(col0[keep], 0, width - 1).astype(np.int64)
    col1 = np.clip(col1[keep], 0, width - 1).astype(np.int64)
    row0 = np.clip(row0[keep], 0, height - 1).astype(np.int64)
    row1 = np.clip(row1[keep], 0, height - 1).astype(np.int64)
    span = np.maximum(col1 - col0 + 1, row1 - row0 + 1)

    # Triangles are grouped by the power of two that bounds their pixel box, so each group
    # is tested against a fixed grid of candidate pixels in one vectorised step.
    level = np.ceil(np.log2(span)).astype(np.int64)
    box = (col0, col1, row0, row1)
    for lv in np.unique(level):
        side = 1 << int(lv)
        ids = np.flatnonzero(level == lv)
        offsets = np.arange(side * side)
        dx, dy = offsets % side, offsets // side
        per_batch = max(1, _BATCH // (side * side))
        for start in range(0, len(ids), per_batch):
            t = ids[start:start + per_batch]
            _raster_group(t, dx, dy, sx, sy, sz, area, box, face_id, width, zbuf, fbuf, tol)
    empty = fbuf < 0
    zbuf[empty] = 1.0
    return Raster(zbuf.reshape(height, width), fbuf.reshape(height, width))


def _screen_columns(clip, faces, width, height, tol):
    """Screen x, y (pixel units, centres on integers) and NDC z of each triangle corner.

    Returns ``(sx, sy, sz, face_id)`` with ``sx`` etc. ``(3, t)`` (one row per corner),
    or None when nothing is in front of the near plane.
    """
    w = clip[:, 3]
    front = (clip[:, 2] + w >= 0) & (w > tol.zero)
    whole = front[faces[:, 0]] & front[faces[:, 1]] & front[faces[:, 2]]
    # Faces wholly in front of the near plane: project each vertex once, then gather.
    safe_w = np.where(front, w, 1.0)
    vx = (clip[:, 0] / safe_w * 0.5 + 0.5) * width - 0.5
    vy = (0.5 - clip[:, 1] / safe_w * 0.5) * height - 0.5
    vz = clip[:, 2] / safe_w
    if whole.all():
        f = faces.T
        return vx[f], vy[f], vz[f], np.arange(len(faces))
    ids = np.flatnonzero(whole)
    f = faces[ids].T
    parts = [(vx[f], vy[f], vz[f], ids)]
    # Faces across the near plane are cut in clip space.
    crossing = np.flatnonzero(~whole)
    tri, sub = clip_near(clip, faces[crossing])
    tw = tri[:, :, 3]
    ok = np.all(tw > tol.zero, axis=1)
    tri, sub, tw = tri[ok], sub[ok], tw[ok]
    parts.append((((tri[:, :, 0] / tw * 0.5 + 0.5) * width - 0.5).T,
                  ((0.5 - tri[:, :, 1] / tw * 0.5) * height - 0.5).T,
                  (tri[:, :, 2] / tw).T, crossing[sub]))
    sx = np.concatenate([p[0] for p in parts], axis=1)
    sy = np.concatenate([p[1] for p in parts], axis=1)
    sz = np.concatenate([p[2] for p in parts], axis=1)
    face_id = np.concatenate([p[3] for p in parts])
    if len(face_id) == 0:
        return None
    return sx, sy, sz, face_id


def _raster_group(t, dx, dy, sx, sy, sz, area, box, face_id, width, zbuf, fbuf, tol):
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
    inside &= (z >= -1.0) & (z <= 1.0)
    pix = (rows[ti, ci] * width + cols[ti, ci])[inside]
    z = z[inside]
    tt = tt[inside]
    np.minimum.at(zbuf, pix, z)
    win = z <= zbuf[pix]
    fbuf[pix[win]] = face_id[tt[win]]
