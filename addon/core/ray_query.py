"""Shadow rays against a triangle mesh, at a cost that grows with the rays and the
triangles, not with their product.

Every shadow ray of one light runs along the light's direction (a sun) or ends at the
light (a point or spot light).  Seen along the rays (orthographically for a sun, from
the light for the others), each ray is one point and each triangle a 2-D triangle: a ray
can meet a triangle only where its point falls in the triangle's image box.  The boxes
are kept in a hierarchical grid, each level's cells four times as wide as the last's
and each box in the level whose cells are at least as wide as it (so it covers at most
2 x 2 cells there): a ray looks up one cell per level and tests, with Moller-Trumbore,
only the triangles listed there.  Nothing is capped: every ray meets every triangle it
could meet.
"""
import numpy as np

from .tolerance import TOL, Tolerance

#: Cells four times as wide from one level to the next.
_LEVEL_RATIO = 4.0
#: Rays (points) looked up together, and (ray, triangle) pairs tested together: what
#: bounds the memory, not the work.
_POINT_CHUNK = 1 << 16
_PAIR_CHUNK = 1 << 21
#: The most (ray, triangle) candidate pairs listed at once: the rays of a block are
#: taken in batches whose candidates stay under it (a ray with more goes alone).  Each
#: pair costs a few dozen bytes while listed, so this holds the lists to some hundred MB
#: whatever the scene: without it, rays through a crowded cell listed every pair at once.
PAIRS_PER_BATCH = 1 << 22


class _View:
    """The view along the rays: 2-D images of points and of triangle corners."""

    def __init__(self, origins, to_light, light_distance):
        from .geometry import Plane
        d0 = to_light[0]
        self.parallel = bool(np.allclose(to_light, d0, atol=1e-12))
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
        if self.parallel:
            return np.stack([p @ self.u, p @ self.v], axis=1), np.ones(len(p), dtype=bool)
        rel = p - self.light
        depth = rel @ self.axis
        ok = depth > 1e-6 * self.size
        safe = np.where(ok, depth, 1.0)
        return np.stack([rel @ self.u, rel @ self.v], axis=1) / safe[:, None], ok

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


class _Level:
    """One level of the grid: the triangles ``ids`` listed by cell ``keys``, sorted."""

    def __init__(self, lo, hi, ids, origin, cell, shape):
        self.origin, self.cell, self.shape = origin, cell, shape
        c0 = np.clip(np.floor((lo - origin) / cell).astype(np.int64), 0, shape - 1)
        c1 = np.clip(np.floor((hi - origin) / cell).astype(np.int64), 0, shape - 1)
        nx, ny = c1[:, 0] - c0[:, 0] + 1, c1[:, 1] - c0[:, 1] + 1
        n = nx * ny
        rep = np.repeat(np.arange(len(ids)), n)
        k = np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n)
        keys = (c0[rep, 0] + k % nx[rep]) * shape[1] + c0[rep, 1] + k // nx[rep]
        order = np.argsort(keys, kind="stable")
        self.keys, self.ids = keys[order], ids[rep[order]]

    def pairs(self, images, limit=PAIRS_PER_BATCH):
        """``(point, triangle)`` index pairs, each point with the triangles of its cell, in
        batches of at most ``limit`` pairs (a point with more comes alone): a generator."""
        c = np.floor((images - self.origin) / self.cell).astype(np.int64)
        inside = np.all((c >= 0) & (c < self.shape), axis=1)
        key = c[:, 0] * self.shape[1] + c[:, 1]
        start = np.searchsorted(self.keys, key, side="left")
        count = np.where(inside, np.searchsorted(self.keys, key, side="right") - start, 0)
        # Cut the points where the running total of pairs passes another ``limit``.
        total = np.cumsum(count)
        cuts = [0]
        while cuts[-1] < len(images):
            base = total[cuts[-1] - 1] if cuts[-1] else 0
            cuts.append(max(int(np.searchsorted(total, base + limit, side="right")), cuts[-1] + 1))
        for a, b in zip(cuts[:-1], cuts[1:]):
            n = count[a:b]
            if not n.any():
                continue
            point = np.repeat(np.arange(a, b), n)
            pick = np.repeat(start[a:b] - np.cumsum(n) + n, n) + np.arange(int(n.sum()))
            yield point, self.ids[pick]


def _grid(points_img, lo, hi, ids):
    """The levels of the grid over the points' image box for triangle boxes ``lo, hi``
    ``(m, 2)`` (triangles ``ids``), the finest level's cells as wide as a typical box."""
    p_lo, p_hi = points_img.min(axis=0), points_img.max(axis=0)
    span = float(np.max(p_hi - p_lo)) + 1e-300
    extent = np.max(hi - lo, axis=1)
    positive = extent[extent > 0]
    base = float(np.median(positive)) if len(positive) else span
    # No finer than 4096 cells across the points' box: finer cells list more boxes twice
    # than they leave out.
    base = max(base, span / 4096.0, 1e-300)
    level = np.ceil(np.log(np.maximum(extent / base, 1.0)) / np.log(_LEVEL_RATIO) - 1e-9).astype(np.int64)
    levels = []
    for lvl in np.unique(level):
        cell = base * _LEVEL_RATIO ** int(lvl)
        shape = np.maximum(np.ceil((p_hi - p_lo) / cell).astype(np.int64) + 1, 1)
        sel = level == lvl
        levels.append(_Level(lo[sel], hi[sel], ids[sel], p_lo, cell, shape))
    return levels


