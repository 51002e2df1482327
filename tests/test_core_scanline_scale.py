"""The scan-line method at scale (issue 17): the preprocessing's pruned pairs, pairs listed
only for the faces a view shows, the compiled row walk and shadow scan conversion
against an independent per-pixel test, and one thread against two."""
import numpy as np
import pytest

from addon.core import jit
from addon.core.angular import IndexedPairs, angular_bounds, shadow_pairs
from addon.core.geometry import Light
from addon.core.scanline import scanline_pairs, scanline_render, shadows_on_receiver_planes
from addon.core.terminator import occluded
from tests.helpers import cube_arrays, on_ground, uv_sphere_arrays
from tests.volume_helpers import look_at

SUN = Light.sun((0.5, 0.2, 1.0))
LAMP = Light.point((1.0, 0.5, 5.0))
LIGHTS = pytest.mark.parametrize("light", [SUN, LAMP], ids=["sun", "point"])


def _scene():
    parts = [uv_sphere_arrays(48, 24, 1.0, (0, 0, 1.5)), cube_arrays(0.8, (1.6, -0.4, 0.6))]
    v, f = on_ground(*parts)
    owners = np.repeat(np.arange(3), [2] + [len(pf) for _, pf in parts])
    return v, f, owners


def _toward(v, f, light):
    tri = v[f]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    side = np.einsum("ij,ij->i", n, light.directions_to_light(tri.mean(axis=1)))
    return n * np.where(side >= 0, 1.0, -1.0)[:, None]


@LIGHTS
def test_pairs_leave_out_only_shadowers_that_shadow_nothing_there(light):
    v, f, owners = _scene()
    every = shadow_pairs(angular_bounds(v, f, light))
    pruned = scanline_pairs(v, f, light, owners)
    receivers = np.arange(len(f))
    kept = set(zip(*pruned.pairs_of(receivers)))
    b, a = every.pairs_of(receivers)
    dropped = np.array([(x, y) not in kept for x, y in zip(b, a)])
    assert kept <= set(zip(b, a))
    # Most of the bound overlaps were neighbours behind the lit faces' planes ...
    assert dropped.sum() > 0.3 * len(a)
    # ... and not one of those left out casts any shadow on its receiver's plane.
    on_plane, _ = shadows_on_receiver_planes(v, f, b[dropped], a[dropped], _toward(v, f, light), light)
    assert len(on_plane) == 0
    # The ground keeps most of the ball over it.
    assert (owners[pruned.of(0)] == 1).sum() > 0.5 * (owners == 1).sum()


def test_lists_of_some_receivers_are_those_of_every_receiver():
    v, f, owners = _scene()
    pairs = scanline_pairs(v, f, SUN, owners)
    rng = np.random.default_rng(3)
    asked = np.concatenate([rng.choice(len(f), 300), [0, 0, 1, 5, 5]])  # repeats, any order
    some = pairs.pairs_of(asked)
    assert pairs._all is None  # only the lists asked for were made
    full = pairs.pairs_of(np.arange(len(f)))
    from addon.core.angular import ShadowPairs
    every = ShadowPairs(np.searchsorted(full[1], np.arange(len(f) + 1)), full[0])
    for got, want in zip(some, every.pairs_of(asked)):
        np.testing.assert_array_equal(got, want)
    assert pairs.size == every.size and np.array_equal(pairs.of(7), every.of(7))


def _render(light, size=64, threads=None, monkeypatch=None):
    v, f, owners = _scene()
    if threads:
        monkeypatch.setenv("UMBRA_THREADS", threads)
    matrix = look_at((5, -6, 5), (0, 0, 0.5))
    pairs = scanline_pairs(v, f, light, owners)
    return v, f, owners, matrix, pairs, scanline_render(matrix, v, f, size, size, light, pairs, owners)


@LIGHTS
def test_the_render_lists_the_pairs_of_the_faces_it_shows_only(light):
    *_, pairs, img = _render(light)
    assert isinstance(pairs, IndexedPairs) and pairs._all is None
    seen = np.unique(img.face[img.face >= 0])
    assert img.seen == len(seen) and 0 < img.pairs == len(pairs.pairs_of(seen)[0]) < pairs.size


@LIGHTS
def test_shadows_from_other_objects_are_where_a_ray_to_the_light_is_blocked(light):
    # Independent of the screen and of the pairs: each pixel centre's point on its
    # face's plane, and a ray from it to the light against every other object's faces.
    size = 64
    v, f, owners, matrix, pairs, img = _render(light, size)
    rows, cols = np.nonzero(img.face >= 0)
    face = img.face[rows, cols]
    inv = np.linalg.inv(matrix)
    ndc = np.column_stack([(cols + 0.5) / size * 2 - 1, 1 - (rows + 0.5) / size * 2])
    ends = [np.column_stack([ndc, np.full(len(ndc), z), np.ones(len(ndc))]) @ inv.T for z in (-1.0, 1.0)]
    p0, p1 = (e[:, :3] / e[:, 3:] for e in ends)
    n = _toward(v, f, light)[face]
    t = np.einsum("ij,ij->i", n, v[f[face, 0]] - p0) / np.einsum("ij,ij->i", n, p1 - p0)
    point = p0 + t[:, None] * (p1 - p0)
    blocked = np.zeros(len(face), dtype=bool)
    for o in range(owners.max() + 1):
        sel = np.flatnonzero(owners[face] == o)
        to_light = light.directions_to_light(point[sel])
        dist = (np.linalg.norm(light.vector - point[sel], axis=1) if light.kind == "POINT"
                else np.full(len(sel), np.inf))
        blocked[sel] = occluded(point[sel], to_light, dist, v, f[owners != o])
    got = img.shadow[rows, cols]
    assert blocked.sum() > 100
    # Only pixel centres on a shadow's very edge may come out either way.
    assert (got != blocked).sum() <= 3


def test_one_thread_and_two_threads_give_the_same_image(monkeypatch):
    if jit.numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("numba started with one thread on this machine")
    images = [_render(LAMP, 96, threads, monkeypatch)[-1] for threads in ("1", "2")]
    for name in ("face", "shadow", "shadow_own", "shaded"):
        np.testing.assert_array_equal(getattr(images[0], name), getattr(images[1], name))
    assert images[0].shadow_triangles == images[1].shadow_triangles
