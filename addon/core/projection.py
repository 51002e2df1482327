"""The homogeneous shadow projection of lesson section 1.2 (eq. 1-6), for any plane."""
import numpy as np

from . import jit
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

    One compiled pass over the points (in parallel), each coordinate summed in the order
    ``x m0 + y m1 + z m2 + m3``, as the numpy expression it replaces did, so the results
    are the same bits; a matrix product with an inner dimension of three is several
    times slower, and the numpy expression makes one temporary array per term.
    """
    points = np.ascontiguousarray(np.asarray(points, dtype=np.float64)[:, :3])
    matrix = np.ascontiguousarray(matrix, dtype=np.float64)
    out = np.empty((len(points), len(matrix)))
    if len(points) < _SMALL:
        # One thread: a parallel launch costs more than a few thousand points (and a
        # numpy expression a dozen calls, on the small meshes of scenes of thousands).
        _transform_serial(matrix, points, out)
        return out
    jit.set_threads()
    _transform(matrix, points, out)
    return out


#: Below this many points the serial kernel is quicker than the parallel one.
_SMALL = 4096


def divided(matrix, points):
    """``points`` ``(n, 3)`` through ``matrix`` ``(r + 1, 4)``, divided by the last row:
    ``(n, r) float64``, the bits of ``apply_homogeneous(matrix, points)[:, :r] / [..., r:]``
    in one pass (no ``(n, r + 1)`` array, no second pass to divide).  The caller makes
    sure the last coordinate is nonzero (the ground shadow's clip does)."""
    points = np.ascontiguousarray(np.asarray(points, dtype=np.float64)[:, :3])
    matrix = np.ascontiguousarray(matrix, dtype=np.float64)
    out = np.empty((len(points), len(matrix) - 1))
    if len(points) < _SMALL:
        _divided_serial(matrix, points, out)
        return out
    jit.set_threads()
    _divided(matrix, points, out)
    return out


@jit.kernel
def _divided_serial(matrix, points, out):
    last = len(matrix) - 1
    for i in range(len(points)):
        x, y, z = points[i, 0], points[i, 1], points[i, 2]
        w = x * matrix[last, 0] + y * matrix[last, 1] + z * matrix[last, 2] + matrix[last, 3]
        for r in range(last):
            out[i, r] = (x * matrix[r, 0] + y * matrix[r, 1] + z * matrix[r, 2] + matrix[r, 3]) / w


@jit.parallel_kernel
def _divided(matrix, points, out):
    last = len(matrix) - 1
    for i in jit.prange(len(points)):
        x, y, z = points[i, 0], points[i, 1], points[i, 2]
        w = x * matrix[last, 0] + y * matrix[last, 1] + z * matrix[last, 2] + matrix[last, 3]
        for r in range(last):
            out[i, r] = (x * matrix[r, 0] + y * matrix[r, 1] + z * matrix[r, 2] + matrix[r, 3]) / w


@jit.kernel
def _transform_serial(matrix, points, out):
    """:func:`_transform` on one thread, the same sums in the same order."""
    for i in range(len(points)):
        x, y, z = points[i, 0], points[i, 1], points[i, 2]
        for r in range(len(matrix)):
            out[i, r] = x * matrix[r, 0] + y * matrix[r, 1] + z * matrix[r, 2] + matrix[r, 3]


@jit.parallel_kernel
def _transform(matrix, points, out):
    for i in jit.prange(len(points)):
        x, y, z = points[i, 0], points[i, 1], points[i, 2]
        for r in range(len(matrix)):
            out[i, r] = x * matrix[r, 0] + y * matrix[r, 1] + z * matrix[r, 2] + matrix[r, 3]


def inverse(matrix):
    """The inverse of a ``(3, 3)`` or ``(4, 4)`` matrix in closed form, ``float64``.

    For the one-matrix inverses on per-object and per-view paths: ``np.linalg.inv`` goes
    through LAPACK, whose thread pool costs a millisecond or more a call on a busy machine
    (measured 1.0 ms for a 3x3 against about 10 us here).  Raises
    ``np.linalg.LinAlgError`` for a singular matrix, as ``np.linalg.inv`` does.
    """
    m = np.asarray(matrix, dtype=np.float64)
    if m.shape == (3, 3):
        a, b, c = m.tolist()
        rows = _cross(b, c), _cross(c, a), _cross(a, b)
        det = a[0] * rows[0][0] + a[1] * rows[0][1] + a[2] * rows[0][2]
        adj = np.array(rows).T
    elif m.shape == (4, 4):
        adj, det = _adjugate4(m.tolist())
    else:
        raise ValueError(f"inverse() takes a 3x3 or 4x4 matrix, not {m.shape}")
    if not np.isfinite(det) or det == 0.0:
        raise np.linalg.LinAlgError("Singular matrix")
    return adj / det


def determinant(matrix):
    """The determinant of a ``(3, 3)`` matrix in closed form (see :func:`inverse`)."""
    a, b, c = np.asarray(matrix, dtype=np.float64).tolist()
    cr = _cross(b, c)
    return a[0] * cr[0] + a[1] * cr[1] + a[2] * cr[2]


def _cross(u, v):
    return (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])


def _adjugate4(m):
    """The adjugate ``(4, 4)`` and determinant of a 4x4 nested list, by 2x2 minors of the
    top and bottom row pairs (Laplace expansion)."""
    (a00, a01, a02, a03), (a10, a11, a12, a13), (a20, a21, a22, a23), (a30, a31, a32, a33) = m
    s0, s1, s2 = a00 * a11 - a10 * a01, a00 * a12 - a10 * a02, a00 * a13 - a10 * a03
    s3, s4, s5 = a01 * a12 - a11 * a02, a01 * a13 - a11 * a03, a02 * a13 - a12 * a03
    c5, c4, c3 = a22 * a33 - a32 * a23, a21 * a33 - a31 * a23, a21 * a32 - a31 * a22
    c2, c1, c0 = a20 * a33 - a30 * a23, a20 * a32 - a30 * a22, a20 * a31 - a30 * a21
    det = s0 * c5 - s1 * c4 + s2 * c3 + s3 * c2 - s4 * c1 + s5 * c0
    adj = np.array([
        [a11 * c5 - a12 * c4 + a13 * c3, -a01 * c5 + a02 * c4 - a03 * c3,
         a31 * s5 - a32 * s4 + a33 * s3, -a21 * s5 + a22 * s4 - a23 * s3],
        [-a10 * c5 + a12 * c2 - a13 * c1, a00 * c5 - a02 * c2 + a03 * c1,
         -a30 * s5 + a32 * s2 - a33 * s1, a20 * s5 - a22 * s2 + a23 * s1],
        [a10 * c4 - a11 * c2 + a13 * c0, -a00 * c4 + a01 * c2 - a03 * c0,
         a30 * s4 - a31 * s2 + a33 * s0, -a20 * s4 + a21 * s2 - a23 * s0],
        [-a10 * c3 + a11 * c1 - a12 * c0, a00 * c3 - a01 * c1 + a02 * c0,
         -a30 * s3 + a31 * s1 - a32 * s0, a20 * s3 - a21 * s1 + a22 * s0]])
    return adj, det
