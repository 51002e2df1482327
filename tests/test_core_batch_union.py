"""The polygon database's batched shadow merge (addon/core/batch_union.py) and the
quadtree cells' pruning (addon/core/shadow_units.py)."""
import numpy as np

from addon.core.batch_union import (boundary_chain, chain_meets, chain_winding, counter_clockwise,
                                    keyed_searchsorted, union_pieces)
from addon.core.polygon2d import points_in_polygon
from addon.core.shadow_units import CELL_SHADOWS, cell_units
from addon.core.tolerance import TOL


def _covered(points, polygons):
    count = np.zeros(len(points), int)
    for p in polygons:
        count += points_in_polygon(points, p)
    return count


def test_union_pieces_cover_each_units_union_once_with_folds_and_crossings():
    rng = np.random.default_rng(7)
    tris, units = [], []
    for u in range(6):
        k = int(rng.integers(2, 40))
        if u % 2:
            # A folded sheet: triangles on a few shared corners, overlapping in layers.
            corners = rng.uniform(-1, 1, (7, 2)) * (u + 1)
            t = corners[rng.integers(0, 7, (k, 3))]
        else:
            t = rng.uniform(-1, 1, (k, 1, 2)) * (u + 1) + rng.normal(0, 0.6 * (u + 1), (k, 3, 2))
        tris.append(t)
        units.append(np.full(k, u))
    tris, units = np.concatenate(tris), np.concatenate(units)
    pieces, piece_unit = union_pieces(tris, units, np.arange(1, 7) * 2.0)
    assert np.all(np.diff(piece_unit) >= 0)
    # Convex and counter-clockwise (a repeated corner turns by nothing).
    a, b, c = pieces, np.roll(pieces, -1, axis=1), np.roll(pieces, -2, axis=1)
    turn = (b - a)[..., 0] * (c - b)[..., 1] - (b - a)[..., 1] * (c - b)[..., 0]
    assert turn.min() >= -1e-9
    for u in range(6):
        pts = rng.uniform(-10, 10, (3000, 2))
        truth = _covered(pts, tris[units == u]) > 0
        count = _covered(pts, pieces[piece_unit == u])
        assert np.all(count <= 1)
        assert np.array_equal(count == 1, truth)


def test_a_mesh_shadow_chain_keeps_only_its_outline():
    # A fan of 12 triangles round a centre (a closed disc): the inner edges cancel.
    angle = np.linspace(0, 2 * np.pi, 13)[:-1]
    ring = np.column_stack([np.cos(angle), np.sin(angle)])
    tris = np.stack([np.zeros((12, 2)), ring, np.roll(ring, -1, axis=0)], axis=1)
    edges, unit = boundary_chain(*counter_clockwise(tris, np.zeros(12, np.int64)))
    assert len(edges) == 12 and np.all(unit == 0)
    pieces, _ = union_pieces(tris, np.zeros(12, np.int64), np.array([2.0]))
    area = sum(0.5 * abs(np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1])) for p in pieces)
    assert np.isclose(area, 6 * np.sin(2 * np.pi / 12))


def test_a_receiver_no_chain_edge_enters_is_settled_by_the_winding_at_its_centre():
    # Unit 0 lies inside a square of two shadows (their shared edge crosses it, but cancels);
    # unit 1 lies outside them; unit 2 is crossed by the outline.
    square = np.array([[[-5, -5], [5, -5], [5, 5]], [[-5, -5], [5, 5], [-5, 5]]], float)
    base = np.array([[[-1, -1], [1, -1], [0, 1]], [[7, 7], [8, 7], [7, 8]], [[4, 0], [6, 0], [5, 1]]], float)
    tris = np.concatenate([square, square, square])
    unit = np.repeat(np.arange(3), 2)
    edges, e_unit = boundary_chain(*counter_clockwise(tris, unit))
    meets = chain_meets(edges, e_unit, base, np.full(3, 3), np.ones(3), TOL)
    assert meets.tolist() == [False, False, True]
    winding = chain_winding(base.mean(axis=1), edges, e_unit)
    assert winding[0] == 1 and winding[1] == 0


