"""Experiment 5 (§5.9): global localization of the box from the depth camera, then particle-filter
tracking while the two arms carry it, a forced loss with automatic recovery, tracking of an
asymmetric object, and hand-eye calibration — all against the simulation's ground truth."""

from __future__ import annotations

import os
import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import mujoco
import numpy as np

from ..cell import Cell
from ..cell.shipped import document_cell
from ..cell.world import arm_models, scene_of
from ..cell.world import build as build_cell
from ..kinematics.model import ArmModel
from ..report.figures import plot_series, plot_tracks
from ..robots.latency import LatencyModel
from ..sim.scene import PadSpec, SceneSpec, scene_xml
from ..spatial import make_transform, matrix_to_quaternion, rot_x, rot_z
from ..trajectory import LiftLineArc
from ..vision.camera import DepthFrame, Intrinsics, backproject, look_at
from ..vision.localize import METHODS, LocalizeParams, Localizer
from ..vision.model import ObjectModel, box_model, l_block_model, rotation_error_deg
from ..vision.sim_camera import SimDepthCamera
from ..vision.tracker import ParticleTracker, TrackerParams
from .common import write_metrics

#: Camera about 1.5 m from the box, looking at it from the front and above.
CAMERA_EYE = (0.0, -1.3, 0.85)
CAMERA_TARGET = (0.0, 0.0, 0.1)
PARK = np.array([0.0, -np.pi / 2, 0.0, -np.pi / 2, 0.0, 0.0])


def one_core() -> None:
    """Pin this process to one CPU so per-frame times are single-core figures."""
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})


def _errors(T_world_true: np.ndarray, T_world_est: np.ndarray, model: ObjectModel) -> tuple[float, float]:
    pos = 1e3 * float(np.linalg.norm(T_world_est[:3, 3] - T_world_true[:3, 3]))
    return pos, rotation_error_deg(T_world_true[:3, :3], T_world_est[:3, :3], model.symmetries)


def localization_trials(model: ArmModel | None, n: int = 100, method: str = "ransac", seed: int = 0,
                        intrinsics: Intrinsics | None = None, spec: SceneSpec | None = None) -> dict:
    """Global localization of the box at ``n`` random poses on the table (arms parked) in the
    default scene, or in ``spec`` (a cell's arms, box and camera; its support removed)."""
    spec = SceneSpec() if spec is None else replace(spec, riser_height=0.0)
    arm = model.with_tool(spec.pad.T_flange_tool()) if model is not None else None
    mj = mujoco.MjModel.from_xml_string(scene_xml(spec, arm))
    d = mujoco.MjData(mj)
    for mount in spec.mounts:
        for j in range(6):
            d.qpos[mj.joint(f"{mount.name}_joint{j + 1}").qposadr[0]] = PARK[j]
    T_world_camera = spec.T_world_camera if spec.T_world_camera is not None else look_at(CAMERA_EYE,
                                                                                       CAMERA_TARGET)
    cam = SimDepthCamera(mj, d, T_world_camera, intrinsics, seed=seed)
    obj = box_model(spec.box.size)
    loc = Localizer(obj, params=LocalizeParams(method=method))
    rng = np.random.default_rng(seed)
    ok, times, pos_err, rot_err = 0, [], [], []
    for _ in range(n):
        R = rot_z(rng.uniform(-np.pi, np.pi)) @ rot_x(rng.integers(0, 4) * np.pi / 2)
        p = np.array([*(np.asarray(spec.box_xy) + rng.uniform(-0.25, 0.25, 2)), spec.box.size[2] / 2])
        d.qpos[0:3], d.qpos[3:7] = p, matrix_to_quaternion(R)
        mujoco.mj_forward(mj, d)
        frame = cam.capture(0.0)
        res = loc.localize(frame)
        times.append(res.time_s)
        if res.status != "ok":
            continue
        e_p, e_r = _errors(make_transform(R, p), frame.T_world_camera @ res.T_camera_object, obj)
        pos_err.append(e_p)
        rot_err.append(e_r)
        ok += e_p < 10.0 and e_r < 5.0
    return {"method": method, "trials": n, "success_rate": ok / n, "time_s_median": float(np.median(times)),
            "time_s_p95": float(np.percentile(times, 95)),
            "position_error_mm_median": float(np.median(pos_err)) if pos_err else float("nan"),
            "rotation_error_deg_median": float(np.median(rot_err)) if rot_err else float("nan")}


