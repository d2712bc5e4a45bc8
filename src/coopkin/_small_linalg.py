"""Compiled (numba) dense linear algebra for the control period's small matrices (4 x 4 to 12 x 12):
plain loops instead of BLAS/LAPACK calls, whose per-call overhead and cold code cost more than the
arithmetic at these sizes (measured: benchmarks/bench_carry.py)."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def matmul(A, B):  # pragma: no cover - compiled
    """A @ B."""
    n, m, p = A.shape[0], A.shape[1], B.shape[1]
    out = np.zeros((n, p))
    for i in range(n):
        for k in range(m):
            a = A[i, k]
            for j in range(p):
                out[i, j] += a * B[k, j]
    return out


@njit(cache=True)
def matvec(A, x):  # pragma: no cover - compiled
    """A @ x."""
    out = np.zeros(A.shape[0])
    for i in range(A.shape[0]):
        s = 0.0
        for k in range(A.shape[1]):
            s += A[i, k] * x[k]
        out[i] = s
    return out


@njit(cache=True)
def gram(A):  # pragma: no cover - compiled
    """A @ A.T."""
    n, m = A.shape
    out = np.empty((n, n))
    for i in range(n):
        for j in range(i, n):
            s = 0.0
            for k in range(m):
                s += A[i, k] * A[j, k]
            out[i, j] = s
            out[j, i] = s
    return out


@njit(cache=True)
def tmatvec(A, x):  # pragma: no cover - compiled
    """A.T @ x."""
    out = np.zeros(A.shape[1])
    for k in range(A.shape[0]):
        xk = x[k]
        for j in range(A.shape[1]):
            out[j] += A[k, j] * xk
    return out


@njit(cache=True)
def solve(A, b):  # pragma: no cover - compiled
    """x with A x = b (A square) by Gaussian elimination with partial pivoting; raises LinAlgError
    when A is singular."""
    n = A.shape[0]
    M = A.copy()
    x = b.copy()
    for c in range(n):
        p = c
        for r in range(c + 1, n):
            if abs(M[r, c]) > abs(M[p, c]):
                p = r
        if M[p, c] == 0.0:
            raise np.linalg.LinAlgError("Matrix is singular to machine precision.")
        if p != c:
            for k in range(n):
                M[c, k], M[p, k] = M[p, k], M[c, k]
            x[c], x[p] = x[p], x[c]
        for r in range(c + 1, n):
            f = M[r, c] / M[c, c]
            for k in range(c, n):
                M[r, k] -= f * M[c, k]
            x[r] -= f * x[c]
    for c in range(n - 1, -1, -1):
        s = x[c]
        for k in range(c + 1, n):
            s -= M[c, k] * x[k]
        x[c] = s / M[c, c]
    return x


@njit(cache=True)
def cholesky_solve(L, b):  # pragma: no cover - compiled
    """x with L L^T x = b for a lower-triangular L with a positive diagonal (forward, then back
    substitution)."""
    n = b.size
    y = np.empty(n)
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * y[k]
        y[i] = s / L[i, i]
    x = np.empty(n)
    for i in range(n - 1, -1, -1):
        s = y[i]
        for k in range(i + 1, n):
            s -= L[k, i] * x[k]
        x[i] = s / L[i, i]
    return x
