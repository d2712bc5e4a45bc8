"""Compiled (numba) kernels of the cooperative task space (:mod:`coopkin.coopspace`): the arms' world
Jacobians with their manipulability, the task variables and Jacobians, the two-level prioritized
damped solve, and the grasp errors of a team step. One team step is two calls: :func:`measure`
(everything the arms' state gives) and :func:`command` (the joint speeds for a reference)."""

from __future__ import annotations

import numpy as np
from numba import njit

from ._small_linalg import gram, matmul, matvec, solve, tmatvec
from .kinematics._kernels import fk_jacobian, pose_error_sin, vee_of_product
from .kinematics._path_kernel import _abs_det6


@njit(cache=True)
def world_jacobians(d, a, alpha, offset, T_flange_tool, qs, R_bases, frames, J_base, J_world,
                    w):  # pragma: no cover - compiled
    """Per arm i: J_base[i] (base axes), J_world[i] = blkdiag(R_i, R_i) J_base[i], w[i] = |det J|
    (= sqrt(det J J^T), Yoshikawa's measure of a 6-joint arm)."""
    for i in range(qs.shape[0]):
        fk_jacobian(d[i], a[i], alpha[i], offset[i], T_flange_tool[i], qs[i], frames[i], J_base[i])
        R = R_bases[i]
        for r in range(3):
            for c in range(J_base.shape[2]):
                s_v = 0.0
                s_w = 0.0
                for k in range(3):
                    s_v += R[r, k] * J_base[i, k, c]
                    s_w += R[r, k] * J_base[i, 3 + k, c]
                J_world[i, r, c] = s_v
                J_world[i, 3 + r, c] = s_w
        w[i] = _abs_det6(J_base[i])


@njit(cache=True)
def implied_objects(T_world_tcps, sticks, out):  # pragma: no cover - compiled
    """out[i] = T_world_tcp_i (T_object_tcp_i)^-1 for every arm (eq. 4.7 per arm)."""
    for m in range(T_world_tcps.shape[0]):
        T, S, T_o = T_world_tcps[m], sticks[m], out[m]
        for i in range(3):
            for j in range(3):
                s = 0.0
                for k in range(3):
                    s += T[i, k] * S[j, k]
                T_o[i, j] = s
        for i in range(3):
            s = 0.0
            for k in range(3):
                s += T_o[i, k] * S[k, 3]
            T_o[i, 3] = T[i, 3] - s
            T_o[3, i] = 0.0
        T_o[3, 3] = 1.0


@njit(cache=True)
def _polar_rotation(A, out):  # pragma: no cover - compiled
    """out = the rotation nearest to A (3 x 3, det A > 0) in the Frobenius norm, A's orthogonal polar
    factor, by Newton's iteration X <- (X + X^-T) / 2 (quadratic convergence; a mean of nearly equal
    rotations needs 2-3 steps); False when det A <= 0 or it does not converge (use the SVD)."""
    X = A.copy()
    for _ in range(30):
        c00 = X[1, 1] * X[2, 2] - X[1, 2] * X[2, 1]  # cofactors: X^-T = cof(X) / det X
        c01 = X[1, 2] * X[2, 0] - X[1, 0] * X[2, 2]
        c02 = X[1, 0] * X[2, 1] - X[1, 1] * X[2, 0]
        c10 = X[0, 2] * X[2, 1] - X[0, 1] * X[2, 2]
        c11 = X[0, 0] * X[2, 2] - X[0, 2] * X[2, 0]
        c12 = X[0, 1] * X[2, 0] - X[0, 0] * X[2, 1]
        c20 = X[0, 1] * X[1, 2] - X[0, 2] * X[1, 1]
        c21 = X[0, 2] * X[1, 0] - X[0, 0] * X[1, 2]
        c22 = X[0, 0] * X[1, 1] - X[0, 1] * X[1, 0]
        det = X[0, 0] * c00 + X[0, 1] * c01 + X[0, 2] * c02
        if not det > 0.0:
            return False
        C = ((c00, c01, c02), (c10, c11, c12), (c20, c21, c22))
        change = 0.0
        for i in range(3):
            for j in range(3):
                x = 0.5 * (X[i, j] + C[i][j] / det)
                change = max(change, abs(x - X[i, j]))
                X[i, j] = x
        if change <= 1e-15:
            out[:3, :3] = X
            return True
    return False


@njit(cache=True)
def mean_pose(T, out):  # pragma: no cover - compiled
    """out = mean of the poses T (M, 4, 4): average position, chordal mean rotation (the nearest
    rotation to the sum: its polar factor, by SVD where Newton's iteration does not apply)."""
    M = T.shape[0]
    R = np.zeros((3, 3))
    for i in range(3):
        p = 0.0
        for m in range(M):
            p += T[m, i, 3]
            for j in range(3):
                R[i, j] += T[m, i, j]
        out[i, 3] = p / M
    if not _polar_rotation(R / M, out):
        U, _, Vt = np.linalg.svd(R)
        if np.linalg.det(U @ Vt) < 0.0:
            for i in range(3):
                U[i, 2] = -U[i, 2]
        out[:3, :3] = U @ Vt
    out[3, :3] = 0.0
    out[3, 3] = 1.0


