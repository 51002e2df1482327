"""A small camera and scene for the shadow-volume tests, in pure numpy."""
import numpy as np


def look_at(eye, target, fov_deg=50.0, aspect=1.0, near=0.1, far=100.0):
    """An OpenGL world-to-clip matrix ``(4, 4)`` like Blender's camera model."""
    eye, target = np.asarray(eye, float), np.asarray(target, float)
    fwd = target - eye
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    if np.linalg.norm(right) < 1e-9:
        right = np.array([1.0, 0.0, 0.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    view = np.eye(4)
    view[0, :3], view[1, :3], view[2, :3] = right, up, -fwd
    view[:3, 3] = -view[:3, :3] @ eye
    f = 1.0 / np.tan(np.radians(fov_deg) / 2)
    proj = np.array([[f / aspect, 0, 0, 0], [0, f, 0, 0],
                     [0, 0, -(far + near) / (far - near), -2 * far * near / (far - near)], [0, 0, -1, 0]])
    return proj @ view


def unproject(matrix, depth, width, height):
    """World points ``(h, w, 3)`` of every pixel's depth."""
    rows, cols = np.mgrid[0:height, 0:width]
    ndc = np.stack([(cols + 0.5) / width * 2 - 1, 1 - (rows + 0.5) / height * 2, depth,
                    np.ones_like(depth)], -1)
    world = ndc @ np.linalg.inv(matrix).T
    return world[..., :3] / world[..., 3:]


def sphere_hit(origins, directions, centre, radius):
    """Whether rays ``origins + t directions`` with t > 0 hit a sphere ``(...)`` bool."""
    oc = origins - centre
    b = np.sum(oc * directions, -1)
    c = np.sum(oc * oc, -1) - radius * radius
    a = np.sum(directions * directions, -1)
    disc = b * b - a * c
    t_far = (-b + np.sqrt(np.maximum(disc, 0))) / a
    return (disc > 0) & (t_far > 1e-6)
