"""The polygon database's compiled cut (``addon.core.split_kernel`` through
``batch_clip.split_units``): the pieces the sequential rule gives, unit by unit."""
import numpy as np

from addon.core import batch_clip as bc
from addon.core.polygon_db import split_by_shadows
from addon.core.polygon2d import points_in_polygon, signed_area
from addon.core.split_kernel import split_all
from addon.core.tolerance import TOL


def _pieces(flat, count, unit, u):
    starts = np.cumsum(count) - count
    return [flat[s:s + c] for s, c, w in zip(starts, count, unit) if w == u]


def _regular(k, centre, radius):
    t = np.linspace(0, 2 * np.pi, k, endpoint=False)
    return np.column_stack([centre[0] + radius * np.cos(t), centre[1] + radius * np.sin(t)])


def test_every_unit_is_cut_as_split_by_shadows_cuts_it():
    rng = np.random.default_rng(3)
    bases, counts, shadows, s_unit = [], [], [], []
    for u in range(80):
        k = int(rng.integers(3, 9))
        bases.append(_regular(k, rng.uniform(-1, 1, 2), rng.uniform(0.5, 2.0)))
        counts.append(k)
        for _ in range(int(rng.integers(0, 30))):
            t = rng.uniform(-2.5, 2.5, (3, 2))
            shadows.append(t if rng.random() < 0.5 else t[::-1])  # either winding
            s_unit.append(u)
    base = np.zeros((len(bases), 8, 2))
    for i, b in enumerate(bases):
        base[i, :len(b)] = b
    (lp, lc, lu), (sp, sc, su) = bc.split_units(base, np.array(counts), np.array(shadows), np.array(s_unit),
                                                TOL.fragment_area)
    for u, b in enumerate(bases):
        lit, dark = split_by_shadows(b, [s for s, w in zip(shadows, s_unit) if w == u])
        mine_lit, mine_dark = _pieces(lp, lc, lu, u), _pieces(sp, sc, su, u)
        for ours, theirs in ((mine_lit, lit), (mine_dark, dark)):
            assert sorted(round(signed_area(p), 9) for p in ours) == sorted(round(signed_area(p), 9) for p in theirs)
        assert abs(sum(signed_area(p) for p in mine_lit + mine_dark) - signed_area(b)) < 1e-9
        # Disjoint, and shadowed exactly where a shadow covers.
        pts = rng.uniform(b.min(axis=0), b.max(axis=0), (200, 2))
        pts = pts[points_in_polygon(pts, b)]
        hits = sum(points_in_polygon(pts, p).astype(int) for p in mine_lit + mine_dark)
        assert np.all(hits == 1)
        dark_hit = np.zeros(len(pts), bool)
        for p in mine_dark:
            dark_hit |= points_in_polygon(pts, p)
        truth = np.zeros(len(pts), bool)
        for s, w in zip(shadows, s_unit):
            if w == u:
                truth |= points_in_polygon(pts, s)
        assert np.array_equal(dark_hit, truth)


def test_a_base_of_many_corners_is_cut_whole():
    # Wider than the kernel's first corner rows: it widens them and cuts again.
    base = _regular(60, (0.0, 0.0), 1.0)[None]
    shadow = np.array([[[-2.0, -0.2], [2.0, -0.2], [2.0, 0.2], [-2.0, 0.2]]])
    edge_real = np.ones((1, 4), bool)
    points, count, unit, lit = split_all(base, np.array([60]), shadow, np.array([0, 1]), edge_real,
                                         np.array([1e-9]))
    starts = np.cumsum(count) - count
    areas = [signed_area(points[s:s + c]) for s, c in zip(starts, count)]
    assert abs(sum(areas) - signed_area(base[0])) < 1e-12
    assert lit.sum() == 2 and (~lit).sum() == 1 and count.max() > 16
    band = np.array(areas)[~lit][0]
    assert 0.78 < band < 0.80  # a band 0.4 high across a unit disc
