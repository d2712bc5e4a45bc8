"""Eye-to-hand calibration of a fixed camera to an arm's base from several arm poses.

With the marker rigidly on the tool, every view i satisfies AX = ZB in the form
T_base_tool_i T_tool_marker = T_base_camera T_camera_marker_i. Closed-form solvers (OpenCV's
hand-eye and robot-world/hand-eye methods) give a first estimate of both unknowns; a robust
nonlinear least-squares refinement over both follows, weighted by noise levels estimated from the
residuals; views whose residual is far above the others are rejected and the fit repeated."""

from __future__ import annotations

from typing import NamedTuple

import cv2
import numpy as np
import numpy.typing as npt
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from ..errors import ConfigError
from ..spatial import make_transform, transform_inverse
from .se3 import mean_rotation

#: OpenCV hand-eye (AX = XB) methods, eye-to-hand form.
HAND_EYE_METHODS = {"tsai": cv2.CALIB_HAND_EYE_TSAI, "park": cv2.CALIB_HAND_EYE_PARK,
                    "horaud": cv2.CALIB_HAND_EYE_HORAUD, "andreff": cv2.CALIB_HAND_EYE_ANDREFF,
                    "daniilidis": cv2.CALIB_HAND_EYE_DANIILIDIS}
#: OpenCV robot-world/hand-eye (AX = ZB) methods.
ROBOT_WORLD_METHODS = {"shah": cv2.CALIB_ROBOT_WORLD_HAND_EYE_SHAH, "li": cv2.CALIB_ROBOT_WORLD_HAND_EYE_LI}
METHODS = (*HAND_EYE_METHODS, *ROBOT_WORLD_METHODS)
#: Default closed-form start of the refinement: Shah's Kronecker solution, the most accurate closed
#: form in the synthetic comparison and close to the best in the simulated one; it gives both unknowns.
DEFAULT_METHOD = "shah"
_MAD_TO_SIGMA = 1.4826


class HandEyeResult(NamedTuple):
    """Calibration outcome: both transforms, the closed-form method and whether they were refined,
    per-view residuals [mm] and [deg] of all views, the mask of views kept, the RMS errors of
    T_base_camera's position [mm] and rotation [deg] predicted from the fit's covariance, and that
    covariance (6 x 6, of the right-multiplied perturbation of T_base_camera: rotation vector
    [rad], then translation [m]); NaN without refinement."""

    T_base_camera: np.ndarray
    T_tool_marker: np.ndarray
    method: str
    refined: bool
    residual_mm: np.ndarray
    residual_deg: np.ndarray
    inliers: np.ndarray
    predicted_error_mm: float
    predicted_error_deg: float
    covariance: np.ndarray

    @property
    def rejected(self) -> np.ndarray:
        """Indices of the views rejected as outliers."""
        return np.flatnonzero(~self.inliers)


def _as_poses(T: npt.ArrayLike, name: str) -> np.ndarray:
    T = np.asarray(T, dtype=float)
    if T.ndim != 3 or T.shape[1:] != (4, 4) or not np.isfinite(T).all():
        raise ConfigError(f"{name} must be finite 4x4 transforms, shape (N, 4, 4), got {T.shape}")
    return T


def check_views(T_base_tool: npt.ArrayLike, T_camera_marker: npt.ArrayLike,
                min_rotation: float = np.radians(2.0)) -> tuple[np.ndarray, np.ndarray]:
    """Validated pose stacks; ConfigError for fewer than 3 views or motions that leave the problem
    degenerate: the RMS rotation [rad] of the relative tool rotations about any axis other than
    their dominant one must reach ``min_rotation`` (rotations about one axis do not fix X)."""
    A = _as_poses(T_base_tool, "T_base_tool")
    B = _as_poses(T_camera_marker, "T_camera_marker")
    if A.shape[0] != B.shape[0]:
        raise ConfigError(f"{A.shape[0]} arm poses but {B.shape[0]} marker observations")
    if A.shape[0] < 3:
        raise ConfigError(f"hand-eye calibration needs at least 3 views, got {A.shape[0]}")
    i, j = np.triu_indices(A.shape[0], 1)
    w = Rotation.from_matrix(A[j, :3, :3] @ np.transpose(A[i, :3, :3], (0, 2, 1))).as_rotvec()
    s = np.linalg.svd(w, compute_uv=False) / np.sqrt(w.shape[0])
    if s[1] < min_rotation:
        raise ConfigError(f"degenerate arm motion: the tool rotations are (nearly) about one axis "
                          f"({np.degrees(s[1]):.3g} deg RMS about any other, need "
                          f"{np.degrees(min_rotation):.3g}); vary the tool orientation about two axes")
    return A, B


