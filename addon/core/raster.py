"""A z-buffer rasterizer: depth and face id per pixel centre.

It takes clip-space coordinates, so the same code renders the scene camera's view
(Blender's ``calc_matrix_camera`` times the inverse camera matrix) and, in the shadow
methods, a light's view (an orthographic or perspective matrix of our own).
Conventions: OpenGL clip space (visible when ``-w <= z <= w``), pixel ``(row, col)``
has its centre at ``col + 0.5`` from the left and ``row + 0.5`` from the top.
"""
from dataclasses import dataclass

import numpy as np

from . import jit
from .tolerance import TOL, Tolerance

#: Fragments :func:`fragment_batches` yields at once; bounds its working memory.
_BATCH = 1 << 20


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
        ``depth`` and ``face``, each ``(height, width)``.  Where two faces give a pixel
        the very same depth, the later face (in ``faces``' order) wins.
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
    fbuf = np.full(width * height if want_face else 1, -1, dtype=np.int64)
    # Bands of rows, a few per thread so that a scene bunched in one part of the image
    # still spreads; each pixel belongs to one band and sees the triangles in their input
    # order (the whole faces, then the near plane's pieces), so the result does not
    # depend on the number of bands.
    threads = jit.set_threads()
    n_bands = int(min(height, 1 if threads == 1 else 4 * threads))
    for vx, vy, vz, faces, face_id, row0, row1, _ in _live_triangles(clip, faces, width, height, tol):
        _zbuffer_bands(vx, vy, vz, faces, face_id, np.flatnonzero(row0 >= 0), row0, row1, n_bands,
                       width, height, want_face, zbuf, fbuf)
    return zbuf, (fbuf if want_face else None)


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
    jit.set_threads()
    for part in _live_triangles(clip, faces, width, height, tol):
        yield from _part_batches(*part, width, 1.0 if far_clip else np.inf)


def _part_batches(vx, vy, vz, faces, face_id, row0, row1, front, width, z_max):
    """:func:`fragment_batches` of one part of :func:`_live_triangles`."""
    live = np.flatnonzero(row0 >= 0)
    if len(live) == 0:
        return
    count = np.zeros(len(live), dtype=np.int64)
    _span_pixels(vx, vy, vz, faces, live, row0, row1, width, count, count[:0], count[:0],
                 count[:0], np.empty(0))
    ends = np.cumsum(count)
    # Batches of triangles whose spans add up to about _BATCH pixels bound the memory.
    cuts = np.searchsorted(ends, np.arange(_BATCH, ends[-1], _BATCH), side="right")
    for lo, hi in zip(np.concatenate([[0], cuts]), np.concatenate([cuts, [len(live)]])):
        if hi <= lo:
            continue
        first = ends[lo - 1] if lo else 0
        size = int(ends[hi - 1] - first)
        pix = np.empty(size, dtype=np.int64)
        tri = np.empty(size, dtype=np.int64)
        z = np.empty(size)
        _span_pixels(vx, vy, vz, faces, live[lo:hi], row0, row1, width, count[lo:hi],
                     ends[lo:hi] - first - count[lo:hi], pix, tri, z)
        ok = (z >= -1.0) & (z <= z_max)
        pix, z, tri = pix[ok], z[ok], tri[ok]
        yield pix, z, face_id[tri], front[tri]


def _live_triangles(clip, faces, width, height, tol):
    """The screen-space view in parts and, per triangle, the clipped rows it covers.

    Returns a list of ``(vx, vy, vz, faces, face_id, row0, row1, front)``, one per part
    of :func:`_screen_parts` (``row0``, ``row1`` ``(t,) int64`` with -1 for a triangle
    that holds no pixel centre, ``front`` ``(t,) bool``); empty when nothing is in front.
    Drawn part after part, the triangles keep the order of one concatenated list.
    """
    clip = np.ascontiguousarray(clip, dtype=np.float64)
    faces = np.ascontiguousarray(np.asarray(faces, dtype=np.int64).reshape(-1, 3))
    if len(faces) == 0:
        return []
    out = []
    jit.set_threads()
    for vx, vy, vz, part, face_id in _screen_parts(clip, faces, width, height, tol):
        row0 = np.empty(len(part), dtype=np.int64)
        row1 = np.empty(len(part), dtype=np.int64)
        front = np.empty(len(part), dtype=np.bool_)
        _cull(vx, vy, part, width, height, tol.zero, row0, row1, front)
        out.append((vx, vy, vz, part, face_id, row0, row1, front))
    return out


# The kernels.  Fill rule: a pixel centre (col, row) is covered when ymin <= row < ymax on
# the triangle's edges and xa <= col < xb on its span, half-open both ways, so a centre on
# an edge two triangles share is covered by exactly one of them (counting passes need
# that).  Each edge is x = a + y k worked out from its upper end, so the two triangles
# that share it get the same crossing bit for bit.

@jit.parallel_kernel
def _cull(vx, vy, faces, width, height, zero, row0, row1, front):
    """Rows ``row0..row1`` (clipped to the image) each triangle may cover, -1 for none:
    off the image, no pixel centre between its x or y extremes, or (next to) no area."""
    for i in jit.prange(len(faces)):
        row0[i] = -1
        row1[i] = -1
        f0, f1, f2 = faces[i, 0], faces[i, 1], faces[i, 2]
        x0, x1, x2 = vx[f0], vx[f1], vx[f2]
        y0, y1, y2 = vy[f0], vy[f1], vy[f2]
        if np.isnan(x0 + x1 + x2 + y0 + y1 + y2):
            continue
        col0 = np.ceil(min(x0, x1, x2))
        col1 = np.ceil(max(x0, x1, x2)) - 1
        if not (col0 <= col1 and col1 >= 0 and col0 <= width - 1):
            continue
        r0 = np.ceil(min(y0, y1, y2))
        r1 = np.ceil(max(y0, y1, y2)) - 1
        area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
        # Pixel rows grow downwards, so a counter-clockwise face in NDC has negative area.
        front[i] = area < 0
        if not (r0 <= r1 and r1 >= 0 and r0 <= height - 1 and abs(area) > zero):
            continue
        row0[i] = int(min(max(r0, 0.0), height - 1.0))
        row1[i] = int(min(max(r1, 0.0), height - 1.0))


@jit.kernel
def _edges(i, vx, vy, vz, faces):
    """Triangle ``i``'s edges and depth plane: ``(ym, a_long, k_long, a0, k0, a1, k1,
    x0, y0, z0, gx, gy)``, the middle corner's y, its long edge (top to bottom) and its
    two short ones (top to middle, middle to bottom); NDC depth is
    ``z0 + gx (x - x0) + gy (y - y0)``."""
    f0, f1, f2 = faces[i, 0], faces[i, 1], faces[i, 2]
    sx0, sx1, sx2 = vx[f0], vx[f1], vx[f2]
    sy0, sy1, sy2 = vy[f0], vy[f1], vy[f2]
    sz0, sz1, sz2 = vz[f0], vz[f1], vz[f2]
    area = (sx1 - sx0) * (sy2 - sy0) - (sx2 - sx0) * (sy1 - sy0)
    gx = ((sz1 - sz0) * (sy2 - sy0) - (sz2 - sz0) * (sy1 - sy0)) / area
    gy = ((sx1 - sx0) * (sz2 - sz0) - (sx2 - sx0) * (sz1 - sz0)) / area
    # Corners from the top down (a stable sort: equal y keep their order).
    xt, yt, xm, ym, xb, yb = sx0, sy0, sx1, sy1, sx2, sy2
    if ym < yt:
        xt, yt, xm, ym = xm, ym, xt, yt
    if yb < ym:
        xm, ym, xb, yb = xb, yb, xm, ym
    if ym < yt:
        xt, yt, xm, ym = xm, ym, xt, yt
    # A level short edge gives inf or nan here, and is never the one a row takes.
    k_long = (xb - xt) / (yb - yt)
    k0 = (xm - xt) / (ym - yt)
    k1 = (xb - xm) / (yb - ym)
    return (ym, xt - yt * k_long, k_long, xt - yt * k0, k0, xm - ym * k1, k1,
            sx0, sy0, sz0, gx, gy)


@jit.kernel
def _span(row, e, width):
    """The first covered column of ``row`` and how many follow it, for edges ``e``."""
    y = float(row)
    x_long = e[1] + y * e[2]
    x_short = e[5] + y * e[6] if y >= e[0] else e[3] + y * e[4]
    if np.isnan(x_long) or np.isnan(x_short):
        return 0.0, 0
    c0 = max(np.ceil(min(x_long, x_short)), 0.0)
    c1 = min(np.ceil(max(x_long, x_short)) - 1, width - 1.0)
    if not np.isfinite(c0 + c1) or c1 < c0:
        return c0, 0
    return c0, int(c1 - c0 + 1)


@jit.parallel_kernel
def _zbuffer_bands(vx, vy, vz, faces, face_id, live, row0, row1, n_bands, width, height,
                   want_face, zbuf, fbuf):
    """The z-test of every fragment with NDC depth in [-1, 1] by the triangles ``live``,
    band by band in parallel."""
    size = (height + n_bands - 1) // n_bands
    for b in jit.prange(n_bands):
        lo, hi = b * size, min((b + 1) * size, height) - 1
        for i in live:
            if row1[i] < lo or row0[i] > hi:
                continue
            e = _edges(i, vx, vy, vz, faces)
            for row in range(max(row0[i], lo), min(row1[i], hi) + 1):
                c0, n = _span(row, e, width)
                if n == 0:
                    continue
                # Along a span, the pixel index and the depth both step by a constant.
                z0 = e[9] + e[10] * (c0 - e[7]) + e[11] * (row - e[8])
                p0 = row * width + int(c0)
                for s in range(n):
                    z = z0 + e[10] * s
                    if z >= -1.0 and z <= 1.0 and z <= zbuf[p0 + s]:
                        zbuf[p0 + s] = z
                        if want_face:
                            fbuf[p0 + s] = face_id[i]


@jit.parallel_kernel
def _span_pixels(vx, vy, vz, faces, tris, row0, row1, width, count, offset, pix, tri, z):
    """Per triangle ``tris[j]``, the pixels of its spans: counted into ``count[j]`` when
    ``pix`` is empty, else written from ``offset[j]`` into ``pix``, ``tri`` and ``z``."""
    fill = len(pix) > 0
    for j in jit.prange(len(tris)):
        i = tris[j]
        e = _edges(i, vx, vy, vz, faces)
        k = offset[j] if fill else 0
        for row in range(row0[i], row1[i] + 1):
            c0, n = _span(row, e, width)
            if n == 0:
                continue
            if fill:
                z0 = e[9] + e[10] * (c0 - e[7]) + e[11] * (row - e[8])
                p0 = row * width + int(c0)
                for s in range(n):
                    pix[k + s] = p0 + s
                    tri[k + s] = i
                    z[k + s] = z0 + e[10] * s
            k += n
        if not fill:
            count[j] = k


def _screen_parts(clip, faces, width, height, tol):
    """Screen positions of the vertices, in up to two parts: the input faces in place,
    then the pieces of those cut by the near plane.

    Returns ``[(vx, vy, vz, faces, face_id)]``: pixel x and y (pixel centres on integers)
    and NDC z of each vertex ``(n',)``, triangles ``(t, 3)`` indexing them, and the input
    face of each triangle ``(t,)``.  The first part is the input's own vertices and faces
    (no copy of them): a face across the near plane stays in it but has a vertex at NaN,
    which the cull drops.  The second (only where some face crosses the near plane) holds
    those faces' pieces, cut in clip space, with vertices of their own.  Drawn in this
    order, the triangles are the whole faces in input order, then the pieces.
    """
    vx, vy, vz = np.empty(len(clip)), np.empty(len(clip)), np.empty(len(clip))
    front = np.empty(len(clip), dtype=np.bool_)
    jit.set_threads()
    _project(clip, width, height, tol.zero, False, vx, vy, vz, front)
    parts = [(vx, vy, vz, faces, np.arange(len(faces)))]
    if front.all():
        return parts
    # Only the faces with one or two corners in front are cut: a face wholly behind the
    # near plane has no piece (clip_near drops it), and in a cube map's face most of the
    # scene is behind.
    count = np.empty(len(faces), dtype=np.int8)
    _front_count(faces, front, count)
    crossing = np.flatnonzero((count == 1) | (count == 2))
    if len(crossing) == 0:
        return parts
    tri, sub = clip_near(clip, faces[crossing])
    ok = np.all(tri[:, :, 3] > tol.zero, axis=1)
    tri = np.ascontiguousarray(tri[ok].reshape(-1, 4))
    if len(tri):
        extra = [np.empty(len(tri)) for _ in range(3)]
        # The cut pieces' corners are in front by construction, whatever rounding says.
        _project(tri, width, height, tol.zero, True, *extra, np.empty(len(tri), dtype=np.bool_))
        parts.append((*extra, np.arange(len(tri)).reshape(-1, 3), crossing[sub[ok]]))
    return parts


def _screen_vertices(clip, faces, width, height, tol):
    """:func:`_screen_parts` as one list: ``(vx, vy, vz, faces, face_id)`` with the faces
    across the near plane left out and their pieces' vertices appended after the
    input's, or None when nothing is in front of the near plane.  For the scan-line
    renderer, whose edge table takes one list."""
    parts = _screen_parts(clip, faces, width, height, tol)
    vx, vy, vz, whole, face_id = parts[0]
    if len(parts) > 1 or not np.isfinite(vx).all():
        keep = np.isfinite(vx[whole]).all(axis=1)
        whole, face_id = whole[keep], face_id[keep]
    if len(parts) > 1:
        px, py, pz, pieces, piece_id = parts[1]
        whole = np.concatenate([whole, len(vx) + pieces])
        face_id = np.concatenate([face_id, piece_id])
        vx, vy, vz = (np.concatenate([a, b]) for a, b in zip((vx, vy, vz), (px, py, pz)))
    if len(whole) == 0:
        return None
    return vx, vy, vz, whole, face_id


@jit.parallel_kernel
def _project(clip, width, height, zero, cut, vx, vy, vz, front):
    """Pixel x, y and NDC z of clip-space points, and whether each is in front of the
    near plane with ``w > zero`` (points behind it get NaN, so that every face that
    uses one is culled); ``cut``: every point counts as in front."""
    for i in jit.prange(len(clip)):
        w = clip[i, 3]
        front[i] = cut or (clip[i, 2] + w >= 0 and w > zero)
        if not front[i]:
            vx[i] = np.nan
            vy[i] = np.nan
            vz[i] = np.nan
            continue
        vx[i] = (clip[i, 0] / w * 0.5 + 0.5) * width - 0.5
        vy[i] = (0.5 - clip[i, 1] / w * 0.5) * height - 0.5
        vz[i] = clip[i, 2] / w


@jit.parallel_kernel
def _front_count(faces, front, count):
    """How many of each face's corners :func:`_project` found in front, ``(m,) int8``."""
    for i in jit.prange(len(faces)):
        count[i] = np.int8(front[faces[i, 0]]) + np.int8(front[faces[i, 1]]) + np.int8(front[faces[i, 2]])


def unproject(inverse, depth, pix, width, height, dx=0.5):
    """World points ``(k, 3)`` of the pixels ``pix`` ``(k,) int64`` (flat, ``row * width +
    col``) at their NDC ``depth`` ``(h * w,)``, ``dx`` pixels right of each pixel's left
    edge (0.5: its centre), under ``inverse`` ``(4, 4)``, the inverse of the view's
    world-to-clip matrix.  Only the pixels asked for are worked out."""
    inverse = np.ascontiguousarray(inverse, dtype=np.float64)
    depth = np.ascontiguousarray(depth, dtype=np.float64).reshape(-1)
    pix = np.ascontiguousarray(pix, dtype=np.int64)
    out = np.empty((len(pix), 3))
    jit.set_threads()
    _unproject(inverse, depth, pix, int(width), int(height), float(dx), out)
    return out


@jit.parallel_kernel
def _unproject(m, depth, pix, width, height, dx, out):
    # The operations of the numpy expressions this replaced, in their order (NDC from
    # the pixel, then x m0 + y m1 + z m2 + m3 per row, then the division by w).
    for i in jit.prange(len(pix)):
        p = pix[i]
        row, col = p // width, p % width
        x = (col + dx) / width * 2 - 1
        y = 1 - (row + 0.5) / height * 2
        z = depth[p]
        w = x * m[3, 0] + y * m[3, 1] + z * m[3, 2] + m[3, 3]
        for r in range(3):
            out[i, r] = (x * m[r, 0] + y * m[r, 1] + z * m[r, 2] + m[r, 3]) / w


def faces_in_views(matrices, vertices, faces, tol: Tolerance = TOL):
    """For several views of one scene (a cube map's six), the faces each view may draw.

    Parameters
    ----------
    matrices : (v, 4, 4) float64
        World-to-clip matrices, at most 6.
    vertices : (n, 3) float64
    faces : (m, 3) int64

    Returns
    -------
    list of (t,) int64
        Per view, the indices of the faces it may show, in input order: every face but
        those wholly behind its near plane and those in front of it and wholly beyond one
        side of its image.  Drawing only these gives the view's depths, face ids and
        fragments bit for bit, so a cube map's faces each cull their own part of the
        scene instead of all of it.
    """
    matrices = np.ascontiguousarray(matrices, dtype=np.float64).reshape(-1, 4, 4)
    if len(matrices) > 6:
        raise ValueError("faces_in_views takes at most 6 views")
    vertices = np.ascontiguousarray(vertices, dtype=np.float64).reshape(-1, 3)
    faces = np.ascontiguousarray(np.asarray(faces, dtype=np.int64).reshape(-1, 3))
    codes = np.empty(len(vertices), dtype=np.uint32)
    keep = np.empty(len(faces), dtype=np.uint32)
    jit.set_threads()
    _outcodes(matrices, vertices, tol.zero, codes)
    _keep_in_views(faces, codes, len(matrices), keep)
    count = np.zeros(len(matrices), dtype=np.int64)
    _list_views(keep, count, count[:0], np.empty(0, dtype=np.int64))
    out = np.empty(int(count.sum()), dtype=np.int64)
    start = np.cumsum(count) - count
    _list_views(keep, count, start, out)
    return [out[a:a + n] for a, n in zip(start, count)]


@jit.parallel_kernel
def _outcodes(matrices, vertices, zero, codes):
    """Five bits per vertex and view (view k's from bit 5 k): bit 0 in front of the near
    plane (as :func:`_project` decides it), bits 1-4 beyond the image's right, left, top
    and bottom edge (x > w, x < -w, y > w, y < -w).  The clip coordinates are summed as
    projection.apply_homogeneous sums them, so they are the very numbers the rasterizer
    projects: with w > 0, x > w gives x / w >= 1 (division rounds monotonically), a
    pixel x of at least width - 0.5, right of every pixel centre the image has."""
    for i in jit.prange(len(vertices)):
        px, py, pz = vertices[i, 0], vertices[i, 1], vertices[i, 2]
        code = 0
        for k in range(len(matrices)):
            x = px * matrices[k, 0, 0] + py * matrices[k, 0, 1] + pz * matrices[k, 0, 2] + matrices[k, 0, 3]
            y = px * matrices[k, 1, 0] + py * matrices[k, 1, 1] + pz * matrices[k, 1, 2] + matrices[k, 1, 3]
            z = px * matrices[k, 2, 0] + py * matrices[k, 2, 1] + pz * matrices[k, 2, 2] + matrices[k, 2, 3]
            w = px * matrices[k, 3, 0] + py * matrices[k, 3, 1] + pz * matrices[k, 3, 2] + matrices[k, 3, 3]
            if z + w >= 0 and w > zero:
                bits = 1
                if x > w:
                    bits |= 2
                if x < -w:
                    bits |= 4
                if y > w:
                    bits |= 8
                if y < -w:
                    bits |= 16
                code |= bits << (5 * k)
        codes[i] = code


@jit.parallel_kernel
def _keep_in_views(faces, codes, n_views, keep):
    """Bit k of ``keep[i]``: face i may show in view k.  A face with no corner in front
    has no part in front (the near plane's cut leaves nothing); one with every corner in
    front and all beyond the same edge covers no pixel centre; one across the near plane
    is always kept (its pieces are new points)."""
    for i in jit.prange(len(faces)):
        a, b, c = codes[faces[i, 0]], codes[faces[i, 1]], codes[faces[i, 2]]
        some, every = a | b | c, a & b & c
        bits = 0
        for k in range(n_views):
            s, e = (some >> (5 * k)) & 31, (every >> (5 * k)) & 31
            if (s & 1) and not ((e & 1) and (e & 30)):
                bits |= 1 << k
        keep[i] = bits


@jit.kernel
def _list_views(keep, count, start, out):
    """Per view, its faces in input order: counted into ``count`` when ``out`` is empty,
    else written from ``start``."""
    fill = len(out) > 0
    at = start.copy()
    for i in range(len(keep)):
        for k in range(len(count)):
            if keep[i] >> k & 1:
                if fill:
                    out[at[k]] = i
                    at[k] += 1
                else:
                    count[k] += 1
