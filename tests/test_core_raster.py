"""The numpy z-buffer rasterizer, the clipping helpers and the mask metrics."""
import subprocess
import sys

import numpy as np

from addon.core.clip import clip_triangles
from addon.core.metrics import compare_masks
from addon.core.polygon2d import clip_to_convex, convex_hull, is_simple, signed_area
from addon.core.raster import rasterize
from tests.helpers import tilted_camera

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


def _floor_behind_the_camera():
    """A dense sphere over a floor of large quads that runs from behind a perspective
    camera to far ahead: the faces that cross the near plane fill the image's lower part,
    cut into pieces with one or two corners in front."""
    from addon.core.raster import to_clip
    from pipeline.scene_build import uv_sphere_arrays
    v, f = uv_sphere_arrays(64, 32, 1.0, (0, 0, 1.2))
    n = 2
    xs = np.linspace(-10, 10, n + 1)
    gx, gy = np.meshgrid(xs, xs)
    floor = np.column_stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)])
    k = np.arange(n * n)
    a = (k // n) * (n + 1) + k % n
    quads = np.column_stack([a, a + 1, a + n + 2, a + n + 1])
    grid = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])
    faces = np.vstack([f, len(v) + grid])
    vertices = np.vstack([v, floor])
    return to_clip(tilted_camera(), vertices), faces


def _concatenated_view(clip, faces, width, height):
    """The rasterizer's input as it was built before the near plane's pieces became a
    part of their own: the whole faces copied out, the pieces' vertices appended."""
    from addon.core import raster
    from addon.core.tolerance import TOL
    n = len(clip)
    vx, vy, vz = np.empty(n), np.empty(n), np.empty(n)
    raster._project(clip, width, height, TOL.zero, True, vx, vy, vz, np.empty(n, dtype=bool))
    front = (clip[:, 2] + clip[:, 3] >= 0) & (clip[:, 3] > TOL.zero)
    whole = front[faces].all(axis=1)
    tri, sub = raster.clip_near(clip, faces[~whole])
    ok = np.all(tri[:, :, 3] > TOL.zero, axis=1)
    tri = np.ascontiguousarray(tri[ok].reshape(-1, 4))
    face_id = np.concatenate([np.flatnonzero(whole), np.flatnonzero(~whole)[sub[ok]]])
    tris = np.concatenate([faces[whole], n + np.arange(len(tri)).reshape(-1, 3)])
    extra = [np.empty(len(tri)) for _ in range(3)]
    raster._project(tri, width, height, TOL.zero, True, *extra, np.empty(len(tri), dtype=bool))
    vx, vy, vz = (np.concatenate([a, b]) for a, b in zip((vx, vy, vz), extra))
    row0, row1 = np.empty(len(tris), np.int64), np.empty(len(tris), np.int64)
    front_face = np.empty(len(tris), dtype=bool)
    raster._cull(vx, vy, tris, width, height, TOL.zero, row0, row1, front_face)
    # How many faces cross the near plane and how many of their pieces cover a pixel.
    pieces = int((row0[int(whole.sum()):] >= 0).sum())
    return vx, vy, vz, tris, face_id, row0, row1, front_face, (int((~whole).sum()), pieces)


def test_faces_across_the_near_plane_give_the_bits_of_one_concatenated_list():
    from addon.core import raster
    from addon.core.raster import depth_map, fragment_batches
    clip, faces = _floor_behind_the_camera()
    for width, height in ((96, 64), (160, 160)):
        vx, vy, vz, tris, face_id, row0, row1, front, crossing = _concatenated_view(clip, faces, width, height)
        assert crossing[0] >= 4 and crossing[1] >= 4  # the case under test: pieces on screen
        live = np.flatnonzero(row0 >= 0)
        for want_face in (True, False):
            zbuf = np.full(width * height, np.inf)
            fbuf = np.full(width * height if want_face else 1, -1, dtype=np.int64)
            raster._zbuffer_bands(vx, vy, vz, tris, face_id, live, row0, row1, 1, width, height, want_face,
                                  zbuf, fbuf)
            if want_face:
                r = rasterize(clip, faces, width, height)
                np.testing.assert_array_equal(r.face.reshape(-1), fbuf)
                zbuf[fbuf < 0] = 1.0
                np.testing.assert_array_equal(r.depth.reshape(-1), zbuf)
            else:
                np.testing.assert_array_equal(depth_map(clip, faces, width, height).reshape(-1), zbuf)
        # The fragment stream, in the same order.
        count = np.zeros(len(live), dtype=np.int64)
        raster._span_pixels(vx, vy, vz, tris, live, row0, row1, width, count, count[:0], count[:0], count[:0],
                            np.empty(0))
        offset = np.cumsum(count) - count
        pix, tri, z = (np.empty(int(count.sum()), dtype=t) for t in (np.int64, np.int64, np.float64))
        raster._span_pixels(vx, vy, vz, tris, live, row0, row1, width, count, offset, pix, tri, z)
        got = [np.concatenate(p) for p in zip(*fragment_batches(clip, faces, width, height, far_clip=False))]
        ok = z >= -1.0
        for mine, want in zip(got, (pix[ok], z[ok], face_id[tri[ok]], front[tri[ok]])):
            np.testing.assert_array_equal(mine, want)