@dataclass
class TrackLog:
    """Per-frame record of a tracking run (world frame)."""

    t: list[float] = field(default_factory=list)
    status: list[str] = field(default_factory=list)
    true: list[np.ndarray] = field(default_factory=list)
    est: list[np.ndarray | None] = field(default_factory=list)
    commanded: list[np.ndarray] = field(default_factory=list)
    ms: list[float] = field(default_factory=list)
    clouds: list[tuple[float, np.ndarray]] = field(default_factory=list)  # (t, camera-frame points)

    def summary(self, model: ObjectModel, t_loss: float | None = None) -> dict:
        """The issue's tracking metrics over the frames with a pose."""
        errs = [_errors(T, E, model) for T, E in zip(self.true, self.est, strict=True) if E is not None]
        e = np.array(errs) if errs else np.full((1, 2), np.nan)
        out = {"frames": len(self.t), "lost_frames": sum(s == "lost" for s in self.status),
               "tracking_position_error_mm_median": float(np.median(e[:, 0])),
               "tracking_position_error_mm_p95": float(np.percentile(e[:, 0], 95)),
               "tracking_rotation_error_deg_median": float(np.median(e[:, 1])),
               "tracking_rotation_error_deg_p95": float(np.percentile(e[:, 1], 95)),
               "tracking_ms_per_frame_median": float(np.median(self.ms)),
               "tracking_ms_per_frame_p95": float(np.percentile(self.ms, 95))}
        if t_loss is not None:
            # Recovery: simulated time from the loss to the first correct pose, plus the processing
            # time of the frames in between (the camera does not wait for a slow re-localization).
            after = [k for k, t in enumerate(self.t) if t >= t_loss]
            good = [k for k in after if self.est[k] is not None
                    and _errors(self.true[k], self.est[k], model)[0] < 10.0]
            out["forced_loss_at_s"] = t_loss
            out["recovery_s"] = (float(self.t[good[0]] - t_loss + 1e-3 * sum(self.ms[after[0]:good[0] + 1]))
                                 if good else float("inf"))
        return out


class FrameTap:
    """Captures a frame whenever the simulated time passes the next camera tick and feeds the
    tracker; ``truth`` returns the object's true world pose, ``commanded`` its reference."""

    def __init__(self, camera: SimDepthCamera, tracker: ParticleTracker, truth, commanded,
                 t_loss: float | None = None, cloud_every: int = 10, cloud_stride: int = 8) -> None:
        self.camera, self.tracker = camera, tracker
        self.cloud_every, self.cloud_stride = cloud_every, cloud_stride  # cloud kept every N frames
        self.truth, self.commanded = truth, commanded
        self.next_t = 0.0
        self.t_loss = t_loss
        self.log = TrackLog()

    def __call__(self, t: float) -> None:
        if t + 1e-9 < self.next_t:
            return
        self.next_t += 1.0 / self.camera.rate_hz
        if self.t_loss is not None and t >= self.t_loss and not getattr(self, "_lost_done", False):
            self.tracker.force_loss()
            self._lost_done = True
        frame = self.camera.capture(t)
        res = self.tracker.update(frame)
        lg = self.log
        lg.t.append(t)
        lg.status.append(res.status)
        lg.true.append(self.truth())
        lg.est.append(None if res.T_camera_object is None else frame.T_world_camera @ res.T_camera_object)
        lg.commanded.append(self.commanded())
        lg.ms.append(1e3 * res.time_s)
        if self.cloud_every and (len(lg.t) - 1) % self.cloud_every == 0:
            lg.clouds.append((t, backproject(frame.depth, frame.intrinsics, stride=self.cloud_stride)))


def initial_localization(camera: SimDepthCamera, localizer: Localizer) -> tuple[DepthFrame, object]:
    """First frame and its global localization."""
    frame = camera.capture(0.0)
    return frame, localizer.localize(frame)


