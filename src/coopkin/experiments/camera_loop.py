"""The camera in the loop (the document's system): the camera's pose from the cell's simulated
hand-eye routine (or the pose the cell gives), the box found by verified global localization in a
depth frame of the simulated cell, the grasp and the carry planned from that estimate, the particle
filter tracking the box during the carry. The box is set down a seeded few millimetres away from
where the cell file says and turned by a seeded few degrees, so a plan from the file would miss
what the camera sees; the grasp is planned from the estimated position and yaw.

Ground truth (the simulator's box and camera poses) only scores: it renders the frames and is
compared with the estimates afterwards; nothing the planner, the controller or the tracker reads
comes from it."""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, NamedTuple

import mujoco
import numpy as np

from ..cell import Cell
from ..cell.path import box_start, object_start
from ..cell.world import arm_models, scene_of
from ..sim.scene import PadSpec, SceneSpec, scene_spec
from ..spatial import make_transform, rot_z
from ..vision.camera import DepthFrame
from ..vision.handeye import transform_error
from ..vision.handeye_sim import CalibrationSetup
from ..vision.model import ObjectModel, box_model, rotation_error_deg
from ..vision.pipeline import (
    CameraEstimate,
    ObjectEstimate,
    camera_from_handeye,
    camera_sigma,
    check_graspable,
    localize_object,
)
from ..vision.render import Window, window_around
from ..vision.self_filter import SelfFilter
from ..vision.sim_camera import SimDepthCamera
from ..vision.tracker import ParticleTracker, TrackerParams
from ..vision.verified import VerifiedLocalizer
from ..vision.verify import VerifyParams

if TYPE_CHECKING:
    from ..cell.world import CarryWorld
    from ..logs import McapLog
    from .tracking import FrameTap

_log = logging.getLogger(__name__)
#: The box is set down up to this far [m] from the cell's position along x and y, and turned up to
#: this much [rad] about the vertical from the cell's yaw (seeded, uniform).
PLACEMENT_ERROR = 0.015
PLACEMENT_YAW = np.radians(3.0)
#: The arms' joints while the camera localizes the box (upright, out of its way) [rad].
PARK = np.array([0.0, -np.pi / 2, 0.0, -np.pi / 2, 0.0, 0.0])
#: With ``CameraLoop.window``: every this many frames (those whose cloud the log keeps, see
#: ``FrameTap.cloud_every``) the whole image is simulated, and the window around the tracked
#: object is widened by this many pixels (the noise's lateral shifts, the verification's margin).
WHOLE_EVERY = 10
WINDOW_MARGIN_PX = 12


class Perception(NamedTuple):
    """What the camera found before any motion: the camera estimate (``handeye`` None when the cell
    gives the pose), the object estimate, the cell the carry is planned with (the object where the
    camera saw it), the scene the simulator holds (the truth, to score only), the object model and
    the cell file's object position [m]."""

    T_world_camera: np.ndarray
    handeye: CameraEstimate | None
    estimate: ObjectEstimate
    plan: Cell
    truth: SceneSpec
    model: ObjectModel
    nominal_xy: np.ndarray


class TrueWorld(NamedTuple):
    """Where the simulated cell differs from its file (robustness studies; no estimator reads it):
    the scene (arm bases, box, camera mount), each arm's encoder zero offsets [rad] (cell order;
    empty: none) and the half-width [rad] of those offsets that a calibration may assume."""

    scene: SceneSpec
    encoder_offsets: tuple[np.ndarray, ...] = ()
    encoder_tolerance_rad: float = 0.0


def true_scene(cell: Cell, seed: int, pad: PadSpec | None = None,
               world: SceneSpec | None = None) -> SceneSpec:
    """The cell's scene (or ``world``, the truly simulated one) with the box set down a seeded
    offset (up to :data:`PLACEMENT_ERROR`) from the cell's position, turned up to
    :data:`PLACEMENT_YAW` from its yaw."""
    pad = pad or PadSpec()
    scene = world if world is not None else scene_of(cell, arm_models(cell, pad), pad)
    rng = np.random.default_rng([seed, 9])
    offset = rng.uniform(-PLACEMENT_ERROR, PLACEMENT_ERROR, 2)
    yaw = scene.box_yaw + float(rng.uniform(-PLACEMENT_YAW, PLACEMENT_YAW))
    return replace(scene, box_xy=tuple(float(v) for v in np.asarray(scene.box_xy) + offset), box_yaw=yaw)


