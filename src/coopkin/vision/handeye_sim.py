"""Simulated eye-to-hand calibration: a UR arm with an L-block marker on its tool, a fixed Kinect-like
depth camera, automatically chosen arm poses, marker localization in each frame, then the
hand-eye solvers of :mod:`coopkin.vision.handeye`, scored against the simulation's ground truth."""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import mujoco
import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from ..errors import ConfigError, UnreachableError
from ..kinematics import forward_kinematics, ik_ur_all, link_frames, preset
from ..kinematics.model import ArmModel
from ..sim.arm_mjcf import ServoParams, add_arm, new_spec
from ..spatial import make_transform, matrix_to_quaternion, rot_z, transform_inverse
from .camera import DepthFrame, Intrinsics, look_at
from .cloud import CloudParams, downsample_with_normals, frame_cloud
from .handeye import DEFAULT_METHOD, HandEyeResult, calibrate, transform_error, view_residuals
from .handeye_kinematic import base_shift, calibrate_kinematics
from .icp import icp_point_to_plane
from .kinect import KinectNoise
from .localize import LocalizeParams, Localizer
from .model import l_block_model
from .sim_camera import SimDepthCamera

#: The L block of :func:`l_block_model` as boxes (centre, half sizes) in the marker frame [m].
L_BLOCK_BOXES = (((0.0, 0.0, -0.05), (0.10, 0.06, 0.05)), ((0.06, 0.0, 0.05), (0.04, 0.06, 0.05)))
_L_BLOCK_HALF = np.array([0.10, 0.06, 0.10])
#: Pixels farther than the block's radius plus this [m] from its planned position are masked out;
#: it covers most of the planning guess's error at the marker (3 cm + 1.5 m x 3 deg ~ 0.11 m).
MASK_MARGIN = 0.10
_FLIP_AXIS, _FLIP_POINT = np.array([-1.0, 0.0, 1.0]) / np.sqrt(2.0), np.array([0.10, 0.0, -0.10])
_FLIP_R = Rotation.from_rotvec(np.pi * _FLIP_AXIS).as_matrix()
#: The L block's near symmetry: a half turn about the bisector of its outer corner swaps its two
#: legs (0.10 m and 0.08 m thick), so a partial view fits either way up to that 0.02 m.
L_BLOCK_FLIP = make_transform(_FLIP_R, _FLIP_POINT - _FLIP_R @ _FLIP_POINT)


@dataclass(frozen=True)
class CalibrationSetup:
    """The simulated calibration: arm preset and base pose in the world, camera position and aim
    in the world [m], the marker direction (marker frame) that faces the camera and its gap from
    the flange [m], the sampling of marker poses in the camera frame (box width [m], distance
    range [m], tilt and spin ranges [rad]), the number of views wanted, the
    error of the rough camera pose used only to plan the views ([m], [rad]), noise and seed.

    As a real cell gives it: the arm's true DH parameters differ from the nominal ones the
    calibration uses by up to ``dh_error`` ([m] for d and a, [rad] for alpha and the joint
    offsets; uniform, seeded), and the joint angles it reads carry encoder noise of
    ``encoder_sigma`` [rad]. With ``marker_from_prior`` the marker is found by ICP from the
    planned pose rather than by (multi-threaded, not repeatable) RANSAC, so the same seed gives a
    bit-identical result. With ``estimate_dh`` the calibration is not told the DH errors: it
    estimates the identifiable ones with both transforms
    (:mod:`coopkin.vision.handeye_kinematic`), a zero-mean prior of ``dh_prior`` ([m], [rad]: the
    manufacturing tolerance it assumes) on each. With ``any_branch`` each view takes a random one of
    the inverse kinematics' solutions (elbow, shoulder, wrist), which spreads the joint angles the
    kinematic calibration needs; otherwise the one nearest the first view's.

    The camera is mounted at ``T_world_camera`` when given (e.g. a perturbed mount; default
    look_at(camera_eye, camera_target)); the arm's encoders read ``encoder_offset`` [rad] (one per
    joint, unknown to the calibration) above its true joint angles."""

    arm: str = "ur5"
    T_world_base: np.ndarray = field(default_factory=lambda: make_transform(rot_z(0.4), [0.3, -0.2, 0.0]))
    camera_eye: tuple[float, float, float] = (1.66, 0.94, 0.95)
    camera_target: tuple[float, float, float] = (0.72, 0.09, 0.35)
    marker_facing: tuple[float, float, float] = (-0.5, 0.4, 1.0)
    marker_gap: float = 0.15
    views: int = 60
    box_width: float = 0.8
    distance: tuple[float, float] = (0.9, 2.0)
    tilt: float = np.radians(50.0)
    spin: float = np.radians(90.0)
    guess_error: tuple[float, float] = (0.03, np.radians(3.0))
    noise: KinectNoise = field(default_factory=KinectNoise)
    method: str = DEFAULT_METHOD
    dh_error: tuple[float, float] = (0.001, np.radians(0.1))
    encoder_sigma: float = np.radians(0.005)
    marker_from_prior: bool = True
    estimate_dh: bool = True
    dh_prior: tuple[float, float] = (0.001, np.radians(0.1))
    any_branch: bool = True
    seed: int = 0
    T_world_camera: np.ndarray | None = None
    encoder_offset: tuple[float, ...] | None = None

    def T_tool_marker(self) -> np.ndarray:
        """Marker pose on the tool: ``marker_facing`` along the tool z axis, the block's nearest
        bounding-box point ``marker_gap`` out of the flange."""
        d = np.asarray(self.marker_facing, dtype=float)
        d /= np.linalg.norm(d)
        R = Rotation.align_vectors([[0.0, 0.0, 1.0]], [d])[0].as_matrix()
        return make_transform(R, [0.0, 0.0, self.marker_gap + float(_L_BLOCK_HALF @ np.abs(d))])


