"""The light-centred preprocessing of scan-line shadows (lesson section 1.3.1; Appel,
Bouknight and Kelley): polygons projected onto a sphere around the light, as (theta, psi)
bounds, and from their overlaps the list of polygons that may shadow each polygon.

For a sun the sphere's limit is the plane across the light's direction: the bounds are
rectangles in that plane's (x, y) and the nearness to the light is the coordinate along it.
"""
from dataclasses import dataclass

import numpy as np

from . import jit
from .geometry import Light, check_mesh, scene_scale
from .tolerance import TOL, Tolerance


@dataclass
class AngularBounds:
    """Per-polygon bounds ``(m,)`` arrays: ``theta`` from ``lo`` to ``hi`` (hi may pass pi:
    the interval wraps; a polygon around a pole spans [-pi, pi]), ``psi`` from ``psi_lo`` to
    ``psi_hi``; ``near``/``far`` bound the distance from the light (for a sun, the
    coordinate away from the light).  For a sun, theta and psi are the plane's x and y."""

    lo: np.ndarray
    hi: np.ndarray
    psi_lo: np.ndarray
    psi_hi: np.ndarray
    near: np.ndarray
    far: np.ndarray
    periodic: bool


@dataclass
class ShadowPairs:
    """For each polygon, the polygons that may shadow it, in CSR form: ``shadowers[start[i]:
    start[i + 1]]`` for polygon ``i``; ``(m + 1,)`` and ``(k,) int64``."""

    start: np.ndarray
    shadowers: np.ndarray

    @property
    def size(self):
        return len(self.shadowers)

    def of(self, i):
        return self.shadowers[self.start[i]:self.start[i + 1]]

    def only_shadowers(self, keep):
        """The pairs whose shadower is one of ``keep`` ``(m,) bool`` (the faces that cast
        shadows at all)."""
        keep = np.asarray(keep, dtype=bool)
        kept = keep[self.shadowers]
        n = len(self.start) - 1
        receiver = np.repeat(np.arange(n), np.diff(self.start))
        counts = np.bincount(receiver[kept], minlength=n)
        return ShadowPairs(np.concatenate([[0], np.cumsum(counts)]).astype(np.int64), self.shadowers[kept])

    def pairs_of(self, receivers):
        """Every candidate pair of the polygons ``receivers`` ``(r,) int64``, flattened:
        ``(shadower (p,) int64, receiver (p,) int64)``."""
        receivers = np.asarray(receivers, dtype=np.int64)
        counts = self.start[receivers + 1] - self.start[receivers]
        receiver = np.repeat(receivers, counts)
        # Position within each receiver's run, plus where that run starts.
        within = np.arange(len(receiver)) - np.repeat(np.cumsum(counts) - counts, counts)
        index = (np.repeat(self.start[receivers], counts) + within).astype(np.int64)
        return self.shadowers[index].astype(np.int64), receiver


def angular_bounds(vertices, faces, light: Light, tol: Tolerance = TOL):
    """(theta, psi, r) bounds of each triangle as the light sees it.

    Parameters
    ----------
    vertices : (n, 3) float64
    faces : (m, 3) int64
    light : Light

    Returns
    -------
    AngularBounds
        Conservative: every direction from the light through a point of a triangle is in
        its bounds, and every distance from the light to it is within [near, far].  A
        triangle is bounded by the smallest spherical cap around its corners' directions
        (the triangle's direction set lies in the cap, which is convex); a cap that
        reaches a pole spans every theta, and one that holds the light spans everything.
    """
    vertices, faces = check_mesh(vertices, faces, "mesh")
    if light.kind == "SUN":
        return _plane_bounds(vertices, faces, light)
    d = vertices - light.vector
    r = np.linalg.norm(d, axis=1)
    scale = scene_scale(vertices)
    unit = np.divide(d, r[:, None], out=np.zeros_like(d), where=r[:, None] > tol.clip * scale)
    out = _cap_bounds(np.ascontiguousarray(unit), np.ascontiguousarray(r), np.ascontiguousarray(vertices),
                      np.ascontiguousarray(faces), np.asarray(light.vector, dtype=np.float64), tol.clip * scale,
                      tol.zero)
    return AngularBounds(*out, True)


