"""Batched SE(3) helpers for particles: exponential perturbations and averaging without Euler
angles, in compiled code (numba): SciPy's ``Rotation`` costs 0.06-0.3 ms per call on this machine
even for one matrix, and the tracker makes several such calls per frame."""

from __future__ import annotations

import numpy as np
from numba import njit


def so3_exp(w: np.ndarray) -> np.ndarray:
    """Rotation matrices (N, 3, 3) of rotation vectors (N, 3) (Rodrigues' formula)."""
    w = np.ascontiguousarray(w, dtype=np.float64)
    out = np.empty((w.shape[0], 3, 3))
    for_each_exp(w, out)
    return out


def so3_log(R: np.ndarray) -> np.ndarray:
    """Rotation vectors (N, 3), angle in [0, pi], of rotation matrices (N, 3, 3) (through
    :func:`quaternions`: 2 atan2(|v|, w) along v)."""
    return _log_kernel(np.ascontiguousarray(R, dtype=np.float64))


def quaternions(R: np.ndarray) -> np.ndarray:
    """Unit quaternions (N, 4) (w, x, y, z), w >= 0 (the package's convention, :mod:`coopkin.spatial`),
    of rotation matrices (N, 3, 3): Shepperd's method, from the largest of the trace and the
    diagonal, so it stays exact near a half turn."""
    return _quaternion_kernel(np.ascontiguousarray(R, dtype=np.float64))


def mean_rotation(R: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Weighted rotation average: the dominant eigenvector of sum w q q^T (Markley et al. 2007),
    quaternions in the package's convention (:mod:`coopkin.spatial`)."""
    R = np.ascontiguousarray(R, dtype=np.float64)
    return _mean_kernel(R, np.ascontiguousarray(weights, dtype=np.float64))


def rotation_angles(R: np.ndarray) -> np.ndarray:
    """Rotation angles [rad] of rotation matrices (N, 3, 3)."""
    return np.arccos(np.clip((np.trace(R, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0))


@njit(cache=True)
def rodrigues(x0, x1, x2, out):  # pragma: no cover - compiled
    """The rotation matrix of the rotation vector (x0, x1, x2) into ``out`` (3, 3)."""
    th = np.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
    if th < 1e-12:
        # First order: exact to rounding below 1e-12 rad.
        out[0, 0], out[0, 1], out[0, 2] = 1.0, -x2, x1
        out[1, 0], out[1, 1], out[1, 2] = x2, 1.0, -x0
        out[2, 0], out[2, 1], out[2, 2] = -x1, x0, 1.0
        return
    k0, k1, k2 = x0 / th, x1 / th, x2 / th
    s, c = np.sin(th), 1.0 - np.cos(th)
    out[0, 0] = 1.0 - c * (k1 * k1 + k2 * k2)
    out[1, 1] = 1.0 - c * (k0 * k0 + k2 * k2)
    out[2, 2] = 1.0 - c * (k0 * k0 + k1 * k1)
    out[0, 1] = -s * k2 + c * k0 * k1
    out[1, 0] = s * k2 + c * k0 * k1
    out[0, 2] = s * k1 + c * k0 * k2
    out[2, 0] = -s * k1 + c * k0 * k2
    out[1, 2] = -s * k0 + c * k1 * k2
    out[2, 1] = s * k0 + c * k1 * k2


@njit(cache=True)
def for_each_exp(w, out):  # pragma: no cover - compiled
    """:func:`rodrigues` of each row of ``w`` (N, 3) into ``out`` (N, 3, 3)."""
    for k in range(w.shape[0]):
        rodrigues(w[k, 0], w[k, 1], w[k, 2], out[k])


@njit(cache=True)
def _quaternion(r, q):  # pragma: no cover - compiled
    """Shepperd's quaternion (w >= 0, unit) of the rotation matrix r (3, 3) into q (4,)."""
    tr = r[0, 0] + r[1, 1] + r[2, 2]
    if tr >= r[0, 0] and tr >= r[1, 1] and tr >= r[2, 2]:
        s = 2.0 * np.sqrt(max(1.0 + tr, 1e-300))
        w, x, y, z = 0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s
    elif r[0, 0] >= r[1, 1] and r[0, 0] >= r[2, 2]:
        s = 2.0 * np.sqrt(max(1.0 + r[0, 0] - r[1, 1] - r[2, 2], 1e-300))
        w, x, y, z = (r[2, 1] - r[1, 2]) / s, 0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s
    elif r[1, 1] >= r[2, 2]:
        s = 2.0 * np.sqrt(max(1.0 + r[1, 1] - r[0, 0] - r[2, 2], 1e-300))
        w, x, y, z = (r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s
    else:
        s = 2.0 * np.sqrt(max(1.0 + r[2, 2] - r[0, 0] - r[1, 1], 1e-300))
        w, x, y, z = (r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s
    m = np.sqrt(w * w + x * x + y * y + z * z)
    if w < 0.0:
        m = -m
    q[0], q[1], q[2], q[3] = w / m, x / m, y / m, z / m


@njit(cache=True)
def _quaternion_kernel(R):  # pragma: no cover - compiled
    q = np.empty((R.shape[0], 4))
    for k in range(R.shape[0]):
        _quaternion(R[k], q[k])
    return q


@njit(cache=True)
def log_into(r, q, out):  # pragma: no cover - compiled
    """The rotation vector of the rotation matrix r (3, 3) into ``out`` (3,); q (4,) is scratch."""
    _quaternion(r, q)
    s = np.sqrt(q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    # 2 atan2(s, w) / s -> 2 as s -> 0 (w -> 1).
    f = 2.0 * np.arctan2(s, q[0]) / s if s > 1e-12 else 2.0
    out[0], out[1], out[2] = f * q[1], f * q[2], f * q[3]


@njit(cache=True)
def _log_kernel(R):  # pragma: no cover - compiled
    out = np.empty((R.shape[0], 3))
    q = np.empty(4)
    for k in range(R.shape[0]):
        log_into(R[k], q, out[k])
    return out


@njit(cache=True)
def _mean_kernel(R, weights):  # pragma: no cover - compiled
    M = np.zeros((4, 4))
    q = np.empty(4)
    for k in range(R.shape[0]):
        _quaternion(R[k], q)
        for i in range(4):
            for j in range(4):
                M[i, j] += weights[k] * q[i] * q[j]
    _, vecs = np.linalg.eigh(M)
    w, x, y, z = vecs[0, 3], vecs[1, 3], vecs[2, 3], vecs[3, 3]
    n2 = w * w + x * x + y * y + z * z
    out = np.empty((3, 3))
    out[0, 0] = 1.0 - 2.0 * (y * y + z * z) / n2
    out[1, 1] = 1.0 - 2.0 * (x * x + z * z) / n2
    out[2, 2] = 1.0 - 2.0 * (x * x + y * y) / n2
    out[0, 1] = 2.0 * (x * y - w * z) / n2
    out[1, 0] = 2.0 * (x * y + w * z) / n2
    out[0, 2] = 2.0 * (x * z + w * y) / n2
    out[2, 0] = 2.0 * (x * z - w * y) / n2
    out[1, 2] = 2.0 * (y * z - w * x) / n2
    out[2, 1] = 2.0 * (y * z + w * x) / n2
    return out
