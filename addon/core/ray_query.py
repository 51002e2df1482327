"""Shadow rays against a triangle mesh, at a cost that grows with the rays and the
triangles, not with their product.

Every shadow ray of one light runs along the light's direction (a sun) or ends at the
light (a point or spot light).  Seen along the rays (orthographically for a sun, from
the light for the others), each ray is one point and each triangle a 2-D triangle: a ray
can meet a triangle only where its point falls in the triangle's image box.  The rays'
points are binned in a uniform grid (cells about as wide as a typical triangle's image,
and no finer than about four a point); one compiled pass over the triangles projects
each, and tests only the points in the cells its image box covers: inside the image
(three edge lines), then where the ray meets its plane.  Nothing is capped: every ray
meets every triangle it could meet.  Cost: the triangles once, plus the (point,
triangle) pairs that share a cell.
"""
import numpy as np

from . import jit
from .geometry import bounds
from .tolerance import TOL, Tolerance

#: (ray, triangle) pairs the every-pair fallback tests together: what bounds its memory,
#: not the work.
_PAIR_CHUNK = 1 << 21
#: Faces sampled for a typical triangle's image size (the grid's cell).
_SAMPLE = 4096
#: Triangles a thread takes at a time.
_CHUNK = 4096


class _View:
    """The view along the rays: 2-D images of points and of triangle corners."""

    def __init__(self, origins, to_light, light_distance):
        from .geometry import Plane
        d0 = to_light[0]
        # np.allclose(to_light, d0, atol=1e-12), without its overhead (it is called per object).
        self.parallel = bool(np.all(np.abs(to_light - d0) <= 1e-12 + 1e-5 * np.abs(d0)))
        axis = d0 if self.parallel else -to_light.mean(axis=0)
        self.ok = bool(np.linalg.norm(axis) > 1e-12)
        if not self.ok:
            return
        _, self.u, self.v = Plane.from_point_normal(np.zeros(3), axis).basis()
        self.axis = axis / np.linalg.norm(axis)
        if not self.parallel:
            # All rays end at the light: see everything from it, round the mean direction.
            finite = np.isfinite(light_distance)
            self.ok = bool(finite.all())
            if not self.ok:
                return
            self.light = origins[0] + to_light[0] * light_distance[0]
            self.size = float(np.abs(origins - self.light).max()) + 1e-300

    def points(self, p):
        """``(images (k, 2), ok (k,) bool)``: a point beside or behind the light has no image."""
        # Written out as _image writes it, so a point and a triangle corner at one place
        # get the same image bit for bit.
        def dot(q, w):
            return q[:, 0] * w[0] + q[:, 1] * w[1] + q[:, 2] * w[2]
        if self.parallel:
            return np.stack([dot(p, self.u), dot(p, self.v)], axis=1), np.ones(len(p), dtype=bool)
        rel = p - self.light
        depth = dot(rel, self.axis)
        ok = depth > 1e-6 * self.size
        safe = np.where(ok, depth, 1.0)
        return np.stack([dot(rel, self.u) / safe, dot(rel, self.v) / safe], axis=1), ok

    def triangles(self, vertices, faces):
        """``(corners (m, 3, 2), ok (m,) bool)``: the images of triangles ``faces`` ``(m, 3)``
        of ``vertices`` ``(n, 3)``; one reaching beside or behind the light has none (it
        must meet every ray).  Each vertex is seen once, then gathered."""
        if self.parallel:
            img = vertices @ np.stack([self.u, self.v], axis=1)
            ok = np.ones(len(faces), dtype=bool)
        else:
            rel = vertices - self.light
            depth = rel @ self.axis
            front = depth > 1e-6 * self.size
            img = (rel @ np.stack([self.u, self.v], axis=1)) / np.where(front, depth, 1.0)[:, None]
            ok = front[faces].all(axis=1)
        corners = img[faces]
        return corners, ok