class SimCalibration(NamedTuple):
    """Outcome: the calibration, the true T_base_camera, the errors of the estimate [mm], [deg],
    arm poses tried, views with the marker found, views kept by the calibration, the stacked arm
    poses (nominal kinematics) and marker observations (and their ground truth), the wall time [s],
    the joint readings, the arm as calibrated, and the errors against the base frame the data can
    define (the true one moved by the first joint's unobservable d and offset errors,
    :func:`~coopkin.vision.handeye_kinematic.base_shift`) [mm], [deg]."""

    calibration: HandEyeResult
    T_base_camera_true: np.ndarray
    position_error_mm: float
    rotation_error_deg: float
    poses_tried: int
    views_found: int
    views_used: int
    T_base_tool: np.ndarray
    T_camera_marker: np.ndarray
    T_camera_marker_true: np.ndarray
    time_s: float
    q: np.ndarray
    arm: ArmModel
    observable_error_mm: float
    observable_error_deg: float

    @property
    def T_base_camera(self) -> np.ndarray:
        """The calibrated camera pose in the arm's base frame."""
        return self.calibration.T_base_camera


def calibration_scene(model: ArmModel, T_world_base: np.ndarray, T_tool_marker: np.ndarray) -> mujoco.MjSpec:
    """A floor and one arm carrying the marker's boxes at ``T_tool_marker`` in the flange (tool)
    frame (kinematic only: poses are set, not simulated)."""
    spec = new_spec("coopkin_handeye")
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[4, 4, 0.1],
                            rgba=[0.9, 0.9, 0.9, 1])
    tool = add_arm(spec, spec.worldbody, model, "", T_world_base, ServoParams())
    R, p = T_tool_marker[:3, :3], T_tool_marker[:3, 3]
    for i, (c, h) in enumerate(L_BLOCK_BOXES):
        tool.add_geom(name=f"marker_{i}", type=mujoco.mjtGeom.mjGEOM_BOX, size=h, pos=R @ np.asarray(c) + p,
                      quat=matrix_to_quaternion(R), contype=0, conaffinity=0, rgba=[0.9, 0.5, 0.1, 1])
    return spec


def perturbed_arm(model: ArmModel, dh_error: tuple[float, float], rng: np.random.Generator) -> ArmModel:
    """The arm as built: every DH length off by up to ``dh_error[0]`` [m], every angle by up to
    ``dh_error[1]`` [rad] (uniform)."""
    n = model.dof
    lengths, angles = dh_error
    return replace(model, d=model.d + rng.uniform(-lengths, lengths, n),
                   a=model.a + rng.uniform(-lengths, lengths, n),
                   alpha=model.alpha + rng.uniform(-angles, angles, n),
                   theta_offset=model.theta_offset + rng.uniform(-angles, angles, n))


def _perturbed(T: np.ndarray, error: tuple[float, float], rng: np.random.Generator) -> np.ndarray:
    """T moved by ``error[0]`` [m] and turned by ``error[1]`` [rad], both in random directions."""
    u, w = rng.normal(size=3), rng.normal(size=3)
    dT = make_transform(Rotation.from_rotvec(error[1] * w / np.linalg.norm(w)).as_matrix(),
                        error[0] * u / np.linalg.norm(u))
    return T @ dT


