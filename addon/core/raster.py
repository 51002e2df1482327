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
_BATCH = 1 << 20
#: Spans at least this long are z-tested as slices of the buffer by :func:`rasterize`.
_RUN = 192


@dataclass
class SpanRuns:
    """Long spans, each a run of ``length`` pixels from index ``start``, depth ``z0`` at
    the first and ``step`` more at each next; arrays ``(r,)``."""

    start: np.ndarray
    length: np.ndarray
    z0: np.ndarray
    step: np.ndarray
    face: np.ndarray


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
    zbuf, fbuf = _zbuffer(clip, faces, width, height, True, tol)
    zbuf[fbuf < 0] = 1.0
    return Raster(zbuf.reshape(height, width), fbuf.reshape(height, width))


def depth_map(clip, faces, width, height, tol: Tolerance = TOL):
    """The nearest NDC depth at every pixel centre, ``(h, w) float64``, +inf where empty:
    :func:`rasterize` without the face ids, for a shadow map's pass 1."""
    zbuf, _ = _zbuffer(clip, faces, width, height, False, tol)
    return zbuf.reshape(height, width)


def _zbuffer(clip, faces, width, height, want_face, tol):
    zbuf = np.full(width * height, np.inf)
    fbuf = np.full(width * height, -1, dtype=np.int64) if want_face else None
    for batch in fragment_batches(clip, faces, width, height, tol=tol, runs_from=_RUN):
        if isinstance(batch, SpanRuns):
            # Long spans: the z-test on a contiguous slice of the buffer, no scatter.
            for p0, n, z0, g, face in zip(batch.start, batch.length, batch.z0, batch.step, batch.face):
                z = z0 + g * np.arange(n)
                zs = zbuf[p0:p0 + n]
                nearer = (z < zs) & (z >= -1.0) & (z <= 1.0)
                zs[nearer] = z[nearer]
                if want_face:
                    fbuf[p0:p0 + n][nearer] = face
            continue
        pix, z, face, _ = batch
        np.minimum.at(zbuf, pix, z)
        if want_face:
            win = z <= zbuf[pix]
            fbuf[pix[win]] = face[win]
    return zbuf, fbuf


def fragment_batches(clip, faces, width, height, far_clip=True, tol: Tolerance = TOL, runs_from=None):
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
    runs_from : int, optional
        Spans of at least this many pixels come as :class:`SpanRuns` batches instead
        (depth not yet clipped to [-1, 1]), for consumers that can take them.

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

    # Fill rule: a pixel centre (col, row) is covered when ymin <= row < ymax on the
    # triangle's edges and xa <= col < xb on its span, half-open both ways, so a centre
    # on an edge two triangles share is covered by exactly one of them (counting passes
    # need that).  Most triangles of a dense mesh hold no pixel centre at all: drop them
    # on x alone, before anything else of them is gathered.
    f0, f1, f2 = faces[:, 0], faces[:, 1], faces[:, 2]
    x0, x1, x2 = vx[f0], vx[f1], vx[f2]
    col0 = np.ceil(np.minimum(np.minimum(x0, x1), x2))
    col1 = np.ceil(np.maximum(np.maximum(x0, x1), x2)) - 1
    keep = np.flatnonzero((col0 <= col1) & (col1 >= 0) & (col0 <= width - 1))
    faces, face_id, col0, col1 = faces[keep], face_id[keep], col0[keep], col1[keep]
    sx = np.stack([x0[keep], x1[keep], x2[keep]])
    sy = vy[faces.T]
    row0 = np.ceil(sy.min(axis=0))
    row1 = np.ceil(sy.max(axis=0)) - 1
    area = (sx[1] - sx[0]) * (sy[2] - sy[0]) - (sx[2] - sx[0]) * (sy[1] - sy[0])
    live = (row0 <= row1) & (row1 >= 0) & (row0 <= height - 1) & (np.abs(area) > tol.zero)
    keep = np.flatnonzero(live)
    if len(keep) == 0:
        return
    sx, sy, area, face_id = sx[:, keep], sy[:, keep], area[keep], face_id[keep]
    sz = vz[faces[keep].T]
    row0 = np.clip(row0[keep], 0, height - 1).astype(np.int64)
    row1 = np.clip(row1[keep], 0, height - 1).astype(np.int64)
    # NDC depth is affine in screen position: z = z0 + gx (x - x0) + gy (y - y0).
    gx = ((sz[1] - sz[0]) * (sy[2] - sy[0]) - (sz[2] - sz[0]) * (sy[1] - sy[0])) / area
    gy = ((sx[1] - sx[0]) * (sz[2] - sz[0]) - (sx[2] - sx[0]) * (sz[1] - sz[0])) / area
    # Pixel rows grow downwards, so a counter-clockwise face in NDC has negative area here.
    front = area < 0
    z_max = 1.0 if far_clip else np.inf

    # Batches of triangles whose pixel boxes add up to about _BATCH candidates.
    rows = row1 - row0 + 1
    work = np.cumsum(rows * (np.clip(col1[keep], 0, width - 1) - np.clip(col0[keep], 0, width - 1) + 2))
    bounds = np.searchsorted(work, np.arange(_BATCH, work[-1] + _BATCH, _BATCH), side="left")
    start = 0
    for stop in np.unique(np.append(np.minimum(bounds + 1, len(work)), len(work))):
        if stop <= start:
            continue
        t = np.arange(start, stop)
        start = stop
        for batch in _spans(t, sx, sy, sz, gx, gy, row0, rows, width, z_max, runs_from):
            if isinstance(batch, SpanRuns):
                batch.face = face_id[batch.face]
                yield batch
            else:
                pix, z, tt = batch
                yield pix, z, face_id[tt], front[tt]


