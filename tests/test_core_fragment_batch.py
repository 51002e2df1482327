"""The fragment meshes of many objects in one pass (issues 14, 17): the same welds and
T-junction repair each object gets built alone, and no T-junctions."""
import numpy as np

from addon.core.angular import angular_bounds, shadow_pairs
from addon.core.fragment_mesh import fragment_mesh, triangulated
from addon.core.geometry import Light
from addon.core.polygon_db import polygon_database
from pipeline.scene_build import uv_sphere_arrays


def _balls_over_a_ground(count):
    side = int(np.ceil(np.sqrt(count)))
    vs = [np.array([[-6, -6, 0], [6, -6, 0], [6, 6, 0], [-6, 6, 0]], float)]
    fs, owners = [np.array([[0, 1, 2], [0, 2, 3]])], [np.zeros(2, np.int64)]
    v, f = uv_sphere_arrays(8, 4, 0.5 * 10.0 / side)
    first = 4
    for k in range(count):
        i, j = divmod(k, side)
        centre = np.array([(i + 0.5) * 10.0 / side - 5.0, (j + 0.5) * 10.0 / side - 5.0, 0.3 + 0.2 * ((i + j) % 3)])
        vs.append(v + centre)
        fs.append(f + first)
        owners.append(np.full(len(f), k + 1))
        first += len(v)
    return np.vstack(vs), np.vstack(fs), np.concatenate(owners)


def _triangles(mesh, rows, face_offset=0):
    corners = mesh.vertices[mesh.corners.reshape(-1, 3)[rows]].reshape(-1, 9)
    return sorted(zip(map(tuple, corners), (mesh.face[rows] + face_offset).tolist(), mesh.lit[rows].tolist()))


def _open_edges(mesh, rows):
    tri = mesh.corners.reshape(-1, 3)[rows]
    edges = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    keys, counts = np.unique(edges, axis=0, return_counts=True)
    return keys[counts == 1]


def test_one_pass_over_many_objects_gives_each_objects_own_mesh():
    vertices, faces, owners = _balls_over_a_ground(12)
    light = Light.sun([0.6, -0.1, 0.77])
    fragments = polygon_database(vertices, faces, light, shadow_pairs(angular_bounds(vertices, faces, light)),
                                 owners=owners)
    batched = triangulated(fragment_mesh(fragments, vertices, faces, groups=owners))
    first = np.searchsorted(owners, np.arange(owners.max() + 2))
    shadowed_ground = 0
    for i in range(owners.max() + 1):
        mine = np.flatnonzero(owners[fragments.face] == i)
        part = fragments.select(mine)
        used, local = np.unique(faces[first[i]:first[i + 1]], return_inverse=True)
        part.face = part.face - first[i]
        alone = triangulated(fragment_mesh(part, vertices[used], local.reshape(-1, 3)))
        rows = np.flatnonzero(owners[batched.face] == i)
        # Bit for bit the same triangles, with the same sources and lit flags.
        assert _triangles(batched, rows) == _triangles(alone, np.arange(alone.n_faces), first[i])
        # No T-junctions: an edge used by one triangle lies on the ground's border, or
        # is one of the few round slivers of no area (two corners 1e-8 apart, not
        # welded) that the object alone has too; a ball's other edges all close up.
        open_edges = batched.vertices[_open_edges(batched, rows)]
        assert len(open_edges) == len(_open_edges(alone, np.arange(alone.n_faces)))
        if i == 0:
            on_border = np.isclose(np.abs(open_edges[:, :, :2]), 6.0).all(axis=1).any(axis=1)
            assert on_border.sum() >= 8
            shadowed_ground = int((~batched.lit[rows]).sum())
        else:
            assert len(open_edges) <= 6
        # Each object's triangles use its own vertices only.
        if i:
            others = np.flatnonzero(owners[batched.face] != i)
            assert not np.intersect1d(batched.corners.reshape(-1, 3)[rows], batched.corners.reshape(-1, 3)[others]).size
    assert shadowed_ground > 12
