"""The numpy z-buffer rasterizer, the clipping helpers and the mask metrics."""
import subprocess
import sys

import numpy as np

from addon.core.clip import clip_triangles
from addon.core.metrics import compare_masks
from addon.core.polygon2d import clip_to_convex, convex_hull, is_simple, signed_area
from addon.core.raster import rasterize

ORTHO = np.eye(4)  # clip space = world: x, y in [-1, 1] fill the image


def clip_of(points):
    p = np.asarray(points, dtype=np.float64)
    return np.column_stack([p, np.ones(len(p))])


def test_full_screen_quad_covers_every_pixel_once_without_cracks():
    v = clip_of([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]])
    r = rasterize(v, np.array([[0, 1, 2], [0, 2, 3]]), 37, 23)
    assert r.covered.all()
    assert set(np.unique(r.face)) == {0, 1}


def test_nearer_face_wins_whatever_the_order():
    far = [[-1, -1, 0.5], [1, -1, 0.5], [0, 1, 0.5]]
    near = [[-1, -1, -0.5], [1, -1, -0.5], [0, 1, -0.5]]
    for order in ((far, near), (near, far)):
        v = clip_of(order[0] + order[1])
        r = rasterize(v, np.array([[0, 1, 2], [3, 4, 5]]), 16, 16)
        near_id = 1 if order[0] is far else 0
        assert np.all(r.face[r.covered] == near_id)
        np.testing.assert_allclose(r.depth[r.covered], -0.5)


def test_pixel_centres_and_top_row_first():
    # A triangle in the upper-left quarter: the first rows and columns, not the last.
    v = clip_of([[-1, 1, 0], [0, 1, 0], [-1, 0, 0]])
    r = rasterize(v, np.array([[0, 1, 2]]), 8, 8)
    assert r.covered[0, 0] and not r.covered[7, 7] and not r.covered[0, 7]
    # Pixel (row 2, col 0) has its centre at x = -0.875, y = 0.375, inside the edge
    # y = x + 1; (row 3, col 0) lies on that edge, which the half-open fill rule leaves
    # to the neighbour on the other side; (3, 4) is outside.
    assert r.covered[2, 0] and not r.covered[3, 0] and not r.covered[3, 4]


def test_shared_edges_through_pixel_centres_are_covered_exactly_once():
    from addon.core.raster import fragment_batches
    # A fan of triangles whose edges run through pixel centres, horizontally, vertically
    # and diagonally: every covered centre must be covered once.
    pts = clip_of([[-0.75, -0.75, 0], [0.75, -0.75, 0], [0.75, 0.75, 0], [-0.75, 0.75, 0], [0.0, 0.0, 0]])
    fan = np.array([[4, 0, 1], [4, 1, 2], [4, 2, 3], [4, 3, 0]])
    for w, h in ((8, 8), (16, 16), (9, 7)):
        hits = np.zeros(w * h, int)
        for pix, _, _, _ in fragment_batches(pts, fan, w, h):
            np.add.at(hits, pix, 1)
        assert hits.max() == 1 and hits.sum() > 0


def test_perspective_near_plane_clipping_keeps_the_visible_part():
    # A floor that runs from behind the eye to far ahead, seen by a perspective camera.
    near, far = 0.1, 100.0
    proj = np.array([[1, 0, 0, 0], [0, 1, 0, 0],
                     [0, 0, -(far + near) / (far - near), -2 * far * near / (far - near)], [0, 0, -1, 0]])
    floor = np.array([[-5, -1, 5], [5, -1, 5], [5, -1, -50], [-5, -1, -50]], dtype=np.float64)
    clip = floor @ proj[:, :3].T + proj[:, 3]
    r = rasterize(clip, np.array([[0, 1, 2], [0, 2, 3]]), 32, 32)
    # Bottom half of the image sees the floor, the top half does not.
    assert r.covered[-1].all() and not r.covered[0].any()
    assert np.all(np.isfinite(r.depth)) and r.depth.max() <= 1.0


def test_degenerate_and_offscreen_triangles_are_ignored():
    v = clip_of([[0, 0, 0], [0, 0, 0], [0.5, 0.5, 0], [5, 5, 0], [6, 5, 0], [5, 6, 0]])
    r = rasterize(v, np.array([[0, 1, 2], [3, 4, 5]]), 10, 10)
    assert not r.covered.any() and np.all(r.depth == 1.0)