def _spans(t, sx, sy, sz, gx, gy, row0, rows, width, z_max, runs_from=None):
    """The covered pixel centres of triangles ``t``, row by row (see the fill rule above)."""
    # Each triangle's corners from the top down: every row it covers crosses its long
    # edge (top to bottom) once and one of its two short edges once.
    order = np.argsort(sy[:, t], axis=0, kind="stable")
    yt, ym, yb = (sy[order[k], t] for k in range(3))
    xt, xm, xb_ = (sx[order[k], t] for k in range(3))
    # Each edge as x = a + y k, worked out from its upper end so that the two triangles
    # that share it get the same crossing, bit for bit.  A level short edge gives inf or
    # nan here, and is never the one a row takes.
    with np.errstate(divide="ignore", invalid="ignore"):
        k_long = (xb_ - xt) / (yb - yt)
        k_short = np.column_stack([(xm - xt) / (ym - yt), (xb_ - xm) / (yb - ym)])
        a_long = xt - yt * k_long
        a_short = np.column_stack([xt, xm]) - np.column_stack([yt, ym]) * k_short
    count = rows[t]
    local = np.repeat(np.arange(len(t)), count)
    y = (np.arange(len(local)) - np.repeat(np.cumsum(count) - count - row0[t], count)).astype(np.float64)
    x_long = a_long[local] + y * k_long[local]
    edge = 2 * local + (y >= ym[local])
    x_short = a_short.reshape(-1)[edge] + y * k_short.reshape(-1)[edge]
    c0 = np.maximum(np.ceil(np.minimum(x_long, x_short)), 0)
    c1 = np.minimum(np.ceil(np.maximum(x_long, x_short)) - 1, width - 1)
    n = np.where(np.isfinite(c0 + c1), np.maximum(c1 - c0 + 1, 0), 0).astype(np.int64)
    live = np.flatnonzero(n > 0)
    local, y, c0, n = local[live], y[live], c0[live], n[live]
    tt = t[local]
    # Along a span, the pixel index and the depth both step by a constant per column.
    z0 = sz[0, tt] + gx[tt] * (c0 - sx[0, tt]) + gy[tt] * (y - sy[0, tt])
    p0 = y.astype(np.int64) * width + c0.astype(np.int64)
    g = gx[tt]
    if runs_from is not None:
        long = n >= runs_from
        if long.any():
            yield SpanRuns(p0[long], n[long], z0[long], g[long], tt[long])
            keep = ~long
            tt, n, z0, p0, g = tt[keep], n[keep], z0[keep], p0[keep], g[keep]
        if len(n) == 0:
            return
    # Spans in chunks of about _BATCH pixels, so that large triangles reuse memory.
    ends = np.cumsum(n)
    cuts = np.searchsorted(ends, np.arange(_BATCH, ends[-1], _BATCH), side="right") if len(ends) else []
    for lo, hi in zip(np.concatenate([[0], cuts]).astype(int), np.concatenate([cuts, [len(n)]]).astype(int)):
        if hi <= lo:
            continue
        m = n[lo:hi]
        frag = np.repeat(np.arange(lo, hi), m)
        step = np.arange(len(frag)) - np.repeat(np.cumsum(m) - m, m)
        z = z0[frag] + g[frag] * step
        ok = (z >= -1.0) & (z <= z_max)
        yield (p0[frag] + step)[ok], z[ok], tt[frag][ok]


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
