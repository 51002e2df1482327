"""Closed-form 3x3 and 4x4 inverses (addon.core.projection.inverse) against LAPACK's."""
import numpy as np
import pytest

from addon.core.projection import determinant, inverse


def test_inverse_matches_lapack_on_random_and_projection_matrices():
    rng = np.random.default_rng(3)
    near, far = 0.1, 1000.0
    persp = np.array([[1.7, 0, 0, 0], [0, 2.1, 0, 0],
                      [0, 0, -(far + near) / (far - near), -2 * far * near / (far - near)], [0, 0, -1, 0]])
    cases = [rng.normal(size=(n, n)) for n in (3, 4) for _ in range(50)] + [persp, persp @ rng.normal(size=(4, 4))]
    for m in cases:
        ours = inverse(m)
        assert ours.shape == m.shape and ours.dtype == np.float64
        np.testing.assert_allclose(ours @ m, np.eye(len(m)), atol=1e-9 * np.linalg.cond(m))
        np.testing.assert_allclose(ours, np.linalg.inv(m), rtol=1e-8, atol=1e-10 * np.abs(np.linalg.inv(m)).max())
        if len(m) == 3:
            assert determinant(m) == pytest.approx(np.linalg.det(m), rel=1e-10)


def test_singular_and_wrong_shapes_raise():
    with pytest.raises(np.linalg.LinAlgError):
        inverse(np.ones((3, 3)))
    with pytest.raises(np.linalg.LinAlgError):
        inverse(np.diag([1.0, 1.0, 1.0, 0.0]))
    with pytest.raises(ValueError):
        inverse(np.eye(2))


def test_apply_homogeneous_kernel_gives_numpys_bits():
    from addon.core.projection import apply_homogeneous
    rng = np.random.default_rng(5)
    points = rng.normal(size=(20_000, 3)) * 10.0 ** rng.uniform(-4, 4, size=(20_000, 1))
    for rows in (3, 4):
        m = rng.normal(size=(rows, 4))
        x, y, z = points[:, 0], points[:, 1], points[:, 2]
        expected = np.stack([x * r[0] + y * r[1] + z * r[2] + r[3] for r in m], axis=1)
        for given in (points, np.asfortranarray(points), np.column_stack([points, np.ones(len(points))])):
            assert np.array_equal(apply_homogeneous(m, given), expected)
        # Small inputs take a one-thread kernel: the same bits.
        for n in (0, 1, 7, 4095):
            assert np.array_equal(apply_homogeneous(m, points[:n]), expected[:n])