def test_many_small_triangles_match_one_big_one():
    # A fan of 400 thin triangles covers what its outline polygon covers.
    n = 400
    ang = np.linspace(0, 2 * np.pi, n, endpoint=False)
    ring = np.column_stack([0.8 * np.cos(ang), 0.8 * np.sin(ang), np.zeros(n)])
    v = clip_of(np.vstack([[0, 0, 0], ring]))
    f = np.column_stack([np.zeros(n, int), 1 + np.arange(n), 1 + (np.arange(n) + 1) % n])
    r = rasterize(v, f, 64, 64)
    ys, xs = np.mgrid[0:64, 0:64]
    x, y = (xs + 0.5) / 32 - 1, 1 - (ys + 0.5) / 32
    inside = np.hypot(x, y) < 0.8 * np.cos(np.pi / n) - 1e-9
    outside = np.hypot(x, y) > 0.8 + 1e-9
    assert r.covered[inside].all() and not r.covered[outside].any()


def test_clip_triangles_shares_cut_vertices():
    v = np.array([[0, 0, -1], [1, 0, 1], [0, 1, 1], [1, 1, -1]], dtype=np.float64)
    f = np.array([[0, 1, 2], [1, 3, 2]])
    nv, nf, parent = clip_triangles(v, f, v[:, 2])
    # Edge 1-2 is not cut; the two triangles share the cut... only through original vertices.
    assert np.all(nv[np.unique(nf)][:, 2] >= -1e-12)
    assert sorted(set(parent)) == [0, 1]
    # Area kept: the upper half of each triangle's height range.
    tri = nv[nf]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum()
    full = v[f]
    full_area = 0.5 * np.linalg.norm(np.cross(full[:, 1] - full[:, 0], full[:, 2] - full[:, 0]), axis=1).sum()
    assert 0 < area < full_area
    # A cut edge shared by two triangles yields one vertex.
    v2 = np.array([[0, 0, 1], [1, 0, 1], [0.5, 1, -1], [0.5, -1, -1]], dtype=np.float64)
    nv2, nf2, _ = clip_triangles(v2, np.array([[0, 1, 2], [1, 0, 3]]), v2[:, 2])
    assert len(nv2) == 4 + 4 and len(np.unique(nf2)) == 2 + 4


def test_polygon_helpers():
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    assert signed_area(square) == 1.0 and signed_area(square[::-1]) == -1.0
    assert is_simple(square)
    assert not is_simple(np.array([[0, 0], [1, 1], [1, 0], [0, 1]], float))  # bow tie
    hull = convex_hull(np.vstack([square, [[0.5, 0.5], [0.2, 0.7]]]))
    assert len(hull) == 4 and signed_area(hull) == 1.0
    cut = clip_to_convex(square + 0.5, square)
    assert signed_area(cut) == 0.25


def test_metrics_iou_wrong_fraction_and_edge_distance():
    ref = np.zeros((20, 20), bool)
    ref[5:15, 5:15] = True
    domain = np.ones_like(ref)
    same = compare_masks(ref, ref, domain)
    assert same == {"iou": 1.0, "wrong_fraction": 0.0, "max_edge_distance_px": 0.0}
    shifted = np.zeros_like(ref)
    shifted[5:15, 8:18] = True
    m = compare_masks(shifted, ref, domain)
    assert m["iou"] == 70 / 130 and m["wrong_fraction"] == 60 / 400
    # Edge pixels are the lit and shadow pixels on either side of the border (columns 14
    # and 15 on the right); the farthest wrong pixels (columns 7 and 17) are 2 from them.
    assert m["max_edge_distance_px"] == 2.0
    # Outside the domain nothing counts, and no reference edge gives a finite distance.
    assert compare_masks(shifted, ref, np.zeros_like(ref))["iou"] == 1.0
    empty = compare_masks(ref, np.zeros_like(ref), domain)
    assert empty["iou"] == 0.0 and np.isfinite(empty["max_edge_distance_px"])


def test_core_imports_no_bpy():
    code = ("import sys; import addon.core.ground_shadow, addon.core.raster, addon.core.metrics; "
            "assert 'bpy' not in sys.modules and 'mathutils' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True)
