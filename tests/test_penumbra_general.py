"""Umbra and penumbra of any caster (issue 16.15): a torus, an L-shaped prism standing
on the ground, an open folded sheet (Suzanne-like: both sides cast, its faces' shadows
overlap) and a small ball under a big light (no umbra at all), against a point's count
of the sample shadows that hold it (umbra iff all n, penumbra iff 0 < k < n) and the
old cut's areas, where that cut is right.  Cycles-free: the geometry alone."""
import math

import numpy as np
import pytest

from addon.core import polygon_union
from addon.core.geometry import Light, Plane
from addon.core.ground_shadow import ground_shadow
from addon.core.polygon2d import points_in_polygon, signed_area, triangulate
from addon.core.polygon_db import split_by_shadows
from addon.core.soft import light_samples, umbra_and_penumbra
from addon.core.tolerance import TOL
from pipeline.soft import torus_arrays
from tests.helpers import uv_sphere_arrays

GROUND = Plane.from_point_normal(np.zeros(3), np.array([0.0, 0.0, 1.0]))


def old_cut(sample_shadows, tol=TOL):
    """The cut umbra_and_penumbra used before: each sample's triangles split by all
    the earlier samples' (quadratic), right where a sample's polygons do not overlap."""
    def tris(polys):
        out = []
        for p in polys:
            p = np.asarray(p, float)
            p = p if signed_area(p) > 0 else p[::-1]
            out.extend(p[t] for t in triangulate(p, tol))
        return out
    layers = [tris(s) for s in sample_shadows]
    umbra = list(layers[0])
    for layer in layers[1:]:
        umbra = [inside for piece in umbra for inside in split_by_shadows(piece, layer, tol)[1]]
    union = []
    for k, layer in enumerate(layers):
        earlier = [t for e in layers[:k] for t in e]
        for t in layer:
            union.extend(split_by_shadows(t, earlier, tol)[0] if earlier else [t])
    umbra_tris = tris(umbra)
    penumbra = [o for piece in union for o in split_by_shadows(piece, umbra_tris, tol)[0]] if umbra_tris else union
    return umbra, penumbra


def area(pieces):
    return sum(signed_area(p) for p in pieces)


def sun(elevation=50.0, azimuth=20.0):
    e, a = math.radians(elevation), math.radians(azimuth)
    return Light.sun((math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)))


def shadows_of(vertices, faces, light, size, n):
    """Each light sample's ground shadow as polygons in the ground's 2-D frame."""
    layers = []
    for sample in light_samples(light, size, n):
        mesh = ground_shadow(vertices, faces, GROUND, sample).mesh
        starts = np.cumsum(mesh.sizes) - mesh.sizes
        layers.append([GROUND.to_2d(mesh.vertices[mesh.corners[s:s + k]]) for s, k in zip(starts, mesh.sizes)])
    return layers


def tilted(v, degrees, centre):
    t = math.radians(degrees)
    rot = np.array([[1, 0, 0], [0, math.cos(t), -math.sin(t)], [0, math.sin(t), math.cos(t)]])
    return (v - centre) @ rot.T + centre


def torus():
    v, f = torus_arrays(1.0, 0.35, 24, 10, (0, 0, 1.5))
    return tilted(v, 20.0, [0, 0, 1.5]), f


def l_prism():
    """An L extruded 1.2 up from the ground: concave, its foot shared by every sample."""
    ell = np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]], float) - 1.0
    k = len(ell)
    v = np.vstack([np.column_stack([ell, np.zeros(k)]), np.column_stack([ell, np.full(k, 1.2)])])
    fan = [[0, i, i + 1] for i in (1, 2)] + [[0, 3, 4], [0, 4, 5]]  # the L's fan from corner 0: 0-1-2-3 convex
    bottom = [[a, c, b] for a, b, c in fan]
    top = [[a + k, b + k, c + k] for a, b, c in fan]
    sides = []
    for i in range(k):
        j = (i + 1) % k
        sides += [[i, j, j + k], [i, j + k, i + k]]
    return v, np.array(bottom + top + sides, dtype=np.int64)


def folded_sheet():
    """An open sheet bent over itself like a page (Suzanne's case: open, both sides
    cast, the faces' shadows overlapping where it folds)."""
    u, w = np.meshgrid(np.linspace(0, 1.6 * np.pi, 14), np.linspace(-1, 1, 5), indexing="ij")
    v = np.stack([0.8 * np.cos(u) - 0.3 * u, w + 0.2 * np.sin(2 * u), 1.6 + 0.8 * np.sin(u)], -1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(13), np.arange(4), indexing="ij")
    a, b, c, d = i * 5 + j, (i + 1) * 5 + j, (i + 1) * 5 + j + 1, i * 5 + j + 1
    f = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    return v, f.astype(np.int64)


CASES = {
    "torus": (torus, sun(), math.radians(8.0), 10),
    "l_prism": (l_prism, sun(40.0, 30.0), math.radians(10.0), 12),
    "folded_sheet": (folded_sheet, sun(60.0, -40.0), math.radians(8.0), 10),
    # A small ball under a big light: the samples' shadows have no point in common.
    "empty_umbra": (lambda: uv_sphere_arrays(16, 8, 0.15, (0, 0, 3.0)), sun(70.0, 0.0), math.radians(40.0), 12),
}


