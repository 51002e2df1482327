"""Soft shadows (lesson fig. 2, umbra and penumbra): a light of some size sampled at a
few stratified positions, each sample a hard light for any of the shadow methods; the
samples' masks averaged into a visibility, and for the ground plane the samples'
shadow polygons intersected (umbra) and united (penumbra)."""
import numpy as np

from .errors import DegenerateInputError
from .geometry import Light, Plane
from .polygon2d import clip_to_convex, signed_area, triangulate
from .polygon_db import split_by_shadows
from .tolerance import TOL, Tolerance

GOLDEN_ANGLE = np.pi * (3.0 - np.sqrt(5.0))


def disc_samples(n):
    """``n`` points ``(n, 2)`` spread evenly over the unit disc (a Vogel spiral: equal
    area per point, no two close), the first at the centre's ring."""
    if n < 1:
        raise DegenerateInputError("A soft light needs at least one sample.")
    k = np.arange(n)
    r = np.sqrt((k + 0.5) / n)
    return np.stack([r * np.cos(k * GOLDEN_ANGLE), r * np.sin(k * GOLDEN_ANGLE)], axis=1) if n > 1 \
        else np.zeros((1, 2))


def ball_samples(n):
    """``n`` points ``(n, 3)`` in the unit ball whose shadow on any plane is spread evenly
    over the unit disc: radial density (1 - r^2)^(-1/2), since the chord through the
    ball at distance r from the centre integrates that to a constant.  So one set of
    positions stands for a sphere light seen from every side: from every point it is a
    disc of its radius.  Directions on a Fibonacci sphere, radii by the inverse of the
    radial distribution at a plastic-ratio sequence."""
    if n < 1:
        raise DegenerateInputError("A soft light needs at least one sample.")
    if n == 1:
        return np.zeros((1, 3))
    k = np.arange(n)
    z = 1.0 - 2.0 * (k + 0.5) / n
    ring = np.sqrt(1.0 - z * z)
    directions = np.stack([ring * np.cos(k * GOLDEN_ANGLE), ring * np.sin(k * GOLDEN_ANGLE), z], axis=1)
    target = (k * 0.7548776662466927 + 0.5 / n) % 1.0  # the plastic ratio: unlike the directions' golden one
    lo, hi = np.zeros(n), np.ones(n)
    for _ in range(48):  # bisection on the radial CDF (asin r - r sqrt(1 - r^2)) / (pi / 2)
        mid = 0.5 * (lo + hi)
        cdf = (np.arcsin(mid) - mid * np.sqrt(1.0 - mid * mid)) / (0.5 * np.pi)
        lo, hi = np.where(cdf < target, mid, lo), np.where(cdf < target, hi, mid)
    return directions * (0.5 * (lo + hi))[:, None]


def light_samples(light: Light, size, n, towards=None):
    """``n`` hard lights standing for a light of ``size``.

    A sun's ``size`` is its angular diameter in radians (Blender's ``angle``): the
    directions fill the cone of that angle round ``light.vector``.  A point light's
    ``size`` is its radius (Blender's ``shadow_soft_size``, a sphere light): with
    ``towards`` the positions fill the disc of that radius facing it; without, they fill
    the ball so that from every point the light is a disc of that radius
    (:func:`ball_samples`), as a renderer samples a sphere light.  ``size`` 0 or ``n`` 1
    gives the light itself.
    """
    if size <= 0 or n <= 1:
        return [light]
    disc = disc_samples(n)
    if light.kind == 'SUN':
        plane = Plane.from_point_normal(np.zeros(3), light.vector)
        _, u, v = plane.basis()
        spread = np.tan(0.5 * size)
        return [Light.sun(light.vector + spread * (x * u + y * v)) for x, y in disc]
    if towards is None:
        return [Light.point(light.vector + size * p) for p in ball_samples(n)]
    facing = np.asarray(towards, dtype=np.float64) - light.vector
    if np.linalg.norm(facing) <= TOL.zero:
        facing = np.array([0.0, 0.0, -1.0])
    _, u, v = Plane.from_point_normal(np.zeros(3), facing).basis()
    return [Light.point(light.vector + size * (x * u + y * v)) for x, y in disc]