def track_carry(model: ArmModel | None, *, t_loss: float | None = 12.0, seed: int = 0,
                intrinsics: Intrinsics | None = None, tracker: TrackerParams | None = None,
                cell: Cell | None = None) -> tuple[dict, TrackLog]:
    """The carry of ``cell`` (default: the document's two-arm carry of the §7 path with ``model``
    arms), tracked by the camera (the cell's, else the default pose) at 30 Hz."""
    cell = cell or document_cell()
    cw = build_cell(cell if model is None else cell.override("arms.preset", model.name), LatencyModel())
    spec, world, runner, phases = cw.scene, cw.world, cw.runner, cw.phases
    T_world_camera = spec.T_world_camera if spec.T_world_camera is not None else look_at(CAMERA_EYE,
                                                                                       CAMERA_TARGET)
    cam = SimDepthCamera(world.mj_model, world.mj_data, T_world_camera, intrinsics, seed=seed)
    obj = box_model(spec.box.size)
    loc = Localizer(obj)
    trk = ParticleTracker(obj, loc, tracker)
    box_id = world.mj_model.body("box").id
    d = world.mj_data

    def truth() -> np.ndarray:
        return make_transform(d.xmat[box_id].reshape(3, 3), d.xpos[box_id])

    frame, first = initial_localization(cam, loc)
    init = {"status": first.status, "score": first.score, "time_s": first.time_s}
    if first.status == "ok":
        init["position_error_mm"], init["rotation_error_deg"] = _errors(
            truth(), frame.T_world_camera @ first.T_camera_object, obj)
        trk.initialize(first.T_camera_object, 0.0)
    commanded = {"p": spec.box_start()}
    observe = runner.observe
    tap = FrameTap(cam, trk, truth, lambda: commanded["p"].copy(), t_loss)

    def observe_and_track() -> dict:
        if len(runner.log.p_object_d):
            commanded["p"] = runner.log.p_object_d[-1]
        tap(world.time)
        return observe()

    runner.observe = observe_and_track
    wall = time.perf_counter()
    runner.run(make_transform(p=spec.box_start()), phases)
    metrics = {"initial_localization": init, **tap.log.summary(obj, t_loss),
               "carry_stopped": runner.log.stopped, "wall_time_s": time.perf_counter() - wall}
    return metrics, tap.log


def track_asymmetric(*, duration: float | None = None, seed: int = 0, intrinsics: Intrinsics | None = None,
                     tracker: TrackerParams | None = None) -> tuple[dict, TrackLog]:
    """An asymmetric L block moved along the §7 path (kinematically), tracked without symmetry."""
    xml = """<mujoco><option timestep="0.002"/><worldbody>
<geom name="table" type="box" size="1.2 0.8 0.05" pos="0 0 -0.05"/>
<body name="obj" mocap="true" pos="0 0 0.1">
<geom type="box" size="0.1 0.06 0.05" pos="0 0 -0.05" contype="0" conaffinity="0"/>
<geom type="box" size="0.04 0.06 0.05" pos="0.06 0 0.05" contype="0" conaffinity="0"/>
</body></worldbody></mujoco>"""
    mj = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(mj)
    cam = SimDepthCamera(mj, d, look_at(CAMERA_EYE, CAMERA_TARGET), intrinsics, seed=seed)
    obj = l_block_model()
    loc = Localizer(obj)
    trk = ParticleTracker(obj, loc, tracker)
    R0 = rot_z(0.6)
    path = LiftLineArc(np.array([0.0, 0.0, 0.1]), R0, (-1.0, 0.0, 0.0), z_d=0.1, r=0.2)
    T_end = duration if duration is not None else path.duration
    state = {"T": make_transform(R0, path.p0)}

    def truth() -> np.ndarray:
        return state["T"].copy()

    tap = FrameTap(cam, trk, truth, lambda: state["T"][:3, 3].copy())
    t = 0.0
    while t <= T_end:
        s = path.at(t)
        state["T"] = make_transform(s.R, s.p)
        d.mocap_pos[0], d.mocap_quat[0] = s.p, matrix_to_quaternion(s.R)
        mujoco.mj_forward(mj, d)
        if t == 0.0:
            _, first = initial_localization(cam, loc)
            if first.status == "ok":
                trk.initialize(first.T_camera_object, 0.0)
            tap.next_t = 1.0 / cam.rate_hz
        else:
            tap(t)
        t += 1.0 / cam.rate_hz
    return tap.log.summary(obj), tap.log


