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
    corners = unit[faces]
    centre = corners.sum(axis=1)
    c_len = np.linalg.norm(centre, axis=1)
    centre = np.divide(centre, c_len[:, None], out=np.zeros_like(centre), where=c_len[:, None] > tol.zero)
    cos = np.clip(np.einsum("kij,kj->ki", corners, centre), -1.0, 1.0)
    alpha = np.arccos(cos.min(axis=1))
    psi_c = np.arcsin(np.clip(centre[:, 2], -1.0, 1.0))
    theta_c = np.arctan2(centre[:, 1], centre[:, 0])
    psi_lo = np.maximum(psi_c - alpha, -np.pi / 2)
    psi_hi = np.minimum(psi_c + alpha, np.pi / 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        half = np.arcsin(np.clip(np.sin(alpha) / np.cos(psi_c), -1.0, 1.0))
    pole = (np.abs(psi_c) + alpha >= np.pi / 2 - 1e-12) | ~np.isfinite(half)
    # A cap of 90 degrees or more, a zero-length centre (the light inside or on the
    # triangle) or a corner at the light: the triangle may cover any direction.
    everywhere = (alpha >= np.pi / 2) | (c_len <= tol.zero) | np.any(r[faces] <= tol.clip * scale, axis=1)
    lo = np.where(pole, -np.pi, theta_c - half)
    hi = np.where(pole, np.pi, theta_c + half)
    lo, hi = np.where(everywhere, -np.pi, lo), np.where(everywhere, np.pi, hi)
    psi_lo, psi_hi = np.where(everywhere, -np.pi / 2, psi_lo), np.where(everywhere, np.pi / 2, psi_hi)
    # Nearest: the plane's distance is a lower bound; farthest: a corner.
    tri = vertices[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n_len = np.linalg.norm(n, axis=1)
    plane = np.abs(np.einsum("ij,ij->i", n, light.vector - tri[:, 0])) / np.maximum(n_len, 1e-300)
    near = np.where(n_len > tol.zero, plane, r[faces].min(axis=1))
    near = np.minimum(near, r[faces].min(axis=1))
    return AngularBounds(lo, hi, psi_lo, psi_hi, near, r[faces].max(axis=1), True)


def _plane_bounds(vertices, faces, light):
    w = light.vector
    helper = np.array([1.0, 0.0, 0.0]) if abs(w[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(helper, w)
    u /= np.linalg.norm(u)
    v = np.cross(w, u)
    x, y, depth = vertices @ u, vertices @ v, -(vertices @ w)  # depth grows away from the sun
    fx, fy, fd = x[faces], y[faces], depth[faces]
    return AngularBounds(fx.min(axis=1), fx.max(axis=1), fy.min(axis=1), fy.max(axis=1),
                         fd.min(axis=1), fd.max(axis=1), False)


def shadow_pairs(bounds: AngularBounds, max_cells=64):
    """The polygons that may shadow each polygon: those whose (theta, psi) bounds overlap
    its own and that come nearer the light somewhere than it goes far.

    Overlaps are found on a uniform grid over (theta, psi), about as fine as a typical
    polygon's bounds: polygons sharing a cell are candidates.  Polygons that would span
    more than ``max_cells`` cells (a ground under everything) are tested against every
    polygon directly.  Intervals across +-pi are entered again shifted by 2 pi.

    Returns
    -------
    ShadowPairs
        A superset of the true shadowing pairs; no polygon lists itself.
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
        return ShadowPairs(np.zeros(m + 1, dtype=np.int64), np.zeros(0, dtype=np.int64))
    width = np.maximum(hi - lo, 0.0)
    height = np.maximum(phi - plo, 0.0)
    cell = max(float(np.median(width)), float(np.median(height)), 1e-12)
    x0, x1 = np.floor((lo - lo.min()) / cell).astype(np.int64), np.floor((hi - lo.min()) / cell).astype(np.int64)
    y0, y1 = np.floor((plo - plo.min()) / cell).astype(np.int64), np.floor((phi - plo.min()) / cell).astype(np.int64)
    nx, ny = x1 - x0 + 1, y1 - y0 + 1
    big = nx * ny > max_cells
    # The grid only finds candidates: the pairs are exactly the overlapping bounds (two
    # intervals that overlap share a cell).  Small intervals are entered in each cell
    # they cover, as (cell key, interval) sorted by key; large ones stay out of it and
    # are tested against every interval directly.
    small = np.flatnonzero(~big)
    cells_per = (nx * ny)[small]
    entry = np.repeat(small, cells_per)
    k = np.arange(len(entry)) - np.repeat(np.cumsum(cells_per) - cells_per, cells_per)
    span = int(y1.max()) + 1
    key = (x0[entry] + k % nx[entry]) * span + y0[entry] + k // nx[entry]
    order = np.argsort(key, kind="stable")
    key, entry = key[order], entry[order]
    del order, k
    cell_key = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
    cell_start = np.append(cell_key, len(key)).astype(np.int64)
    cell_key = key[cell_key]
    del key
    # Each polygon's intervals (itself and its copies across +-pi).
    by_poly = np.argsort(ids, kind="stable")
    poly_start = np.searchsorted(ids[by_poly], np.arange(m + 1)).astype(np.int64)
    near, far = np.ascontiguousarray(bounds.near, dtype=np.float64), np.ascontiguousarray(bounds.far, dtype=np.float64)
    ids = ids.astype(np.int64)
    # The cells' entries carry their own bounds, so a cell is read in one sweep.
    cells = np.stack([lo[entry], hi[entry], plo[entry], phi[entry], near[ids[entry]]])
    args = (lo, hi, plo, phi, ids, big, np.arange(len(lo), dtype=np.int64), np.flatnonzero(big), x0, x1, y0, y1, span,
            cell_key, cell_start, cells, ids[entry], by_poly.astype(np.int64), poly_start, near, far)
    jit.set_threads()
    chunks = max(1, min(m, 64 * jit.thread_count()))
    count = np.zeros(m, dtype=np.int64)
    _pairs(*args, chunks, count, np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64))
    start = np.concatenate([[0], np.cumsum(count)]).astype(np.int64)
    shadower = np.empty(int(start[-1]), dtype=np.int64)
    _pairs(*args, chunks, count, start, shadower)
    return ShadowPairs(start, shadower)


@jit.parallel_kernel
def _pairs(lo, hi, plo, phi, ids, big, every, bigs, x0, x1, y0, y1, span, cell_key, cell_start, cells, cell_id, by_poly,
           poly_start, near, far, chunks, count, start, shadower):
    """Per polygon ``a``, the polygons ``b != a`` with an interval whose bounds overlap one
    of ``a``'s and that come nearer the light than ``a`` goes far: counted into
    ``count[a]`` when ``shadower`` is empty, else written sorted from ``start[a]``.
    Polygons are split into ``chunks`` runs, each with its own marks."""
    m = len(poly_start) - 1
    fill = len(shadower) > 0
    size = (m + chunks - 1) // chunks
    for c in jit.prange(chunks):
        mark = np.full(m, -1, dtype=np.int64)
        for a in range(c * size, min((c + 1) * size, m)):
            n = 0
            at = start[a] if fill else 0
            for t in range(poly_start[a], poly_start[a + 1]):
                i = by_poly[t]
                # A large interval against every interval; the others against the large
                # ones, then against those that share one of its cells.
                for j in (every if big[i] else bigs):
                    b = ids[j]
                    if lo[i] <= hi[j] and lo[j] <= hi[i] and plo[i] <= phi[j] and plo[j] <= phi[i] \
                            and b != a and near[b] < far[a] and mark[b] != a:
                        mark[b] = a
                        if fill:
                            shadower[at + n] = b
                        n += 1
                if big[i]:
                    continue
                li, hi_i, pli, phi_i, far_a = lo[i], hi[i], plo[i], phi[i], far[a]
                for cx in range(x0[i], x1[i] + 1):
                    for cy in range(y0[i], y1[i] + 1):
                        g = np.searchsorted(cell_key, cx * span + cy)
                        for e in range(cell_start[g], cell_start[g + 1]):
                            b = cell_id[e]
                            if li <= cells[1, e] and cells[0, e] <= hi_i and pli <= cells[3, e] \
                                    and cells[2, e] <= phi_i and cells[4, e] < far_a and b != a and mark[b] != a:
                                mark[b] = a
                                if fill:
                                    shadower[at + n] = b
                                n += 1
            if fill:
                shadower[at:at + n].sort()
            else:
                count[a] = n
