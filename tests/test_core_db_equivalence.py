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
