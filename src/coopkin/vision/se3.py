"""Batched SE(3) helpers for particles: exponential perturbations and averaging without Euler angles."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from ..spatial import matrix_to_quaternion, quaternion_to_matrix


def so3_exp(w: np.ndarray) -> np.ndarray:
    """Rotation matrices (N, 3, 3) of rotation vectors (N, 3) (SciPy's ``Rotation``, batched)."""
    return Rotation.from_rotvec(w).as_matrix()


def so3_log(R: np.ndarray) -> np.ndarray:
    """Rotation vectors (N, 3) of rotation matrices (N, 3, 3) (SciPy's ``Rotation``, batched)."""
    return Rotation.from_matrix(R).as_rotvec()


def mean_rotation(R: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Weighted rotation average: the dominant eigenvector of sum w q q^T (Markley et al. 2007),
    quaternions in the package's convention (:mod:`coopkin.spatial`)."""
    q = matrix_to_quaternion(R)
    M = (q * weights[:, None]).T @ q
    _, vecs = np.linalg.eigh(M)
    return quaternion_to_matrix(vecs[:, -1])


def rotation_angles(R: np.ndarray) -> np.ndarray:
    """Rotation angles [rad] of rotation matrices (N, 3, 3)."""
    return np.arccos(np.clip((np.trace(R, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0))
