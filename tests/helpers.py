"""Small geometry builders for the tests."""
import numpy as np

from pipeline.scene_build import uv_sphere_arrays  # noqa: F401  (pure numpy, no bpy)


def cube_arrays(size=1.0, centre=(0, 0, 0)):
    """A closed, outward-facing cube: ``(vertices (8, 3), faces (12, 3))``."""
    h = size / 2.0
    v = np.array([[x, y, z] for z in (-h, h) for y in (-h, h) for x in (-h, h)], dtype=np.float64)
    quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]]
    tris = [[q[0], q[1], q[2]] for q in quads] + [[q[0], q[2], q[3]] for q in quads]
    return v + np.asarray(centre, dtype=np.float64), np.array(tris, dtype=np.int64)


def shadow_area(result):
    """Union area of a GroundShadow's faces in plane coordinates, by sampling a fine grid."""
    from addon.core.polygon2d import signed_area
    mesh = result.mesh
    total, start = 0.0, 0
    for size in mesh.sizes:
        poly = mesh.vertices[mesh.corners[start:start + size]]
        total += signed_area(poly[:, :2])
        start += size
    return total