def _figures(out_dir: Path, log: TrackLog, title: str) -> None:
    t = np.asarray(log.t)
    true = np.array([T[:3, 3] for T in log.true])
    est = np.array([E[:3, 3] if E is not None else [np.nan] * 3 for E in log.est])
    cmd = np.asarray(log.commanded)
    plot_tracks(out_dir / "tracked_path.png", {"commanded": cmd, "true": true, "tracked": est},
                f"Object path: commanded, true and tracked (world) — {title}")
    err = 1e3 * np.linalg.norm(est - true, axis=1)
    plot_series(out_dir / "tracking_error.png", t, {"|p_tracked - p_true|": err}, "[mm]",
                f"Tracking position error — {title}")
    plot_series(out_dir / "tracking_time.png", t, {"per frame": np.asarray(log.ms)}, "[ms]",
                f"Tracker time per frame (one core) — {title}")


def run(model: ArmModel | None, out_dir: Path, *, trials: int = 100, compare_trials: int = 20,
        handeye: bool = True, cell: Cell | None = None) -> dict:
    """Everything, with figures and metrics.json in ``out_dir``: on the document's scene with
    ``model`` arms, or on ``cell`` (its arms, box and camera; its carry on its own path; ``model``
    overrides its presets)."""
    one_core()
    out_dir.mkdir(parents=True, exist_ok=True)
    spec = None
    if cell is not None:
        cell = cell if model is None else cell.override("arms.preset", model.name)
        spec = scene_of(cell, arm_models(cell, PadSpec()))
        model = None
    print("tracking: global localization trials ...", file=sys.stderr)
    comparison = {m: localization_trials(model, compare_trials, m, seed=1, spec=spec) for m in METHODS}
    main = localization_trials(model, trials, "ransac", seed=0, spec=spec)
    print("tracking: two-arm carry with the camera ...", file=sys.stderr)
    carry, carry_log = track_carry(model, cell=cell)
    (out_dir / "carry").mkdir(exist_ok=True)
    _figures(out_dir / "carry", carry_log, "two-arm carry")
    print("tracking: asymmetric object ...", file=sys.stderr)
    asym, asym_log = track_asymmetric()
    (out_dir / "asymmetric").mkdir(exist_ok=True)
    _figures(out_dir / "asymmetric", asym_log, "asymmetric L block")
    metrics = {"experiment": "tracking", "camera_eye_m": list(CAMERA_EYE),
               "localization_success_rate": main["success_rate"],
               "localization_time_s_median": main["time_s_median"], "localization": main,
               "localization_method_comparison": comparison,
               **{k: v for k, v in carry.items()
                  if k.startswith(("tracking_", "lost_", "recovery", "forced"))},
               "carry": carry, "asymmetric": asym,
               "document": {"update_period_s": 0.08, "error": "cm-level", "rotation": "lost (symmetric box)"}}
    if handeye:
        from ..vision.handeye_sim import CalibrationSetup, simulate_calibration

        print("tracking: hand-eye calibration ...", file=sys.stderr)
        he = simulate_calibration(CalibrationSetup())
        metrics["handeye_position_error_mm"] = he.position_error_mm
        metrics["handeye_rotation_error_deg"] = he.rotation_error_deg
        metrics["handeye"] = {"views_used": he.views_used, "poses_tried": he.poses_tried,
                              "method": he.calibration.method, "time_s": he.time_s}
    write_metrics(out_dir, metrics, cell=cell, seeds={"localization_trials": 0, "method_comparison": 1,
                                                      "carry_camera": 0, "asymmetric_camera": 0})
    keys = ["localization_success_rate", "localization_time_s_median", "tracking_position_error_mm_median",
            "tracking_position_error_mm_p95", "tracking_rotation_error_deg_median",
            "tracking_rotation_error_deg_p95", "tracking_ms_per_frame_median", "lost_frames", "recovery_s",
            "handeye_position_error_mm", "handeye_rotation_error_deg"]
    print("\ntracking")
    for k in keys:
        if k in metrics:
            v = metrics[k]
            print(f"  {k:40s} {v:.4g}" if isinstance(v, float) else f"  {k:40s} {v}")
    return metrics
