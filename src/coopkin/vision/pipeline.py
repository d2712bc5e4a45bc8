"""The camera in the loop: the camera's pose from the simulated hand-eye calibration (never from the
simulator), the object's pose in the world from verified global localization on a depth frame, and
the decision whether that estimate is good enough to grasp. True poses are used only to score."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..errors import ConfigError
from .camera import DepthFrame, backproject
from .decide import Verified
from .handeye_sim import CalibrationSetup, SimCalibration, simulate_calibration
from .verified import VerifiedLocalizer


class CameraEstimate(NamedTuple):
    """T_world_camera from hand-eye calibration (T_world_base, known from the cell's layout, times
    the calibrated T_base_camera), with the calibration's predicted RMS errors [mm], [deg] and its
    covariance (6 x 6, right-multiplied perturbation of the camera pose: rotation vector [rad], then
    translation [m]); ``base`` is the calibrating arm's T_world_base and ``base_prior`` the standard
    deviations ([m], [rad]) of its first joint's d and offset, which no view of its tool can see
    (:func:`~coopkin.vision.handeye_kinematic.base_shift`). A pose given by the user has no
    calibration: zero errors, no covariance, no base."""

    T_world_camera: np.ndarray
    predicted_error_mm: float
    predicted_error_deg: float
    calibration: SimCalibration | None
    covariance: np.ndarray | None = None
    base: np.ndarray | None = None
    base_prior: tuple[float, float] = (0.0, 0.0)

    def object_covariance(self, p_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Covariances (3 x 3, world frame) of the position [m^2] and rotation [rad^2] of an object
        seen at ``p_world`` [m] that this camera pose's error alone causes: the calibration's
        covariance carried through the lever from the camera to the object, plus the calibrating
        arm's unobservable first-joint d (along its axis) and offset (a turn about it)."""
        p_world = np.asarray(p_world, dtype=float)
        S_p, S_r = np.zeros((3, 3)), np.zeros((3, 3))
        if self.covariance is not None:
            R, t = self.T_world_camera[:3, :3], self.T_world_camera[:3, 3]
            p_c = R.T @ (p_world - t)
            J = np.hstack([-skew(p_c), np.eye(3)])  # d(R_c^T p) / d(rotvec, translation), camera frame
            S_p = R @ J @ self.covariance @ J.T @ R.T
            S_r = R @ self.covariance[:3, :3] @ R.T
        if self.base is not None:
            axis, origin = self.base[:3, 2], self.base[:3, 3]
            lever = np.cross(axis, p_world - origin)
            s_d, s_theta = self.base_prior
            S_p = S_p + s_d**2 * np.outer(axis, axis) + s_theta**2 * np.outer(lever, lever)
            S_r = S_r + s_theta**2 * np.outer(axis, axis)
        return S_p, S_r


