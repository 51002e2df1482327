"""The homogeneous shadow projection of lesson section 1.2 (eq. 1-6), for any plane."""
import numpy as np

from .geometry import Light, Plane


def shadow_matrix(plane: Plane, light: Light):
    """The 4x4 matrix that projects points onto ``plane`` away from ``light``.

    For column vectors, ``M = (pi . L) I - L pi^T`` with ``pi`` the plane and ``L`` the
    homogeneous light, divided by ``pi . L``.  For the plane z = 0 and a sun this is the
    transpose of the lesson's eq. 6 (the lesson multiplies row vectors).  The projected
    point's ``w`` is ``1 - h / h_L`` for a point light at height ``h_L`` (it vanishes at
    the light's height), and 1 for a sun.

    Returns ``(4, 4) float64``.  The caller must ensure ``pi . L > 0`` (the light is on
    the plane's lit side); :func:`addon.core.ground_shadow.check_light` does.
    """
    pi = plane.homogeneous
    lh = light.homogeneous
    dot = float(pi @ lh)
    return (dot * np.eye(4) - np.outer(lh, pi)) / dot


def apply_homogeneous(matrix, points):
    """Transform ``points`` ``(n, 3)`` by ``matrix`` ``(r, 4)``; returns ``(n, r)`` homogeneous points.

    Written column by column: for a handful of rows this is several times faster than
    a matrix product with an inner dimension of three.
    """
    points = np.asarray(points, dtype=np.float64)
    x, y, z = points[:, 0], points[:, 1], points[:, 2]
    out = np.empty((len(points), len(matrix)))
    for r, row in enumerate(np.asarray(matrix, dtype=np.float64)):
        out[:, r] = x * row[0] + y * row[1] + z * row[2] + row[3]
    return out
