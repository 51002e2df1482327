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


class LightSpaceIndex:
    """The light-space grid of :func:`light_space_index`, which lists the candidate
    shadowers of any polygons asked for."""

    def __init__(self, m, args):
        self.m = m
        self._args = args

    def lists(self, receivers):
        """The candidate shadowers of ``receivers`` ``(r,) int64`` in CSR form: ``(start
        (r + 1,), shadowers (k,))``, the shadowers of ``receivers[i]`` sorted at
        ``shadowers[start[i]:start[i + 1]]``."""
        which = np.ascontiguousarray(receivers, dtype=np.int64)
        empty = np.zeros(0, dtype=np.int64)
        if self._args is None or len(which) == 0:
            return np.zeros(len(which) + 1, dtype=np.int64), empty
        jit.set_threads()
        # Each run of receivers has its marks (one per polygon): few runs for few receivers.
        chunks = max(1, min(len(which) // 4096 + 1, 8 * jit.thread_count()))
        count = np.zeros(len(which), dtype=np.int64)
        _pairs(*self._args, which, chunks, count, empty, empty)
        start = np.concatenate([[0], np.cumsum(count)]).astype(np.int64)
        shadower = np.empty(int(start[-1]), dtype=np.int64)
        if len(shadower):
            _pairs(*self._args, which, chunks, count, start, shadower)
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

    Overlaps are found on a uniform grid over (theta, psi), about as fine as a typical
    polygon's bounds: polygons sharing a cell are candidates.  Polygons that would span
    more than ``max_cells`` cells (a ground under everything) are tested against every
    polygon directly.  Intervals across +-pi are entered again shifted by 2 pi.

    Returns
    -------
    LightSpaceIndex
        Its lists are a superset of the true shadowing pairs; no polygon lists itself.
    """
    m = len(bounds.lo)
    lo, hi, plo, phi = bounds.lo, bounds.hi, bounds.psi_lo, bounds.psi_hi
    ids = np.arange(m)
    if bounds.periodic:
        wrap_hi, wrap_lo = hi > np.pi, lo < -np.pi
        lo = np.concatenate([lo, lo[wrap_hi] - 2 * np.pi, lo[wrap_lo] + 2 * np.pi])
        hi = np.concatenate([hi, hi[wrap_hi] - 2 * np.pi, hi[wrap_lo] + 2 * np.pi])
        plo = np.concatenate([plo, plo[wrap_hi], plo[wrap_lo]])
        phi = np.concatenate([phi, phi[wrap_hi], phi[wrap_lo]])
        ids = np.concatenate([ids, ids[wrap_hi], ids[wrap_lo]])
    if m < 2:
        return LightSpaceIndex(m, None)
    width = np.maximum(hi - lo, 0.0)
    height = np.maximum(phi - plo, 0.0)
    cell = max(float(np.median(width)), float(np.median(height)), 1e-12)
    # The grid is dense (a cell's entries are found by its index, not searched for), so
    # it is kept to a few cells per interval: a coarser grid finds the same pairs.
    extent = max(float(hi.max() - lo.min()), 0.0), max(float(phi.max() - plo.min()), 0.0)
    most = 8 * len(lo) + 4096
    while (extent[0] / cell + 2) * (extent[1] / cell + 2) > most:
        cell *= 1.5
    x0, x1 = np.floor((lo - lo.min()) / cell).astype(np.int64), np.floor((hi - lo.min()) / cell).astype(np.int64)
    y0, y1 = np.floor((plo - plo.min()) / cell).astype(np.int64), np.floor((phi - plo.min()) / cell).astype(np.int64)
    nx, ny = x1 - x0 + 1, y1 - y0 + 1
    big = nx * ny > max_cells
    # The grid only finds candidates: the pairs are exactly the overlapping bounds (two
    # intervals that overlap share a cell).  Small intervals are entered in each cell
    # they cover (a counting sort by cell); large ones stay out of it and are tested
    # against every interval directly.
    span = int(y1.max()) + 1
    n_cells = (int(x1.max()) + 1) * span
    cell_start = np.zeros(n_cells + 1, dtype=np.int64)
    _count_cells(x0, x1, y0, y1, big, span, cell_start)
    cell_start = np.cumsum(cell_start)
    entry = np.empty(int(cell_start[-1]), dtype=np.int64)
    _fill_cells(x0, x1, y0, y1, big, span, cell_start.copy(), entry)
    # Each polygon's intervals (itself and its copies across +-pi).
    by_poly = np.argsort(ids, kind="stable")
    poly_start = np.searchsorted(ids[by_poly], np.arange(m + 1)).astype(np.int64)
    near, far = np.ascontiguousarray(bounds.near, dtype=np.float64), np.ascontiguousarray(bounds.far, dtype=np.float64)
    ids = ids.astype(np.int64)
    # The cells' entries carry their own bounds, so a cell is read in one sweep.
    cells = np.stack([lo[entry], hi[entry], plo[entry], phi[entry], near[ids[entry]]])
    if planes is None:
        normal, offset, corners, corner_of, margin = np.zeros((0, 3)), np.zeros(0), np.zeros((0, 3)), \
            np.zeros((0, 3), dtype=np.int64), 0.0
    else:
        normal, offset, corners = (np.ascontiguousarray(x, dtype=np.float64) for x in planes[:3])
        corner_of, margin = np.ascontiguousarray(planes[3], dtype=np.int64), float(planes[4])
    casters = np.ones(m, dtype=bool) if casters is None else np.ascontiguousarray(casters, dtype=bool)
    args = (lo, hi, plo, phi, ids, big, np.arange(len(lo), dtype=np.int64), np.flatnonzero(big), x0, x1, y0, y1, span,
            cell_start, cells, ids[entry], by_poly.astype(np.int64), poly_start, near, far, normal, offset, corners,
            corner_of, margin, casters)
    return LightSpaceIndex(m, args)


@jit.parallel_kernel
def _pairs(lo, hi, plo, phi, ids, big, every, bigs, x0, x1, y0, y1, span, cell_start, cells, cell_id, by_poly,
           poly_start, near, far, normal, offset, corners, corner_of, margin, casters, which, chunks, count, start,
           shadower):
    """Per polygon ``a = which[q]``, the polygons ``b != a`` with an interval whose bounds
    overlap one of ``a``'s and that come nearer the light than ``a`` goes far (and, with
    planes, reach in front of ``a``'s plane): counted into ``count[q]`` when
    ``shadower`` is empty, else written sorted from ``start[q]``.  Receivers are split
    into ``chunks`` runs, each with its own marks."""
    m = len(poly_start) - 1
    r = len(which)
    use_planes = len(offset) > 0
    fill = len(shadower) > 0
    size = (r + chunks - 1) // chunks
    for c in jit.prange(chunks):
        mark = np.full(m, -1, dtype=np.int64)
        for q in range(c * size, min((c + 1) * size, r)):
            a = which[q]
            n = 0
            at = start[q] if fill else 0
            for t in range(poly_start[a], poly_start[a + 1]):
                i = by_poly[t]
                # A large interval against every interval; the others against the large
                # ones, then against those that share one of its cells.
                for j in (every if big[i] else bigs):
                    b = ids[j]
                    if lo[i] <= hi[j] and lo[j] <= hi[i] and plo[i] <= phi[j] and plo[j] <= phi[i] \
                            and b != a and near[b] < far[a] and casters[b] and mark[b] != q:
                        n = _take(b, a, q, mark, use_planes, corners, corner_of, normal, offset, margin,
                                  fill, shadower, at, n)
                if big[i]:
                    continue
                li, hi_i, pli, phi_i, far_a = lo[i], hi[i], plo[i], phi[i], far[a]
                for cx in range(x0[i], x1[i] + 1):
                    for cy in range(y0[i], y1[i] + 1):
                        g = cx * span + cy
                        for e in range(cell_start[g], cell_start[g + 1]):
                            b = cell_id[e]
                            if li <= cells[1, e] and cells[0, e] <= hi_i and pli <= cells[3, e] \
                                    and cells[2, e] <= phi_i and cells[4, e] < far_a and b != a and casters[b] \
                                    and mark[b] != q:
                                n = _take(b, a, q, mark, use_planes, corners, corner_of, normal, offset,
                                          margin, fill, shadower, at, n)
            if fill and n > 32:
                shadower[at:at + n].sort()
            elif fill:
                _insertion_sort(shadower, at, at + n)
            else:
                count[q] = n


@jit.kernel
def _count_cells(x0, x1, y0, y1, big, span, count):
    """``count[g + 1]``: how many small intervals cover grid cell ``g``."""
    for i in range(len(x0)):
        if not big[i]:
            for cx in range(x0[i], x1[i] + 1):
                for cy in range(y0[i], y1[i] + 1):
                    count[cx * span + cy + 1] += 1


@jit.kernel
def _fill_cells(x0, x1, y0, y1, big, span, at, entry):
    """The small intervals of each cell, in interval order, from ``at[g]`` on."""
    for i in range(len(x0)):
        if not big[i]:
            for cx in range(x0[i], x1[i] + 1):
                for cy in range(y0[i], y1[i] + 1):
                    g = cx * span + cy
                    entry[at[g]] = i
                    at[g] += 1


@jit.kernel
def _take(b, a, q, mark, use_planes, corners, corner_of, normal, offset, margin, fill, shadower, at, n):
    """Receiver ``a`` (the ``q``-th asked for) meets candidate ``b`` for the first time:
    mark it, and list it (in ``shadower`` from ``at``, when filling) unless it lies wholly
    behind ``a``'s plane.  Returns how many are listed now."""
    mark[b] = q
    if use_planes and _behind(corners, corner_of, b, normal, offset, margin, a):
        return n
    if fill:
        shadower[at + n] = b
    return n + 1


@jit.kernel
def _behind(corners, corner_of, b, normal, offset, margin, a):
    """True when every corner of polygon ``b`` is strictly behind polygon ``a``'s plane."""
    for k in range(3):
        v = corner_of[b, k]
        if normal[a, 0] * corners[v, 0] + normal[a, 1] * corners[v, 1] + normal[a, 2] * corners[v, 2] \
                - offset[a] >= margin:
            return False
    return True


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
