"""Pass 1's linear depths and pass 2's lookup, compiled, against the numpy expressions
they replaced (kept here as the reference): the same depths bit for bit, the same lit
fractions at every point."""
import numpy as np
import pytest

from addon.core.geometry import Light
from addon.core.shadow_map import cube_views, lookup, render_map, spot_view, sun_view
from addon.core.tolerance import TOL
from tests.helpers import on_ground, uv_sphere_arrays


def _numpy_linear_depth(view, ndc_z):
    finite = np.isfinite(ndc_z)
    z = np.where(finite, ndc_z, 0.0)
    if view.ortho:
        d = 0.5 * (z + 1.0) * (view.far - view.near) + view.near
    else:
        n, f = view.near, view.far
        d = 2.0 * f * n / ((f + n) - z * (f - n))
    return np.where(finite, d, np.inf)


def _numpy_plane_rise(view, eye, n_eye, tol):
    nx, ny, nz = n_eye[:, 0], n_eye[:, 1], n_eye[:, 2]
    if view.ortho:
        den, ray = nz, np.ones(len(nz))
    else:
        d = np.maximum(-eye[:, 2], 1e-300)
        den = nz - (nx * eye[:, 0] + ny * eye[:, 1]) / d
        ray = np.sqrt(1.0 + (eye[:, 0] ** 2 + eye[:, 1] ** 2) / (d * d))
    floor = tol.facing * ray
    den = np.where(np.abs(den) < floor, np.where(den < 0, -floor, floor), den)
    scale = np.where((nx == 0) & (ny == 0) & (nz == 0), 0.0, 1.0 / den)
    return nx * scale, ny * scale


def _numpy_lookup(shadow_map, points, normals, light, bias=1.0, slope=2.0, kernel=1, tol=TOL):
    """The numpy pass 2 as it was before it was compiled."""
    from addon.core.projection import apply_homogeneous
    from addon.core.shadow_map import _choose_view
    lit = np.ones(len(points))
    n = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    n_len = np.linalg.norm(n, axis=1)
    known = n_len > tol.zero * float(n_len.max(initial=0.0))
    n_hat = np.divide(n, n_len[:, None], out=np.zeros_like(n), where=known[:, None])
    face = _choose_view(shadow_map.views, points, light)
    half = kernel // 2
    offsets = [(dy, dx) for dy in range(-half, kernel - half) for dx in range(-half, kernel - half)]
    for i, view in enumerate(shadow_map.views):
        sel = np.flatnonzero(face == i)
        if len(sel) == 0:
            continue
        with np.errstate(divide="ignore"):  # the spot's apex: d = 1e-300
            rise = _numpy_plane_rise(view, apply_homogeneous(view.view, points[sel])[:, :3],
                                     n_hat[sel] @ view.view[:3, :3].T, tol)
        clip = apply_homogeneous(view.matrix, points[sel])
        w = clip[:, 3]
        inside = w > 0
        ndc = clip[:, :3] / np.where(inside, w, 1.0)[:, None]
        eye = apply_homogeneous(view.view, points[sel])[:, :3]
        depth = -eye[:, 2]
        inside &= (np.abs(ndc[:, 0]) <= 1) & (np.abs(ndc[:, 1]) <= 1) & (depth >= view.near) & (depth <= view.far)
        r = view.resolution
        col_f = (ndc[:, 0] * 0.5 + 0.5) * r
        row_f = (0.5 - ndc[:, 1] * 0.5) * r
        col = np.rint(col_f - 0.5).astype(np.int64)
        row = np.rint(row_f - 0.5).astype(np.int64)
        texel = view.texel if view.ortho else view.texel * depth
        hits = np.zeros(len(sel))
        for dy, dx in offsets:
            rr, cc = np.clip(row + dy, 0, r - 1), np.clip(col + dx, 0, r - 1)
            step_x = (cc + 0.5 - col_f) * texel
            step_y = (row_f - (rr + 0.5)) * texel
            towards = np.maximum(-(rise[0] * step_x + rise[1] * step_y), 0.0)
            allowed = depth - texel * bias - slope * towards
            hits += allowed <= shadow_map.depths[i][rr, cc]
        lit[sel] = np.where(inside, hits / len(offsets), 1.0)
    return lit


V, F = on_ground(uv_sphere_arrays(96, 48, 1.0, (0, 0, 1.5)))
SUN = Light.sun(np.array([0.3, -0.2, 1.0]) / np.linalg.norm([0.3, -0.2, 1.0]))
LAMP = Light.point((1.5, -1.0, 6.0))
VIEWS = {
    "sun": lambda: [sun_view(SUN, V, 256)],
    "spot": lambda: [spot_view(LAMP, (0, 0, -1.0), np.radians(50.0), V, 256)],
    "cube": lambda: cube_views(LAMP, V, 128),
}


@pytest.mark.parametrize("kind", sorted(VIEWS))
def test_linear_depths_are_the_numpy_expressions_bits(kind):
    from addon.core.projection import apply_homogeneous
    from addon.core.raster import depth_map
    views = VIEWS[kind]()
    got = render_map(views, V, F)
    empty = 0
    for view, depth in zip(views, got.depths):
        ndc = depth_map(apply_homogeneous(view.matrix, V), F, view.resolution, view.resolution)
        empty += int(np.isinf(ndc).sum())
        np.testing.assert_array_equal(depth, _numpy_linear_depth(view, ndc))
    assert empty > 0  # empty texels (+inf) are in the comparison


@pytest.mark.parametrize("kernel", [1, 3])
@pytest.mark.parametrize("kind", sorted(VIEWS))
def test_compiled_lookup_gives_the_numpy_lookups_lit_fractions(kind, kernel):
    rng = np.random.default_rng(7)
    views = VIEWS[kind]()
    light = SUN if kind == "sun" else LAMP
    shadow_map = render_map(views, V, F)
    # Points on the ground (in and out of the ball's shadow), in the air, and outside the
    # map; normals of every length, zero and almost zero among them.
    points = rng.uniform([-4, -4, 0], [4, 4, 3], (40000, 3))
    points[:2000] *= 3.0  # some outside the map
    points[::2, 2] = 0.0
    normals = rng.normal(size=points.shape)
    normals[::5] = (0.0, 0.0, 1.0)
    normals[::7] = 0.0
    normals[::11] *= 1e-14
    got = lookup(shadow_map, points, normals, light, kernel=kernel, bias=0.7, slope=1.5)
    want = _numpy_lookup(shadow_map, points, normals, light, kernel=kernel, bias=0.7, slope=1.5)
    assert 0.02 < np.mean(want < 0.5) < 0.98  # both lit and shadowed points are compared
    np.testing.assert_array_equal(got, want)
