"""Planes, lights and per-face quantities shared by the shadow algorithms."""
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .errors import DegenerateInputError, NonFiniteError, NotPlanarError
from .tolerance import TOL, Tolerance


@dataclass(frozen=True)
class Plane:
    """The plane ``normal . x = offset``; ``normal`` is a unit vector pointing to the lit side."""

    normal: np.ndarray
    offset: float

    @staticmethod
    def from_point_normal(point, normal):
        n = np.asarray(normal, dtype=np.float64)
        length = np.linalg.norm(n)
        if not np.isfinite(length) or length <= TOL.zero:
            raise DegenerateInputError("The plane's normal has zero length.")
        n = n / length
        return Plane(n, float(n @ np.asarray(point, dtype=np.float64)))

    def heights(self, points):
        """Signed distances of ``points`` ``(n, 3)`` to the plane, ``(n,)``; positive on the normal's side."""
        return np.asarray(points, dtype=np.float64) @ self.normal - self.offset

    @property
    def homogeneous(self):
        """The plane as the row vector ``(a, b, c, -d)`` with ``pi . [x, 1] = height``, ``(4,)``."""
        return np.append(self.normal, -self.offset)

    def basis(self):
        """Origin ``(3,)`` and orthonormal in-plane axes ``u, v`` ``(3,)`` with ``u x v = normal``."""
        return self._basis

    @cached_property
    def _basis(self):
        # Worked out once per plane: the polygon database maps thousands of pieces per plane.
        nx, ny, nz = (float(c) for c in self.normal)
        # u = helper x n, with helper the x axis (or the y axis when n is near it).
        u = np.array([0.0, -nz, ny]) if abs(nx) < 0.9 else np.array([nz, 0.0, -nx])
        u /= np.linalg.norm(u)
        v = np.array([ny * u[2] - nz * u[1], nz * u[0] - nx * u[2], nx * u[1] - ny * u[0]])
        return self.normal * self.offset, u, v

    def to_2d(self, points):
        """In-plane coordinates ``(n, 2)`` of ``points`` ``(n, 3)`` (projected orthogonally)."""
        origin, u, v = self.basis()
        d = np.asarray(points, dtype=np.float64) - origin
        return np.stack([d @ u, d @ v], axis=1)

    def from_2d(self, coords, lift=0.0):
        """Points ``(n, 3)`` on the plane (raised by ``lift`` along the normal) from ``coords`` ``(n, 2)``."""
        origin, u, v = self.basis()
        c = np.asarray(coords, dtype=np.float64)
        return origin + lift * self.normal + c[:, :1] * u + c[:, 1:2] * v


@dataclass(frozen=True)
class Light:
    """A light as the shadow algorithms see it.

    ``kind`` is ``'SUN'`` (a light at infinity; ``vector`` is the unit direction *towards*
    the light, the lesson's L) or ``'POINT'`` (``vector`` is the position).  Spot lights
    are point lights for shadow purposes.
    """

    kind: str
    vector: np.ndarray

    @staticmethod
    def sun(direction_to_light):
        d = np.asarray(direction_to_light, dtype=np.float64)
        length = np.linalg.norm(d)
        if not np.isfinite(length) or length <= TOL.zero:
            raise DegenerateInputError("The sun's direction has zero length.")
        return Light("SUN", d / length)

    @staticmethod
    def point(position):
        p = np.asarray(position, dtype=np.float64)
        if not np.all(np.isfinite(p)):
            raise DegenerateInputError("The light's position is not a finite point.")
        return Light("POINT", p)

    @property
    def homogeneous(self):
        """``(x, y, z, w)`` with ``w = 0`` for a sun and ``1`` for a point light, ``(4,)``."""
        return np.append(self.vector, 0.0 if self.kind == "SUN" else 1.0)

    def directions_to_light(self, points):
        """Unit vectors ``(n, 3)`` from ``points`` ``(n, 3)`` towards the light (zero where a point is on it)."""
        points = np.asarray(points, dtype=np.float64)
        if self.kind == "SUN":
            return np.broadcast_to(self.vector, points.shape).copy()
        d = self.vector - points
        length = np.linalg.norm(d, axis=1, keepdims=True)
        return np.divide(d, length, out=np.zeros_like(d), where=length > TOL.zero)


def bounds(points):
    """The smallest and largest coordinate ``(d,)`` each of ``points`` ``(n, d)``, n > 0.

    Column by column: numpy's reduction down the long axis of an ``(n, 3)`` array
    (``points.min(axis=0)``) is some twenty times slower, and min and max are exact, so
    the result is the same."""
    points = np.asarray(points)
    return np.array([c.min() for c in points.T]), np.array([c.max() for c in points.T])


def scene_scale(vertices):
    """Size of the geometry ``(n, 3)``, its bounding-box diagonal, never below 1e-30."""
    vertices = np.asarray(vertices, dtype=np.float64)
    if len(vertices) == 0:
        return 1.0
    lo, hi = bounds(vertices)
    return max(float(np.linalg.norm(hi - lo)), 1e-30)


def face_normals(vertices, faces):
    """Unnormalised normals ``(m, 3)`` (twice the area) of triangles ``faces`` ``(m, 3)``."""
    tri = vertices[faces]
    return np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])