@jit.parallel_kernel
def _cap_bounds(unit, r, vertices, faces, light, at_light, zero):
    """Per face, from its corners' unit directions ``unit`` ``(n, 3)`` from the light and
    distances ``r`` ``(n,)``: ``(lo, hi, psi_lo, psi_hi, near, far)`` (see
    :func:`angular_bounds`), each ``(m,)``."""
    m = len(faces)
    out = np.empty((6, m))
    half_pi = np.pi / 2
    for f in jit.prange(m):
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        cx = unit[a, 0] + unit[b, 0] + unit[c, 0]
        cy = unit[a, 1] + unit[b, 1] + unit[c, 1]
        cz = unit[a, 2] + unit[b, 2] + unit[c, 2]
        c_len = np.sqrt(cx * cx + cy * cy + cz * cz)
        if c_len > zero:
            cx, cy, cz = cx / c_len, cy / c_len, cz / c_len
        else:
            cx, cy, cz = 0.0, 0.0, 0.0
        low = np.inf
        for v in (a, b, c):
            low = min(low, min(max(unit[v, 0] * cx + unit[v, 1] * cy + unit[v, 2] * cz, -1.0), 1.0))
        alpha = np.arccos(low)
        psi_c = np.arcsin(min(max(cz, -1.0), 1.0))
        theta_c = np.arctan2(cy, cx)
        ratio = np.sin(alpha) / np.cos(psi_c)
        half = np.arcsin(min(max(ratio, -1.0), 1.0)) if ratio == ratio else np.nan
        pole = abs(psi_c) + alpha >= half_pi - 1e-12 or not np.isfinite(half)
        r_lo, r_hi = min(r[a], min(r[b], r[c])), max(r[a], max(r[b], r[c]))
        # A cap of 90 degrees or more, a zero-length centre (the light inside or on the
        # triangle) or a corner at the light: the triangle may cover any direction.
        if alpha >= half_pi or c_len <= zero or r_lo <= at_light:
            out[0, f], out[1, f], out[2, f], out[3, f] = -np.pi, np.pi, -half_pi, half_pi
        else:
            out[0, f] = -np.pi if pole else theta_c - half
            out[1, f] = np.pi if pole else theta_c + half
            out[2, f] = max(psi_c - alpha, -half_pi)
            out[3, f] = min(psi_c + alpha, half_pi)
        # Nearest: the plane's distance is a lower bound; farthest: a corner.
        u0, u1, u2 = vertices[b, 0] - vertices[a, 0], vertices[b, 1] - vertices[a, 1], vertices[b, 2] - vertices[a, 2]
        w0, w1, w2 = vertices[c, 0] - vertices[a, 0], vertices[c, 1] - vertices[a, 1], vertices[c, 2] - vertices[a, 2]
        n0, n1, n2 = u1 * w2 - u2 * w1, u2 * w0 - u0 * w2, u0 * w1 - u1 * w0
        n_len = np.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
        near = r_lo
        if n_len > zero:
            near = abs(n0 * (light[0] - vertices[a, 0]) + n1 * (light[1] - vertices[a, 1])
                       + n2 * (light[2] - vertices[a, 2])) / max(n_len, 1e-300)
        out[4, f] = min(near, r_lo)
        out[5, f] = r_hi
    return out[0], out[1], out[2], out[3], out[4], out[5]


