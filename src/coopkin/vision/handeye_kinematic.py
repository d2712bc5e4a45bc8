"""Joint hand-eye and kinematic calibration: T_base_camera, T_tool_marker and the arm's DH errors
from joint readings and marker observations, as real cells calibrate.

The arm's tool pose is not taken as measured: it is the forward kinematics of the read joint angles
through the nominal DH table plus unknown offsets (d, a, alpha, theta_offset per joint). Offsets the
data cannot tell apart from the two unknown transforms or from each other (the first joint's d and
offset move with T_base_camera, the last link's with T_tool_marker, the d of parallel joints only
in sum) are found from the rank of the problem's Jacobian and kept at zero; the rest are estimated
with the two transforms by regularised, robust least squares (a zero-mean prior of the size of the
manufacturing tolerance keeps weakly identified ones near nominal)."""

from __future__ import annotations

from dataclasses import replace
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
import scipy.linalg
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from ..errors import ConfigError
from ..kinematics import forward_kinematics
from ..kinematics.model import ArmModel
from ..spatial import make_transform
from .handeye import pose_errors, robust_sigma

#: The DH fields estimated, in the order of the offset vector (each one entry per joint).
DH_FIELDS = ("d", "a", "alpha", "theta_offset")
_LENGTH_FIELDS = ("d", "a")


class KinematicCalibration(NamedTuple):
    """Outcome: both transforms, the arm as calibrated (nominal DH plus the estimated offsets), the
    names of the estimated offsets (``"a2"`` is joint 2's a), all offsets (4 x dof, DH_FIELDS order,
    zero where not estimated), per-view residuals [mm], [deg], the RMS errors of T_base_camera's
    position [mm] and rotation [deg] predicted from the fit's covariance, and that covariance (6 x
    6, as :attr:`coopkin.vision.handeye.HandEyeResult.covariance`)."""

    T_base_camera: np.ndarray
    T_tool_marker: np.ndarray
    arm: ArmModel
    estimated: tuple[str, ...]
    offsets: np.ndarray
    residual_mm: np.ndarray
    residual_deg: np.ndarray
    predicted_error_mm: float
    predicted_error_deg: float
    covariance: np.ndarray


def with_offsets(nominal: ArmModel, offsets: np.ndarray) -> ArmModel:
    """The arm with ``offsets`` (4 x dof, DH_FIELDS order) added to its DH table."""
    return replace(nominal, **{f: getattr(nominal, f) + offsets[k] for k, f in enumerate(DH_FIELDS)})


def _tool_poses(nominal: ArmModel, offsets: np.ndarray, q: np.ndarray) -> np.ndarray:
    arm = with_offsets(nominal, offsets)
    return np.array([forward_kinematics(arm, qi) for qi in q])