def _in_any(points, polys):
    """Whether some polygon of ``polys`` holds each point ``(p,) bool``: the triangles
    all at once (inside all three edges' sides), the others one by one."""
    tris = np.array([p for p in polys if len(p) == 3], float).reshape(-1, 3, 2)
    tris = np.where((np.array([signed_area(t) for t in tris]) < 0)[:, None, None], tris[:, ::-1], tris)
    parts = []
    for chunk in np.array_split(points, max(1, len(points) // 2000)):
        ok = np.ones((len(chunk), len(tris)), bool)
        for i in range(3):
            a, b = tris[:, i], tris[:, (i + 1) % 3]
            ok &= ((b[:, 0] - a[:, 0]) * (chunk[:, None, 1] - a[:, 1])
                   - (b[:, 1] - a[:, 1]) * (chunk[:, None, 0] - a[:, 0])) > 0
        parts.append(ok.any(axis=1))
    inside = np.concatenate(parts)
    for p in polys:
        if len(p) != 3:
            inside |= points_in_polygon(points, np.asarray(p, float))
    return inside


def coverage(points, layers):
    """How many samples' shadows hold each point ``(p,)``."""
    return sum(_in_any(points, layer).astype(int) for layer in layers)


def cover(points, pieces):
    hits = np.zeros(len(points), int)
    for p in pieces:
        hits += points_in_polygon(points, p)
    return hits


@pytest.mark.parametrize("case", sorted(CASES))
def test_general_umbra_and_penumbra_hold_exactly_the_points_they_should(case):
    build, light, size, n = CASES[case]
    v, f = build()
    layers = shadows_of(v, f, light, size, n)
    umbra, penumbra = umbra_and_penumbra(layers)
    pts = np.concatenate([p for layer in layers for p in layer])
    lo, hi = pts.min(axis=0) - 0.05, pts.max(axis=0) + 0.05
    points = np.random.default_rng(3).uniform(lo, hi, (20000, 2))
    k = coverage(points, layers)
    cu, cp = cover(points, umbra), cover(points, penumbra)
    assert cu.max(initial=0) <= 1 and cp.max(initial=0) <= 1 and not np.any((cu > 0) & (cp > 0))  # disjoint
    assert np.array_equal(cu == 1, k == n)
    assert np.array_equal(cp == 1, (k > 0) & (k < n))
    assert np.any(k == n) == bool(umbra) == (case != "empty_umbra")
    assert np.any((k > 0) & (k < n))
    # Convex, counter-clockwise pieces with area: no zero-area triangles to write.
    scale = float(np.ptp(pts, axis=0).max())
    for p in umbra + penumbra:
        assert signed_area(p) > 1e-12 * scale * scale
        e = np.roll(p, -1, axis=0) - p
        assert np.all(e[:, 0] * np.roll(e[:, 1], -1) - e[:, 1] * np.roll(e[:, 0], -1) >= -1e-9 * scale * scale)


@pytest.mark.parametrize("case", ["l_prism", "empty_umbra"])
def test_general_areas_match_the_old_cut(case):
    """Where each sample's shadow is pieces that do not overlap (an outline), the old
    cut was exact: the same areas to rounding."""
    build, light, size, n = CASES[case]
    v, f = build()
    layers = shadows_of(v, f, light, size, n)
    assert all(sum(signed_area(np.asarray(p)) for p in layer) > 0 for layer in layers)
    umbra, penumbra = umbra_and_penumbra(layers)
    umbra_ref, penumbra_ref = old_cut(layers)
    assert area(umbra) == pytest.approx(area(umbra_ref), rel=1e-9, abs=1e-12)
    assert area(penumbra) == pytest.approx(area(penumbra_ref), rel=1e-9)


def test_ring_with_a_hole_matches_the_old_cut_and_covers_right():
    """Rings (an outline and a hole, given as two halves that share edges) offset at
    random: the hole makes every sample non-convex."""
    rng = np.random.default_rng(5)
    t = np.linspace(0, np.pi, 7)
    top = np.vstack([np.column_stack([np.cos(t), 0.7 * np.sin(t)]), 0.4 * np.column_stack([np.cos(t), 0.7 * np.sin(t)])[::-1]])
    halves = [top, top * [1, -1]]
    offsets = rng.uniform(-0.15, 0.15, (5, 2))
    layers = [[h + o for h in halves] for o in offsets]
    umbra, penumbra = umbra_and_penumbra(layers)
    umbra_ref, penumbra_ref = old_cut(layers)
    assert area(umbra) == pytest.approx(area(umbra_ref), rel=1e-9)
    assert area(penumbra) == pytest.approx(area(penumbra_ref), rel=1e-9)
    points = rng.uniform(-1.3, 1.3, (20000, 2))
    k = coverage(points, layers)
    assert np.array_equal(cover(points, umbra) == 1, k == len(layers))
    assert np.array_equal(cover(points, penumbra) == 1, (k > 0) & (k < len(layers)))


def test_general_work_grows_linearly_with_the_samples(monkeypatch):
    """The edge crossings the general path finds, at 16 and 64 samples of a ring with a
    hole: four times the samples, about four times the crossings (cutting each sample by
    all the earlier ones, or one arrangement of every edge, would be sixteen)."""
    found = []
    real = polygon_union._split_points

    def counted(a, b, eps):
        out = real(a, b, eps)
        found.append(len(out[0][0]))
        return out
    monkeypatch.setattr(polygon_union, "_split_points", counted)
    t = np.linspace(0, np.pi, 16)
    half = np.vstack([np.column_stack([np.cos(t), 0.7 * np.sin(t)]),
                      0.4 * np.column_stack([np.cos(t), 0.7 * np.sin(t)])[::-1]])
    work = {}
    for n in (16, 64):
        found.clear()
        offsets = np.random.default_rng(n).uniform(-0.1, 0.1, (n, 2))
        umbra, penumbra = umbra_and_penumbra([[half + o, half * [1, -1] + o] for o in offsets])
        assert umbra and penumbra
        work[n] = sum(found)
    assert work[64] < 6 * work[16]