def handeye_setup(cell: Cell, seed: int, world: TrueWorld | None = None) -> CalibrationSetup:
    """The cell's hand-eye routine: its calibration arm shows the L-block marker to the camera
    from 20 views between 5 and 35 cm nearer than the object. With ``world`` the arm stands on
    its true base, the camera on its true mount, the encoders read their zero offsets, and the
    calibration's prior on the joint offsets adds in quadrature the standard deviation of the
    encoders' zero offsets (uniform within the tolerance: tolerance / sqrt(3))."""
    cam = cell.camera
    T = cam.T_world_camera
    i = handeye_arm(cell)
    arm = cell.arms[i]
    eye = T[:3, 3]
    d = float(np.linalg.norm(box_start(cell) - eye))
    true: dict = {}
    if world is not None:
        length, angle = CalibrationSetup.dh_prior
        true = {"T_world_base": np.asarray(world.scene.mounts[i].T_world_base, float),
                "T_world_camera": world.scene.T_world_camera,
                "encoder_offset": tuple(world.encoder_offsets[i]) if world.encoder_offsets else None,
                "dh_prior": (length, float(np.hypot(angle, world.encoder_tolerance_rad / np.sqrt(3.0))))}
    return CalibrationSetup(**{"arm": _preset_of(arm.preset), "T_world_base": np.asarray(arm.T_world_base),
                               "camera_eye": tuple(eye), "camera_target": tuple(eye + d * T[:3, 2]),
                               "marker_facing": (0.3, -1.0, 0.6), "distance": (d - 0.35, d - 0.05),
                               "box_width": 0.25, "views": cam.handeye_views, "seed": seed, **true})


def handeye_arm(cell: Cell) -> int:
    """Index of the arm that calibrates the camera (``camera.handeye_arm``, default the first)."""
    name = cell.camera.handeye_arm or cell.arms[0].name
    return next(k for k, a in enumerate(cell.arms) if a.name == name)


def _preset_of(name: str) -> str:
    return "ur5" if name == "ur5_document" else name


def perceive(cell: Cell, seed: int = 0, tolerance: tuple[float, float] | None = None,
             world: TrueWorld | None = None, check: bool = True) -> Perception:
    """Calibrate the camera (when the cell asks for it), localize the box in a frame of the
    simulated cell with the arms parked, and decide: GraspRefused (exit 2, with the scores) when
    the estimate is ambiguous, not found, or (with ``check``; without it the caller decides with
    :func:`~coopkin.vision.pipeline.check_graspable`) its expected error exceeds ``tolerance``
    [mm, deg] (default: the cell's grasp tolerance). ``world``: the cell as truly simulated
    (default: as its file says); the estimators still know only the file."""
    cam = cell.camera
    if cam.T_world_camera is None:
        raise cell.error("camera", "the camera in the loop needs a camera: give camera.position and "
                         "camera.target")
    if cell.object.mesh is not None:
        raise cell.error("object.mesh", "the camera in the loop localizes box objects only (give "
                         "object.size, or run without the camera)")
    handeye = None
    if cam.handeye:
        _log.info("hand-eye calibration of the camera with %s (%d views) ...",
                  cam.handeye_arm or cell.arms[0].name, cam.handeye_views)
        T_world_base = np.asarray(cell.arms[handeye_arm(cell)].T_world_base, float)  # as the cell says
        handeye = camera_from_handeye(handeye_setup(cell, seed, world), T_world_base)
        camera = handeye
    else:  # the cell's pose is taken as calibrated elsewhere: no camera error is expected
        camera = CameraEstimate(np.asarray(cam.T_world_camera, float), 0.0, 0.0, None)
    truth = true_scene(cell, seed, world=None if world is None else world.scene)
    model = box_model(cell.object.size)
    frame = _parked_frame(truth, truth.T_world_camera, seed)
    _log.info("localizing the box in the depth frame ...")
    est = localize_object(VerifiedLocalizer(model), frame, camera, np.asarray(cell.object.size))
    T = est.T_world_object
    if check or T is None:
        T = check_graspable(est, *(tolerance or (cell.grasp.tolerance_mm, cell.grasp.tolerance_deg)))
    x, y, yaw = planar_pose(T, model.symmetries, cell.object.yaw)
    plan = replace(cell, object=replace(cell.object, xy=(x, y), yaw=yaw))
    return Perception(camera.T_world_camera, handeye, est, plan, truth, model, np.asarray(cell.object.xy))


