"""Soft shadows (lesson fig. 2, umbra and penumbra): a light of some size sampled at a
few stratified positions, each sample a hard light for any of the shadow methods; the
samples' masks averaged into a visibility, and for the ground plane the samples'
shadow polygons intersected (umbra) and united (penumbra)."""
import numpy as np

from .errors import DegenerateInputError
from .geometry import Light, Plane
from .polygon2d import clip_to_convex, drop_repeated_corners, signed_area
from .polygon_union import combine, combine_all, trapezoids, union_of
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


def umbra_fast(umbra, convex):
    """True when :func:`umbra_and_penumbra` takes its star-shaped path: every sample's
    shadow one convex polygon (``convex``), and their intersection ``umbra`` of some area."""
    umbra = [u for u in (umbra or []) if u is not None]
    return bool(convex) and all(c is not None for c in convex) and len(umbra) == 1 \
        and len(umbra[0]) >= 3 and signed_area(umbra[0]) > 0


def umbra_and_penumbra(sample_shadows, tol: Tolerance = TOL):
    """Where every sample is shadowed (umbra) and where some but not all are (penumbra).

    Parameters
    ----------
    sample_shadows : list of list of (k, 2) float64
        For each light sample, its shadow as simple polygons on the receiver's plane.

    Returns
    -------
    umbra, penumbra : list of (j, 2) float64
        Convex, counter-clockwise, disjoint pieces of some area: the intersection of
        the samples' shadows, and their union less that intersection (exact, whatever
        the caster: :mod:`addon.core.polygon_union`).
    """
    convex = [_convex_ccw(s[0], tol) if len(s) == 1 else None for s in sample_shadows]
    all_convex = bool(sample_shadows) and all(c is not None for c in convex)
    if all_convex:
        # One convex shadow per sample (a convex caster): the umbra is one convex piece.
        umbra = [convex[0]]
        for c in convex[1:]:
            piece = clip_to_convex(umbra[0], c)
            umbra = [piece] if len(piece) >= 3 and signed_area(piece) > tol.fragment_area * signed_area(c) else []
            if not umbra:
                break
        if umbra_fast(umbra, convex):
            # Convex shadows round a common umbra: their union is star-shaped about any
            # point of the umbra, its outline the farthest of their boundaries along
            # each ray from there, and the penumbra the ring between the two outlines.
            # Linear in the samples, where splitting each sample's shadow by all the
            # earlier ones (below) is quadratic.
            centre = umbra[0].mean(axis=0)
            return umbra, star_ring(umbra[0], star_union(convex, centre, tol), centre, tol)
    # Any other caster (a hole, a concave outline, several pieces, no common umbra): each
    # sample's shadow as one boundary, then all of them intersected and united pairwise
    # in a balanced tree, each step cutting two boundaries where they cross, so the cost
    # goes with the samples times the outlines' size, not with its square.
    regions = [union_of(s, tol) for s in sample_shadows]
    inside = combine_all(regions, "intersection", tol)
    union = combine_all(regions, "union", tol)
    return trapezoids(inside, tol), trapezoids(combine(union, inside, "difference", tol), tol)


def star_union(polygons, centre, tol: Tolerance = TOL):
    """The outline ``(k, 2)``, counter-clockwise, of the union of convex counter-clockwise
    ``polygons`` ``[(j, 2)]`` that all hold ``centre`` ``(2,)`` strictly inside.

    The union is star-shaped about the centre: along each ray from it, its boundary is
    the farthest of the polygons' boundaries.  The polygons join the outline one at a
    time (:func:`_star_envelope`), each at the cost of its corners and the outline's,
    so the whole is linear in the polygons for an outline of bounded size.
    """
    c = np.asarray(centre, dtype=np.float64)
    outline = None
    for poly in polygons:
        rel = np.asarray(poly, dtype=np.float64) - c
        outline = rel if outline is None else _star_envelope(outline, rel, tol)
    return outline + c


