"""The control period's compiled small-matrix solvers against NumPy/LAPACK on random systems."""

import numpy as np
import pytest

from coopkin._small_linalg import cholesky_solve, solve


@pytest.mark.parametrize("n", [3, 6, 12])
def test_cholesky_solve_and_pivoting_solve_match_lapack(n):
    rng = np.random.default_rng(n)
    J = rng.normal(size=(n, n + 2))
    A = J @ J.T + 1e-3 * np.eye(n)
    b = rng.normal(size=n)
    x = np.linalg.solve(A, b)
    assert np.allclose(cholesky_solve(np.linalg.cholesky(A), b), x, rtol=1e-10, atol=1e-12)
    assert np.allclose(solve(A, b), x, rtol=1e-10, atol=1e-12)


def test_pivoting_solve_refuses_a_singular_matrix():
    with pytest.raises(np.linalg.LinAlgError):
        solve(np.zeros((3, 3)), np.ones(3))