def planar_pose(T_world_object: np.ndarray, symmetries: np.ndarray,
                yaw_nominal: float) -> tuple[float, float, float]:
    """(x [m], y [m], yaw [rad]) a box resting on its support is grasped at: the estimate's
    position and the yaw of its symmetric equivalent nearest the nominal orientation Rz(yaw_nominal)
    (so the cell's faces stay the faces it names; its small tilt is the support's, ignored)."""
    R0 = rot_z(yaw_nominal)
    R = min((T_world_object[:3, :3] @ S for S in symmetries),
            key=lambda Rs: rotation_error_deg(R0, Rs, np.eye(3)[None]))
    return float(T_world_object[0, 3]), float(T_world_object[1, 3]), float(np.arctan2(R[1, 0], R[0, 0]))


def _parked_frame(truth: SceneSpec, T_world_camera_true: np.ndarray, seed: int) -> DepthFrame:
    """One depth frame of the true scene with every arm parked (rendered from the true mount)."""
    mj = scene_spec(truth).compile()
    d = mujoco.MjData(mj)
    for m in truth.mounts:
        for j in range(6):
            d.qpos[mj.joint(f"{m.name}_joint{j + 1}").qposadr[0]] = PARK[j]
    mujoco.mj_forward(mj, d)
    return SimDepthCamera(mj, d, T_world_camera_true, seed=seed).capture(0.0)


def grasp_scores(p: Perception) -> dict:
    """The perception figures of a run (metrics.json): the error of the pose the grasp is planned
    from (its x, y and yaw from the camera; its height from the cell's known support) against the
    truth, the expected error, the localization's scores and, with hand-eye, the camera's error."""
    T_true = make_transform(rot_z(p.truth.box_yaw), p.truth.box_start())
    T_plan = object_start(p.plan)
    T_est = p.estimate.T_world_object
    loc = p.estimate.localization
    out = {"grasp_pose_error_mm": 1e3 * float(np.linalg.norm(T_plan[:2, 3] - T_true[:2, 3])),
           "grasp_pose_error_deg": rotation_error_deg(T_true[:3, :3], T_plan[:3, :3], p.model.symmetries),
           "grasp_expected_error_mm": p.estimate.expected_error_mm,
           "grasp_expected_error_deg": p.estimate.expected_error_deg,
           "estimate_height_error_mm": 1e3 * float(T_est[2, 3] - T_true[2, 3]),
           "localization": {"status": loc.status, "score": loc.score, "rival_score": loc.rival_score,
                            "coverage": loc.coverage, "time_s": loc.time_s,
                            "distance_m": float(np.linalg.norm(loc.T_camera_object[:3, 3]))},
           "box_placement_offset_mm": (1e3 * (np.asarray(p.truth.box_xy) - p.nominal_xy)).tolist(),
           "planned_object_xy_m": list(p.plan.object.xy), "true_object_xy_m": list(p.truth.box_xy),
           "planned_object_yaw_deg": float(np.degrees(p.plan.object.yaw)),
           "true_object_yaw_deg": float(np.degrees(p.truth.box_yaw)),
           "camera": "hand-eye" if p.handeye is not None else "given by the cell"}
    if p.handeye is not None:
        cal = p.handeye.calibration
        sigma = camera_sigma(T_est[:3, 3], p.handeye)
        mm, deg = transform_error(p.T_world_camera, p.truth.T_world_camera)
        T_local = p.truth.T_world_camera @ np.linalg.inv(p.T_world_camera) @ T_est  # with the true camera
        out["localization"]["error_mm"] = 1e3 * float(np.linalg.norm(T_local[:2, 3] - T_true[:2, 3]))
        out["handeye"] = {"T_world_camera": p.T_world_camera.tolist(), "camera_error_mm": mm,
                          "camera_error_deg": deg,
                          "predicted_error_mm": p.handeye.predicted_error_mm,
                          "predicted_error_deg": p.handeye.predicted_error_deg,
                          "object_sigma_mm": sigma[0], "object_sigma_deg": sigma[1],
                          "observable_error_mm": cal.observable_error_mm,
                          "observable_error_deg": cal.observable_error_deg,
                          "views_used": cal.views_used, "poses_tried": cal.poses_tried, "time_s": cal.time_s}
    return out