def check_mesh(vertices, faces, what="mesh"):
    """Validate and convert a triangle mesh; returns ``(vertices (n, 3) float64, faces (m, 3) int64)``."""
    vertices = np.ascontiguousarray(vertices, dtype=np.float64).reshape(-1, 3)
    faces = np.ascontiguousarray(faces, dtype=np.int64).reshape(-1, 3)
    if not np.all(np.isfinite(vertices)):
        raise DegenerateInputError(f"The {what} has vertices that are not finite numbers.")
    if len(faces) and (faces.min() < 0 or faces.max() >= len(vertices)):
        raise DegenerateInputError(f"The {what} has faces that point at missing vertices.")
    return vertices, faces


def _finite(vertices):
    """``vertices`` as ``(n, 3) float64``; NonFiniteError where one is NaN or infinite
    (an SVD of them would not converge)."""
    vertices = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    if not np.all(np.isfinite(vertices)):
        raise NonFiniteError("The mesh has vertices with NaN or infinite coordinates: fix or delete them.")
    return vertices


def fit_plane(vertices, tol: Tolerance = TOL, up=None):
    """Least-squares plane through ``vertices`` ``(n, 3)``.

    The normal is oriented along ``up`` ``(3,)`` when given.  Raises
    :class:`NotPlanarError` when a vertex lies farther than ``tol.planar`` times the
    mesh size from the plane, and :class:`DegenerateInputError` for fewer than three
    distinct points.
    """
    vertices = _finite(vertices)
    scale = scene_scale(vertices)
    if len(vertices) < 3 or scale <= tol.zero:
        raise DegenerateInputError("A plane needs at least three distinct vertices.")
    centre = vertices.mean(axis=0)
    _, singular, vt = np.linalg.svd(vertices - centre, full_matrices=False)
    if singular[1] <= tol.zero * scale * np.sqrt(len(vertices)):
        raise DegenerateInputError("The vertices lie on a line, not on a plane.")
    normal = vt[2]
    if up is not None and normal @ np.asarray(up, dtype=np.float64) < 0:
        normal = -normal
    plane = Plane.from_point_normal(centre, normal)
    deviation = float(np.abs(plane.heights(vertices)).max())
    if deviation > tol.planar * scale:
        raise NotPlanarError(
            f"The mesh is not flat: a vertex is {deviation:.3g} from its best plane "
            f"({deviation / scale:.2%} of its size)."
        )
    return plane


def flat_plane(vertices, tol: Tolerance = TOL):
    """The plane of ``vertices`` ``(n, 3)`` if they are flat (see :func:`fit_plane`), else None.

    A plane through a sample of the vertices is tried first, so that a dense mesh that is
    far from flat costs one pass over its vertices, not a full fit.
    """
    vertices = _finite(vertices)
    if len(vertices) < 3:
        return None
    scale = scene_scale(vertices)
    sample = vertices[:: max(1, len(vertices) // 256)]
    centre = sample.mean(axis=0)
    normal = np.linalg.svd(sample - centre, full_matrices=False)[2][2]
    if np.abs((vertices - centre) @ normal).max() > 10 * tol.planar * scale:
        return None
    try:
        return fit_plane(vertices, tol)
    except (NotPlanarError, DegenerateInputError):
        return None


def winding_number(vertices, faces, point):
    """The generalised winding number of the triangle mesh ``faces`` ``(m, 3)`` of
    ``vertices`` ``(n, 3)`` about ``point`` ``(3,)``: the solid angle its faces span seen
    from the point over 4 pi (Van Oosterom and Strackee).  About 1 inside a closed,
    outward-facing mesh, 0 outside, -1 inside an inward-facing one."""
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if len(faces) == 0:
        return 0.0
    a, b, c = (vertices[faces[:, k]] - np.asarray(point, dtype=np.float64) for k in range(3))
    la, lb, lc = (np.linalg.norm(x, axis=1) for x in (a, b, c))
    numerator = np.einsum("ij,ij->i", a, np.cross(b, c))
    denominator = (la * lb * lc + np.einsum("ij,ij->i", a, b) * lc + np.einsum("ij,ij->i", b, c) * la
                   + np.einsum("ij,ij->i", c, a) * lb)
    return float(2.0 * np.arctan2(numerator, denominator).sum() / (4.0 * np.pi))


def surface_distance(vertices, faces, point):
    """The distance from ``point`` ``(3,)`` to the nearest point of the triangles ``faces``
    ``(m, 3)`` of ``vertices`` ``(n, 3)`` (inf for no faces)."""
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if len(faces) == 0:
        return float("inf")
    p = np.asarray(point, dtype=np.float64)
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    # The nearest point is inside the triangle (its plane's foot) or on one of its sides.
    n = np.cross(b - a, c - a)
    nn = np.einsum("ij,ij->i", n, n)
    ok = nn > 0
    t = np.einsum("ij,ij->i", p - a, n) / np.where(ok, nn, 1.0)
    foot = p - t[:, None] * n

    def inside(x, y, z):
        return np.einsum("ij,ij->i", np.cross(y - x, foot - x), n) >= 0

    interior = ok & inside(a, b, c) & inside(b, c, a) & inside(c, a, b)
    best = np.where(interior, np.abs(t) * np.sqrt(np.where(ok, nn, 0.0)), np.inf)
    for x, y in ((a, b), (b, c), (c, a)):
        d = y - x
        dd = np.einsum("ij,ij->i", d, d)
        s = np.clip(np.einsum("ij,ij->i", p - x, d) / np.where(dd > 0, dd, 1.0), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(x + s[:, None] * d - p, axis=1))
    return float(best.min())