def _star_envelope(p, q, tol: Tolerance = TOL):
    """The union's outline of two outlines ``p``, ``q`` ``(k, 2)``, counter-clockwise and
    star-shaped about the origin.  Between consecutive corner directions each is one line
    ``m . x = 1``, met by the ray ``u`` at ``x = u / (m . u)``; the farther is the one of
    smaller ``m . u``, which is linear along the sector, so the two swap at most once."""
    mid, a, b = _sectors(p, q)
    mp, mq = _star_lines(p, mid), _star_lines(q, mid)
    ap, bp = np.einsum("ij,ij->i", mp, a), np.einsum("ij,ij->i", mp, b)
    aq, bq = np.einsum("ij,ij->i", mq, a), np.einsum("ij,ij->i", mq, b)
    first = a / np.minimum(ap, aq)[:, None]
    da, db = ap - aq, bp - bq
    swap = da * db < 0
    t = np.where(swap, da / np.where(swap, da - db, 1.0), 0.0)
    u = (1.0 - t)[:, None] * a + t[:, None] * b
    crossing = u / np.einsum("ij,ij->i", mp, u)[:, None]
    points = np.stack([first, crossing], axis=1).reshape(-1, 2)[np.column_stack([np.ones_like(swap), swap]).reshape(-1)]
    # Corners where the outline goes straight on, or repeats, are dropped.
    scale = float(np.ptp(points, axis=0).max()) or 1.0
    prev, nxt = np.roll(points, 1, axis=0), np.roll(points, -1, axis=0)
    turn = (points[:, 0] - prev[:, 0]) * (nxt[:, 1] - prev[:, 1]) - (points[:, 1] - prev[:, 1]) * (nxt[:, 0] - prev[:, 0])
    step = np.linalg.norm(points - prev, axis=1)
    keep = (np.abs(turn) > tol.clip * scale * scale) & (step > tol.clip * scale)
    return points[keep] if keep.sum() >= 3 else points


def _sectors(p, q):
    """The sectors between consecutive corner directions of two outlines ``p``, ``q``
    ``(k, 2)`` star-shaped about the origin: each sector's mid angle ``(j,)`` and the unit
    vectors of its first and last direction, ``a`` and ``b`` ``(j, 2)``."""
    events = np.unique(np.concatenate([np.arctan2(p[:, 1], p[:, 0]), np.arctan2(q[:, 1], q[:, 0])]))
    ends = np.append(events[1:], events[0] + 2.0 * np.pi)
    mid = 0.5 * (events + ends)
    mid = np.where(mid > np.pi, mid - 2.0 * np.pi, mid)
    return mid, np.column_stack([np.cos(events), np.sin(events)]), np.column_stack([np.cos(ends), np.sin(ends)])


def _star_lines(poly, directions):
    """The line ``m . x = 1`` of the edge of ``poly`` ``(k, 2)`` (counter-clockwise,
    star-shaped about the origin, its corners' directions in turn) that each direction
    angle of ``directions`` ``(j,)`` crosses: ``(j, 2)``."""
    a = np.arctan2(poly[:, 1], poly[:, 0])
    order = np.argsort(a)
    first = order[(np.searchsorted(a[order], directions, side="right") - 1) % len(a)]
    p, q = poly[first], poly[(first + 1) % len(poly)]
    normal = np.column_stack([q[:, 1] - p[:, 1], p[:, 0] - q[:, 0]])
    return normal / np.einsum("ij,ij->i", normal, p)[:, None]


def star_ring(inner, outer, centre, tol: Tolerance = TOL):
    """The region between two outlines star-shaped about ``centre`` ``(2,)``, ``inner``
    within ``outer`` (``(k, 2)`` each, counter-clockwise), as convex counter-clockwise
    quadrilaterals: one per sector between consecutive corner directions of either, each
    bounded by the two rays and one edge of each outline."""
    c = np.asarray(centre, dtype=np.float64)
    inner, outer = np.asarray(inner, dtype=np.float64) - c, np.asarray(outer, dtype=np.float64) - c
    mid, a, b = _sectors(inner, outer)
    m_in, m_out = _star_lines(inner, mid), _star_lines(outer, mid)

    def on(m, u):
        return u / np.einsum("ij,ij->i", m, u)[:, None]

    quads = np.stack([on(m_in, a), on(m_out, a), on(m_out, b), on(m_in, b)], axis=1) + c
    x, y = quads[..., 0], quads[..., 1]
    area = 0.5 * (x * np.roll(y, -1, axis=1) - np.roll(x, -1, axis=1) * y).sum(axis=1)
    quads = np.where((area < 0)[:, None, None], quads[:, ::-1], quads)
    scale = float(np.ptp(outer, axis=0).max()) or 1.0
    pieces = []
    for quad, size in zip(quads, np.abs(area)):
        if size <= tol.fragment_area * scale * scale:
            continue
        quad = drop_repeated_corners(quad, tol.clip * scale)
        if len(quad) >= 3:
            pieces.append(quad)
    return pieces
