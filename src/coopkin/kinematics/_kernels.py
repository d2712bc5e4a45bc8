"""Compiled (numba) kernels behind forward kinematics and the Jacobians; pure array in, array out."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, fastmath=False)
def dh_frames(d, a, alpha, offset, T_flange_tool, q, out):  # pragma: no cover - compiled
    """Write T_base_i for i = 0..n (base .. flange) and the tool frame into out[(n + 2), 4, 4]."""
    n = q.shape[0]
    for r in range(4):  # the base frame: identity
        for c in range(4):
            out[0, r, c] = 1.0 if r == c else 0.0
    for j in range(n):
        th = q[j] + offset[j]
        ct, st = np.cos(th), np.sin(th)
        ca, sa = np.cos(alpha[j]), np.sin(alpha[j])
        P = out[j]
        C = out[j + 1]
        for r in range(3):
            p0, p1, p2 = P[r, 0], P[r, 1], P[r, 2]
            x = p0 * ct + p1 * st
            y = -p0 * st + p1 * ct
            C[r, 0] = x
            C[r, 1] = y * ca + p2 * sa
            C[r, 2] = -y * sa + p2 * ca
            C[r, 3] = P[r, 3] + p2 * d[j] + x * a[j]
        C[3, 0] = 0.0
        C[3, 1] = 0.0
        C[3, 2] = 0.0
        C[3, 3] = 1.0
    F, T = out[n], out[n + 1]  # the tool: flange @ T_flange_tool
    for r in range(4):
        for c in range(4):
            x = 0.0
            for k in range(4):
                x += F[r, k] * T_flange_tool[k, c]
            T[r, c] = x


@njit(cache=True)
def geometric_jacobian_from_frames(frames, J):  # pragma: no cover - compiled
    """J[6, n] at the tool point (last frame) in base coordinates: [z x (p - o); z] per joint."""
    n = J.shape[1]
    pe = frames[n + 1, :3, 3]
    for j in range(n):
        z = frames[j, :3, 2]
        r = pe - frames[j, :3, 3]
        J[0, j] = z[1] * r[2] - z[2] * r[1]
        J[1, j] = z[2] * r[0] - z[0] * r[2]
        J[2, j] = z[0] * r[1] - z[1] * r[0]
        J[3, j] = z[0]
        J[4, j] = z[1]
        J[5, j] = z[2]


@njit(cache=True)
def fk_jacobian(d, a, alpha, offset, T_flange_tool, q, frames, J):  # pragma: no cover - compiled
    """Frames and geometric Jacobian in one call (the hot path of a control step)."""
    dh_frames(d, a, alpha, offset, T_flange_tool, q, frames)
    geometric_jacobian_from_frames(frames, J)


@njit(cache=True)
def pose_error_sin(T_d, T, out):  # pragma: no cover - compiled
    """out = (p_d - p, vee(R_d R^T)) = (e_p, u sin(theta)), the error of eqs. 5.25-5.28."""
    for i in range(3):
        out[i] = T_d[i, 3] - T[i, 3]
    vee_of_product(T_d, T, out, 3)


@njit(cache=True)
def vee_of_product(Ra, Rb, out, at):  # pragma: no cover - compiled
    """out[at:at+3] = vee(Ra Rb^T) = u sin(theta) of the rotation from Rb to Ra (only the top-left
    3×3 blocks of Ra and Rb are read, so 4×4 transforms may be passed)."""
    r = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            s = 0.0
            for k in range(3):
                s += Ra[i, k] * Rb[j, k]
            r[i, j] = s
    out[at] = 0.5 * (r[2, 1] - r[1, 2])
    out[at + 1] = 0.5 * (r[0, 2] - r[2, 0])
    out[at + 2] = 0.5 * (r[1, 0] - r[0, 1])