def plan_views(setup: CalibrationSetup, model: ArmModel, T_base_camera_guess: np.ndarray,
               rng: np.random.Generator, count: int, max_tries: int = 5000) -> tuple[np.ndarray, np.ndarray]:
    """``count`` joint configurations (N, 6) and planned marker poses in the camera frame (N, 4, 4):
    random positions in the sampling box, the marker facing the camera up to ``tilt``/``spin``
    away, reachable by IK with every link frame above the floor. UnreachableError if too few fit."""
    T_tool_marker, T_world_base = setup.T_tool_marker(), setup.T_world_base
    d = np.asarray(setup.marker_facing, dtype=float)
    Q, T_cm = [], []
    seed: np.ndarray | None = None
    for _ in range(max_tries):
        if len(Q) == count:
            break
        w = setup.box_width / 2
        p = np.array([rng.uniform(-w, w), rng.uniform(-w, w), rng.uniform(*setup.distance)])
        R_face = Rotation.align_vectors([-p], [d])[0]
        turn = Rotation.from_rotvec(rng.uniform(-1, 1, 3) * [setup.tilt, setup.tilt, setup.spin])
        T = make_transform((turn * R_face).as_matrix(), p)
        T_base_tool = T_base_camera_guess @ T @ transform_inverse(T_tool_marker)
        sols = ik_ur_all(model, T_base_tool, np.zeros(6) if seed is None else seed)
        if sols.shape[0] == 0:
            continue
        q = sols[rng.integers(sols.shape[0])] if setup.any_branch else sols[0]
        heights = (T_world_base @ link_frames(model, q))[2:, 2, 3]
        if heights.min() < 0.05:
            continue
        if seed is None:
            seed = q
        Q.append(q)
        T_cm.append(T)
    if len(Q) < count:
        raise UnreachableError(f"only {len(Q)} of {count} calibration poses were reachable")
    return np.array(Q), np.array(T_cm)


def _mask_near(frame: DepthFrame, p_camera: np.ndarray, radius: float,
               up_camera: np.ndarray | None = None) -> DepthFrame:
    """The frame with only the pixels within ``radius`` [m] of ``p_camera`` kept and, given the
    rough up direction ``up_camera`` (camera frame), the floor under the marker removed
    (:func:`floor_pixels`)."""
    rays = frame.intrinsics.ray_directions()
    pts = rays * frame.depth[..., None]
    drop = ~(np.linalg.norm(pts - p_camera, axis=-1) <= radius)
    if up_camera is not None:
        drop |= floor_pixels(pts, ~drop, up_camera)
    return DepthFrame(frame.t, np.where(drop, np.nan, frame.depth).astype(np.float32), frame.intrinsics,
                      frame.T_world_camera)


#: Floor removal: candidates lie within FLOOR_BAND [m] above the lowest points, the plane fitted to
#: them must be within FLOOR_TILT [rad] of the rough up direction, hold FLOOR_SHARE of the points
#: and spread wider than FLOOR_SPREAD [m] (RMS in the plane; the marker's largest face spreads less
#: than 0.07 m); pixels within FLOOR_GAP [m] of it (or below it) are dropped.
FLOOR_BAND, FLOOR_TILT, FLOOR_SHARE, FLOOR_SPREAD, FLOOR_GAP = 0.03, np.radians(10.0), 0.2, 0.08, 0.012


