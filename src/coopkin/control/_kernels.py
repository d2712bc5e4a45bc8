"""Compiled (numba) kernel of the damped least-squares solve with manipulability-based damping."""

from __future__ import annotations

import numpy as np
from numba import njit

from .._small_linalg import cholesky_solve


@njit(cache=True)
def dls_solve(J, v, lambda0, w0, out):  # pragma: no cover - compiled
    """out = J^T (J J^T + lambda^2 I)^-1 v with lambda = lambda0 (1 - w/w0)^2 for w < w0.

    Returns (w, lambda). The system is solved by Cholesky (J J^T + lambda^2 I is SPD whenever
    lambda > 0 or J has full row rank); a rank-deficient undamped system raises.
    """
    m, n = J.shape
    A = J @ J.T
    w = np.sqrt(max(np.linalg.det(A), 0.0))
    lam = lambda0 * (1.0 - w / w0) ** 2 if w < w0 else 0.0
    for i in range(m):
        A[i, i] += lam * lam
    x = cholesky_solve(np.linalg.cholesky(A), v)
    for j in range(n):
        s = 0.0
        for i in range(m):
            s += J[i, j] * x[i]
        out[j] = s
    return w, lam


@njit(cache=True)
def limit_scale(qd, q, qd_prev, q_min, q_max, qd_max, qdd_max, dt, margin, use_pos, use_vel, use_acc,
                out):  # pragma: no cover - compiled
    """Write the limited command into ``out``; returns (scale, direction_kept). See limits.py."""
    n = qd.shape[0]
    s_v = 1.0
    for j in range(n):
        v = qd[j]
        mag = abs(v)
        if mag <= 1e-15:
            continue
        if use_vel:
            s_v = min(s_v, qd_max[j] / mag)
        if use_pos:
            room = max(q_max[j] - margin - q[j], 0.0) if v > 0 else max(q[j] - q_min[j] - margin, 0.0)
            bound = min(np.sqrt(2.0 * qdd_max[j] * room), room / dt)
            s_v = min(s_v, bound / mag)
    s_v = max(s_v, 0.0)
    if not use_acc:
        for j in range(n):
            out[j] = s_v * qd[j]
        return s_v, True
    s_lo, s_hi = 0.0, s_v
    feasible = True
    for j in range(n):
        step = qdd_max[j] * dt
        if abs(qd[j]) > 1e-15:
            a = (qd_prev[j] - step) / qd[j]
            b = (qd_prev[j] + step) / qd[j]
            s_lo = max(s_lo, min(a, b))
            s_hi = min(s_hi, max(a, b))
        elif abs(qd_prev[j]) > step:
            feasible = False
    if feasible and s_lo <= s_hi:
        for j in range(n):
            out[j] = s_hi * qd[j]
        return s_hi, True
    beta = 1.0
    for j in range(n):
        delta = s_v * qd[j] - qd_prev[j]
        if abs(delta) > 1e-15:
            beta = min(beta, qdd_max[j] * dt / abs(delta))
    for j in range(n):
        out[j] = qd_prev[j] + beta * (s_v * qd[j] - qd_prev[j])
    return beta, False


@njit(cache=True)
def team_limit(qd, q, qd_prev, q_min, q_max, qd_max, qdd_max, dt, margin, out, scales):  # pragma: no cover
    """Every arm's command (rows) scaled by the largest factor every arm admits, then each arm limited
    on its own (its acceleration limit may refuse that factor): ``out`` the commands, ``scales``
    each arm's total factor. Every limit is enabled (see limits.py)."""
    M = qd.shape[0]
    common = 1.0
    for i in range(M):
        s, _ = limit_scale(qd[i], q[i], qd_prev[i], q_min[i], q_max[i], qd_max[i], qdd_max[i], dt, margin,
                           True, True, True, out[i])
        common = min(common, s)
    for i in range(M):
        s, _ = limit_scale(common * qd[i], q[i], qd_prev[i], q_min[i], q_max[i], qd_max[i], qdd_max[i], dt,
                           margin, True, True, True, out[i])
        scales[i] = common * s
