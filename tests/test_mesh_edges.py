"""``addon.core.mesh_edges``: a mesh's edges worked out for Blender, and written by
``mesh_write.polygon_mesh`` in place of Blender's own edge calculation."""
import numpy as np
import pytest

from addon.core.ground_shadow import PolygonMesh
from addon.core.mesh_edges import corner_edges


def _random_mesh(seed, n_vertices=60, n_faces=400):
    """Faces of 3 to 6 distinct random vertices: edges shared by many faces, both ways round."""
    rng = np.random.default_rng(seed)
    sizes = rng.integers(3, 7, n_faces)
    corners = np.concatenate([rng.choice(n_vertices, s, replace=False) for s in sizes])
    return corners, sizes


def _next_corner(corners, sizes):
    starts = np.cumsum(sizes) - sizes
    nxt = np.roll(corners, -1)
    nxt[starts + sizes - 1] = corners[starts]
    return nxt


def test_every_corner_names_the_one_edge_to_its_next_corner():
    for seed in range(5):
        corners, sizes = _random_mesh(seed)
        edge_verts, corner_edge = corner_edges(corners, sizes, 60)
        nxt = _next_corner(corners, sizes)
        pair = np.sort(np.column_stack([corners, nxt]), axis=1)
        # Each corner's edge joins it and the next corner of its face ...
        np.testing.assert_array_equal(edge_verts[corner_edge], pair)
        # ... and there is one edge per vertex pair, no more, lower vertex first.
        assert len(np.unique(edge_verts, axis=0)) == len(edge_verts) == len(np.unique(pair, axis=0))
        assert np.all(edge_verts[:, 0] < edge_verts[:, 1])


def test_a_face_with_a_repeated_corner_is_left_to_blender():
    edge_verts, corner_edge = corner_edges(np.array([0, 1, 2, 2, 3, 4, 5]), np.array([4, 3]), 6)
    assert len(edge_verts) == 0 and len(corner_edge) == 0


def test_no_faces_no_edges():
    edge_verts, corner_edge = corner_edges(np.zeros(0, np.int64), np.zeros(0, np.int64), 0)
    assert edge_verts.shape == (0, 2) and corner_edge.shape == (0,)


@pytest.mark.parametrize("n_vertices, n_faces", [(60, 400), (6000, 12000)])
def test_polygon_mesh_writes_the_edges_blender_would_calculate(bpy_module, n_vertices, n_faces):
    # (The larger mesh's edges are worked out on a thread beside the face starts' writing.)
    bpy = bpy_module
    from addon import mesh_write
    corners, sizes = _random_mesh(7, n_vertices, n_faces)
    vertices = np.random.default_rng(7).normal(size=(n_vertices, 3))
    data = mesh_write.polygon_mesh("edges written", PolygonMesh(vertices, corners, sizes), validate=False)
    reference = bpy.data.meshes.new("edges calculated")
    starts = np.cumsum(sizes) - sizes
    reference.from_pydata(vertices.tolist(), [], [corners[s:s + k].tolist() for s, k in zip(starts, sizes)])
    reference.update(calc_edges=True)
    try:
        assert sorted(tuple(sorted(e.vertices)) for e in data.edges) == \
            sorted(tuple(sorted(e.vertices)) for e in reference.edges)
        # Every face's edges in its corners' order, as Blender's own.
        assert [tuple(p.edge_keys) for p in data.polygons] == [tuple(p.edge_keys) for p in reference.polygons]
        # Nothing for Blender's validation to mend.
        assert data.validate(verbose=False) is False
    finally:
        bpy.data.meshes.remove(data)
        bpy.data.meshes.remove(reference)