@njit(cache=True)
def task_variables(T_world_tcps, sticks, T_objects, T_object, e_relative):  # pragma: no cover - compiled
    """Implied object poses, their mean and the relative errors (p_1 - p_i, vee(R_1 R_i^T)) of arms
    2..M with respect to arm 1."""
    implied_objects(T_world_tcps, sticks, T_objects)
    mean_pose(T_objects, T_object)
    for i in range(1, T_objects.shape[0]):
        for k in range(3):
            e_relative[i - 1, k] = T_objects[0, k, 3] - T_objects[i, k, 3]
        vee_of_product(T_objects[0, :3, :3], T_objects[i, :3, :3], e_relative[i - 1], 3)


@njit(cache=True)
def object_twist_maps(T_world_tcps, T_objects, G):  # pragma: no cover - compiled
    """G[i] = G_i^-1 = [[I, [r_i]x], [0, I]] with r_i from the implied object origin to the TCP."""
    for m in range(T_world_tcps.shape[0]):
        G[m] = 0.0
        for k in range(6):
            G[m, k, k] = 1.0
        x = T_world_tcps[m, 0, 3] - T_objects[m, 0, 3]
        y = T_world_tcps[m, 1, 3] - T_objects[m, 1, 3]
        z = T_world_tcps[m, 2, 3] - T_objects[m, 2, 3]
        G[m, 0, 4], G[m, 0, 5] = -z, y
        G[m, 1, 3], G[m, 1, 5] = z, -x
        G[m, 2, 3], G[m, 2, 4] = -y, x


@njit(cache=True)
def task_jacobians(J_world, G, J_a, J_r):  # pragma: no cover - compiled
    """J_a = (1/M) [A_1 .. A_M] and J_r (rows i = 2..M: -A_1 in arm 1's columns, A_i in arm i's),
    A_i = G_i^-1 J_i."""
    M = J_world.shape[0]
    n = J_world.shape[2]
    J_r[:] = 0.0
    for m in range(M):
        for r in range(6):
            for c in range(n):
                s = 0.0
                for k in range(6):
                    s += G[m, r, k] * J_world[m, k, c]
                J_a[r, n * m + c] = s / M
                if m == 0:
                    for i in range(1, M):
                        J_r[6 * (i - 1) + r, c] = -s
                else:
                    J_r[6 * (m - 1) + r, n * m + c] = s


@njit(cache=True)
def measure(d, a, alpha, offset, T_flange_tool, qs, R_bases, T_world_tcps, sticks, frames, J_base, J_world,
            w, T_objects, T_object, e_relative, G, J_a, J_r):  # pragma: no cover - compiled
    """Everything a team step takes from the arms' state: the Jacobians and manipulabilities, the
    task variables, the twist maps and the task Jacobians."""
    world_jacobians(d, a, alpha, offset, T_flange_tool, qs, R_bases, frames, J_base, J_world, w)
    task_variables(T_world_tcps, sticks, T_objects, T_object, e_relative)
    object_twist_maps(T_world_tcps, T_objects, G)
    task_jacobians(J_world, G, J_a, J_r)


@njit(cache=True)
def _damped_apply(J, x, lam2):  # pragma: no cover - compiled
    """J^T (J J^T + lam2 I)^-1 x; NaN when singular."""
    A = gram(J)
    for k in range(A.shape[0]):
        A[k, k] += lam2
    return tmatvec(J, solve(A, x))


#: Smallest ratio of the Cholesky pivots of J_r J_r^T (the ratio of J_r's singular values, roughly)
#: for which the null-space projector is formed from J_r J_r^T; below it, from the SVD of J_r.
_CHOLESKY_RATIO = 1e-3


