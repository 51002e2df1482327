"""The scan-line method's light-centred preprocessing: (theta, psi) bounds and shadow pairs."""
import numpy as np

from addon.core.angular import angular_bounds, shadow_pairs
from addon.core.geometry import Light
from addon.core.terminator import occluded


def _tri(centre, size=0.3, normal_axis=2):
    c = np.asarray(centre, float)
    a = np.zeros((3, 3))
    axes = [i for i in range(3) if i != normal_axis]
    a[0, axes[0]], a[1, axes[1]], a[2, axes[0]] = size, size, -size
    return c + a


def _mesh(tris):
    v = np.concatenate(tris)
    return v, np.arange(len(v)).reshape(-1, 3)


def test_upper_triangle_shadows_lower_not_the_other_way():
    v, f = _mesh([_tri((0, 0, 2)), _tri((0, 0, 0))])
    pairs = shadow_pairs(angular_bounds(v, f, Light.point((0, 0, 5))))
    assert list(pairs.of(1)) == [0] and list(pairs.of(0)) == []
    sun = shadow_pairs(angular_bounds(v, f, Light.sun((0, 0, 1))))
    assert list(sun.of(1)) == [0] and list(sun.of(0)) == []


def test_theta_wrap_behind_the_light():
    # Both triangles straddle theta = +-pi (on the -x side of the light), one nearer.
    v, f = _mesh([_tri((-1.0, 0, 0), 0.2, normal_axis=0), _tri((-3.0, 0, 0), 0.5, normal_axis=0)])
    b = angular_bounds(v, f, Light.point((0, 0, 0)))
    assert np.all(b.hi > np.pi) or np.all(b.lo < -np.pi)
    assert list(shadow_pairs(b).of(1)) == [0]


def test_polygon_around_the_pole_spans_every_theta():
    v, f = _mesh([_tri((0, 0, 2), 0.5), _tri((0.3, 0.2, 4), 1.0)])
    b = angular_bounds(v, f, Light.point((0, 0, 0)))
    assert b.lo[0] == -np.pi and b.hi[0] == np.pi and b.psi_hi[0] == np.pi / 2
    assert list(shadow_pairs(b).of(1)) == [0]


def test_light_inside_a_triangle_bounds_everything():
    v = np.array([[-1, -1, 0], [2, -1, 0], [-1, 2, 0], [0, 0, 3], [1, 0, 3], [0, 1, 3]], float)
    b = angular_bounds(v, np.array([[0, 1, 2], [3, 4, 5]]), Light.point((0, 0, 0)))
    assert b.lo[0] == -np.pi and b.hi[0] == np.pi and b.psi_lo[0] == -np.pi / 2
    assert np.all(np.isfinite(b.near)) and b.near[0] == 0.0


def test_pairs_hold_every_true_occlusion_and_far_fewer_than_n_squared():
    rng = np.random.default_rng(4)
    tris = [_tri(rng.uniform(-4, 4, 3) * [1, 1, 0.5] + [0, 0, 2], 0.4, int(rng.integers(3))) for _ in range(120)]
    v, f = _mesh(tris)
    for light in (Light.point((0.5, -0.3, 8.0)), Light.sun((0.3, 0.2, 1.0))):
        pairs = shadow_pairs(angular_bounds(v, f, light))
        assert pairs.size < 0.25 * len(f) ** 2
        # Sample points on every triangle and cast a ray to the light against every other.
        w = rng.dirichlet([1, 1, 1], size=12)
        for i in range(len(f)):
            pts = w @ v[f[i]]
            d = light.directions_to_light(pts)
            dist = (np.linalg.norm(light.vector - pts, axis=1) if light.kind == "POINT"
                    else np.full(len(pts), np.inf))
            listed = set(pairs.of(i).tolist())
            for j in range(len(f)):
                if j != i and j not in listed:
                    assert not occluded(pts, d, dist, v, f[j:j + 1]).any(), (i, j)