def _plane_bounds(vertices, faces, light):
    w = light.vector
    helper = np.array([1.0, 0.0, 0.0]) if abs(w[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(helper, w)
    u /= np.linalg.norm(u)
    v = np.cross(w, u)
    # Depth grows away from the sun.
    out = _face_ranges(np.ascontiguousarray(vertices), np.ascontiguousarray(faces), np.stack([u, v, -w]))
    return AngularBounds(*out, False)


@jit.parallel_kernel
def _face_ranges(vertices, faces, axes):
    """Per face, the smallest and largest of its corners' coordinates along each of the
    three ``axes`` ``(3, 3)``: ``(lo_0, hi_0, lo_1, hi_1, lo_2, hi_2)``, each ``(m,)``."""
    m = len(faces)
    out = np.empty((6, m))
    for f in jit.prange(m):
        for k in range(3):
            ax, ay, az = axes[k, 0], axes[k, 1], axes[k, 2]
            lo, hi = np.inf, -np.inf
            for c in range(3):
                v = faces[f, c]
                t = vertices[v, 0] * ax + vertices[v, 1] * ay + vertices[v, 2] * az
                lo, hi = min(lo, t), max(hi, t)
            out[2 * k, f] = lo
            out[2 * k + 1, f] = hi
    return out[0], out[1], out[2], out[3], out[4], out[5]


def shadow_pairs(bounds: AngularBounds, max_cells=64, planes=None, casters=None):
    """The polygons that may shadow each polygon, for every polygon: the lists of
    :func:`light_space_index` (see there), as :class:`ShadowPairs`."""
    index = light_space_index(bounds, max_cells, planes, casters)
    return ShadowPairs(*index.lists(np.arange(index.m, dtype=np.int64)))


@dataclass
class Intervals:
    """The light-space intervals of :func:`light_space_index`, ``(k,)`` arrays (a polygon
    whose theta range crosses +-pi has a second interval shifted by 2 pi): bounds ``lo``,
    ``hi``, ``plo``, ``phi`` and the polygon ``ids`` of each; the intervals of polygon
    ``p`` are ``by_poly[poly_start[p]:poly_start[p + 1]]``.  Per polygon ``(m,)``:
    ``near``, ``far``, ``casters``; ``normal`` ``(m, 3)``, ``offset`` ``(m,)``, ``corners``
    ``(n, 3)``, ``corner_of`` ``(m, 3)`` and ``margin`` for the plane test (empty
    ``offset``: no plane test)."""

    lo: np.ndarray
    hi: np.ndarray
    plo: np.ndarray
    phi: np.ndarray
    ids: np.ndarray
    by_poly: np.ndarray
    poly_start: np.ndarray
    near: np.ndarray
    far: np.ndarray
    normal: np.ndarray
    offset: np.ndarray
    corners: np.ndarray
    corner_of: np.ndarray
    margin: float
    casters: np.ndarray

    def of(self, polys):
        """The intervals ``(s,) int64`` of the polygons ``polys`` ``(p,) int64``."""
        polys = np.asarray(polys, dtype=np.int64)
        counts = self.poly_start[polys + 1] - self.poly_start[polys]
        if len(self.by_poly) == len(self.poly_start) - 1:
            return self.by_poly[polys]
        within = np.arange(int(counts.sum())) - np.repeat(np.cumsum(counts) - counts, counts)
        return self.by_poly[np.repeat(self.poly_start[polys], counts) + within]

    def args(self):
        """The arrays in the order the kernels take them."""
        return (self.lo, self.hi, self.plo, self.phi, self.ids, self.by_poly, self.poly_start, self.near, self.far,
                self.normal, self.offset, self.corners, self.corner_of, self.margin, self.casters)


def interval_grid(iv: Intervals, sel, max_cells=64):
    """A dense uniform grid over the intervals ``sel`` ``(s,) int64`` of ``iv``, about as
    fine as a typical one of them, made coarser where it would hold more than 8 cells per
    interval (two overlapping intervals share a cell whatever its size, so the size
    changes which cells are read, never which pairs are found).  An interval that would
    span more than ``max_cells`` cells (a ground under everything) is not entered: it is
    listed in ``bigs`` and tested against every other directly.

    Returns
    -------
    tuple
        ``(x_origin, y_origin, cell, nx, ny, cell_start (nx * ny + 1,) int64, entry (e,)
        int64, bigs (b,) int64, smalls (s - b,) int64)``: the intervals entered in cell
        ``gx * ny + gy`` are ``entry[cell_start[g]:cell_start[g + 1]]``, in ``sel`` order.
    """
    sel = np.ascontiguousarray(sel, dtype=np.int64)
    if len(sel) == 0:
        empty = np.zeros(0, dtype=np.int64)
        return 0.0, 0.0, 1.0, 1, 1, np.zeros(2, dtype=np.int64), empty, empty, empty
    ox, oy, x_end, y_end, w_med, h_med = _grid_extent(iv.lo, iv.hi, iv.plo, iv.phi, sel)
    cell = max(w_med, h_med, 1e-12)
    # The grid is dense (a cell's entries are found by its index, not searched for), so
    # it is kept to a few cells per interval.
    most = 8 * len(sel) + 4096
    while ((x_end - ox) / cell + 2) * ((y_end - oy) / cell + 2) > most:
        cell *= 1.5
    nx = int(np.floor((x_end - ox) / cell)) + 1
    ny = int(np.floor((y_end - oy) / cell)) + 1
    cell_start = np.zeros(nx * ny + 1, dtype=np.int64)
    big = np.zeros(len(sel), dtype=np.bool_)
    _count_cells(iv.lo, iv.hi, iv.plo, iv.phi, sel, ox, oy, cell, nx, ny, max_cells, big, cell_start)
    cell_start = np.cumsum(cell_start)
    entry = np.empty(int(cell_start[-1]), dtype=np.int64)
    _fill_cells(iv.lo, iv.hi, iv.plo, iv.phi, sel, ox, oy, cell, nx, ny, big, cell_start.copy(), entry)
    return ox, oy, cell, nx, ny, cell_start, entry, sel[big], sel[~big]


@jit.kernel
def _grid_extent(lo, hi, plo, phi, sel):
    """The intervals ``sel``'s lowest x and y, highest x and y, and median width and height."""
    n = len(sel)
    width, height = np.empty(n), np.empty(n)
    x0, y0, x1, y1 = np.inf, np.inf, -np.inf, -np.inf
    for k in range(n):
        i = sel[k]
        x0, x1, y0, y1 = min(x0, lo[i]), max(x1, hi[i]), min(y0, plo[i]), max(y1, phi[i])
        width[k] = max(hi[i] - lo[i], 0.0)
        height[k] = max(phi[i] - plo[i], 0.0)
    return x0, y0, x1, y1, np.median(width), np.median(height)


@jit.inline_kernel
def cell_range(lo, hi, origin, cell, n):
    """The cells ``(first, last)`` an interval ``[lo, hi]`` covers on an axis of ``n``
    cells of size ``cell`` from ``origin``, cut to the grid (``first > last``: none).
    ``floor((x - origin) / cell)`` never decreases as x grows (each step is correctly
    rounded), so intervals that overlap share a cell."""
    first = np.floor((lo - origin) / cell)
    last = np.floor((hi - origin) / cell)
    if not (last >= 0.0 and first <= n - 1.0):
        return 1, 0
    return int(max(first, 0.0)), int(min(last, n - 1.0))


@jit.kernel
def _count_cells(lo, hi, plo, phi, sel, ox, oy, cell, nx, ny, max_cells, big, count):
    """``count[g + 1]``: how many of the intervals ``sel`` cover grid cell ``g``; ``big[k]``
    where interval ``sel[k]`` covers more than ``max_cells`` (and is not counted)."""
    for k in range(len(sel)):
        i = sel[k]
        x0, x1 = cell_range(lo[i], hi[i], ox, cell, nx)
        y0, y1 = cell_range(plo[i], phi[i], oy, cell, ny)
        if (x1 - x0 + 1) * (y1 - y0 + 1) > max_cells:
            big[k] = True
            continue
        for cx in range(x0, x1 + 1):
            for cy in range(y0, y1 + 1):
                count[cx * ny + cy + 1] += 1


@jit.kernel
def _fill_cells(lo, hi, plo, phi, sel, ox, oy, cell, nx, ny, big, at, entry):
    """The small intervals of each cell, in ``sel`` order, from ``at[g]`` on."""
    for k in range(len(sel)):
        if big[k]:
            continue
        i = sel[k]
        x0, x1 = cell_range(lo[i], hi[i], ox, cell, nx)
        y0, y1 = cell_range(plo[i], phi[i], oy, cell, ny)
        for cx in range(x0, x1 + 1):
            for cy in range(y0, y1 + 1):
                g = cx * ny + cy
                entry[at[g]] = i
                at[g] += 1


class LightSpaceIndex:
    """The light-space intervals of :func:`light_space_index`: :meth:`lists` lists the
    candidate shadowers of any polygons asked for (from a grid over every interval, made
    on the first call); a view that scan-converts its shadows at once walks
    ``intervals`` itself (:func:`addon.core.scanline_shadows.walk_shadows`)."""

    def __init__(self, m, intervals: Intervals, max_cells=64):
        self.m = m
        self.intervals = intervals
        self.max_cells = max_cells
        self._grid = None

    def lists(self, receivers):
        """The candidate shadowers of ``receivers`` ``(r,) int64`` in CSR form: ``(start
        (r + 1,), shadowers (k,))``, the shadowers of ``receivers[i]`` sorted at
        ``shadowers[start[i]:start[i + 1]]``."""
        which = np.ascontiguousarray(receivers, dtype=np.int64)
        empty = np.zeros(0, dtype=np.int64)
        if self.intervals is None or len(which) == 0:
            return np.zeros(len(which) + 1, dtype=np.int64), empty
        if self._grid is None:
            self._grid = interval_grid(self.intervals, np.arange(len(self.intervals.lo)), self.max_cells)
        jit.set_threads()
        # Each run of receivers has its marks (one per polygon): few runs for few receivers.
        chunks = max(1, min(len(which) // 4096 + 1, 8 * jit.thread_count()))
        count = np.zeros(len(which), dtype=np.int64)
        _pairs(*self.intervals.args(), *self._grid, which, chunks, count, empty, empty)
        start = np.concatenate([[0], np.cumsum(count)]).astype(np.int64)
        shadower = np.empty(int(start[-1]), dtype=np.int64)
        if len(shadower):
            _pairs(*self.intervals.args(), *self._grid, which, chunks, count, start, shadower)
        return start, shadower


class IndexedPairs:
    """:class:`ShadowPairs` read from a :class:`LightSpaceIndex` as they are asked for:
    :meth:`pairs_of` lists the given receivers' shadowers only (a view needs those of
    the polygons it shows); ``start``, ``shadowers``, ``size`` and :meth:`of` list every
    polygon's, once."""

    def __init__(self, index: LightSpaceIndex):
        self.index = index
        self._all = None

    def _every(self):
        if self._all is None:
            self._all = ShadowPairs(*self.index.lists(np.arange(self.index.m, dtype=np.int64)))
        return self._all

    start = property(lambda self: self._every().start)
    shadowers = property(lambda self: self._every().shadowers)
    size = property(lambda self: self._every().size)

    def of(self, i):
        return self._every().of(i)

    def only_shadowers(self, keep):
        return self._every().only_shadowers(keep)

    def pairs_of(self, receivers):
        """As :meth:`ShadowPairs.pairs_of`, from the index unless every list is made."""
        if self._all is not None:
            return self._all.pairs_of(receivers)
        receivers = np.asarray(receivers, dtype=np.int64)
        start, shadower = self.index.lists(receivers)
        return shadower, np.repeat(receivers, np.diff(start))


def light_space_index(bounds: AngularBounds, max_cells=64, planes=None, casters=None):
    """The polygons that may shadow each polygon: those whose (theta, psi) bounds overlap
    its own and that come nearer the light somewhere than it goes far.

    With ``planes`` = ``(normal (m, 3), offset (m,), vertices (n, 3), faces (m, 3),
    margin)`` (each polygon's unit normal turned to the light, ``normal . x = offset`` on
    its plane, the polygons' corners, and a distance), a polygon whose corners all lie behind another's plane or
    less than ``margin`` in front of it (seen from the light) is not listed for it
    either: no part of it is between that plane and the light, so it shadows nothing
    there (on a closed mesh, the faces lit by the light have their neighbours there).
    With ``casters`` ``(m,) bool``, only those polygons are listed as shadowers.

    Overlaps are found on a uniform grid over (theta, psi) (:func:`interval_grid`):
    polygons sharing a cell are candidates, and polygons that would span more than
    ``max_cells`` cells (a ground under everything) are tested against every polygon
    directly.  Intervals across +-pi are entered again shifted by 2 pi.

    Returns
    -------
    LightSpaceIndex
        Its lists are a superset of the true shadowing pairs; no polygon lists itself.
    """
    m = len(bounds.lo)
    if m < 2:
        return LightSpaceIndex(m, None, max_cells)
    lo, hi, plo, phi = (np.ascontiguousarray(x, dtype=np.float64)
                        for x in (bounds.lo, bounds.hi, bounds.psi_lo, bounds.psi_hi))
    ids = np.arange(m, dtype=np.int64)
    by_poly, poly_start = ids, np.arange(m + 1, dtype=np.int64)
    if bounds.periodic:
        wrap_hi, wrap_lo = hi > np.pi, lo < -np.pi
        if wrap_hi.any() or wrap_lo.any():
            lo = np.concatenate([lo, lo[wrap_hi] - 2 * np.pi, lo[wrap_lo] + 2 * np.pi])
            hi = np.concatenate([hi, hi[wrap_hi] - 2 * np.pi, hi[wrap_lo] + 2 * np.pi])
            plo = np.concatenate([plo, plo[wrap_hi], plo[wrap_lo]])
            phi = np.concatenate([phi, phi[wrap_hi], phi[wrap_lo]])
            ids = np.concatenate([ids, ids[wrap_hi], ids[wrap_lo]])
            # Each polygon's intervals (itself and its copies across +-pi).
            by_poly = np.argsort(ids, kind="stable").astype(np.int64)
            poly_start = np.searchsorted(ids[by_poly], np.arange(m + 1)).astype(np.int64)
    near, far = np.ascontiguousarray(bounds.near, dtype=np.float64), np.ascontiguousarray(bounds.far, dtype=np.float64)
    if planes is None:
        normal, offset, corners, corner_of, margin = np.zeros((0, 3)), np.zeros(0), np.zeros((0, 3)), \
            np.zeros((0, 3), dtype=np.int64), 0.0
    else:
        normal, offset, corners = (np.ascontiguousarray(x, dtype=np.float64) for x in planes[:3])
        corner_of, margin = np.ascontiguousarray(planes[3], dtype=np.int64), float(planes[4])
    casters = np.ones(m, dtype=np.bool_) if casters is None else np.ascontiguousarray(casters, dtype=np.bool_)
    return LightSpaceIndex(m, Intervals(lo, hi, plo, phi, ids, by_poly, poly_start, near, far, normal, offset, corners,
                                        corner_of, margin, casters), max_cells)


@jit.inline_kernel
def overlap(lo, hi, plo, phi, i, j):
    """Intervals ``i`` and ``j`` overlap (closed bounds)."""
    return lo[i] <= hi[j] and lo[j] <= hi[i] and plo[i] <= phi[j] and plo[j] <= phi[i]


@jit.inline_kernel
def behind(corners, corner_of, b, normal, offset, margin, a):
    """True when no corner of polygon ``b`` is ``margin`` or more in front of polygon
    ``a``'s plane (empty ``offset``: never)."""
    if len(offset) == 0:
        return False
    for k in range(3):
        v = corner_of[b, k]
        if normal[a, 0] * corners[v, 0] + normal[a, 1] * corners[v, 1] + normal[a, 2] * corners[v, 2] \
                - offset[a] >= margin:
            return False
    return True


@jit.parallel_kernel
def _pairs(lo, hi, plo, phi, ids, by_poly, poly_start, near, far, normal, offset, corners, corner_of, margin, casters,
           ox, oy, cell, nx, ny, cell_start, entry, bigs, smalls, which, chunks, count, start, shadower):
    """Per polygon ``a = which[q]``, the polygons ``b != a`` with an interval whose bounds
    overlap one of ``a``'s, that come nearer the light than ``a`` goes far and that reach
    in front of ``a``'s plane: counted into ``count[q]`` when ``shadower`` is empty, else
    written sorted from ``start[q]``.  Receivers are split into ``chunks`` runs, each with
    its own marks."""
    m = len(poly_start) - 1
    r = len(which)
    fill = len(shadower) > 0
    size = (r + chunks - 1) // chunks
    for c in jit.prange(chunks):
        mark = np.full(m, -1, dtype=np.int64)
        for q in range(c * size, min((c + 1) * size, r)):
            a = which[q]
            n = 0
            at = start[q] if fill else 0
            far_a = far[a]
            for t in range(poly_start[a], poly_start[a + 1]):
                i = by_poly[t]
                x0, x1 = cell_range(lo[i], hi[i], ox, cell, nx)
                y0, y1 = cell_range(plo[i], phi[i], oy, cell, ny)
                for j in bigs:
                    b = ids[j]
                    if overlap(lo, hi, plo, phi, i, j) and b != a and near[b] < far_a and casters[b] \
                            and mark[b] != q:
                        n = _take(b, a, q, mark, corners, corner_of, normal, offset, margin, fill, shadower, at, n)
                # A large interval (the ground's) against every small one; the others
                # against those that share one of its cells.
                if (x1 - x0 + 1) * (y1 - y0 + 1) > len(smalls):
                    for j in smalls:
                        b = ids[j]
                        if overlap(lo, hi, plo, phi, i, j) and b != a and near[b] < far_a and casters[b] \
                                and mark[b] != q:
                            n = _take(b, a, q, mark, corners, corner_of, normal, offset, margin, fill, shadower, at,
                                      n)
                    continue
                for cx in range(x0, x1 + 1):
                    for cy in range(y0, y1 + 1):
                        g = cx * ny + cy
                        for e in range(cell_start[g], cell_start[g + 1]):
                            j = entry[e]
                            b = ids[j]
                            if overlap(lo, hi, plo, phi, i, j) and b != a and near[b] < far_a and casters[b] \
                                    and mark[b] != q:
                                n = _take(b, a, q, mark, corners, corner_of, normal, offset, margin, fill, shadower,
                                          at, n)
            if fill and n > 32:
                shadower[at:at + n].sort()
            elif fill:
                _insertion_sort(shadower, at, at + n)
            else:
                count[q] = n


@jit.kernel
def _take(b, a, q, mark, corners, corner_of, normal, offset, margin, fill, shadower, at, n):
    """Receiver ``a`` (the ``q``-th asked for) meets candidate ``b`` for the first time:
    mark it, and list it (in ``shadower`` from ``at``, when filling) unless it lies wholly
    behind ``a``'s plane.  Returns how many are listed now."""
    mark[b] = q
    if behind(corners, corner_of, b, normal, offset, margin, a):
        return n
    if fill:
        shadower[at + n] = b
    return n + 1


@jit.kernel
def _insertion_sort(x, first, last):
    """Sort ``x[first:last]`` in place (a receiver's few shadowers)."""
    for i in range(first + 1, last):
        v = x[i]
        j = i - 1
        while j >= first and x[j] > v:
            x[j + 1] = x[j]
            j -= 1
        x[j + 1] = v