@njit(cache=True)
def null_space_projector(J):  # pragma: no cover - compiled
    """N = I - J^+ J, the exact projector on the null space of J (m x n, m <= n). A well-conditioned
    J (full row rank) gives N = I - J^T (J J^T)^-1 J by Cholesky; otherwise the SVD gives its row
    space, keeping the singular values above 1e-9 of the largest."""
    m, n = J.shape
    A = gram(J)
    L = np.zeros((m, m))
    ok = True
    for j in range(m):  # Cholesky A = L L^T, stopped at a pivot too small against the first
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0 or (j > 0 and np.sqrt(s) < _CHOLESKY_RATIO * L[0, 0]):
            ok = False
            break
        L[j, j] = np.sqrt(s)
        for i in range(j + 1, m):
            t = A[i, j]
            for k in range(j):
                t -= L[i, k] * L[j, k]
            L[i, j] = t / L[j, j]
    if ok:
        X = np.empty((m, n))  # X = L^-1 J: N = I - X^T X
        for c in range(n):
            for i in range(m):
                t = J[i, c]
                for k in range(i):
                    t -= L[i, k] * X[k, c]
                X[i, c] = t / L[i, i]
        V = X
    else:
        _, s, Vt = np.linalg.svd(J)
        tol = 1e-9 * max(s.max(), 1e-12)
        rank = 0
        for v in s:
            if v > tol:
                rank += 1
        V = np.ascontiguousarray(Vt[:rank])
    N = -gram(np.ascontiguousarray(V.T))
    for k in range(n):
        N[k, k] += 1.0
    return N


@njit(cache=True)
def prioritized_solve(J_r, xd_r, J_a, xd_a, lam2_r, lam2_a):  # pragma: no cover - compiled
    """Relative task first (inverse damped by lam2_r), absolute in its exact null space (damped by
    lam2_a)."""
    qd = _damped_apply(J_r, xd_r, lam2_r)
    JaN = matmul(J_a, null_space_projector(J_r))
    return qd + _damped_apply(JaN, xd_a - matvec(J_a, qd), lam2_a)


@njit(cache=True)
def command(G, J_a, J_r, e_relative, R_object, T_object, T_object_d, twist_object_d, stick_rates, kp_a, kp_r,
            lam2_r, lam2_a, e_absolute, qd):  # pragma: no cover - compiled
    """Joint speeds qd (M, n) of the prioritized solve for the object reference (pose, twist) from the
    task Jacobians and relative errors, the absolute task closed on ``T_object``; ``stick_rates``
    (M, 3) [object frame] map to world axes by ``R_object`` (the arms' own estimate). Writes the
    absolute error into ``e_absolute``; returns False when the command is not finite."""
    M = G.shape[0]
    Gc = np.zeros((M, 6))
    c = np.empty(3)
    for m in range(M):
        for i in range(3):
            s = 0.0
            for k in range(3):
                s += stick_rates[m, k] * R_object[i, k]
            c[i] = s
        for r in range(6):
            s = 0.0
            for k in range(3):
                s += G[m, r, k] * c[k]
            Gc[m, r] = s
    for k in range(3):
        e_absolute[k] = T_object_d[k, 3] - T_object[k, 3]
    vee_of_product(T_object_d[:3, :3], T_object[:3, :3], e_absolute, 3)
    xd_a = np.empty(6)
    for r in range(6):
        s = 0.0
        for m in range(M):
            s += Gc[m, r]
        xd_a[r] = twist_object_d[r] + kp_a * e_absolute[r] + s / M
    xd_r = np.empty(6 * (M - 1))
    for i in range(1, M):
        for r in range(6):
            xd_r[6 * (i - 1) + r] = kp_r * e_relative[i - 1, r] + Gc[i, r] - Gc[0, r]
    out = prioritized_solve(J_r, xd_r, J_a, xd_a, lam2_r, lam2_a)
    n = qd.shape[1]
    finite = True
    for m in range(M):
        for j in range(n):
            qd[m, j] = out[n * m + j]
            finite = finite and np.isfinite(out[n * m + j])
    return finite


@njit(cache=True)
def grasp_errors(T_object_d, sticks, T_base_worlds, T_base_tcps, out):  # pragma: no cover - compiled
    """Each arm's pose error (eq. 5.28, base frame) against its grasp of the reference object pose:
    the target T_base_world_i T_object_d S_i."""
    T_w = np.empty((4, 4))
    T_d = np.empty((4, 4))
    for m in range(sticks.shape[0]):
        for i in range(4):
            for j in range(4):
                s = 0.0
                for k in range(4):
                    s += T_object_d[i, k] * sticks[m, k, j]
                T_w[i, j] = s
        for i in range(4):
            for j in range(4):
                s = 0.0
                for k in range(4):
                    s += T_base_worlds[m, i, k] * T_w[k, j]
                T_d[i, j] = s
        pose_error_sin(T_d, T_base_tcps[m], out[m])


@njit(cache=True)
def damping(lambda0, w0, w):  # pragma: no cover - compiled
    """lambda(w) of eq. 5.12: lambda0 (1 - w / w0)^2 below w0, else 0."""
    return lambda0 * (1.0 - w / w0) ** 2 if w < w0 else 0.0


@njit(cache=True)
def relative_manipulability(J_r):  # pragma: no cover - compiled
    """w_r = det(J_r J_r^T)^(1/(2(M-1))) of the relative task Jacobian (6(M-1), 6M)."""
    n = J_r.shape[0] // 6
    return max(np.linalg.det(gram(J_r)), 0.0) ** (1.0 / (2 * n))
