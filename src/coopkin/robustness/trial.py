"""One perturbed carry trial: ``trial(setup, perturbation, seed) -> metrics``.

The controller plans and runs with the nominal cell; the world holds the perturbation. Ground truth
(box pose and velocity, true pad forces, true joint angles) is recorded only to score the trial."""

from __future__ import annotations

import time
from dataclasses import dataclass, fields, replace
from pathlib import Path

import numpy as np

from ..carry import CarryTimeout
from ..cell import Cell
from ..cell.world import arm_models, grasp_params, scene_of
from ..cell.world import build as build_cell
from ..errors import ConfigError, CoopkinError
from ..experiments import dual_arm
from ..ftsensor import SENSORS
from ..grasp import GRAVITY, GraspParams
from ..robots.latency import LatencyModel
from ..sim.scene import PadSpec, SceneSpec
from ..sim.truth import TruthRecorder
from .perturbation import Perturbation, Spread, draw

HELD = ("lift-off", "carry", "place")
#: Wall-clock bound [s] of a trial, and of one with the camera in the loop (hand-eye calibration,
#: localization and the tracker at 30 Hz during the carry, on one core).
TIME_LIMIT_S = 60.0
PERCEPTION_TIME_LIMIT_S = 300.0
#: Error [m] below the reference height beyond which the box has fallen (dropped).
DROP_HEIGHT = 0.03


@dataclass(frozen=True)
class TrialSetup:
    """What every trial of a run shares: the nominal cell (``cell``; None: the document's cell with
    the carry ``run``, a name of ``dual_arm.RUNS`` or a
    :class:`~coopkin.experiments.dual_arm.RunSpec`), and what overrides it (None: the cell's own):
    the arm preset, grasp settings, gain, period and the force sensor model (a key of
    :data:`coopkin.ftsensor.SENSORS`, its noise and bias replaced by each draw); with ``perception``
    the camera in the loop (:mod:`coopkin.robustness.perceived`; the draw then moves the camera
    mount); the wall-clock bound [s] (None: :data:`TIME_LIMIT_S`, with perception
    :data:`PERCEPTION_TIME_LIMIT_S`) and how long [s] the world runs on after a stop to see whether
    the box falls."""

    arm: str | None = None
    run: str | dual_arm.RunSpec = "path"
    cell: Cell | None = None
    params: GraspParams | None = None
    kp: float | None = None
    period: float | None = None
    sensor: str | None = None
    perception: bool = False
    time_limit_s: float | None = None
    settle_s: float = 2.0

    def __post_init__(self) -> None:
        for name in ("kp", "period", "time_limit_s"):
            v = getattr(self, name)
            if v is not None and not (np.isfinite(v) and v > 0):
                raise ConfigError(f"{name} must be positive and finite, got {v}")
        if not (np.isfinite(self.settle_s) and self.settle_s >= 0):
            raise ConfigError(f"settle_s must be >= 0, got {self.settle_s}")
        if self.cell is not None and self.run != "path":
            raise ConfigError("a run chooses one of the document's carries; with a cell the cell's own "
                              "path runs")
        cell = self.nominal()
        if self.perception and cell.camera.T_world_camera is None:
            raise ConfigError(f"the cell {cell.name!r} has no camera: perception needs camera.position and "
                              "camera.target")
        if self.perception and cell.object.mesh is not None:
            raise ConfigError(f"the cell {cell.name!r} holds a mesh object: the camera in the loop localizes "
                              "box objects only")
        name = cell.controller.force_sensor
        if name not in SENSORS:
            raise ConfigError(f"the Monte Carlo perturbs the pad force sensors' noise and bias; the "
                              f"sensor {name!r} has none: choose one of {sorted(SENSORS)}")

    #: Keys a sweep may set: these fields, and every field of :class:`GraspParams`.
    SWEEP_KEYS = ("kp", "period")

    @classmethod
    def sweep_keys(cls) -> list[str]:
        """Every parameter ``with_values`` accepts."""
        return [*cls.SWEEP_KEYS, *(f.name for f in fields(GraspParams))]

    def with_values(self, **values: float) -> TrialSetup:
        """A copy with sweep parameters set (e.g. ``kp=4, squeeze_force=20``)."""
        unknown = sorted(set(values) - set(self.sweep_keys()))
        if unknown:
            raise ConfigError(f"unknown sweep key(s) {unknown}; choose from {self.sweep_keys()}")
        grasp = {k: v for k, v in values.items() if k not in self.SWEEP_KEYS}
        own = {k: v for k, v in values.items() if k in self.SWEEP_KEYS}
        return replace(self, params=replace(self.grasp(), **grasp), **own)

    def _memo(self, name: str, make):
        """``make()`` once per setup (kept with it, also through pickling: a Ray task's setup brings
        its cell and scene)."""
        if name not in self.__dict__:
            object.__setattr__(self, name, make())
        return self.__dict__[name]

    def nominal(self) -> Cell:
        """The cell the controller plans with, overrides applied (the perturbation perturbs it)."""
        return self._memo("_nominal", self._nominal)

    def _nominal(self) -> Cell:
        if self.cell is not None:
            c = self.cell
        else:
            run = self.run if isinstance(self.run, dual_arm.RunSpec) else dual_arm.RUNS[self.run]
            c = dual_arm.run_cell(run)
        for key, value in (("arms.preset", self.arm), ("controller.kp", self.kp),
                           ("controller.period", self.period), ("controller.force_sensor", self.sensor)):
            if value is not None:
                c = c.override(key, value)
        return c

    @property
    def limit_s(self) -> float:
        """The wall-clock bound [s] of one trial."""
        if self.time_limit_s is not None:
            return self.time_limit_s
        return PERCEPTION_TIME_LIMIT_S if self.perception else TIME_LIMIT_S

    def grasp(self) -> GraspParams:
        """The grasp settings (default: the cell's squeeze force)."""
        return self.params if self.params is not None else grasp_params(self.nominal())

    def scene(self) -> SceneSpec:
        """The nominal cell's scene."""
        c = self.nominal()
        return self._memo("_scene", lambda: scene_of(c, arm_models(c, PadSpec()), PadSpec()))

    def describe(self) -> dict:
        """What a run records about its setup."""
        c = self.nominal()
        run = None if self.cell is not None else getattr(self.run, "name", self.run)
        return {"cell": c.summary(), "run": run, "kp": c.controller.kp, "period_s": c.controller.period,
                "squeeze_force_n": self.grasp().squeeze_force, "perception": self.perception,
                "time_limit_s": self.limit_s}