@dataclass
class CameraLoop:
    """The camera during one carry: frames rendered at the true mount but labelled with the
    estimated camera pose, the particle filter started from the grasp estimate, an optional
    forced loss at ``t_loss`` [s] (recovery is scored). With ``window``, while the tracker holds a
    pose only the image window its next update reads is simulated (rendered, given noise, self-
    filtered; the rest of the frame is NaN), from its estimate alone: the sphere of the model's
    radius, the tracker's 2 cm search margin and one frame at its ``max_speed``, and
    :data:`WINDOW_MARGIN_PX`; every :data:`WHOLE_EVERY`-th frame and whenever the tracker has no
    pose, the whole image. A global localization the tracker runs while in doubt then searches
    only the window. Without ``window`` every frame is simulated whole, and the self-filter (a
    processing step, not the camera) blanks the arms in that window widened by the reach of the
    tracker's checks (:class:`~coopkin.vision.verify.VerifyParams`: the measured points they
    weigh around the model), the whole image on those same frames and whenever the tracker runs
    a global localization (which reads it all)."""

    perception: Perception
    seed: int = 0
    t_loss: float | None = None
    tracker: TrackerParams | None = None
    track: bool = True
    tap: FrameTap | None = None
    window: bool = False

    def attach(self, cw: CarryWorld) -> None:
        """Feed the tracker from ``cw``'s world once per camera tick during the carry."""
        if not self.track:
            return
        from .tracking import FrameTap

        p = self.perception
        T_cam = p.T_world_camera
        runner = cw.runner
        camera = SimDepthCamera(cw.world.mj_model, cw.world.mj_data, p.truth.T_world_camera, seed=self.seed)
        arms = SelfFilter(cw.world.mj_model, [a.name for a in p.plan.arms], T_cam, camera.K)
        filtered = _ArmFilter(arms, lambda: runner.log.q[-1], complete=not self.window)
        trk = ParticleTracker(p.model, _FilteredLocalizer(p.model, filtered), self.tracker)
        trk.initialize(np.linalg.inv(T_cam) @ p.estimate.T_world_object, 0.0)
        reach = p.model.radius + 0.02 + trk.params.max_speed / camera.rate_hz
        if not self.window:  # the self-filter's window also covers the band the checks read
            reach += VerifyParams().reach

        def window(k: int) -> Window | None:  # from the tracker's estimate only
            T = trk.estimate
            if T is None or k % WHOLE_EVERY == 0:
                return None
            return window_around(camera.K, T[:3, 3], reach, WINDOW_MARGIN_PX)

        sim = _Relabelled(camera, T_cam, filtered, window, self.window)
        d, box_id = cw.world.mj_data, cw.world.mj_model.body("box").id

        def truth() -> np.ndarray:  # scores only
            return make_transform(d.xmat[box_id].reshape(3, 3), d.xpos[box_id])

        def commanded() -> np.ndarray:
            return runner.log.p_object_d[-1].copy() if len(runner.log.p_object_d) else box_start(p.plan)

        self.tap = FrameTap(sim, trk, truth, commanded, self.t_loss)
        runner.hook = _FrameHook(self.tap, cw.world)

    def metrics(self) -> dict:
        """Grasp scores and, when tracked, the tracking figures."""
        out = {"perception": grasp_scores(self.perception)}
        out.update({k: out["perception"][k] for k in ("grasp_pose_error_mm", "grasp_pose_error_deg")})
        if self.tap is not None:
            out["tracking"] = self.tap.log.summary(self.perception.model, self.t_loss)
        return out

    def write(self, log: McapLog) -> None:
        """The camera's topics (:func:`coopkin.logs.carry.write_camera`): ``world -> camera`` (the
        estimate), the tracker's pose on /object/pose/estimated, its status changes on /rosout, the
        decimated depth clouds on /camera/depth/points."""
        from ..logs.carry import write_camera
        from .tracking import TrackLog

        track = self.tap.log if self.tap is not None else TrackLog()
        write_camera(log, track, self.perception.T_world_camera)