class _Triangles:
    """What a pair test needs of each triangle: its image's three edge lines (for the
    inside test along the ray), its plane (for where the ray meets it)."""

    def __init__(self, vertices, faces, corners):
        nxt = np.roll(corners, -1, axis=1)
        a = corners[:, :, 1] - nxt[:, :, 1]
        b = nxt[:, :, 0] - corners[:, :, 0]
        c = -(a * corners[:, :, 0] + b * corners[:, :, 1])
        self.edges = np.stack([a, b, c], axis=2)  # (m, 3 edges, 3 coefficients)
        v0 = vertices[faces[:, 0]]
        self.normal = np.cross(vertices[faces[:, 1]] - v0, vertices[faces[:, 2]] - v0)
        self.offset = np.einsum("ij,ij->i", self.normal, v0)
        self.area2 = np.abs(np.einsum("ij,ij->i", self.edges[:, :, 2], np.ones((len(faces), 3))))


def _hits(images, origins, to_light, light_distance, tris, point, face, scale, tol):
    """``(q,) bool``: whether each pair's segment crosses its triangle, either side:
    the ray's image inside the triangle's (edges included), and the triangle's plane
    met past ``tol.clip * scale`` from the origin and before the light."""
    q = images[point]
    e = tris.edges[face]
    side = e[:, :, 0] * q[:, 0:1] + e[:, :, 1] * q[:, 1:2] + e[:, :, 2]
    inside = (np.all(side >= 0, axis=1) | np.all(side <= 0, axis=1)) & (tris.area2[face] > 0)
    hit = np.zeros(len(point), dtype=bool)
    k = np.flatnonzero(inside)
    if len(k) == 0:
        return hit
    pk, fk = point[k], face[k]
    n = tris.normal[fk]
    along = np.einsum("ij,ij->i", n, to_light[pk])
    ok = np.abs(along) > 1e-14 * scale * np.linalg.norm(n, axis=1)
    t = (tris.offset[fk] - np.einsum("ij,ij->i", n, origins[pk])) / np.where(ok, along, 1.0)
    hit[k] = ok & (t > tol.clip * scale) & (t < light_distance[pk])
    return hit


def _test_pairs(hit, images, origins, to_light, light_distance, tris, point, face, scale, tol):
    for s in range(0, len(point), _PAIR_CHUNK):
        pi, fi = point[s:s + _PAIR_CHUNK], face[s:s + _PAIR_CHUNK]
        inside = _hits(images, origins, to_light, light_distance, tris, pi, fi, scale, tol)
        hit[pi[inside]] = True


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


def _every_pair(hit, origins, to_light, light_distance, vertices, faces, points, face_ids, scale, tol,
                limit=_PAIR_CHUNK):
    """Test each of ``points`` against each of ``face_ids`` (Moller-Trumbore), in chunks
    of at most ``limit`` pairs (or one point)."""
    if len(points) == 0 or len(face_ids) == 0:
        return
    step = max(1, min(_PAIR_CHUNK, limit) // len(face_ids))
    for s in range(0, len(points), step):
        block = points[s:s + step]
        point = np.repeat(block, len(face_ids))
        face = np.tile(face_ids, len(block))
        inside = _mt_hits(origins, to_light, light_distance, vertices, faces, point, face, scale, tol)
        hit[point[inside]] = True


def occluded(origins, to_light, light_distance, vertices, faces, tol: Tolerance = TOL,
             pairs_per_batch=PAIRS_PER_BATCH):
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
    pairs_per_batch : int
        The most candidate pairs listed at once (:data:`PAIRS_PER_BATCH`): the memory
        bound, which leaves the answer and the work as they are.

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
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    scale = float(np.abs(vertices).max()) + 1.0
    everything = np.arange(len(faces))
    view = _View(origins, to_light, light_distance)
    if not view.ok:
        # Rays in no common view (pointing every way at once): every ray with every face.
        _every_pair(hit, origins, to_light, light_distance, vertices, faces, np.arange(len(origins)), everything,
                    scale, tol, pairs_per_batch)
        return hit
    images, seen = view.points(origins)
    corners, boxed = view.triangles(vertices, faces)
    lo, hi = corners.min(axis=1), corners.max(axis=1)
    # Rays the view cannot hold, and triangles reaching beside the light, meet everything.
    _every_pair(hit, origins, to_light, light_distance, vertices, faces, np.flatnonzero(~seen), everything,
                scale, tol, pairs_per_batch)
    todo = np.flatnonzero(seen)
    if len(todo) == 0:
        return hit
    _every_pair(hit, origins, to_light, light_distance, vertices, faces, todo, np.flatnonzero(~boxed), scale, tol,
                pairs_per_batch)
    p_lo, p_hi = images[todo].min(axis=0), images[todo].max(axis=0)
    near = boxed & np.all(hi >= p_lo, axis=1) & np.all(lo <= p_hi, axis=1)
    ids = np.flatnonzero(near)
    if len(ids) == 0:
        return hit
    levels = _grid(images[todo], lo[ids], hi[ids], ids)
    tris = _Triangles(vertices, faces, corners)
    for level in levels:
        for s in range(0, len(todo), _POINT_CHUNK):
            block = todo[s:s + _POINT_CHUNK]
            block = block[~hit[block]]  # a ray that met one triangle is done
            if len(block) == 0:
                continue
            for point, face in level.pairs(images[block], pairs_per_batch):
                _test_pairs(hit, images, origins, to_light, light_distance, tris, block[point], face, scale, tol)
    return hit