class _Problem:
    """Residuals of the joint fit in the perturbation vector x = (dX, dY, DH offsets of ``free``)."""

    def __init__(self, nominal: ArmModel, q: np.ndarray, B: np.ndarray, X: np.ndarray, Y: np.ndarray,
                 free: np.ndarray, prior: np.ndarray) -> None:
        self.nominal, self.q, self.B, self.X, self.Y = nominal, q, B, X, Y
        self.free, self.prior = free, prior
        self.s_p, self.s_r = 1.0, 1.0

    def unpack(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        dX = make_transform(Rotation.from_rotvec(x[:3]).as_matrix(), x[3:6])
        dY = make_transform(Rotation.from_rotvec(x[6:9]).as_matrix(), x[9:12])
        offsets = np.zeros(4 * self.nominal.dof)
        offsets[self.free] = x[12:]
        return self.X @ dX, self.Y @ dY, offsets.reshape(4, -1)

    def errors(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        X, Y, offsets = self.unpack(x)
        return pose_errors(_tool_poses(self.nominal, offsets, self.q), self.B, X, Y)

    def residual(self, x: np.ndarray) -> np.ndarray:
        e_p, e_r = self.errors(x)
        return np.concatenate([e_p.ravel() / self.s_p, e_r.ravel() / self.s_r, x[12:] / self.prior])


def _prior_sigma(dof: int, tolerance: tuple[float, float]) -> np.ndarray:
    return np.concatenate([np.full(dof, tolerance[0] if f in _LENGTH_FIELDS else tolerance[1])
                           for f in DH_FIELDS])


def identifiable(nominal: ArmModel, q: npt.ArrayLike, T_camera_marker: npt.ArrayLike,
                 T_base_camera: np.ndarray, T_tool_marker: np.ndarray,
                 tolerance: tuple[float, float] = (1e-3, np.radians(0.1)), rtol: float = 1e-2) -> np.ndarray:
    """Indices (into the 4 x dof offsets, DH_FIELDS order) the views can tell apart: the columns that
    pivoted QR of the Jacobian (each column scaled by its tolerance) keeps above ``rtol`` of the
    strongest, after the 12 columns of the two transforms."""
    q, B = np.asarray(q, dtype=float), np.asarray(T_camera_marker, dtype=float)
    n = 4 * nominal.dof
    sigma = _prior_sigma(nominal.dof, tolerance)
    prob = _Problem(nominal, q, B, T_base_camera, T_tool_marker, np.arange(n), sigma)
    prob.s_p, prob.s_r = tolerance
    m = 6 * q.shape[0]
    J = np.empty((m, 12 + n))
    # Central differences over 1 % of each unknown's scale (rotations and angles: the angle
    # tolerance; translations and lengths: the length tolerance), columns in units of that scale.
    scale = np.concatenate([np.tile(np.repeat(tolerance[::-1], 3), 2), sigma])
    for k in range(12 + n):
        x = np.zeros(12 + n)
        x[k] = 1e-2 * scale[k]
        J[:, k] = (prob.residual(x)[:m] - prob.residual(-x)[:m]) / 2e-2
    # The transforms' columns first (always estimated), then the DH columns in pivoted order.
    Qx, _ = np.linalg.qr(J[:, :12])
    rest = J[:, 12:] - Qx @ (Qx.T @ J[:, 12:])
    _, R, piv = scipy.linalg.qr(rest, mode="economic", pivoting=True)
    diag = np.abs(np.diag(R))
    keep = piv[: int(np.count_nonzero(diag > rtol * max(diag[0], 1e-300)))]
    return np.sort(keep)


def offset_names(nominal: ArmModel, indices: npt.ArrayLike) -> tuple[str, ...]:
    """Names such as ``"a2"`` of offset indices (DH_FIELDS order, joints from 1)."""
    n = nominal.dof
    return tuple(f"{DH_FIELDS[i // n]}{i % n + 1}" for i in np.asarray(indices, dtype=int))


def calibrate_kinematics(nominal: ArmModel, q: npt.ArrayLike, T_camera_marker: npt.ArrayLike,
                         T_base_camera: np.ndarray, T_tool_marker: np.ndarray,
                         tolerance: tuple[float, float] = (1e-3, np.radians(0.1)), loss: str = "soft_l1",
                         f_scale: float = 3.0, passes: int = 2) -> KinematicCalibration:
    """Joint fit from joint readings ``q`` (N, dof) [rad] and marker poses (N, 4, 4), started from a
    hand-eye estimate of both transforms; ``tolerance`` ([m], [rad]) is the prior's standard
    deviation of every DH length and angle offset. Needs twice as many residuals as unknowns."""
    q = np.asarray(q, dtype=float)
    B = np.asarray(T_camera_marker, dtype=float)
    if q.ndim != 2 or q.shape[1] != nominal.dof or B.shape != (q.shape[0], 4, 4):
        raise ConfigError(f"need joint readings (N, {nominal.dof}) and marker poses (N, 4, 4), got "
                          f"{q.shape} and {B.shape}")
    if not (np.isfinite(q).all() and np.isfinite(B).all()):
        raise ConfigError("joint readings and marker poses must be finite")
    free = identifiable(nominal, q, B, T_base_camera, T_tool_marker, tolerance)
    unknowns = 12 + free.size
    if 6 * q.shape[0] < 2 * unknowns:
        raise ConfigError(f"kinematic calibration of {unknowns} unknowns needs at least "
                          f"{int(np.ceil(unknowns / 3))} views, got {q.shape[0]}")
    prior = _prior_sigma(nominal.dof, tolerance)[free]
    X0, Y0 = np.asarray(T_base_camera, dtype=float), np.asarray(T_tool_marker, dtype=float)
    prob = _Problem(nominal, q, B, X0, Y0, free, prior)
    x = np.zeros(unknowns)
    cov = np.full((unknowns, unknowns), np.nan)
    for _ in range(passes):
        e_p, e_r = prob.errors(x)
        prob.s_p, prob.s_r = robust_sigma(e_p, 1e-9), robust_sigma(e_r, 1e-9)
        sol = least_squares(prob.residual, x, loss=loss, f_scale=f_scale, x_scale="jac")
        x = sol.x
        n_data = 6 * q.shape[0]
        chi2 = float(sol.fun[:n_data] @ sol.fun[:n_data]) / max(n_data - unknowns, 1)
        cov = np.linalg.pinv(sol.jac.T @ sol.jac) * chi2
    X, Y, offsets = prob.unpack(x)
    # The covariance is of the right-multiplied perturbation of X; the camera position error in the
    # base frame is its rotation by X's rotation, which keeps the trace.
    e_p, e_r = pose_errors(_tool_poses(nominal, offsets, q), B, X, Y)
    return KinematicCalibration(X, Y, with_offsets(nominal, offsets), offset_names(nominal, free), offsets,
                                1e3 * np.linalg.norm(e_p, axis=1), np.degrees(np.linalg.norm(e_r, axis=1)),
                                1e3 * float(np.sqrt(np.trace(cov[3:6, 3:6]))),
                                float(np.degrees(np.sqrt(np.trace(cov[:3, :3])))), cov[:6, :6])


def base_shift(nominal: ArmModel, actual: ArmModel) -> np.ndarray:
    """The part of the arm's error that no observation of its tool can see: the first joint's d and
    offset errors, Rz(offset) Tz(d) ahead of the nominal chain. A calibration finds T_base_camera
    in the base frame moved by it: compare with inv(shift) @ T_base_camera (scoring only)."""
    dd = float(actual.d[0] - nominal.d[0])
    do = float(actual.theta_offset[0] - nominal.theta_offset[0])
    return make_transform(Rotation.from_rotvec([0.0, 0.0, do]).as_matrix(), [0.0, 0.0, dd])