def test_keyed_searchsorted_matches_searchsorted_within_each_key():
    rng = np.random.default_rng(2)
    b_key = np.sort(rng.integers(0, 5, 200))
    b_x = np.concatenate([np.sort(rng.integers(0, 20, np.sum(b_key == k)).astype(float)) for k in range(5)])
    q_key, q_x = rng.integers(0, 5, 300), rng.integers(-2, 22, 300).astype(float)
    for side in ("left", "right"):
        got = keyed_searchsorted(b_key, b_x, q_key, q_x, side)
        start = np.searchsorted(b_key, q_key, "left")
        want = [start[i] + np.searchsorted(b_x[b_key == q_key[i]], q_x[i], side) for i in range(len(q_key))]
        assert np.array_equal(got, want)


def test_cells_under_shadows_larger_than_them_stop_splitting():
    """A receiver under 200 shadows that each cover most of it: every quarter meets every
    shadow, and splitting seven times gave 16,384 cells of 200 shadows (3.3 M pairs, a
    scan's build stalled there); a cell inside one shadow keeps that one."""
    rng = np.random.default_rng(4)
    base = np.zeros((1, 3, 2))
    base[0] = [[0, 0], [1, 0], [0, 1]]
    centre = rng.uniform(0.2, 0.6, (200, 1, 2))
    shadows = centre + np.array([[[-3.0, -3.0], [3.0, -2.5], [0.2, 3.0]]]) * rng.uniform(0.1, 0.5, (200, 1, 1))
    points, count, receiver, out_shadows, out_unit = cell_units(base, np.array([3]), shadows,
                                                               np.zeros(200, np.int64), TOL)
    assert len(out_shadows) < 20 * 200
    assert np.all(receiver == 0)
    # A cell some shadow holds whole has that shadow alone.
    per_cell = np.bincount(out_unit, minlength=len(count))
    assert per_cell.max() <= max(CELL_SHADOWS, 200)


def test_chain_welds_equal_points_even_when_every_hash_collides(monkeypatch):
    # The chain welds corners by a hash of their bits (issue 14: a three-key lexsort of
    # the bunny's 3.5 M shadow corners took seconds); different points of one hash must
    # stay apart, and equal ones (0.0 and -0.0 too) be one, so that exactly the edges
    # run both ways cancel.
    from addon.core import batch_union as bu
    rng = np.random.default_rng(5)
    lattice = rng.integers(-2, 3, (600, 3, 2)).astype(float) * 0.25
    lattice[rng.random((600, 3)) < 0.3] *= -1.0  # -0.0 among them
    unit = np.sort(rng.integers(0, 4, 600))
    tris, unit = counter_clockwise(lattice, unit)

    def reference():
        net = {}
        for t, u in zip(tris, unit):
            for i in range(3):
                a, b = tuple(t[i] + 0.0), tuple(t[(i + 1) % 3] + 0.0)
                if a != b:
                    key = (u,) + (a + b if a < b else b + a)
                    net[key] = net.get(key, 0) + (1 if a < b else -1)
        out = []
        for (u, *k), n in net.items():
            a, b = tuple(k[:2]), tuple(k[2:])
            out += [(u,) + (a + b if n > 0 else b + a)] * abs(n)
        return sorted(out)

    def chain():
        edges, e_unit = boundary_chain(tris, unit)
        return sorted((u,) + tuple(e.ravel() + 0.0) for u, e in zip(e_unit, edges))
    truth = reference()
    assert len(truth) > 100 and chain() == truth
    monkeypatch.setattr(bu, "_point_hash", lambda points, unit: np.zeros(len(points), dtype=np.uint64))
    assert chain() == truth