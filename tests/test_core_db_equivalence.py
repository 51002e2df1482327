"""The polygon database's compiled steps against the whole-array numpy code they replaced
(issue 14): on a bunny-like self-made scan (an open, smooth, lumpy noise sphere over a
ground, under a sun: folds, self-shadows, a smooth terminator), the build with the old
step put back must give the very same fragments, bit for bit, in the same order."""
import numpy as np
import pytest

from addon.core import batch_union as bu
from addon.core import shadow_units as su
from addon.core.geometry import Light
from addon.core.polygon_db import polygon_database
from addon.core.scanline import scanline_pairs
from addon.core.tolerance import TOL, Tolerance
from pipeline.scan_meshes import noise_sphere_arrays


def open_scan_scene(subdivisions=4):
    """A noise sphere with its bottom cut off (a scan's hole) standing over a ground of
    two triangles: ``(vertices, faces, owners, corner normals, light)``."""
    v, f = noise_sphere_arrays(subdivisions)
    f = f[v[f].mean(axis=1)[:, 2] > -0.6]
    v = v + [0.0, 0.0, 1.3]
    ground = np.array([[-4.0, -4, 0], [4, -4, 0], [4, 4, 0], [-4, 4, 0]])
    vertices = np.vstack([v, ground])
    faces = np.vstack([f, np.array([[0, 1, 2], [0, 2, 3]]) + len(v)])
    owners = np.r_[np.zeros(len(f), np.int64), np.ones(2, np.int64)]
    # Smooth shading: area-weighted vertex normals at each corner (the ground's are flat).
    tri = vertices[faces]
    fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    vn = np.zeros_like(vertices)
    np.add.at(vn, faces, fn[:, None, :])
    vn /= np.maximum(np.linalg.norm(vn, axis=1, keepdims=True), 1e-300)  # the cut-off vertices have none
    light = Light.sun([np.cos(np.radians(45)) * np.sin(np.radians(30)), -np.cos(np.radians(45)) * np.cos(np.radians(30)),
                       np.sin(np.radians(45))])
    return vertices, faces, owners, vn[faces], light


@pytest.fixture(scope="module")
def scan():
    vertices, faces, owners, normals, light = open_scan_scene()
    pairs = scanline_pairs(vertices, faces, light, owners, np.ones(2, bool))
    return vertices, faces, owners, normals, light, pairs


def _build(scan):
    vertices, faces, owners, normals, light, pairs = scan
    return polygon_database(vertices, faces, light, pairs, owners=owners, corner_normals=normals)


def _same(a, b):
    return all(np.array_equal(getattr(a, k), getattr(b, k)) for k in ("points", "sizes", "face", "lit"))


# --- The numpy code of commit e1a5aa5, as it was -----------------------------------------

def _old_weld(points, unit):
    points = np.asarray(points, dtype=np.float64) + 0.0
    unit = np.asarray(unit, dtype=np.int64)
    h = bu._point_hash(points, unit)
    order = np.argsort(h)
    hs = h[order]
    same_hash = hs[1:] == hs[:-1]

    def same_point(order):
        p, u = points[order], unit[order]
        return (u[1:] == u[:-1]) & (p[1:, 0] == p[:-1, 0]) & (p[1:, 1] == p[:-1, 1])
    same = same_point(order)
    clash = same_hash & ~same
    if clash.any():
        run = np.cumsum(np.r_[True, ~same_hash])
        at = np.flatnonzero(np.isin(run, run[1:][clash]))
        sub = order[at]
        order[at] = sub[np.lexsort((points[sub, 1], points[sub, 0], unit[sub], run[at]))]
        same = same_point(order)
    ids = np.empty(len(points), dtype=np.int64)
    ids[order] = np.cumsum(np.r_[True, ~same]) - 1
    return ids


def old_boundary_chain(triangles, unit):
    corners = triangles.reshape(-1, 2)
    corner_unit = np.repeat(unit, 3)
    ids = _old_weld(corners, corner_unit)
    n_ids = int(ids.max(initial=-1)) + 1
    point = np.zeros((n_ids, 2))
    point[ids] = corners
    point_unit = np.zeros(n_ids, dtype=np.int64)
    point_unit[ids] = corner_unit
    tri = ids.reshape(-1, 3)
    a, b = tri.reshape(-1), tri[:, [1, 2, 0]].reshape(-1)
    real = a != b
    a, b = a[real], b[real]
    low, high = np.minimum(a, b), np.maximum(a, b)
    keys, inverse = np.unique(low * n_ids + high, return_inverse=True)
    net = np.bincount(inverse, weights=np.where(a < b, 1.0, -1.0), minlength=len(keys)).astype(np.int64)
    low, high = keys // n_ids, keys % n_ids
    start, end = np.where(net > 0, low, high), np.where(net > 0, high, low)
    start, end = np.repeat(start, np.abs(net)), np.repeat(end, np.abs(net))
    return np.stack([point[start], point[end]], axis=1), point_unit[start]