class _Grid:
    """The ray points' images binned in a uniform grid: ``order`` lists the points cell by
    cell, ``start`` ``(cells + 1,)`` where each cell's run begins."""

    def __init__(self, images, cell):
        self.lo, top = bounds(images)
        span = top - self.lo
        self.cell = float(cell)
        self.nx, self.ny = (int(n) for n in np.maximum(np.ceil(span / self.cell), 1).astype(np.int64))
        ix = np.clip(np.floor((images[:, 0] - self.lo[0]) / self.cell).astype(np.int64), 0, self.nx - 1)
        iy = np.clip(np.floor((images[:, 1] - self.lo[1]) / self.cell).astype(np.int64), 0, self.ny - 1)
        key = ix * self.ny + iy
        self.order = np.argsort(key, kind="stable")
        self.start = np.concatenate([[0], np.cumsum(np.bincount(key, minlength=self.nx * self.ny))])


def _cell_size(view, vertices, faces, images):
    """The grid's cell: about as wide as a typical triangle's image (a stride sample of the
    faces gives the median), and no finer than needed for about four cells a point."""
    lo, hi = bounds(images)
    span = float(np.max(hi - lo))
    sample = faces[::max(1, len(faces) // _SAMPLE)]
    corners, ok = view.triangles(vertices[sample.reshape(-1)], np.arange(3 * len(sample)).reshape(-1, 3))
    c0, c1, c2 = corners[:, 0], corners[:, 1], corners[:, 2]
    extent = np.max(np.maximum(np.maximum(c0, c1), c2) - np.minimum(np.minimum(c0, c1), c2), axis=1)[ok]
    extent = extent[np.isfinite(extent) & (extent > 0)]
    typical = float(np.partition(extent, len(extent) // 2)[len(extent) // 2]) if len(extent) else span
    return max(typical, span / (2.0 * np.sqrt(len(images)) + 1.0), 1e-300)


@jit.numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _image(vertices, i, parallel, u, v, axis, light, front_depth):
    """Vertex ``i``'s image along the rays: ``(x, y, ok)``; not ok beside or behind the light."""
    px, py, pz = vertices[i, 0], vertices[i, 1], vertices[i, 2]
    if parallel:
        return px * u[0] + py * u[1] + pz * u[2], px * v[0] + py * v[1] + pz * v[2], True
    rx, ry, rz = px - light[0], py - light[1], pz - light[2]
    depth = rx * axis[0] + ry * axis[1] + rz * axis[2]
    if not depth > front_depth:
        return 0.0, 0.0, False
    return (rx * u[0] + ry * u[1] + rz * u[2]) / depth, (rx * v[0] + ry * v[1] + rz * v[2]) / depth, True


@jit.parallel_kernel
def _cast(hit, images, origins, to_light, light_distance, order, start, glo, cell, nx, ny,
          vertices, faces, parallel, u, v, axis, light, front_depth, clip, scale, unboxed, ray_owner, face_owner):
    """Each triangle against the not yet hit points of the grid cells its image box
    covers: the point's image inside the triangle's (edges included, either winding; no
    area, no hit), then the triangle's plane met past ``clip`` and before the light.
    Only pairs of one owner are tested (``ray_owner``, ``face_owner``).
    Triangles with a corner beside or behind the light are flagged ``unboxed``.  Chunks of
    triangles go to the threads; a point is only ever set hit, so the result does not
    depend on their order."""
    m = len(faces)
    for chunk in jit.prange((m + _CHUNK - 1) // _CHUNK):
        xs, ys = np.empty(3), np.empty(3)
        for f in range(chunk * _CHUNK, min(m, (chunk + 1) * _CHUNK)):
            seen = True
            # A loop, not three calls written out: numba compiles those several times slower.
            for k in range(3):
                x, y, ok = _image(vertices, faces[f, k], parallel, u, v, axis, light, front_depth)
                xs[k], ys[k] = x, y
                seen = seen and ok
            if not seen:
                unboxed[f] = True
                continue
            x0, x1, x2, y0, y1, y2 = xs[0], xs[1], xs[2], ys[0], ys[1], ys[2]
            c0x = int(min(max(np.floor((min(x0, x1, x2) - glo[0]) / cell), -1.0), nx))
            c1x = int(min(max(np.floor((max(x0, x1, x2) - glo[0]) / cell), -1.0), nx))
            c0y = int(min(max(np.floor((min(y0, y1, y2) - glo[1]) / cell), -1.0), ny))
            c1y = int(min(max(np.floor((max(y0, y1, y2) - glo[1]) / cell), -1.0), ny))
            if c1x < 0 or c0x >= nx or c1y < 0 or c0y >= ny:
                continue
            c0x, c1x = max(c0x, 0), min(c1x, nx - 1)
            c0y, c1y = max(c0y, 0), min(c1y, ny - 1)
            # Most boxes cover only empty cells: the triangle's lines are worked out once
            # some cell holds a point.
            busy = False
            for cx in range(c0x, c1x + 1):
                key = cx * ny
                if start[key + c1y + 1] > start[key + c0y]:
                    busy = True
                    break
            if not busy:
                continue
            # The image's edge lines a x + b y + c, from each corner to the next.
            a0, b0 = y0 - y1, x1 - x0
            a1, b1 = y1 - y2, x2 - x1
            a2, b2 = y2 - y0, x0 - x2
            e0 = -(a0 * x0 + b0 * y0)
            e1 = -(a1 * x1 + b1 * y1)
            e2 = -(a2 * x2 + b2 * y2)
            if abs(e0 + e1 + e2) == 0.0:
                continue
            i0, i1, i2 = faces[f, 0], faces[f, 1], faces[f, 2]
            px, py, pz = vertices[i0, 0], vertices[i0, 1], vertices[i0, 2]
            ux, uy, uz = vertices[i1, 0] - px, vertices[i1, 1] - py, vertices[i1, 2] - pz
            wx, wy, wz = vertices[i2, 0] - px, vertices[i2, 1] - py, vertices[i2, 2] - pz
            nxv, nyv, nzv = uy * wz - uz * wy, uz * wx - ux * wz, ux * wy - uy * wx
            offset = nxv * px + nyv * py + nzv * pz
            small = 1e-14 * scale * np.sqrt(nxv * nxv + nyv * nyv + nzv * nzv)
            for cx in range(c0x, c1x + 1):
                # A column's cells are consecutive keys, so their points are one run.
                for j in range(start[cx * ny + c0y], start[cx * ny + c1y + 1]):
                    p = order[j]
                    if hit[p] or ray_owner[p] != face_owner[f]:
                        continue
                    qx, qy = images[p, 0], images[p, 1]
                    s0 = a0 * qx + b0 * qy + e0
                    s1 = a1 * qx + b1 * qy + e1
                    s2 = a2 * qx + b2 * qy + e2
                    if not ((s0 >= 0 and s1 >= 0 and s2 >= 0) or (s0 <= 0 and s1 <= 0 and s2 <= 0)):
                        continue
                    along = nxv * to_light[p, 0] + nyv * to_light[p, 1] + nzv * to_light[p, 2]
                    if not abs(along) > small:
                        continue
                    t = (offset - (nxv * origins[p, 0] + nyv * origins[p, 1] + nzv * origins[p, 2])) / along
                    if t > clip and t < light_distance[p]:
                        hit[p] = True


def _mt_hits(origins, to_light, light_distance, vertices, faces, point, face, scale, tol):
    """Moller-Trumbore on pairs, for rays no common view holds."""
    v0 = vertices[faces[face, 0]]
    e1, e2 = vertices[faces[face, 1]] - v0, vertices[faces[face, 2]] - v0
    d, o = to_light[point], origins[point]
    p = np.cross(d, e2)
    det = np.einsum("ij,ij->i", p, e1)
    ok = np.abs(det) > 1e-14 * scale * scale
    inv = 1.0 / np.where(ok, det, 1.0)
    t_vec = o - v0
    u = np.einsum("ij,ij->i", t_vec, p) * inv
    q = np.cross(t_vec, e1)
    v = np.einsum("ij,ij->i", d, q) * inv
    t = np.einsum("ij,ij->i", q, e2) * inv
    return ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > tol.clip * scale) & (t < light_distance[point])


def _every_pair(hit, origins, to_light, light_distance, vertices, faces, points, face_ids, scale, tol):
    """Test each of ``points`` against each of ``face_ids`` (Moller-Trumbore), in chunks."""
    if len(points) == 0 or len(face_ids) == 0:
        return
    step = max(1, _PAIR_CHUNK // len(face_ids))
    for s in range(0, len(points), step):
        block = points[s:s + step]
        point = np.repeat(block, len(face_ids))
        face = np.tile(face_ids, len(block))
        inside = _mt_hits(origins, to_light, light_distance, vertices, faces, point, face, scale, tol)
        hit[point[inside]] = True


def _every_owned_pair(hit, origins, to_light, light_distance, vertices, faces, points, face_ids, scale, tol,
                      ray_owner, face_owner):
    """:func:`_every_pair` of ``points`` and ``face_ids`` of one owner, owner by owner."""
    if len(points) == 0 or len(face_ids) == 0:
        return
    for owner in np.intersect1d(ray_owner[points], face_owner[face_ids]):
        _every_pair(hit, origins, to_light, light_distance, vertices, faces, points[ray_owner[points] == owner],
                    face_ids[face_owner[face_ids] == owner], scale, tol)


def occluded(origins, to_light, light_distance, vertices, faces, tol: Tolerance = TOL, scale=None,
             ray_owner=None, face_owner=None):
    """Whether the segments from ``origins`` towards the light cross any triangle.

    Parameters
    ----------
    origins : (k, 3) float64
        Ray origins, world space.
    to_light : (k, 3) float64
        Unit directions to the light: all equal for a sun, all towards one point otherwise.
    light_distance : (k,) float64
        Segment lengths (inf for a sun).
    vertices : (n, 3) float64
    faces : (m, 3) int64
        Only the vertices these use are read.
    scale : float, optional
        The geometry's size for the tolerances: ``max |vertices| + 1`` when not given.  A
        caller that asks once per object of one scene passes the scene's, once.
    ray_owner, face_owner : (k,) and (m,) int64, optional
        With both, a ray is tested only against the triangles of its own owner: one call
        for the self-shadow rays of every object of a scene (each against its own
        faces), without the cost of a call per object.

    Returns
    -------
    (k,) bool
        True where a triangle lies between the origin (farther than ``tol.clip`` of the
        geometry's size) and the light, whichever side of it faces the ray.
    """
    origins = np.asarray(origins, dtype=np.float64)
    to_light = np.asarray(to_light, dtype=np.float64)
    light_distance = np.asarray(light_distance, dtype=np.float64)
    hit = np.zeros(len(origins), dtype=bool)
    if len(origins) == 0 or len(faces) == 0:
        return hit
    vertices = np.ascontiguousarray(vertices, dtype=np.float64)
    faces = np.ascontiguousarray(faces, dtype=np.int64)
    scale = float(np.abs(vertices).max()) + 1.0 if scale is None else float(scale)
    if ray_owner is None or face_owner is None:
        ray_owner, face_owner = np.zeros(len(origins), dtype=np.int64), np.zeros(len(faces), dtype=np.int64)
    ray_owner = np.ascontiguousarray(ray_owner, dtype=np.int64)
    face_owner = np.ascontiguousarray(face_owner, dtype=np.int64)
    everything = np.arange(len(faces))
    view = _View(origins, to_light, light_distance)
    owned = (hit, origins, to_light, light_distance, vertices, faces)
    if not view.ok:
        # Rays in no common view (pointing every way at once): every ray with every face.
        _every_owned_pair(*owned, np.arange(len(origins)), everything, scale, tol, ray_owner, face_owner)
        return hit
    images, seen = view.points(origins)
    # Rays the view cannot hold meet everything.
    _every_owned_pair(*owned, np.flatnonzero(~seen), everything, scale, tol, ray_owner, face_owner)
    todo = np.flatnonzero(seen)
    if len(todo) == 0:
        return hit
    grid = _Grid(images[todo], _cell_size(view, vertices, faces, images[todo]))
    sub = np.zeros(len(todo), dtype=bool)
    unboxed = np.zeros(len(faces), dtype=bool)
    light = view.light if not view.parallel else np.zeros(3)
    front_depth = 0.0 if view.parallel else 1e-6 * view.size
    jit.set_threads()
    _cast(sub, np.ascontiguousarray(images[todo]), np.ascontiguousarray(origins[todo]),
          np.ascontiguousarray(to_light[todo]), np.ascontiguousarray(light_distance[todo]), grid.order,
          grid.start, grid.lo, grid.cell, grid.nx, grid.ny, vertices, faces, view.parallel,
          view.u, view.v, view.axis, light, front_depth, tol.clip * scale, scale, unboxed,
          ray_owner[todo], face_owner)
    hit[todo] = sub
    # Triangles reaching beside or behind the light have no image: they meet every ray.
    _every_owned_pair(*owned, todo[~sub], np.flatnonzero(unboxed), scale, tol, ray_owner, face_owner)
    return hit
