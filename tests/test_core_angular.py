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