def _old_slab_edges(edges, e_unit, b_unit, b_x, eps):
    x0, x1 = edges[:, 0, 0], edges[:, 1, 0]
    lo, hi = np.minimum(x0, x1), np.maximum(x0, x1)
    e_eps = eps[e_unit]
    first = bu.keyed_searchsorted(b_unit, b_x, e_unit, lo - e_eps, "left")
    last = bu.keyed_searchsorted(b_unit, b_x, e_unit, hi + e_eps, "right") - 1
    count = np.maximum(last - first, 0)
    e = np.repeat(np.arange(len(edges)), count)
    slab = np.repeat(first, count) + np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count)
    xl, xr = b_x[slab], b_x[slab + 1]
    return e, slab, bu._y_at(edges, lo, hi, e, xl), bu._y_at(edges, lo, hi, e, xr)


def _old_boundaries(b_unit, b_x, eps):
    order = np.lexsort((b_x, b_unit))
    u, x = b_unit[order], b_x[order]
    # Within eps of the last one kept: a run of close values keeps its first.
    keep = np.r_[True, (u[1:] != u[:-1]) | (np.diff(x) > eps[u[1:]])]
    return u[keep], x[keep]


def old_chain_pieces(edges, e_unit, scale, tol: Tolerance = TOL):
    if not len(edges):
        return np.zeros((0, 4, 2)), np.zeros(0, dtype=np.int64)
    eps = tol.clip * scale
    b_unit, b_x = _old_boundaries(np.repeat(e_unit, 2), edges[:, :, 0].reshape(-1), eps)
    while True:
        e, slab, yl, yr = _old_slab_edges(edges, e_unit, b_unit, b_x, eps)
        order = np.lexsort((yl + yr, slab))
        e, slab, yl, yr = e[order], slab[order], yl[order], yr[order]
        # Two edges next to each other in a slab out of order at one side cross inside
        # it: the slab is cut where they do, until no slab holds a crossing.
        same = slab[1:] == slab[:-1]
        d_l, d_r = yl[1:] - yl[:-1], yr[1:] - yr[:-1]
        e_eps = eps[e_unit[e[1:]]]
        crossed = same & ((d_l < -e_eps) | (d_r < -e_eps))
        if not crossed.any():
            break
        c = np.flatnonzero(crossed)
        xl, xr = b_x[slab[c]], b_x[slab[c] + 1]
        at = xl + (xr - xl) * np.clip(d_l[c] / (d_l[c] - d_r[c]), 0.0, 1.0)
        before = len(b_x)
        b_unit, b_x = _old_boundaries(np.r_[b_unit, b_unit[slab[c]]], np.r_[b_x, at], eps)
        if len(b_x) == before:
            break  # crossings within eps of a slab's side: no slab left to cut
    up = np.where(edges[e, 1, 0] > edges[e, 0, 0], 1, -1)
    total = np.cumsum(up)
    start = np.r_[0, np.flatnonzero(slab[1:] != slab[:-1]) + 1]
    after = total - np.repeat(total[start] - up[start], np.diff(np.r_[start, len(slab)]))
    before = after - up
    rise = (before <= 0) & (after > 0)
    fall = (before > 0) & (after <= 0)
    flips = np.flatnonzero(rise | fall)
    # In a slab the winding starts at zero below every edge: rises and falls alternate.
    lower, upper = flips[:-1], flips[1:]
    span = rise[lower] & fall[upper] & (slab[lower] == slab[upper])
    bot, top, s = e[lower[span]], e[upper[span]], slab[lower[span]]
    order = np.lexsort((s, top, bot))
    bot, top, s = bot[order], top[order], s[order]
    new = np.r_[True, (bot[1:] != bot[:-1]) | (top[1:] != top[:-1]) | (s[1:] != s[:-1] + 1)]
    g0 = np.flatnonzero(new)
    g1 = np.r_[g0[1:] - 1, len(s) - 1]
    bot, top = bot[g0], top[g0]
    left, right = b_x[s[g0]], b_x[s[g1] + 1]
    x0, x1 = edges[:, 0, 0], edges[:, 1, 0]
    lo, hi = np.minimum(x0, x1), np.maximum(x0, x1)
    quad = np.stack([np.stack([left, bu._y_at(edges, lo, hi, bot, left)], 1),
                     np.stack([right, bu._y_at(edges, lo, hi, bot, right)], 1),
                     np.stack([right, bu._y_at(edges, lo, hi, top, right)], 1),
                     np.stack([left, bu._y_at(edges, lo, hi, top, left)], 1)], axis=1)
    p_unit = e_unit[bot]
    p_eps = eps[p_unit]
    # Where the two edges meet at a side, its two corners there are one.
    keep = np.stack([np.ones(len(quad), bool), np.ones(len(quad), bool),
                     np.abs(quad[:, 2, 1] - quad[:, 1, 1]) > p_eps, np.abs(quad[:, 3, 1] - quad[:, 0, 1]) > p_eps], 1)
    count = keep.sum(axis=1)
    slot = np.minimum(np.cumsum(keep, axis=1) - 1, 3)
    rows = np.arange(len(quad))[:, None]
    # Kept corners in order, the last kept one repeated into the unused slots.
    src = np.zeros((len(quad), 4), dtype=np.int64)
    src[np.repeat(np.arange(len(quad)), 4)[keep.ravel()], slot[keep]] = np.nonzero(keep)[1]
    fill = np.arange(4)[None, :] >= count[:, None]
    src = np.where(fill, src[rows, np.maximum(count - 1, 0)[:, None]], src)
    out = quad[rows, src]
    nxt = np.roll(out, -1, axis=1)
    area2 = np.sum(out[:, :, 0] * nxt[:, :, 1] - nxt[:, :, 0] * out[:, :, 1], axis=1)
    good = (count >= 3) & (0.5 * area2 > tol.sliver_area * scale[p_unit] ** 2)
    out, p_unit = out[good], p_unit[good]
    order = np.argsort(p_unit, kind="stable")
    return out[order], p_unit[order]