class _FrameHook:
    """The runner's hook (:class:`~coopkin.carry.PeriodHook`) that gives ``tap`` the world's
    time [s]; due after the period that reaches its next camera tick."""

    def __init__(self, tap: FrameTap, world) -> None:
        self.tap, self.world = tap, world

    def __call__(self) -> None:
        self.tap(self.world.time)

    def periods_left(self) -> int:
        # the tap's own test: due once t + 1e-9 >= next_t
        return max(1, int(np.ceil((self.tap.next_t - 1e-9 - self.world.time) / self.world.period)))


class _ArmFilter:
    """The self-filter of each frame's depth at the arms' last measured joints (``q()``, (arms,
    6) [rad]), in the frame's window (None: whole); with ``complete``, :meth:`complete` blanks
    the rest of the last frame filtered in a window when something reads all of it."""

    def __init__(self, arms: SelfFilter, q, complete: bool) -> None:
        self.arms, self.q, self.completes = arms, q, complete
        self._last: list | None = None  # [the output, its joints, its completion or None]

    def __call__(self, depth: np.ndarray, window: Window | None) -> np.ndarray:
        """``depth`` (a frame just captured, its own) self-filtered in place."""
        q = np.array(self.q(), dtype=float)
        out = self.arms.apply(depth, q, window, in_place=True)
        self._last = [out, q, None] if self.completes and window is not None else None
        return out

    def complete(self, depth: np.ndarray) -> np.ndarray:
        """``depth`` self-filtered whole: the last frame's, completed once (the filter is the
        same at its pixels already filtered: it blanks by depth against the arms' rendering), or
        ``depth`` itself when it is already whole or not that frame's."""
        if self._last is None or depth is not self._last[0]:
            return depth
        if self._last[2] is None:
            self._last[2] = self.arms.apply(depth, self._last[1])
        return self._last[2]


class _FilteredLocalizer(VerifiedLocalizer):
    """The localizer of ``model`` reading depth images the :class:`_ArmFilter` ``arms`` completes
    first (its global search reads the whole image)."""

    def __init__(self, model: ObjectModel, arms: _ArmFilter) -> None:
        super().__init__(model)
        self._arms = arms

    def localize_depth(self, depth: np.ndarray, K, up: np.ndarray | None = None,
                       mask: np.ndarray | None = None):
        return super().localize_depth(self._arms.complete(depth), K, up, mask)


class _Relabelled:
    """A simulated camera whose frames carry the estimated T_world_camera, not the true one, with
    ``filter(depth, window)`` applied to each depth image; ``window(k)`` gives the window of
    frame k (None: none), simulated alone with ``simulate_window`` (else the whole frame is, and
    the window is the filter's); ``pixels`` counts the pixels simulated."""

    def __init__(self, camera: SimDepthCamera, T_world_camera: np.ndarray, filter, window,
                 simulate_window: bool) -> None:
        self.camera, self.T_world_camera, self.filter = camera, np.asarray(T_world_camera, float), filter
        self.rate_hz = camera.rate_hz
        self.window, self.simulate_window, self.frames, self.pixels = window, simulate_window, 0, 0

    def capture(self, t: float) -> DepthFrame:
        w = self.window(self.frames)
        self.frames += 1
        K = self.camera.K
        part = w if self.simulate_window else None
        self.pixels += K.width * K.height if part is None else part.width * part.height
        f = self.camera.capture(t, window=part)
        return DepthFrame(f.t, self.filter(f.depth, w), f.intrinsics, self.T_world_camera.copy())
