"""addon.core.volume_kernels: the compiled passes give what the numpy steps they replace gave."""
import numpy as np
import pytest

from addon.core.geometry import Light
from addon.core.volume_kernels import far_points, gather_caps


def _numpy_far_points(near, owner, has_plane, normals, offsets, reach, light, infinite):
    """The volume build's far points as numpy computed them before the kernel."""
    out = np.empty((len(near), 4))
    sun = light.kind == "SUN"
    for on in (False, True):
        sel = has_plane[owner] == on
        p = near[sel]
        ray = -np.broadcast_to(light.vector, p.shape) if sun else p - light.vector
        if on:
            n, o = normals[owner[sel]], offsets[owner[sel]]
            t = np.maximum(np.einsum("ij,ij->i", p, n) - o, 0.0) / np.maximum(-np.einsum("ij,ij->i", ray, n), 1e-300)
            out[sel] = np.column_stack([p + ray * t[:, None], np.ones(len(p))])
        elif infinite:
            out[sel] = np.column_stack([ray, np.zeros(len(p))])
        elif sun:
            out[sel] = np.column_stack([p + ray * reach[owner[sel]][:, None], np.ones(len(p))])
        else:
            dist = np.linalg.norm(ray, axis=1, keepdims=True)
            scale = np.maximum(reach[owner[sel]][:, None], dist * 1.01) / np.maximum(dist, 1e-300)
            out[sel] = np.column_stack([light.vector + ray * scale, np.ones(len(p))])
    return out


@pytest.mark.parametrize("kind", ["SUN", "POINT"])
@pytest.mark.parametrize("infinite", [False, True])
def test_far_points_are_the_numpy_steps(kind, infinite):
    rng = np.random.default_rng(3)
    near = rng.normal(size=(500, 3))
    owner = np.sort(rng.integers(0, 4, 500))
    has_plane = np.array([True, False, True, False]) & (not infinite)
    # Planes under the scene, facing up: the light at a real angle to each, as far_plane
    # makes sure.
    normals = np.array([0.0, 0.0, 1.0]) + 0.2 * rng.normal(size=(4, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    offsets = rng.normal(size=4) - 5.0
    reach = rng.uniform(1.0, 9.0, 4)
    vector = np.array([0.3, -0.2, 0.93]) if kind == "SUN" else np.array([0.5, 0.5, 6.0])
    light = Light(kind, vector / np.linalg.norm(vector) if kind == "SUN" else vector)
    got = far_points(near, owner, has_plane, normals, offsets, reach, light.vector, kind == "SUN", infinite)
    # The same arithmetic; numpy's einsum sums its three products in its own order.
    np.testing.assert_allclose(got, _numpy_far_points(near, owner, has_plane, normals, offsets, reach, light,
                                                      infinite), rtol=1e-13, atol=1e-13)


def test_gathered_caps_turn_round_with_their_edge_ids():
    rng = np.random.default_rng(5)
    faces = rng.integers(0, 100, (300, 3))
    ids = rng.integers(0, 400, (300, 3))
    which = rng.permutation(300)[:200]
    turn = rng.random(200) < 0.5
    caps, cap_ids = gather_caps(faces, ids, which, turn)
    want_caps, want_ids = faces[which], ids[which]
    want_caps[turn] = want_caps[turn][:, ::-1]
    want_ids[turn] = want_ids[turn][:, [1, 0, 2]]
    np.testing.assert_array_equal(caps, want_caps)
    np.testing.assert_array_equal(cap_ids, want_ids)


def test_open_edges_are_counted_per_caster():
    # Two closed tetrahedra and one with a face missing; the edge ids of the casters apart.
    from addon.core.volume_kernels import open_edge_counts
    tet = np.array([[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]])

    def ids_of(faces, base):
        lo = np.minimum(faces, np.roll(faces, -1, axis=1))
        hi = np.maximum(faces, np.roll(faces, -1, axis=1))
        return np.unique(lo * 10 + hi, return_inverse=True)[1].reshape(-1, 3) + base

    faces = np.concatenate([tet, tet[1:] + 4, tet + 8])
    ids = np.concatenate([ids_of(tet, 0), ids_of(tet[1:] + 4, 6), ids_of(tet + 8, 12)])
    owner = np.repeat([0, 1, 2], [4, 3, 4])
    np.testing.assert_array_equal(open_edge_counts(faces, ids, owner, 3), [0, 3, 0])
    # A face wound the wrong way leaves its three edges met twice one way.
    flipped, flipped_ids = faces.copy(), ids.copy()
    flipped[0], flipped_ids[0] = faces[0][::-1], ids[0][[1, 0, 2]]
    np.testing.assert_array_equal(open_edge_counts(flipped, flipped_ids, owner, 3), [3, 3, 0])