def average_visibility(shadows, weights=None):
    """Visibility ``(h, w)`` in [0, 1] from the samples' ``(h, w) bool`` shadow masks:
    the share of them in which each pixel is lit, or with ``weights`` ``(k, h, w)`` (each
    sample's share of the light there: the cosine to a diffuse surface's normal) the
    weighted share, which is what a renderer's ratio of shadowed to unshadowed light
    measures near a terminator; pixels no sample lights are 1."""
    shadows = list(shadows)
    if not shadows:
        raise DegenerateInputError("No sample masks to average.")
    lit = 1.0 - np.stack(shadows).astype(np.float64)
    if weights is None:
        return lit.mean(axis=0)
    weights = np.asarray(weights, dtype=np.float64)
    total = weights.sum(axis=0)
    out = np.ones(lit.shape[1:])
    np.divide((weights * lit).sum(axis=0), total, out=out, where=total > 0)
    return out


def penumbra_width(visibility, domain, low=0.05, high=0.95):
    """Mean width, in pixels, of the penumbra: the pixels of the domain with a
    visibility strictly between ``low`` and ``high``, divided by the length of the
    half-lit contour (domain pixels at or above 1/2 beside one below it).  0 for a hard
    shadow or no shadow."""
    domain = np.asarray(domain, dtype=bool)
    v = np.where(domain, visibility, 1.0)
    soft = domain & (v > low) & (v < high)
    dark = v < 0.5
    edge = np.zeros_like(dark)
    edge[:-1] |= dark[:-1] != dark[1:]
    edge[:, :-1] |= dark[:, :-1] != dark[:, 1:]
    length = int((edge & domain).sum())
    return float(soft.sum()) / length if length else 0.0


def _triangles(polygons, tol):
    """Counter-clockwise triangles of simple polygons ``[(k, 2)]``."""
    out = []
    for poly in polygons:
        poly = np.asarray(poly, dtype=np.float64)
        if len(poly) < 3:
            continue
        if signed_area(poly) < 0:
            poly = poly[::-1]
        out.extend(poly[t] for t in triangulate(poly, tol))
    return out


def _convex_ccw(poly, tol):
    """``poly`` counter-clockwise when it is convex, else None."""
    poly = np.asarray(poly, dtype=np.float64)
    if len(poly) < 3:
        return None
    if signed_area(poly) < 0:
        poly = poly[::-1]
    e = np.roll(poly, -1, axis=0) - poly
    turn = e[:, 0] * np.roll(e[:, 1], -1) - e[:, 1] * np.roll(e[:, 0], -1)
    scale = float(np.ptp(poly, axis=0).max()) ** 2 or 1.0
    return poly if np.all(turn >= -tol.clip * scale) else None


def umbra_and_penumbra(sample_shadows, tol: Tolerance = TOL):
    """Where every sample is shadowed (umbra) and where some but not all are (penumbra).

    Parameters
    ----------
    sample_shadows : list of list of (k, 2) float64
        For each light sample, its shadow as simple polygons on the receiver's plane.

    Returns
    -------
    umbra, penumbra : list of (j, 2) float64
        Convex, counter-clockwise, disjoint pieces: the intersection of the samples'
        shadows, and their union less that intersection.
    """
    layers = [_triangles(s, tol) for s in sample_shadows]
    convex = [_convex_ccw(s[0], tol) if len(s) == 1 else None for s in sample_shadows]
    if layers and all(c is not None for c in convex):
        # One convex shadow per sample (a convex caster): the umbra is one convex piece.
        umbra = [convex[0]]
        for c in convex[1:]:
            piece = clip_to_convex(umbra[0], c)
            umbra = [piece] if len(piece) >= 3 and signed_area(piece) > tol.fragment_area * signed_area(c) else []
            if not umbra:
                break
    elif not layers or not layers[0]:
        umbra = []
    else:
        umbra = list(layers[0])
        for layer in layers[1:]:
            umbra = [inside for piece in umbra for inside in split_by_shadows(piece, layer, tol)[1]]
            if not umbra:
                break
    union = []
    for k, layer in enumerate(layers):
        earlier = [t for e in layers[:k] for t in e]
        for t in layer:
            union.extend(split_by_shadows(t, earlier, tol)[0] if earlier else [t])
    umbra_tris = _triangles(umbra, tol)
    penumbra = [outside for piece in union for outside in split_by_shadows(piece, umbra_tris, tol)[0]] \
        if umbra_tris else union
    return umbra, penumbra
