"""The light-centred preprocessing of scan-line shadows (lesson section 1.3.1; Appel,
Bouknight and Kelley): polygons projected onto a sphere around the light, as (theta, psi)
bounds, and from their overlaps the list of polygons that may shadow each polygon.

For a sun the sphere's limit is the plane across the light's direction: the bounds are
rectangles in that plane's (x, y) and the nearness to the light is the coordinate along it.
"""
from dataclasses import dataclass

import numpy as np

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


def shadow_pairs(bounds: AngularBounds):
    """The polygons that may shadow each polygon: those whose (theta, psi) bounds overlap
    its own and that come nearer the light somewhere than it goes far (a sweep along theta;
    intervals across +-pi are tested again shifted by 2 pi).

    Returns
    -------
    ShadowPairs
        A superset of the true shadowing pairs; no polygon lists itself.
    """
    lo, hi = bounds.lo, bounds.hi
    ids = np.arange(len(lo))
    if bounds.periodic:
        wrap_hi, wrap_lo = hi > np.pi, lo < -np.pi
        lo = np.concatenate([lo, lo[wrap_hi] - 2 * np.pi, lo[wrap_lo] + 2 * np.pi])
        hi = np.concatenate([hi, hi[wrap_hi] - 2 * np.pi, hi[wrap_lo] + 2 * np.pi])
        ids = np.concatenate([ids, ids[wrap_hi], ids[wrap_lo]])
    order = np.argsort(lo, kind="stable")
    slo = lo[order]
    stop = np.searchsorted(slo, hi[order], side="right")
    count = np.maximum(stop - np.arange(len(order)) - 1, 0)
    first = np.repeat(np.arange(len(order)), count)
    within = np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count)
    a, b = ids[order[first]], ids[order[first + 1 + within]]
    keep = a != b
    a, b = a[keep], b[keep]
    keep = (bounds.psi_lo[a] <= bounds.psi_hi[b]) & (bounds.psi_lo[b] <= bounds.psi_hi[a])
    a, b = a[keep], b[keep]
    # Both directions: b may shadow a when b comes nearer than a goes far, and vice versa.
    shadowed = np.concatenate([a[bounds.near[b] < bounds.far[a]], b[bounds.near[a] < bounds.far[b]]])
    shadower = np.concatenate([b[bounds.near[b] < bounds.far[a]], a[bounds.near[a] < bounds.far[b]]])
    key = np.unique(shadowed * len(bounds.lo) + shadower)
    shadowed, shadower = key // len(bounds.lo), key % len(bounds.lo)
    start = np.searchsorted(shadowed, np.arange(len(bounds.lo) + 1))
    return ShadowPairs(start, shadower)