def _score(setup: TrialSetup, pert: Perturbation, rec: TruthRecorder, log, model, world,
           normals: np.ndarray) -> dict:
    """The trial's outcome on ground truth; ``normals``: the held faces' outward normals (object frame)."""
    n = rec.n
    phase = np.asarray(log.phase[:n])
    held = np.isin(phase, HELD)
    out: dict = {"completed": not log.stopped and "release" in log.phases, "stopped": log.stopped}
    q = rec.q[:n]
    lim = model.limits
    qd = np.abs(np.asarray(log.qd_cmd[:n])) if n else np.zeros((0, 2, 6))
    out["max_normal_force_n"] = float(rec.F[:n].max()) if n else 0.0  # from first touch to release
    out["joint_limit_violations"] = int(np.sum(np.any((q < lim.q_min) | (q > lim.q_max), axis=(1, 2)))
                                        + np.sum(np.any(qd > lim.qd_max * (1 + 1e-9), axis=(1, 2))))
    p_d = np.asarray(log.p_object_d[:n])
    if not np.any(held):
        return {**out, "dropped": False, "contact_lost": False, "held_s": 0.0}
    p_box = rec.T_box[:n, :3, 3]
    err = np.linalg.norm(p_box - p_d, axis=1)[held]
    F = rec.F[:n][held]
    dt = world.period
    a = np.diff(rec.v[:n], axis=0, prepend=rec.v[:1]) / dt
    need = pert.mass_kg * np.linalg.norm(a[held] + [0.0, 0.0, GRAVITY], axis=1)
    mu = max(pert.pad_friction, pert.box_friction)  # MuJoCo combines friction by the maximum
    margin = mu * F.sum(axis=1) / np.maximum(need, 1e-9)
    w = np.clip(np.abs(rec.quat[:n, 0][held]), 0.0, 1.0)
    rel = p_box[:, None, :][held] - rec.T_tcp[:n, :, :3, 3][held]  # box centre seen from each pad (world)
    slip = np.linalg.norm(rel - rel[0], axis=2).max()
    inward = -np.einsum("nij,mj->nmi", rec.T_box[:n, :3, :3][held], np.asarray(normals, float))  # world
    tilt = np.arccos(np.clip(np.einsum("nmi,nmi->nm", rec.T_tcp[:n, :, :3, 2][held], inward), -1.0, 1.0))
    fell = bool(np.any(p_box[:, 2][held] < p_d[held, 2] - DROP_HEIGHT))
    if log.stopped:
        z_ref = p_d[held][-1, 2]
        world.mj_data.ctrl[:] = 0.0
        steps = int(np.ceil(setup.settle_s / world.period))
        for _ in range(steps):
            world.advance()
        fell = fell or bool(world.mj_data.xpos[rec.box_id][2] < z_ref - DROP_HEIGHT)
    out.update({
        "dropped": fell,
        "contact_lost": bool(np.any(F <= 0.0)),
        "held_s": float(held.sum() * dt),
        "object_error_peak_mm": float(1e3 * err.max()),
        "object_error_rms_mm": float(1e3 * np.sqrt(np.mean(err ** 2))),
        "object_error_p95_mm": float(1e3 * np.percentile(err, 95)),
        "object_rotation_peak_deg": float(np.degrees(2 * np.arccos(w.min()))),
        "min_normal_force_n": float(F.min()),
        "min_squeeze_margin": float(margin.min()),
        "slip_peak_mm": float(1e3 * slip),
        "pad_face_angle_peak_deg": float(np.degrees(tilt.max())),
    })
    return out


