"""The batched Jacobi singular values against closed forms and LAPACK, for every Jacobian kind and task space."""

import numpy as np
import pytest

from robosculpt.errors import InvalidInput
from robosculpt.model import augment, measures_batch
from robosculpt.model.measures import SPACES


def _orthogonal(rng: np.random.Generator, n: int) -> np.ndarray:
    q, r = np.linalg.qr(rng.standard_normal((n, n)))
    return q * np.sign(np.diag(r))


def _stack(sigma: np.ndarray, rows: int, cols: int, seed: int) -> np.ndarray:
    """Matrices U diag(sigma) V^T (K, rows, cols) with random orthogonal U, V: their singular values are sigma."""
    rng = np.random.default_rng(seed)
    out = np.empty((sigma.shape[0], rows, cols))
    for k, s in enumerate(sigma):
        d = np.zeros((rows, cols))
        d[np.arange(s.size), np.arange(s.size)] = s
        out[k] = _orthogonal(rng, rows) @ d @ _orthogonal(rng, cols).T
    return out


def test_prescribed_singular_values_come_back() -> None:
    rng = np.random.default_rng(4)
    sigma = np.sort(10.0 ** rng.uniform(-6, 1, (500, 6)), axis=1)[:, ::-1]
    J = _stack(sigma, 6, 7, seed=5)
    got = measures_batch(J, "geometric", method="jacobi").sigma
    assert np.abs(got - sigma).max() < 1e-13 * sigma.max()
    assert np.all(np.diff(got, axis=1) <= 0)  # descending


def test_rank_deficient_and_zero_matrices() -> None:
    J = np.zeros((3, 6, 7))
    J[1, :, 2] = [1, 2, 3, 0, 0, 1]  # rank one
    J[2, :, :6] = np.eye(6)  # the seventh column is zero
    m = measures_batch(J, "geometric", method="jacobi")
    assert np.all(m.sigma[0] == 0.0) and m.mu1[0] == 0.0 and m.mu2[0] == 0.0
    assert m.sigma[1, 0] == pytest.approx(np.sqrt(15.0), rel=1e-15) and np.all(m.sigma[1, 1:] == 0.0)
    assert np.allclose(m.sigma[2], 1.0, rtol=1e-15, atol=0) and m.mu3[2] == pytest.approx(1.0)
    aug = measures_batch(J, "augmented", method="jacobi")  # J_aug of the third: [I 0; 0 1]
    assert np.allclose(aug.sigma[2], 1.0, rtol=1e-15) and aug.mu1[2] == pytest.approx(1.0)


@pytest.mark.parametrize("jacobian", ["geometric", "augmented"])
@pytest.mark.parametrize("space", list(SPACES))
@pytest.mark.parametrize("joints", [1, 3, 6, 7, 9])
def test_agrees_with_lapack_for_every_shape(jacobian: str, space: str, joints: int) -> None:
    """Any count of matrices (not a multiple of the kernel's 64 lanes), rows fewer or more than joints."""
    J = np.random.default_rng(joints).standard_normal((131, 6, joints))
    lapack = measures_batch(J, jacobian, space, method="lapack")
    jacobi = measures_batch(J, jacobian, space, method="jacobi")
    assert jacobi.sigma.shape == lapack.sigma.shape
    rows = J[:, SPACES[space]]
    M = augment(rows) if jacobian == "augmented" else rows
    assert jacobi.sigma.shape[1] == min(M.shape[1:])
    scale = lapack.sigma[:, :1]
    assert np.abs(jacobi.sigma - lapack.sigma).max() < 1e-13 * scale.max()
    assert np.allclose(jacobi.mu1, lapack.mu1, rtol=1e-12, atol=1e-300)
    assert np.allclose(jacobi.mu2, lapack.mu2, rtol=1e-10, atol=1e-15)


def test_graded_columns_keep_their_small_singular_values_to_relative_accuracy() -> None:
    """J = B D, B well conditioned (6x6), D = diag(1 .. 1e-12): |det J| = |det B| prod(d) exactly.

    One-sided Jacobi is accurate relative to each singular value for column-scaled matrices
    (Demmel and Veselic 1992), so prod(sigma), over twelve orders of magnitude of sigma, matches
    the exact determinant to ~1e-13.
    """
    rng = np.random.default_rng(9)
    B = np.eye(6) + 0.1 * rng.standard_normal((6, 6))
    d = np.logspace(0, -12, 6)
    J = (B * d)[None]
    exact = abs(np.linalg.det(B)) * np.prod(d)
    jacobi = measures_batch(J, "geometric", method="jacobi")
    assert jacobi.mu1[0] == pytest.approx(exact, rel=1e-12)
    assert jacobi.mu3[0] < 1e-11


def test_refuses_a_non_finite_jacobian() -> None:
    J = np.ones((4, 6, 7))
    J[2, 1, 3] = np.nan
    with pytest.raises(InvalidInput, match=r"jacobian\[2\]"):
        measures_batch(J, "augmented", method="jacobi")
    with pytest.raises(InvalidInput, match="method"):
        measures_batch(J, "augmented", method="qr")


@pytest.mark.parametrize("scale", [1e-150, 1e-30, 1e30, 1e160])
def test_entries_far_from_one_neither_overflow_nor_underflow(scale: float) -> None:
    J = np.random.default_rng(2).standard_normal((70, 6, 7))
    ref = measures_batch(J, "geometric", method="jacobi").sigma
    with np.errstate(over="ignore"):  # mu1 = prod(sigma) of the largest is inf; the sigmas are not
        got = measures_batch(J * scale, "geometric", method="jacobi").sigma
    assert np.allclose(got / scale, ref, rtol=1e-14, atol=0)
