"""Small geometry builders for the tests."""
import numpy as np
import pytest

from pipeline.scene_build import uv_sphere_arrays  # noqa: F401  (pure numpy, no bpy)


#: A 12 x 12 ground square at z = 0, two triangles.
GROUND_V = np.array([[-6, -6, 0], [6, -6, 0], [6, 6, 0], [-6, 6, 0]], float)
GROUND_F = np.array([[0, 1, 2], [0, 2, 3]])


def on_ground(*parts):
    """``(vertices, faces)`` of the ground square and each ``(vertices, faces)`` part."""
    vs, fs, n = [GROUND_V], [GROUND_F], len(GROUND_V)
    for v, f in parts:
        vs.append(v)
        fs.append(f + n)
        n += len(v)
    return np.vstack(vs), np.vstack(fs)


def tilted_camera(near=0.1, far=50.0):
    """World to clip space ``(4, 4)`` of a perspective camera looking down at a floor
    from above and behind it, whose near plane cuts what lies just in front of it."""
    proj = np.array([[1.2, 0, 0, 0], [0, 1.2, 0, 0],
                     [0, 0, -(far + near) / (far - near), -2 * far * near / (far - near)], [0, 0, -1, 0]])
    view = np.array([[1, 0, 0, 0], [0, 0.6, 0.8, -2.0], [0, -0.8, 0.6, -3.5], [0, 0, 0, 1]], float)
    return proj @ view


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


def ball_over_ground(scene, size, elevation=60.0, azimuth=10.0, ground=8.0):
    """A 12 x 6 UV ball of radius 1 at z = 1.5 over a square ground of side ``ground``, a
    sun at ``elevation`` and ``azimuth`` (degrees) and a camera of ``size`` looking at them."""
    from pipeline import scene_build as sb
    sb.plane(scene, "Ground", ground)
    sb.uv_sphere(scene, "Ball", 12, 6, 1.0, (0, 0, 1.5))
    sun = sb.sun(scene, "Sun", elevation, azimuth)
    sb.camera(scene, (0, -9, 5), (0, 0, 0.5), size=size)
    return sun


def saved_blend(bpy, tmp_path, name="scene"):
    """Save the open file as ``<tmp_path>/<name>.blend`` and return that path."""
    path = str(tmp_path / f"{name}.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    return path


def assert_refused_over_memory_budget(bpy):
    """Run Build Polygon Database with its memory estimate forced over any budget (a
    gigabyte a triangle) and check it is refused with the budget's message."""
    from addon.core import polygon_db
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(polygon_db, "BYTES_PER_TRIANGLE", 10 ** 9)
        with pytest.raises(RuntimeError, match="memory budget"):
            bpy.ops.umbra.polygon_db()