def skew(v: np.ndarray) -> np.ndarray:
    """[v]x: skew(v) @ w == cross(v, w)."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


class ObjectEstimate(NamedTuple):
    """The object's pose in the world (None unless localization said ok), its verification, and
    the expected error of the pose [mm], [deg] (camera calibration and localization together)."""

    T_world_object: np.ndarray | None
    localization: Verified
    expected_error_mm: float
    expected_error_deg: float


class GraspRefused(ConfigError):
    """The estimate is too uncertain to grasp from (nothing has moved)."""


#: RMS error of right localizations (position [mm], rotation [deg]) up to 1.5 m and beyond, measured
#: by benchmarks/bench_localization.py --trials 300 (seeds 0-299: 96 and 108 right answers) on
#: varied scenes (flat boxes, look-alikes, occlusion).
LOCALIZATION_RMS = ((1.5, 1.7, 0.4), (np.inf, 2.1, 1.2))
#: The expected-error model in the document's cell (its box on the table 1.35-1.65 m from the
#: camera; position = the x, y the grasp is planned from, rotation = its yaw): the localization
#: term L (position [mm], rotation [deg]: the largest error with the true camera pose on the
#: calibration seeds) and the scales K of the camera's propagated error (position, rotation:
#: :meth:`CameraEstimate.object_covariance`, its RMS) with which sqrt(L^2 + (K sigma)^2) covers
#: the true error on every calibration seed with hand-eye (rounded up). Measured by
#: ``benchmarks/bench_camera_loop.py`` (seeds 100-119 with hand-eye, 40 views, and with
#: ``--given-camera``, then ``--fit``: 0.658 mm, 0.280 deg, 1.177, 3.020); no reported run uses
#: these seeds.
CELL_ERROR_MODEL = ((1.35, 1.65), (0.66, 0.29), (1.18, 3.03))


def camera_from_handeye(setup: CalibrationSetup, T_world_base: np.ndarray | None = None) -> CameraEstimate:
    """Run the simulated calibration and express the camera in the world frame through the
    calibrating arm's base as the cell gives it, ``T_world_base`` (default: ``setup.T_world_base``,
    where the simulated arm stands), the calibration's unobservable first-joint errors counted with
    the prior it assumes, ``setup.dh_prior``."""
    sim = simulate_calibration(setup)
    cal = sim.calibration
    T_base = np.asarray(setup.T_world_base if T_world_base is None else T_world_base, float)
    return CameraEstimate(T_base @ sim.T_base_camera, float(cal.predicted_error_mm),
                          float(cal.predicted_error_deg), sim, np.asarray(cal.covariance, float),
                          T_base, tuple(setup.dh_prior))


#: Fraction of the points left out at each end of a measured extent (the points of a face seen
#: face-on are spread evenly along it, so the middle of the rest is still the face's middle).
TAIL = 0.02


def centre_unseen_axes(T_camera_object: np.ndarray, frame: DepthFrame, size: np.ndarray,
                       up_camera: np.ndarray, margin: float = 0.01, seen_cos: float = 0.2) -> np.ndarray:
    """A box's pose moved to the middle of its measured extent along each horizontal box axis whose
    two faces the camera does not see (seen face-on, ICP on the visible faces leaves the box free
    to slide along them; the two edges it does see fix it), when the points span the box's size
    there within ``margin`` [m]. Points: the frame's, within ``margin`` of the box, above its
    bottom face."""
    half = np.asarray(size, dtype=float) / 2
    R, p = T_camera_object[:3, :3], T_camera_object[:3, 3]
    pts = backproject(frame.depth, frame.intrinsics).reshape(-1, 3)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    po = (pts - p) @ R
    po = po[np.all(np.abs(po) <= half + margin, axis=1) & (po[:, 2] > -half[2] + margin / 2)]
    to_camera = -(R.T @ p) / np.linalg.norm(p)  # object frame
    shift = np.zeros(3)
    for a in range(3):
        horizontal = abs(R[:, a] @ up_camera) < 0.5
        if not horizontal or abs(to_camera[a]) > seen_cos or po.shape[0] < 50:
            continue
        lo, hi = np.percentile(po[:, a], [100 * TAIL, 100 * (1 - TAIL)])  # robust to stray pixels
        if abs((hi - lo) / (1 - 2 * TAIL) - 2 * half[a]) <= margin / 2:
            shift[a] = (lo + hi) / 2
    out = T_camera_object.copy()
    out[:3, 3] = p + R @ shift
    return out


def localize_object(localizer: VerifiedLocalizer, frame: DepthFrame, camera: CameraEstimate,
                    box_size: np.ndarray | None = None) -> ObjectEstimate:
    """Localize in ``frame`` with the estimated camera pose (``frame``'s own pose is ignored); a
    box of ``box_size`` [m] is then centred along the axes it is seen face-on
    (:func:`centre_unseen_axes`)."""
    est = DepthFrame(frame.t, frame.depth, frame.intrinsics, camera.T_world_camera)
    loc = localizer.localize(est)
    if loc.status != "ok":
        return ObjectEstimate(None, loc, float("inf"), float("inf"))
    if box_size is not None:
        up = camera.T_world_camera[2, :3]
        loc = loc._replace(T_camera_object=centre_unseen_axes(loc.T_camera_object, frame, box_size, up))
    distance = float(np.linalg.norm(loc.T_camera_object[:3, 3]))
    T_world_object = camera.T_world_camera @ loc.T_camera_object
    return ObjectEstimate(T_world_object, loc, *expected_error(T_world_object[:3, 3], distance, camera))


def expected_error(p_world: np.ndarray, distance: float, camera: CameraEstimate) -> tuple[float, float]:
    """Expected error [mm], [deg] of the planar pose (x, y and yaw) of an object localized at
    ``p_world`` [m], ``distance`` [m] from ``camera``: the localization term and the camera's
    propagated error (:meth:`CameraEstimate.object_covariance`, horizontal RMS and yaw), in
    quadrature; calibrated in the document's cell within its distances
    (:data:`CELL_ERROR_MODEL`), elsewhere the varied-scene RMS and the camera's RMS as is."""
    (lo, hi), (L_mm, L_deg), (K_mm, K_deg) = CELL_ERROR_MODEL
    if not lo <= distance <= hi:
        _, L_mm, L_deg = next(b for b in LOCALIZATION_RMS if distance <= b[0])
        K_mm = K_deg = 1.0
    cam_mm, cam_deg = camera_sigma(p_world, camera)
    return float(np.hypot(L_mm, K_mm * cam_mm)), float(np.hypot(L_deg, K_deg * cam_deg))


def camera_sigma(p_world: np.ndarray, camera: CameraEstimate) -> tuple[float, float]:
    """RMS error [mm] of the horizontal position and [deg] of the yaw of an object at ``p_world``
    [m] that ``camera``'s pose error causes (:meth:`CameraEstimate.object_covariance`)."""
    S_p, S_r = camera.object_covariance(p_world)
    return 1e3 * float(np.sqrt(S_p[0, 0] + S_p[1, 1])), float(np.degrees(np.sqrt(S_r[2, 2])))


def check_graspable(est: ObjectEstimate, tolerance_mm: float = 3.0, tolerance_deg: float = 1.0) -> np.ndarray:
    """T_world_object when the estimate can be grasped from; GraspRefused with the scores otherwise
    (ambiguous, not found, or an expected error beyond the grasp's tolerance)."""
    loc = est.localization
    scores = f"score {loc.score:.3f}, best rival {loc.rival_score:.3f}, visible coverage {loc.coverage:.2f}"
    if est.T_world_object is None:
        raise GraspRefused(f"object localization is {loc.status!r} ({scores}); not grasping")
    if est.expected_error_mm > tolerance_mm or est.expected_error_deg > tolerance_deg:
        raise GraspRefused(f"expected pose error {est.expected_error_mm:.1f} mm / "
                           f"{est.expected_error_deg:.2f} deg exceeds the grasp tolerance "
                           f"{tolerance_mm} mm / {tolerance_deg} deg ({scores})")
    return est.T_world_object