# --------------------------------------------------------------------------------------

def test_the_scan_is_cut_into_many_lit_and_shadowed_fragments(scan):
    fr = _build(scan)
    # Self-shadows, a ground shadow and merged outlines: the case the kernels serve.
    assert fr.lit.sum() > 1000 and (~fr.lit).sum() > 1000


def test_the_compiled_chain_gives_the_numpy_chains_fragments(scan, monkeypatch):
    new = _build(scan)
    monkeypatch.setattr(su, "boundary_chain", old_boundary_chain)
    assert _same(new, _build(scan))


def test_the_compiled_chain_is_the_same_on_one_thread(scan, monkeypatch):
    new = _build(scan)
    monkeypatch.setenv("UMBRA_THREADS", "1")
    assert _same(new, _build(scan))


def test_the_compiled_slabs_give_the_numpy_slabs_fragments(scan, monkeypatch):
    new = _build(scan)
    monkeypatch.setattr(su, "chain_pieces", old_chain_pieces)
    assert _same(new, _build(scan))


@pytest.mark.parametrize("kind", ["SUN", "POINT"])
def test_the_compiled_plane_shadows_are_the_numpy_ones_bit_for_bit(scan, kind):
    # polygon_db's one pass (plane_shadows.shadows_in_frames) against the scan-line
    # method's whole-array shadows on the receivers' planes put into the same frames.
    from addon.core.plane_shadows import shadows_in_frames
    from addon.core.scanline import shadows_on_receiver_planes
    vertices, faces, owners, _, light, pairs = scan
    if kind == "POINT":
        # Close above the scan, so that shadowers reach above the light's height too.
        light = Light.point([0.4, -0.3, 2.9])
    tri = vertices[faces]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    side = np.einsum("ij,ij->i", normals, light.directions_to_light(tri.mean(axis=1)))
    toward = normals * np.where(side >= 0, 1.0, -1.0)[:, None]
    a, b = pairs.pairs_of(np.arange(len(faces)))
    frames = su.plane_frames(toward, tri[:, 0])
    on_plane, pair = shadows_on_receiver_planes(vertices, faces, a, b, toward, light, TOL)
    flat, got_pair = shadows_in_frames(vertices, faces, a, b, toward, light, frames, b, TOL)
    assert len(pair) > len(a) // 2
    assert np.array_equal(got_pair, pair)
    assert np.array_equal(flat, su.in_frames(frames, b[pair], on_plane))
