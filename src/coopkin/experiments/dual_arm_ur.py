"""Experiment 4 (§5.8) over the network: the carry against UR controllers over RTDE (simulated
controllers sharing one world, started in a process of their own), planned before any motion on
placeholder robots. The cells and the scoring are those of :mod:`.dual_arm`."""

from __future__ import annotations

import time
from pathlib import Path

from ..carry import CarryRunner
from ..cell import Cell
from ..cell.path import object_start
from ..cell.world import arm_models, check_cell, controller_for, grasp_params, pad_offsets, plan, scene_of
from ..control import ArmController
from ..errors import ConfigError
from ..kinematics.model import ArmModel
from ..sim.scene import PadSpec
from ..team import Member, Team
from .carry_metrics import carry_metrics
from .common import write_metrics
from .dual_arm import RunSpec, carry_figures, run_cell, with_overrides


class Placeholder:
    """Stands in for a robot while a plan is checked (only ``model`` and ``period`` are used)."""

    def __init__(self, model: ArmModel, period: float = 0.008) -> None:
        self.model, self.period = model, period


def build_ur(cell: Cell, hosts: tuple[str, ...], speedj_time_s: float | None = None, port_offset: int = 0,
             serve: bool = True):
    """The cell over the network: each arm a UR controller at ``hosts`` (with ``serve``, simulated
    controllers sharing one world are started here, in a process of their own; the world's truth
    scores the run). The pad forces come from each controller's ``actual_TCP_force``. Returns
    (scene, team_process or None, team, runner, phases)."""
    from ..robots.ur import URRobot
    from ..ursim.team_process import TeamProcess

    pad = PadSpec()
    for i, a in enumerate(cell.arms):
        if a.joint_speed_scale != 1.0:
            raise cell.error(f"arms[{i}].joint_speed_scale", "reduced joint speed limits apply only with "
                             "--backend sim", a.name)
    models = arm_models(cell, pad)
    if len({m.name for m in models}) != 1:
        raise cell.error("arms", "the simulated controllers share one arm type; use --backend sim for a "
                         "mixed team")
    params = grasp_params(cell)
    check_cell(cell, models, pad, params)
    spec = scene_of(cell, models, pad)
    period = cell.controller.period
    offsets = pad_offsets(cell)
    planner = Team([Member(a.name, Placeholder(m, period), ArmController(m), a.T_world_base, f, o)
                    for a, m, f, o in zip(cell.arms, models, cell.grasp.faces, offsets, strict=True)],
                   cell.object.size)
    _, phases, _, q0 = plan(cell, planner, params)
    sim = TeamProcess(models[0], spec, q0, hosts, port_offset=port_offset) if serve else None
    try:
        robots = [URRobot(m, h, speedj_time_s=speedj_time_s, port_offset=port_offset)
                  for m, h in zip(models, hosts, strict=True)]
    except Exception:
        if sim is not None:
            sim.close()
        raise
    for r, q in zip(robots, q0, strict=True):
        r.move_to(q)
    members = [Member(a.name, r, controller_for(cell, m), a.T_world_base, f, o)
               for a, r, m, f, o in zip(cell.arms, robots, models, cell.grasp.faces, offsets, strict=True)]
    team = Team(members, cell.object.size)

    def forces() -> list[float]:
        return [max(0.0, -float(r.tcp_force()[:3] @ r.read_state().T_base_tcp[:3, 2])) for r in robots]

    observe = sim.truth if sim is not None else None
    return spec, sim, team, CarryRunner(team, params, forces, observe), phases


def run_network(model: ArmModel | None, out_dir: Path, run: RunSpec | None,
                hosts: tuple[str, ...] = ("127.0.0.2", "127.0.0.3"), *, speedj_hold: float = 0.0,
                port_offset: int = 0, cell: Cell | None = None) -> dict:
    """The carry of ``run`` (None: ``cell``'s own path) against simulated UR controllers over RTDE
    (one shared world, one clock); with ``speedj_hold`` the controller-side speedj uses the
    document's t instead of one period."""
    if run is None:
        if cell is None:
            raise ConfigError("run_network needs a run or a cell")
        cell = with_overrides(cell, model, {})
    else:
        cell = run_cell(run, model, cell=cell)
    _, sim, team, runner, phases = build_ur(cell, hosts, speedj_time_s=speedj_hold or None,
                                               port_offset=port_offset)
    names = [m.name for m in team.members]
    models = [m.robot.model for m in team.members]
    try:
        wall = time.perf_counter()
        log = runner.run(object_start(cell), phases)
        wall = time.perf_counter() - wall
        m = {"experiment": "dual-arm", "backend": "ur (simulated controllers over RTDE)",
             "run": run.name if run else cell.name,
             "cell": cell.summary(), "hosts": list(hosts), "speedj_t_s": speedj_hold or team.period,
             "wall_time_s": wall,
             "command_latency": {mb.name: mb.robot.command_latency_s() for mb in team.members},
             **carry_metrics(log, names, models, runner.params, team.period)}
    finally:
        for mb in team.members:
            mb.robot.close()
        if sim is not None:
            sim.close()
    m["controller_overruns"] = sim.overruns if sim is not None else None
    out_dir.mkdir(parents=True, exist_ok=True)
    carry_figures(out_dir, log, names, f"{run.title if run else cell.name}, over RTDE")
    write_metrics(out_dir, m)
    return m