def test_views_with_most_of_the_scene_behind_them_give_the_bits_of_one_concatenated_list():
    """A cube map's faces look away from most of the scene: only the faces across the
    near plane are cut (not those wholly behind it), with the same pieces as before."""
    from addon.core import raster
    from addon.core.raster import depth_map
    from pipeline.scene_build import uv_sphere_arrays
    clip, faces = _floor_behind_the_camera()
    # A second dense sphere wholly behind the camera (eye space z > 0 is behind).
    v, f = uv_sphere_arrays(48, 24, 1.0, (0, 0, 0))
    proj = np.array([[1.2, 0, 0, 0], [0, 1.2, 0, 0], [0, 0, -1.004, -0.2004], [0, 0, -1, 0]])
    behind_clip = np.column_stack([v + (0, 0, 4.0), np.ones(len(v))]) @ proj.T
    assert (behind_clip[:, 2] + behind_clip[:, 3] < 0).all()
    clip = np.vstack([behind_clip, clip])
    faces = np.vstack([f, faces + len(v)])
    for width, height in ((96, 64), (128, 128)):
        vx, vy, vz, tris, face_id, row0, row1, front, crossing = _concatenated_view(clip, faces, width, height)
        assert crossing[0] > len(f) and crossing[1] >= 4
        live = np.flatnonzero(row0 >= 0)
        zbuf = np.full(width * height, np.inf)
        fbuf = np.full(width * height, -1, dtype=np.int64)
        raster._zbuffer_bands(vx, vy, vz, tris, face_id, live, row0, row1, 1, width, height, True, zbuf, fbuf)
        r = rasterize(clip, faces, width, height)
        np.testing.assert_array_equal(r.face.reshape(-1), fbuf)
        np.testing.assert_array_equal(depth_map(clip, faces, width, height).reshape(-1), zbuf)
        zbuf[fbuf < 0] = 1.0
        np.testing.assert_array_equal(r.depth.reshape(-1), zbuf)


def test_unproject_is_the_numpy_expression_of_every_pixel_bit_for_bit():
    from addon.core.projection import apply_homogeneous
    from addon.core.raster import unproject
    clip, faces = _floor_behind_the_camera()
    width, height = 80, 60
    r = rasterize(clip, faces, width, height)
    matrix = np.array([[1.2, 0, 0, 0], [0, 0.72, 0.96, -2.4], [0, 0.8016, -0.6024, 1.5054], [0, 0.8, -0.6, 3.5]])
    inv = np.linalg.inv(matrix)
    for dx in (0.5, 1.5):
        rows, cols = np.divmod(np.arange(width * height), width)
        ndc = np.column_stack([(cols + dx) / width * 2 - 1, 1 - (rows + 0.5) / height * 2, r.depth.reshape(-1)])
        world = apply_homogeneous(inv, ndc)
        want = world[:, :3] / world[:, 3:]
        pix = np.flatnonzero(r.covered.reshape(-1))
        assert 100 < len(pix) < width * height
        np.testing.assert_array_equal(unproject(inv, r.depth, pix, width, height, dx), want[pix])
        np.testing.assert_array_equal(unproject(inv, r.depth, np.arange(width * height), width, height, dx), want)


def test_faces_sorted_into_cube_views_draw_each_view_bit_for_bit():
    """raster.faces_in_views: each cube face drawn from its own faces gives the depths,
    face ids and fragment stream of drawing every face, while the six lists together
    hold far fewer faces than six times the scene."""
    from addon.core.geometry import Light
    from addon.core.raster import depth_map, faces_in_views, fragment_batches, to_clip
    from addon.core.shadow_map import cube_views
    from pipeline.scene_build import uv_sphere_arrays
    vertices, faces, offset = [], [], 0
    # Spheres all round the light, one of them around it (every view cuts it at the near
    # plane), and a large floor that runs under the light through four views.
    for centre, radius in (((0, 0, 0), 0.3), ((3, 0, 0), 1), ((-2, 1, 0.5), 1), ((0, 2.5, -1), 1),
                           ((0.5, -3, 0), 1), ((0, 0, 3), 1)):
        v, f = uv_sphere_arrays(32, 16, radius, centre)
        vertices.append(v)
        faces.append(f + offset)
        offset += len(v)
    vertices.append(np.array([[-8, -8, -1.5], [8, -8, -1.5], [8, 8, -1.5], [-8, 8, -1.5]], float))
    faces.append(offset + np.array([[0, 1, 2], [0, 2, 3]]))
    vertices, faces = np.vstack(vertices), np.vstack(faces)
    views = cube_views(Light.point((0.1, 0.05, 0.0)), vertices, 48)
    subsets = faces_in_views([v.matrix for v in views], vertices, faces)
    assert sum(len(s) for s in subsets) < 2.5 * len(faces)
    for view, sub in zip(views, subsets):
        clip = to_clip(view.matrix, vertices)
        full, part = rasterize(clip, faces, 48, 48), rasterize(clip, faces[sub], 48, 48)
        assert full.covered.any()
        np.testing.assert_array_equal(np.where(part.covered, sub[np.maximum(part.face, 0)], -1), full.face)
        np.testing.assert_array_equal(part.depth, full.depth)
        np.testing.assert_array_equal(depth_map(clip, faces[sub], 48, 48), depth_map(clip, faces, 48, 48))
        want = [np.concatenate(p) for p in zip(*fragment_batches(clip, faces, 48, 48))]
        got = [np.concatenate(p) for p in zip(*fragment_batches(clip, faces[sub], 48, 48))]
        got[2] = sub[got[2]]
        for mine, theirs in zip(got, want):
            np.testing.assert_array_equal(mine, theirs)
