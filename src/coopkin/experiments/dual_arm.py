"""Experiment 4 (§5.8): arms grasp a box from opposite faces and carry it. Without a cell file it
runs the document's cell three times — its two runs (0.60 m lift from a low start; 0.20 m lift from
a higher start, then the §7 path) and the full §7 path from the table; with one it runs that cell.
An optional speedj-like command hold reproduces §4.7.5. The cell assembles the world
(:mod:`coopkin.cell.world`); this module chooses cells, runs them on the simulation and scores
them (over RTDE: :mod:`.dual_arm_ur`)."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..blend import Blended
from ..carry import CarryLog, CarryRunner
from ..cell import Cell
from ..cell.shipped import document_cell, find_cell
from ..cell.world import build as build_cell
from ..cell.world import (
    with_document_run,
)
from ..coopspace import CooperativeGains
from ..errors import ConfigError, CoopkinError
from ..ftsensor import FTSensorSpec
from ..grasp import GraspParams
from ..kinematics.model import ArmModel
from ..logs import McapLog
from ..logs.carry import write_carry
from ..progress import bar as progress_bar
from ..report.figures import plot_paths, plot_series
from ..robots.latency import LatencyModel
from ..robots.sim import SimWorld
from ..sim.scene import SceneSpec
from ..team import Team
from .carry_metrics import carry_metrics
from .common import KP, write_metrics

if TYPE_CHECKING:
    from ..view.live import LiveView
    from .camera_loop import CameraLoop


@dataclass(frozen=True)
class RunSpec:
    """One of the document's carries: the support under the box at the start [m], the lift [m],
    and the §7 radius [m] (0 = lift only); or, with ``cell``, the shipped cell of that name as it
    stands (its own path)."""

    name: str
    title: str
    riser: float
    lift: float
    r: float
    cell: str = ""


RUNS = {
    "path": RunSpec("path", "full §7 path from the table (lift 0.10 m, r = 0.20 m)", 0.0, 0.10, 0.20),
    "lift60": RunSpec("lift60", "0.60 m lift from a low start (document run 1)", 0.0, 0.60, 0.0),
    "lift20_path": RunSpec("lift20_path", "0.20 m lift from a higher start, then the §7 path "
                           "(document run 2)", 0.15, 0.20, 0.20),
    "rotate": RunSpec("rotate", "lift 0.10 m, then tilt 30° and yaw 90° while moving 0.10 m", 0.0, 0.10,
                      0.10, cell="rotation"),
}
_log = logging.getLogger(__name__)


def run_cell(run: RunSpec, model: ArmModel | None = None, period: float | None = None,
             cell: Cell | None = None) -> Cell:
    """The cell of a document run: ``cell`` (default: the document's) with the run's support,
    lift and radius (a run with its own cell: that cell); ``model`` and ``period`` override the
    cell's presets and period."""
    if run.cell:
        cell = find_cell(run.cell)
    else:
        cell = with_document_run(cell or document_cell(), run.riser, run.lift, run.r)
    if model is not None:
        cell = cell.override("arms.preset", model.name)
    if period is not None:
        cell = cell.override("controller.period", period)
    return cell


def with_scene(cell: Cell, spec: SceneSpec) -> Cell:
    """``cell`` with the arms' names and base poses, and the box, of the scene ``spec``."""
    if len(spec.mounts) != len(cell.arms):
        raise ConfigError(f"the scene has {len(spec.mounts)} arms, the cell {len(cell.arms)}")
    b = spec.box
    arms = tuple(replace(a, name=m.name, T_world_base=np.asarray(m.T_world_base, float))
                 for a, m in zip(cell.arms, spec.mounts, strict=True))
    return replace(cell, arms=arms, object=replace(cell.object, size=tuple(b.size), mass=b.mass,
                                                   friction=b.friction, mesh=b.mesh, xy=tuple(spec.box_xy),
                                                   yaw=spec.box_yaw))


def build(model: ArmModel | None, run: RunSpec, latency: LatencyModel | list[LatencyModel] | None = None,
          params: GraspParams | None = None, spec: SceneSpec | None = None, period: float = 0.008, *,
          coordination: str = "cooperative", sensor: str | FTSensorSpec | None = "pad",
          blend: bool = True, seed: int = 0, gains: CooperativeGains | None = None,
          compensate_delay: bool = False, truth: SceneSpec | None = None,
          encoder_offsets: list[np.ndarray] | None = None, kp: float = KP, cell: Cell | None = None
          ) -> tuple[SceneSpec, SimWorld, Team, CarryRunner, list]:
    """``run`` of ``cell`` (default: the document's) on the simulation, every check made before any
    motion: (scene, world, team, runner, phases). ``spec`` replaces the cell's arms' base poses and
    box; ``coordination``, ``sensor`` (a model name or spec, None: the simulator's exact force),
    ``blend`` (False: sharp corners) and ``kp`` [1/s] set the cell's controller and path; the rest
    as in :func:`coopkin.cell.world.build` (``truth``: the scene the world simulates)."""
    c = run_cell(run, model, period, cell)
    if spec is not None:
        c = with_scene(c, spec)
    named = sensor if isinstance(sensor, str) or sensor is None else c.controller.force_sensor
    for key, value in (("controller.coordination", coordination), ("controller.kp", float(kp)),
                       ("controller.force_sensor", named or "exact"), ("path.blend", bool(blend))):
        c = c.override(key, value)
    cw = build_cell(c, latency, spec.pad if spec is not None else None, seed=seed, gains=gains,
                    compensate_delay=compensate_delay, params=params, truth=truth,
                    encoder_offsets=encoder_offsets,
                    sensor=sensor if not (isinstance(sensor, str) or sensor is None) else None)
    return cw.scene, cw.world, cw.team, cw.runner, cw.phases


def carry_figures(out_dir: Path, log: CarryLog, names: list[str], title: str) -> None:
    """The carry's figures into ``out_dir``: arm errors, object height, object error, pad forces, path."""
    t = np.asarray(log.t)
    marks = [v for k, v in log.phases.items() if k != "approach"]
    e_arm = 1e3 * np.linalg.norm(np.asarray(log.e)[:, :, :3], axis=2)
    plot_series(out_dir / "arm_errors.png", t, {n: e_arm[:, i] for i, n in enumerate(names)},
                "|e_p| [mm]", f"Tracking error of the arms — {title}", marks, mark_label="phase start")
    box = np.array([o["box"][:3, 3] for o in log.observed])
    p_d = np.asarray(log.p_object_d)
    plot_series(out_dir / "z_path.png", t, {"commanded": p_d[:, 2], "actual (box)": box[:, 2]}, "z [m]",
                f"Object height — {title}", marks, mark_label="phase start")
    plot_series(out_dir / "object_error.png", t, {"|p_box - p_d|": 1e3 * np.linalg.norm(box - p_d, axis=1)},
                "[mm]", f"Object position error — {title}", marks, mark_label="phase start")
    plot_series(out_dir / "forces.png", t, {n: np.asarray(log.forces)[:, i] for i, n in enumerate(names)},
                "normal force [N]", f"Pad normal forces — {title}", marks, mark_label="phase start")
    plot_paths(out_dir / "xyz_path.png", {"actual (box)": box}, p_d, f"Object path (world) — {title}")


def carry(cell: Cell, out_dir: Path, *, latency: LatencyModel | list[LatencyModel] | None = None,
          title: str = "", label: str = "", figures: bool = True, seed: int = 0,
          gains: CooperativeGains | None = None, mcap: bool = True, mcap_path: Path | None = None,
          view: LiveView | None = None, compensate_delay: bool = False, truth: SceneSpec | None = None,
          camera: CameraLoop | None = None) -> dict:
    """Run one cell on the simulation; writes metrics.json (and with ``figures`` the figures) into
    ``out_dir`` and, with ``mcap``, the ROS 2 log ``run.mcap`` there (or at ``mcap_path``; a refused
    carry leaves its reason on the log's /rosout). ``latency``: one model for every arm or one per
    arm; ``seed``: the force sensors' noise; ``gains``: of the cooperative task space; ``view``
    shows the carry live in the browser (its pacing is left out of the wall time);
    ``compensate_delay``: the team compensates the transport delays stated in ``latency``; ``truth``:
    the scene the world simulates when it differs from the cell's (the box where the camera found
    it, not where the cell says); ``camera``: the camera in the loop during the carry."""
    names = [a.name for a in cell.arms]
    lats = list(latency) if isinstance(latency, list) else [latency or LatencyModel()] * len(names)
    mcap_log = McapLog(mcap_path or out_dir / "run.mcap") if mcap else None
    try:
        cw = build_cell(cell, lats, seed=seed, gains=gains, compensate_delay=compensate_delay, truth=truth)
    except CoopkinError as exc:
        if mcap_log is not None:
            mcap_log.rosout(0.0, f"refused: {exc}", level="error")
            mcap_log.close()
        raise
    label = label or cell.name
    bar = progress_bar(100, f"dual-arm/{label}", unit="%")

    def report(phase: str, frac: float) -> None:
        bar.set_description_str(f"dual-arm/{label}: {phase}", refresh=False)
        bar.update(round(100 * frac, 1) - bar.n)

    cw.runner.progress = report
    if view is not None:
        view.attach(cw.runner, cw.world, names)
    if camera is not None:
        camera.attach(cw)
    wall, cpu = time.perf_counter(), time.process_time()
    try:
        log = cw.runner.run(cw.T_world_object0, cw.phases)
    finally:
        bar.close()
    wall = time.perf_counter() - wall - (view.waited_s if view is not None else 0.0)
    cpu = time.process_time() - cpu
    if log.stopped:
        _log.warning("dual-arm/%s stopped: %s", label, log.stopped)
    c = cell.controller
    period = cw.team.period
    blends = [p for _, p in cw.phases if isinstance(p, Blended)]
    m = {"experiment": "dual-arm", "run": label, "title": title or cell.name, "cell": cell.summary(),
         "law": c.law, "kp_per_s": c.kp, "inverse": c.inverse, "period_s": period,
         "v_m_s": cell.path.speed, "squeeze_force_n": cell.grasp.squeeze_force,
         "coordination": c.coordination,
         "force_sensor": "exact (simulator)" if c.force_sensor == "exact" else c.force_sensor,
         "blend": {"a_max_m_s2": blends[0].limits.a_max, "j_max_m_s3": blends[0].limits.j_max,
                   "alpha_max_rad_s2": blends[0].limits.alpha_max,
                   "deviation_mm": 1e3 * max(p.deviation(period) for p in blends)} if blends else None,
         "latency": {"delay_cycles": max(lat.delay_cycles for lat in lats),
                     "speedj_hold_s": max(lat.hold_s for lat in lats),
                     "per_arm": {n: {"delay_cycles": lat.delay_cycles, "speedj_hold_s": lat.hold_s}
                                 for n, lat in zip(names, lats, strict=True)},
                     "compensated": compensate_delay},
         **carry_metrics(log, names, cw.models, cw.runner.params, period)}
    if camera is not None:
        m.update(camera.metrics())
    m["wall_time_s"] = wall
    m["real_time_factor"] = m.get("simulated_time_s", 0.0) / wall if wall > 0 else float("inf")
    # the process's CPU time in the carry (every thread): on a shared machine the wall time also
    # counts the other processes' turns
    m["cpu_time_s"] = cpu
    m["real_time_factor_cpu"] = m.get("simulated_time_s", 0.0) / cpu if cpu > 0 else float("inf")
    out_dir.mkdir(parents=True, exist_ok=True)
    if mcap_log is not None:
        with mcap_log:
            mcap_log.attachment("scene.xml", cw.world.xml.encode(), "application/xml")
            write_carry(mcap_log, log, names, [a.T_world_base for a in cell.arms],
                        cw.scene.pad.T_flange_tool(),
                        arms_estimate="/object/pose/arms" if camera is not None else "/object/pose/estimated")
            if camera is not None:
                camera.write(mcap_log)
    if figures:
        carry_figures(out_dir, log, names, m["title"])
    seeds = {"force_sensor": seed} | ({"camera": camera.seed} if camera is not None else {})
    write_metrics(out_dir, m, cell=cell, seeds=seeds)
    return m


def run_one(model: ArmModel, out_dir: Path, run: RunSpec, *,
            latency: LatencyModel | list[LatencyModel] | None = None, period: float = 0.008,
            coordination: str = "cooperative", sensor: str | None = "pad",
            blend: bool = True, spec: SceneSpec | None = None, **kw) -> dict:
    """One of the document's carries with ``model`` arms: ``coordination`` (``cooperative`` or
    ``sticks``), ``sensor`` (a force sensor model, None: the simulator's exact force) and ``blend``
    (False: sharp corners) set the cell's controller and path; ``spec`` replaces the arms' base
    poses and the box; ``kw`` as in :func:`carry`."""
    cell = run_cell(run, model, period)
    if spec is not None:
        cell = with_scene(cell, spec)
    for key, value in (("controller.coordination", coordination),
                       ("controller.force_sensor", sensor or "exact"), ("path.blend", bool(blend))):
        cell = cell.override(key, value)
    return carry(cell, out_dir, latency=latency, title=run.title, label=run.name, **kw)


_COLUMNS = ["object_position_rms_mm", "object_position_peak_mm", "object_rotation_peak_deg",
            "relative_tcp_drift_mm", "max_joint_speed_rad_s", "dropped", "real_time_factor"]


def with_overrides(cell: Cell, model: ArmModel | None, settings: dict[str, object]) -> Cell:
    """``cell`` with ``model``'s preset and each setting (cell key -> value) that is not None."""
    if model is not None:
        cell = cell.override("arms.preset", model.name)
    for key, value in settings.items():
        if value is not None:
            cell = cell.override(key, value)
    return cell


def run(model: ArmModel | None, out_dir: Path, *, runs: tuple[str, ...] = tuple(RUNS),
        speedj_hold: float = 0.0, delay_cycles: int | tuple[int, ...] = 0, period: float | None = None,
        coordination: str | None = None, sensor: str | None = None, blend: bool | None = None,
        compensate_delay: bool = False, cell: Cell | None = None, perception: bool = False) -> dict:
    """Every requested run, each in its own sub-folder, or the one ``cell`` (its own path, in
    ``out_dir``). With ``perception`` each carry is planned from what the camera saw and tracked
    by it (:mod:`coopkin.experiments.camera_loop`; GraspRefused before any motion when too
    uncertain). ``model``, ``period``, ``coordination``, ``sensor`` (a force sensor model or
    ``exact``) and ``blend`` override the cell's (None: the cell's own). ``delay_cycles``: one
    transport delay for every arm or one per arm. Prints a table."""
    unknown = [r for r in runs if r not in RUNS]
    if unknown:
        raise ConfigError(f"unknown dual-arm run(s) {unknown}; choose from {sorted(RUNS)}")
    settings = {"controller.period": period, "controller.coordination": coordination,
                "controller.force_sensor": sensor, "path.blend": blend}
    cells = ({cell.name: with_overrides(cell, model, settings)} if cell is not None else
             {r: with_overrides(run_cell(RUNS[r]), model, settings) for r in runs})
    results = {}
    for name, c in cells.items():
        delays = (delay_cycles,) * len(c.arms) if isinstance(delay_cycles, int) else tuple(delay_cycles)
        if len(delays) != len(c.arms):
            raise ConfigError(f"the cell {c.name!r} has {len(c.arms)} arms: give one delay or "
                              f"{len(c.arms)}, got {list(delays)}")
        latency = [LatencyModel(d, speedj_hold) for d in delays]
        title = RUNS[name].title if cell is None else ""
        truth = camera = None
        if perception:
            from .camera_loop import CameraLoop, perceive

            seen = perceive(c)
            c, truth, camera = seen.plan, seen.truth, CameraLoop(seen)
        results[name] = carry(c, out_dir if cell is not None else out_dir / name, latency=latency,
                              title=title, label=name, compensate_delay=compensate_delay, truth=truth,
                              camera=camera)
    if cell is None:
        write_metrics(out_dir, {"runs": results})
    first = next(iter(results.values()))
    print(f"\ndual-arm ({first['coordination']}, {first['law']}, K_p = {first['kp_per_s']}, "
          f"{first['inverse']}, {1 / first['period_s']:.0f} Hz, corners "
          f"{'blended' if first['blend'] else 'sharp'}, force sensor {first['force_sensor']}, "
          f"speedj hold {speedj_hold} s, delay {delay_cycles} cycles)")
    print("run".ljust(14) + "".join(c[:22].rjust(24) for c in _COLUMNS))
    for name, m in results.items():
        cells = [(f"{m.get(c):.4g}" if isinstance(m.get(c), float) else str(m.get(c))).rjust(24)
                 for c in _COLUMNS]
        print(name.ljust(14) + "".join(cells))
    return results
