"""The corner normals the terminator offset reads, through the vertex normals where
Blender's normals are per vertex: the same bits as reading every corner normal."""
import numpy as np
import pytest


def _by_corner_normals(obj, depsgraph, triangles):
    """world_corner_normals as it was: every corner normal of the mesh read, then picked."""
    from addon import scene_read
    evaluated = obj.evaluated_get(depsgraph)
    matrix = scene_read.checked_matrix(obj.name, scene_read.matrix_to_numpy(evaluated.matrix_world))
    with scene_read.evaluated_mesh(evaluated) as mesh:
        normals = scene_read._mesh_corner_normals(mesh, triangles)
    return scene_read._corner_normals_to_world(normals, matrix)


@pytest.mark.parametrize("reading_once", [False, True])
def test_corner_normals_by_vertex_normals_are_the_corner_normals_bits(bpy_module, scene, reading_once):
    from addon import scene_read
    bpy = bpy_module
    made = {}
    bpy.ops.mesh.primitive_uv_sphere_add(segments=48, ring_count=24, location=(0, 0, 1))
    bpy.ops.object.shade_smooth()
    made["POINT"] = bpy.context.active_object
    bpy.ops.mesh.primitive_monkey_add(location=(3, 0, 1))  # triangles and quads, mirrored
    bpy.ops.object.shade_smooth()
    made["mirrored"] = bpy.context.active_object
    made["mirrored"].scale = (-1.0, 0.5, 2.0)
    bpy.ops.mesh.primitive_cylinder_add(vertices=12, location=(-3, 0, 1))  # n-gon caps
    bpy.ops.object.shade_smooth()
    made["ngons"] = bpy.context.active_object
    bpy.ops.mesh.primitive_cube_add(location=(0, 3, 1))  # flat: the Face domain
    made["FACE"] = bpy.context.active_object
    bpy.ops.mesh.primitive_torus_add(location=(0, -3, 1))
    bpy.ops.object.shade_smooth()
    torus = bpy.context.active_object
    sharp = torus.data.attributes.new("sharp_edge", 'BOOLEAN', 'EDGE')
    sharp.data[0].value = True  # one sharp edge: the Corner domain
    made["CORNER"] = torus
    bpy.context.view_layer.update()
    depsgraph = bpy.context.evaluated_depsgraph_get()
    domains = set()
    for label, obj in made.items():
        with scene_read.evaluated_mesh(obj.evaluated_get(depsgraph)) as mesh:
            domains.add(mesh.normals_domain)
        n = len(scene_read.world_mesh(obj, depsgraph)[1])
        triangles = np.arange(n)[::2][::-1]
        if reading_once:
            with scene_read.reading_once():
                got = scene_read.world_corner_normals(obj, depsgraph, triangles)
        else:
            got = scene_read.world_corner_normals(obj, depsgraph, triangles)
        want = _by_corner_normals(obj, depsgraph, triangles)
        assert got.shape == (len(triangles), 3, 3)
        np.testing.assert_array_equal(got, want, err_msg=label)
    assert domains == {"POINT", "FACE", "CORNER"}


def test_checked_matrix_decides_as_the_numpy_determinant_did():
    """checked_matrix works its determinant out on the floats it already holds; it must
    refuse and accept exactly the transforms it did (the closed form of projection)."""
    import math

    from addon.core.errors import NonFiniteError, SingularTransformError
    from addon.core.projection import determinant
    from addon.core.tolerance import TOL
    from addon.scene_read import checked_matrix
    rng = np.random.default_rng(3)
    decided = set()
    for k in range(3000):
        m = np.eye(4)
        m[:3, :4] = rng.normal(size=(3, 4)) * 10.0 ** rng.integers(-8, 8)
        if k % 3 == 0:  # near the threshold: a column almost in the plane of the others
            m[:3, 2] = m[:3, 0] + m[:3, 1] * 1.0000001 + rng.normal(size=3) * 10.0 ** -rng.integers(5, 16)
        if k % 101 == 0:
            m[rng.integers(0, 4), rng.integers(0, 4)] = [np.nan, np.inf, -np.inf][k % 3]
        rows = m.tolist()
        if not all(math.isfinite(x) for row in rows for x in row):
            want = NonFiniteError
        else:
            columns = math.prod(math.sqrt(rows[0][j] ** 2 + rows[1][j] ** 2 + rows[2][j] ** 2) for j in range(3))
            want = SingularTransformError if abs(determinant(m[:3, :3])) <= TOL.zero * columns else None
        try:
            checked_matrix("o", m)
            got = None
        except (NonFiniteError, SingularTransformError) as err:
            got = type(err)
        assert got is want
        decided.add(want)
    assert decided == {None, NonFiniteError, SingularTransformError}