def test_pairs_of_flattens_each_receivers_candidates():
    from addon.core.angular import ShadowPairs
    pairs = ShadowPairs(np.array([0, 2, 2, 5]), np.array([1, 2, 0, 1, 4]))
    shadower, receiver = pairs.pairs_of(np.array([2, 0, 1]))
    assert receiver.tolist() == [2, 2, 2, 0, 0]
    assert shadower.tolist() == [0, 1, 4, 1, 2]
    assert [len(x) for x in pairs.pairs_of(np.zeros(0, np.int64))] == [0, 0]


def _brute_pairs(bounds):
    """Every (shadowed, shadower) pair whose bounds overlap (with the copies across
    +-pi) and whose shadower comes nearer the light than the shadowed goes far."""
    m = len(bounds.lo)
    lo, hi, plo, phi, ids = bounds.lo, bounds.hi, bounds.psi_lo, bounds.psi_hi, np.arange(m)
    if bounds.periodic:
        up, down = hi > np.pi, lo < -np.pi
        lo = np.concatenate([lo, lo[up] - 2 * np.pi, lo[down] + 2 * np.pi])
        hi = np.concatenate([hi, hi[up] - 2 * np.pi, hi[down] + 2 * np.pi])
        plo, phi = (np.concatenate([p, p[up], p[down]]) for p in (plo, phi))
        ids = np.concatenate([ids, ids[up], ids[down]])
    overlap = (lo[:, None] <= hi[None]) & (lo[None] <= hi[:, None]) & (plo[:, None] <= phi[None]) \
        & (plo[None] <= phi[:, None])
    i, j = np.nonzero(overlap)
    a, b = ids[i], ids[j]
    keep = (a != b) & (bounds.near[b] < bounds.far[a])
    key = np.unique(a[keep] * m + b[keep])
    return key // m, key % m


def test_pairs_are_exactly_the_overlapping_bounds_in_order_for_any_light():
    # Small and large triangles (a ground under everything spans many cells), polygons
    # across theta = +-pi and around the poles of a point light inside the cloud.
    rng = np.random.default_rng(5)
    centres = rng.uniform(-2, 2, (300, 3))
    v = (centres[:, None] + rng.normal(0, 0.15, (300, 3, 3))).reshape(-1, 3)
    f = np.arange(len(v)).reshape(-1, 3)
    ground = np.array([[-9, -9, -3], [9, -9, -3], [9, 9, -3], [-9, 9, -3]], float)
    v = np.vstack([v, ground])
    f = np.vstack([f, len(v) - 4 + np.array([[0, 1, 2], [0, 2, 3]])])
    for light in (Light.sun(np.array([0.3, -0.2, 0.93])), Light.point(np.array([0.1, 0.2, 0.3])),
                  Light.point(np.array([1.0, -1.0, 8.0]))):
        bounds = angular_bounds(v, f, light)
        pairs = shadow_pairs(bounds)
        shadowed, shadower = _brute_pairs(bounds)
        assert pairs.size == len(shadower) > 0
        np.testing.assert_array_equal(pairs.start, np.searchsorted(shadowed, np.arange(len(f) + 1)))
        np.testing.assert_array_equal(pairs.shadowers, shadower)


def test_pairs_take_memory_of_the_order_of_their_output():
    # The pairs were once deduplicated through every candidate key at once (6.5 GB
    # added at a million triangles); their working memory now stays within a few times
    # the output's.  numpy's allocations are traced, the compiled kernel allocates per
    # thread one mark per polygon, which is less than the output here.
    import tracemalloc

    from pipeline.scene_build import uv_sphere_arrays
    v, f = uv_sphere_arrays(220, 110, 1.0, (0, 0, 1.5))
    light = Light.sun(np.array([0.63, -0.11, 0.77]))
    shadow_pairs(angular_bounds(v[:30], f[:5], light))  # the kernel loaded before tracing
    bounds = angular_bounds(v, f, light)
    tracemalloc.start()
    try:
        pairs = shadow_pairs(bounds)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    output = (pairs.size + len(f) + 1) * 8
    assert pairs.size > 10 * len(f) and peak < 6 * output