def solve_closed_form(T_base_tool: npt.ArrayLike, T_camera_marker: npt.ArrayLike,
                      method: str = DEFAULT_METHOD) -> tuple[np.ndarray, np.ndarray]:
    """(T_base_camera, T_tool_marker) by one of OpenCV's closed-form ``METHODS``."""
    A, B = check_views(T_base_tool, T_camera_marker)
    if method not in METHODS:
        raise ConfigError(f"unknown hand-eye method {method!r}; choose one of {list(METHODS)}")
    try:
        X, Y = _opencv(A, B, method)
    except cv2.error as exc:
        raise ConfigError(f"hand-eye method {method!r} failed on these views: {exc}") from exc
    if not (np.isfinite(X).all() and np.isfinite(Y).all()):
        raise ConfigError(f"hand-eye method {method!r} failed on these views (non-finite result)")
    return X, Y


def _opencv(A: np.ndarray, B: np.ndarray, method: str) -> tuple[np.ndarray, np.ndarray]:
    """The OpenCV call of ``method`` in eye-to-hand form; T_tool_marker averaged for AX = XB ones."""
    A_inv = transform_inverse(A)
    if method in HAND_EYE_METHODS:
        # Eye-to-hand: base->tool poses in place of tool->base give camera->base as "cam2gripper".
        R, t = cv2.calibrateHandEye(list(A_inv[:, :3, :3]), list(A_inv[:, :3, 3:]), list(B[:, :3, :3]),
                                    list(B[:, :3, 3:]), method=HAND_EYE_METHODS[method])
        X = make_transform(R, t.ravel())
        Y_i = A_inv @ X @ B
        return X, make_transform(mean_rotation(Y_i[:, :3, :3], np.ones(len(Y_i))), Y_i[:, :3, 3].mean(axis=0))
    # A X = Z B with A = T_marker_camera, X = T_camera_base, Z = T_marker_tool, B = T_tool_base.
    B_inv = transform_inverse(B)
    R_cb, t_cb, R_mt, t_mt = cv2.calibrateRobotWorldHandEye(
        list(B_inv[:, :3, :3]), list(B_inv[:, :3, 3:]), list(A_inv[:, :3, :3]), list(A_inv[:, :3, 3:]),
        method=ROBOT_WORLD_METHODS[method])
    return (transform_inverse(make_transform(R_cb, t_cb.ravel())),
            transform_inverse(make_transform(R_mt, t_mt.ravel())))