def floor_pixels(pts: np.ndarray, keep: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Mask of the pixels (of ``pts`` (H, W, 3) [m], camera frame, among ``keep``) on the floor
    under the marker: the plane through the lowest points along ``up`` (least squares, twice,
    deterministic), when it is level, large and wide enough to be a floor and not a marker face;
    an all-false mask otherwise."""
    none = np.zeros(keep.shape, dtype=bool)
    sel = keep & np.all(np.isfinite(pts), axis=-1)
    p = pts[sel]
    if p.shape[0] < 100:
        return none
    h = p @ up
    cand = p[h < np.percentile(h, 1.0) + FLOOR_BAND]
    for _ in range(2):
        c = cand.mean(axis=0)
        _, sv, Vt = np.linalg.svd(cand - c, full_matrices=False)
        n = Vt[2] if Vt[2] @ up > 0 else -Vt[2]
        cand = p[np.abs((p - c) @ n) < FLOOR_GAP]
        if cand.shape[0] < 50:
            return none
    spread = sv[1] / np.sqrt(cand.shape[0])
    if n @ up < np.cos(FLOOR_TILT) or cand.shape[0] < FLOOR_SHARE * p.shape[0] or spread < FLOOR_SPREAD:
        return none
    out = none.copy()
    out[sel] = (p - c) @ n < FLOOR_GAP
    return out


def localize_marker(localizer: Localizer, frame: DepthFrame, T_camera_marker_prior: np.ndarray,
                    max_deviation: tuple[float, float] = (0.15, np.radians(20.0)),
                    from_prior: bool = False, at_prior: bool = False) -> np.ndarray | None:
    """T_camera_marker of the L block in ``frame``, or None. The global localization (or, with
    ``from_prior``, the planned orientation moved onto the centroid of the points, which is
    deterministic) and its near-symmetric flip are both ICP-refined on the frame's cloud and the
    better-fitting one is kept; with ``at_prior`` too, the prior pose itself (within a few mm and a
    degree: no flip, short ICP) is refined. It must lie within ``max_deviation`` ([m], [rad]) of
    the prior pose."""
    cloud = localizer.cloud
    pcd = downsample_with_normals(frame_cloud(frame, cloud), cloud)
    pts = np.asarray(pcd.points)
    if pts.shape[0] < 30:
        return None
    model = localizer.model
    if from_prior and at_prior:
        T0 = np.asarray(T_camera_marker_prior, dtype=float)
    elif from_prior:
        R = T_camera_marker_prior[:3, :3]
        facing = (model.normals @ R.T) @ (-T_camera_marker_prior[:3, 3]) > 0
        T0 = make_transform(R, pts.mean(axis=0) - R @ model.points[facing].mean(axis=0))
    else:
        loc = localizer.localize(frame)
        if loc.status != "ok":
            return None
        T0 = loc.T_camera_object
    d = localizer.params.inlier_distance * cloud.voxel
    model_tree = cKDTree(model.points)
    best, best_inliers = T0, -1
    for F in (np.eye(4),) if at_prior else (np.eye(4), L_BLOCK_FLIP):
        T_object_camera = transform_inverse(T0 @ F)
        if from_prior:
            steps = (2 * d, d) if at_prior else (6 * d, 3 * d, 2 * d, d)
            T_object_camera = icp_point_to_plane(pts, model.points, model.normals, T_object_camera, steps,
                                                 tree=model_tree)
        for dist in () if from_prior else (2 * d, d):
            T_object_camera = localizer.refine(pcd, T_object_camera, dist)
        near, _ = model_tree.query(pts @ T_object_camera[:3, :3].T + T_object_camera[:3, 3])
        inliers = int((near < d).sum())
        if inliers > best_inliers:
            best, best_inliers = transform_inverse(T_object_camera), inliers
    dp, dr = transform_error(best, T_camera_marker_prior)
    return best if dp <= 1e3 * max_deviation[0] and dr <= np.degrees(max_deviation[1]) else None


#: Once the rough camera pose's error is known (:func:`_consensus`), views are masked to the
#: marker's radius plus this [m] around the corrected prior, and a view must agree with that prior
#: within AGREE ([m], [rad]).
CORRECTED_MARGIN = 0.03
AGREE = (0.01, np.radians(1.0))


def _agrees(view: tuple[np.ndarray, ...], correction: np.ndarray) -> bool:
    """Whether a found view's marker pose lies within :data:`AGREE` of its corrected plan."""
    mm, deg = transform_error(view[1], correction @ view[4])
    return mm <= 1e3 * AGREE[0] and deg <= np.degrees(AGREE[1])


def _consensus(found: list[tuple[np.ndarray, ...]]) -> np.ndarray | None:
    """The correction T_found inv(T_planned) of one found view with which at least two others
    agree (:func:`_agrees`; the one most agree with, first on ties); None while there is none."""
    corrections = [f[1] @ transform_inverse(f[4]) for f in found]
    counts = [sum(_agrees(f, c) for f in found) for c in corrections]
    best = int(np.argmax(counts))
    return corrections[best] if counts[best] >= 3 else None


def _consistent(found: list[tuple[np.ndarray, ...]], correction: np.ndarray | None) -> list:
    """The found views that agree with ``correction`` (all while it is unknown)."""
    return found if correction is None else [f for f in found if _agrees(f, correction)]


def simulate_calibration(setup: CalibrationSetup | None = None) -> SimCalibration:
    """Plan the views, place the arm, capture, localize the marker, calibrate, compare to truth."""
    t0 = time.perf_counter()
    setup = setup or CalibrationSetup()
    rng = np.random.default_rng(setup.seed)
    model = preset(setup.arm)
    built = perturbed_arm(model, setup.dh_error, np.random.default_rng([setup.seed, 1]))
    encoder = np.random.default_rng([setup.seed, 2])
    T_tool_marker = setup.T_tool_marker()
    mj_model = calibration_scene(built, setup.T_world_base, T_tool_marker).compile()
    mj_data = mujoco.MjData(mj_model)
    T_world_camera = (look_at(setup.camera_eye, setup.camera_target) if setup.T_world_camera is None
                      else np.asarray(setup.T_world_camera, dtype=float))
    offset = np.zeros(model.dof) if setup.encoder_offset is None else np.asarray(setup.encoder_offset, float)
    if offset.shape != (model.dof,) or not np.isfinite(offset).all():
        raise ConfigError(f"encoder_offset needs {model.dof} finite joint offsets [rad], "
                          f"got {setup.encoder_offset}")
    T_base_camera_true = transform_inverse(setup.T_world_base) @ T_world_camera
    camera = SimDepthCamera(mj_model, mj_data, T_world_camera, Intrinsics.from_fov(), setup.noise, setup.seed)
    T_base_camera_guess = _perturbed(T_base_camera_true, setup.guess_error, rng)
    Q, T_cm_planned = plan_views(setup, model, T_base_camera_guess, rng, 2 * setup.views)
    localizer = Localizer(l_block_model(), CloudParams(crop_lo=None, crop_hi=None), LocalizeParams())
    radius = float(np.linalg.norm(_L_BLOCK_HALF)) + MASK_MARGIN
    up = (setup.T_world_base @ T_base_camera_guess)[2, :3]  # world z in the camera frame, roughly
    found: list[tuple[np.ndarray, ...]] = []  # (T_base_tool, T_camera_marker, q_read, true, planned)
    correction = None  # the rough camera pose's error seen in the views: T_found inv(T_planned)
    tried = 0
    for q, T_cm in zip(Q, T_cm_planned, strict=True):
        if len(_consistent(found, correction)) == setup.views:
            break
        tried += 1
        mj_data.qpos[:6] = q
        mujoco.mj_forward(mj_model, mj_data)
        q_read = q + offset + encoder.normal(scale=setup.encoder_sigma, size=q.shape)
        prior = T_cm if correction is None else correction @ T_cm
        r = radius if correction is None else float(np.linalg.norm(_L_BLOCK_HALF)) + CORRECTED_MARGIN
        frame = _mask_near(camera.capture(float(tried)), prior[:3, 3], r, up)
        T_camera_marker = localize_marker(localizer, frame, prior, from_prior=setup.marker_from_prior,
                                          at_prior=setup.marker_from_prior and correction is not None,
                                          **({} if correction is None else {"max_deviation": AGREE}))
        if T_camera_marker is not None:
            true = transform_inverse(T_base_camera_true) @ forward_kinematics(built, q) @ T_tool_marker
            found.append((forward_kinematics(model, q_read), T_camera_marker, q_read, true, T_cm))
            correction = correction if correction is not None else _consensus(found)
    kept = _consistent(found, correction)
    A, B, Q_read, B_true = (np.array([f[k] for f in kept]) for k in range(4))
    result, arm = calibrate(A, B, setup.method), model
    if setup.estimate_dh:
        result, arm = _with_kinematics(result, model, Q_read, B, setup.dh_prior)
    err_mm, err_deg = transform_error(result.T_base_camera, T_base_camera_true)
    obs_mm, obs_deg = transform_error(result.T_base_camera,
                                      transform_inverse(base_shift(model, built)) @ T_base_camera_true)
    return SimCalibration(result, T_base_camera_true, err_mm, err_deg, tried, len(A),
                          int(result.inliers.sum()), A, B, B_true, time.perf_counter() - t0, Q_read, arm,
                          obs_mm, obs_deg)


def _with_kinematics(result: HandEyeResult, nominal: ArmModel, q: np.ndarray, B: np.ndarray,
                     tolerance: tuple[float, float]) -> tuple[HandEyeResult, ArmModel]:
    """The hand-eye result refined jointly with the arm's DH offsets on its inlier views (the
    tolerance is the prior of each offset), its residuals over all views with the calibrated arm."""
    keep = result.inliers
    kin = calibrate_kinematics(nominal, q[keep], B[keep], result.T_base_camera, result.T_tool_marker,
                               tolerance)
    A = np.array([forward_kinematics(kin.arm, qi) for qi in q])
    res_mm, res_deg = view_residuals(A, B, kin.T_base_camera, kin.T_tool_marker)
    return HandEyeResult(kin.T_base_camera, kin.T_tool_marker, f"{result.method}+dh", True, res_mm, res_deg,
                         keep, kin.predicted_error_mm, kin.predicted_error_deg, kin.covariance), kin.arm