def _write_mcap(path: Path, log, world, spec: SceneSpec, names: list[str], row: dict) -> None:
    from ..logs import McapLog
    from ..logs.carry import write_carry

    path.parent.mkdir(parents=True, exist_ok=True)
    with McapLog(path) as mcap:
        mcap.attachment("scene.xml", world.xml.encode(), "application/xml")
        write_carry(mcap, log, names, [m.T_world_base for m in spec.mounts], spec.pad.T_flange_tool())
        mcap.rosout(log.t[-1] if len(log.t) else 0.0, f"trial {row['status']}: {row['message']}")


#: A 1 cm lift of the document's cell: what :func:`warm_up` carries.
_WARM_UP = TrialSetup(run=dual_arm.RunSpec("warm-up", "1 cm lift", 0.0, 0.01, 0.0), time_limit_s=3600.0)
_warmed = False


def warm_up() -> float:
    """Once per process, carry a short nominal lift so that every compiled kernel (numba) is built and
    every module imported before a trial's clock starts: compiling is not the trial's time, and in a
    cold worker under load it alone can pass the 60 s bound. Returns the seconds it took (0 after)."""
    global _warmed
    if _warmed:
        return 0.0
    _warmed = True
    t0 = time.perf_counter()
    trial(_WARM_UP, draw(Spread.none(), _WARM_UP.scene(), np.random.default_rng(0)), 0)
    return time.perf_counter() - t0


def trial(setup: TrialSetup, perturbation: Perturbation, seed: int, mcap: Path | None = None) -> dict:
    """Run one carry of ``setup`` in the world perturbed by ``perturbation``; ``seed`` drives the
    sensor noise and the delay jitter; with ``mcap`` the carry's ROS 2 log is written there. Returns
    one flat row: the perturbation, then the outcome (``status`` ok / stopped / dropped / refused /
    timeout / error; with perception the grasp and tracking columns of
    :mod:`coopkin.robustness.perceived`, a grasp refused before motion being ``refused``) and timing
    fields ``*_wall_s`` (``warmup_wall_s``: this process's :func:`warm_up`, outside the trial's time
    bound)."""
    warm = warm_up()
    t0 = time.perf_counter()
    row: dict = {**perturbation.row(), "status": "error", "message": "", "warmup_wall_s": warm}
    seen = None
    try:
        cell = setup.nominal()
        truth = perturbation.scene(setup.scene())
        if setup.perception:  # imported here: a trial without the camera loads no vision library
            from .perceived import perceive_trial

            seen = perceive_trial(cell, perturbation, truth, seed, row)
            cell, truth = seen.plan, seen.truth
        delay = perturbation.delay_cycles
        latency = LatencyModel(delay, 0.0, perturbation.jitter_cycles if delay else 0, seed)
        sensor = replace(SENSORS[cell.controller.force_sensor], noise_force=perturbation.force_noise_n,
                         bias_force=perturbation.force_bias_n)
        cw = build_cell(cell, latency, seed=seed, params=setup.grasp(), sensor=sensor,
                        truth=truth, encoder_offsets=[np.asarray(o) for o in perturbation.encoder_offset_rad])
    except CoopkinError as exc:
        row.update(status="refused", message=str(exc), trial_wall_s=time.perf_counter() - t0)
        return row
    except Exception as exc:  # perceiving raised: reported as a row, the run goes on
        row.update(status="error", message=f"{type(exc).__name__}: {exc}",
                   trial_wall_s=time.perf_counter() - t0)
        return row
    world, team, runner = cw.world, cw.team, cw.runner
    names = [m.name for m in team.members]
    runner.deadline = t0 + setup.limit_s
    t_build = time.perf_counter()
    camera = None
    try:
        if seen is not None:
            from .perceived import track

            camera = track(seen, cw, seed)
        log = runner.run(cw.T_world_object0, cw.phases)
        row.update(_score(setup, perturbation, runner.truth, log, team.members[0].robot.model, world,
                          team.normals))
        row["status"] = ("dropped" if row["dropped"] else "stopped" if row["stopped"] else "ok")
        row["message"] = row.pop("stopped")
        if camera is not None:
            from .perceived import tracking_columns

            row.update(tracking_columns(camera))
        if mcap is not None:
            _write_mcap(mcap, log, world, cw.scene, names, row)
    except CarryTimeout as exc:
        row.update(status="timeout", message=f"{exc} ({setup.limit_s:.0f} s)")
    except Exception as exc:  # a trial reports every failure as a row; the run goes on
        row.update(status="error", message=f"{type(exc).__name__}: {exc}")
    row["build_wall_s"] = t_build - t0
    row["trial_wall_s"] = time.perf_counter() - t0
    return row