def pose_errors(A: np.ndarray, B: np.ndarray, X: np.ndarray, Y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Position [m] (base frame) and rotation-vector [rad] (marker frame) residuals (N, 3) of
    T_base_tool_i T_tool_marker against T_base_camera T_camera_marker_i."""
    P, Q = A @ Y, X @ B
    dR = np.transpose(Q[:, :3, :3], (0, 2, 1)) @ P[:, :3, :3]
    return P[:, :3, 3] - Q[:, :3, 3], Rotation.from_matrix(dR).as_rotvec()


def view_residuals(T_base_tool: npt.ArrayLike, T_camera_marker: npt.ArrayLike, T_base_camera: np.ndarray,
                   T_tool_marker: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-view marker pose disagreement between the arm and the camera: position [mm], angle [deg]."""
    e_p, e_r = pose_errors(_as_poses(T_base_tool, "T_base_tool"),
                           _as_poses(T_camera_marker, "T_camera_marker"), T_base_camera, T_tool_marker)
    return 1e3 * np.linalg.norm(e_p, axis=1), np.degrees(np.linalg.norm(e_r, axis=1))


def robust_sigma(e: np.ndarray, floor: float) -> float:
    """Robust per-component standard deviation of zero-mean residuals."""
    return max(_MAD_TO_SIGMA * float(np.median(np.abs(e))), floor)


def refine(T_base_tool: npt.ArrayLike, T_camera_marker: npt.ArrayLike, T_base_camera: np.ndarray,
           T_tool_marker: np.ndarray, loss: str = "soft_l1", f_scale: float = 3.0,
           passes: int = 2) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Least-squares refinement of both transforms (rotation as a rotation vector, right-multiplied
    perturbations) with a robust ``loss``; residuals are scaled by position and rotation noise
    levels re-estimated (MAD) before each pass, ``f_scale`` in those units. Returns T_base_camera,
    T_tool_marker and the 12x12 covariance of the perturbations (rotvec, translation) of X then Y."""
    A, B = _as_poses(T_base_tool, "T_base_tool"), _as_poses(T_camera_marker, "T_camera_marker")
    X, Y = np.asarray(T_base_camera, dtype=float), np.asarray(T_tool_marker, dtype=float)

    def perturbed(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        dX = make_transform(Rotation.from_rotvec(x[:3]).as_matrix(), x[3:6])
        dY = make_transform(Rotation.from_rotvec(x[6:9]).as_matrix(), x[9:])
        return X @ dX, Y @ dY

    cov = np.full((12, 12), np.nan)
    for _ in range(passes):
        e_p, e_r = pose_errors(A, B, X, Y)
        s_p, s_r = robust_sigma(e_p, 1e-9), robust_sigma(e_r, 1e-9)

        def residual(x: np.ndarray, s_p: float = s_p, s_r: float = s_r) -> np.ndarray:
            e_p, e_r = pose_errors(A, B, *perturbed(x))
            return np.concatenate([e_p.ravel() / s_p, e_r.ravel() / s_r])

        sol = least_squares(residual, np.zeros(12), loss=loss, f_scale=f_scale, x_scale="jac")
        X, Y = perturbed(sol.x)
        dof = max(sol.fun.size - 12, 1)
        cov = np.linalg.pinv(sol.jac.T @ sol.jac) * float(sol.fun @ sol.fun) / dof
    return X, Y, cov


def calibrate(T_base_tool: npt.ArrayLike, T_camera_marker: npt.ArrayLike, method: str = DEFAULT_METHOD,
              refined: bool = True, outlier_factor: float = 3.0, min_outlier_mm: float = 1.0,
              min_outlier_deg: float = 0.1, max_rounds: int = 3) -> HandEyeResult:
    """T_base_camera and T_tool_marker from arm poses and marker observations: closed form by
    ``method``, refinement, then rejection of views whose position or angle residual exceeds
    ``outlier_factor`` times the median (and the given floors), refitting on the rest."""
    A, B = check_views(T_base_tool, T_camera_marker)
    keep = np.ones(A.shape[0], dtype=bool)
    for rounds_left in range(max_rounds, -1, -1):
        X, Y = solve_closed_form(A[keep], B[keep], method)
        cov = np.full((12, 12), np.nan)
        if refined:
            X, Y, cov = refine(A[keep], B[keep], X, Y)
        res_mm, res_deg = view_residuals(A, B, X, Y)
        lim_mm = max(outlier_factor * float(np.median(res_mm[keep])), min_outlier_mm)
        lim_deg = max(outlier_factor * float(np.median(res_deg[keep])), min_outlier_deg)
        new_keep = keep & (res_mm <= lim_mm) & (res_deg <= lim_deg)
        if rounds_left == 0 or new_keep.sum() == keep.sum() or new_keep.sum() < 3:
            break
        keep = new_keep
    pred_mm = 1e3 * float(np.sqrt(np.trace(cov[3:6, 3:6])))
    pred_deg = float(np.degrees(np.sqrt(np.trace(cov[:3, :3]))))
    return HandEyeResult(X, Y, method, refined, res_mm, res_deg, keep, pred_mm, pred_deg, cov[:6, :6])


def transform_error(T_est: np.ndarray, T_true: np.ndarray) -> tuple[float, float]:
    """Position error [mm] and rotation error [deg] of an estimated transform."""
    angle = Rotation.from_matrix(T_true[:3, :3].T @ T_est[:3, :3]).magnitude()
    return 1e3 * float(np.linalg.norm(T_est[:3, 3] - T_true[:3, 3])), float(np.degrees(angle))
