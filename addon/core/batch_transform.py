"""Many objects' points to world space in one compiled pass (issue 17: scenes of thousands
of small objects, whose per-object numpy calls cost more than the arithmetic)."""
import numpy as np

from . import jit


def transform_owned(matrices, points, source, counts):
    """Each object's points through its own affine matrix, all objects in one pass.

    Parameters
    ----------
    matrices : (k, 3, 4) float64
        Each object's matrix (the upper three rows of its 4 x 4).
    points : (p, 3) float32 or float64
        Object-space points of all the meshes (shared meshes once).
    source : (k,) int64
        Where each object's points start in ``points``.
    counts : (k,) int64
        How many points each object has.

    Returns
    -------
    (sum(counts), 3) float64
        Object after object; each coordinate summed as ``x m0 + y m1 + z m2 + m3`` on
        float64, as :func:`addon.core.projection.apply_homogeneous` sums it, so the same
        bits as that call per object.
    """
    matrices = np.ascontiguousarray(matrices, dtype=np.float64).reshape(-1, 3, 4)
    source = np.ascontiguousarray(source, dtype=np.int64)
    counts = np.ascontiguousarray(counts, dtype=np.int64)
    start = np.cumsum(counts) - counts
    out = np.empty((int(counts.sum()), 3))
    if len(counts):
        _owned(matrices, np.ascontiguousarray(points).reshape(-1, 3), source, counts, start, out)
    return out


@jit.kernel
def _owned(matrices, points, source, counts, start, out):
    for k in range(len(counts)):
        m = matrices[k]
        s, o = source[k], start[k]
        for i in range(counts[k]):
            x, y, z = np.float64(points[s + i, 0]), np.float64(points[s + i, 1]), np.float64(points[s + i, 2])
            for r in range(3):
                out[o + i, r] = x * m[r, 0] + y * m[r, 1] + z * m[r, 2] + m[r, 3]


def inverses3(m):
    """Closed-form inverses ``(k, 3, 3)`` and determinants ``(k,)`` of matrices ``(k, 3, 3)``,
    each the same bits as :func:`addon.core.projection.inverse` and ``determinant`` give
    (the same products and sums, elementwise); a singular one's inverse is left inf/nan
    for the caller to refuse."""
    m = np.asarray(m, dtype=np.float64).reshape(-1, 3, 3)
    a, b, c = m[:, 0], m[:, 1], m[:, 2]

    def cross(u, v):
        return np.stack([u[:, 1] * v[:, 2] - u[:, 2] * v[:, 1], u[:, 2] * v[:, 0] - u[:, 0] * v[:, 2],
                         u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]], axis=1)
    r0, r1, r2 = cross(b, c), cross(c, a), cross(a, b)
    det = a[:, 0] * r0[:, 0] + a[:, 1] * r0[:, 1] + a[:, 2] * r0[:, 2]
    adj = np.stack([r0, r1, r2], axis=2)  # np.array(rows).T: the rows as columns
    with np.errstate(divide="ignore", invalid="ignore"):
        return adj / det[:, None, None], det


def rows_times(n, m):
    """``n @ m`` for rows ``n`` ``(..., 3)`` and matrices ``m`` ``(..., 3, 3)`` (broadcast),
    as three products and two sums per entry, in the same order for one matrix or many
    (a matrix product's order depends on its shapes, so per-object and batched results
    would differ in the last bits)."""
    return n[..., 0, None] * m[..., 0, :] + n[..., 1, None] * m[..., 1, :] + n[..., 2, None] * m[..., 2, :]
