"""From a Cell to a simulated world ready to carry: the MjSpec scene, the arms, the team, the
runner and the object's phases. Every check is made here, before any motion, and every refusal
names the cell file, the key and the arm: payloads, the squeeze against the weight, each arm's
reach to the object, and each arm's whole path (workspace, singularities, joint limits)."""

from __future__ import annotations

import pickle
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import replace
from typing import NamedTuple

import numpy as np

from ..carry import CarryRunner
from ..carry_refs import check_plan, ready_configurations
from ..control import ArmController, make_inverse, make_law
from ..cooperative import face_stick
from ..coopspace import CooperativeGains
from ..errors import ConfigError, PeriodError, UnreachableError, WorkspaceError
from ..ftsensor import FTSensorSpec, PadSensors
from ..grasp import GraspError, GraspParams, check_grasp_holds
from ..kinematics.model import ArmModel, JointLimits
from ..kinematics.presets import preset, ratings
from ..monitor import ForceMonitor
from ..robots.latency import LatencyModel
from ..robots.sim import SimWorld, sim_arms
from ..sim.contacts import ContactForces
from ..sim.scene import ArmMount, BoxSpec, PadSpec, SceneSpec, scene_spec
from ..sim.truth import TruthRecorder
from ..team import Member, Team
from ..trajectory import Trajectory
from .model import Cell
from .path import object_phases, object_start

#: Seed that picks the elbow-up, wrist-out IK branch at each arm's ready pose [rad].
Q_SEED = np.array([-0.3, -0.9, 1.6, -0.8, 1.2, 1.6])


class CarryWorld(NamedTuple):
    """A cell assembled on the simulation; its runner's ``truth`` records the ground truth (to score
    only)."""

    cell: Cell
    scene: SceneSpec
    world: SimWorld
    team: Team
    runner: CarryRunner
    phases: list[tuple[str, Trajectory]]
    T_world_object0: np.ndarray
    models: list[ArmModel]


def arm_models(cell: Cell, pad: PadSpec) -> list[ArmModel]:
    """Each arm's preset with the pad as its tool and its joint speed limits scaled by the arm's
    ``joint_speed_scale``."""
    out = []
    for a in cell.arms:
        m = preset(a.preset).with_tool(pad.T_flange_tool())
        if a.joint_speed_scale != 1.0:
            lim = m.limits
            m = m.with_limits(JointLimits.create(m.dof, lim.q_min, lim.q_max,
                                                 lim.qd_max * a.joint_speed_scale, lim.qdd_max))
        out.append(m)
    return out


def scene_of(cell: Cell, models: list[ArmModel], pad: PadSpec | None = None) -> SceneSpec:
    """The scene of the cell (timestep 2 ms)."""
    o = cell.object
    try:
        box = BoxSpec(o.size, o.mass, o.friction, o.mesh)
    except ConfigError as exc:
        raise cell.error("object", str(exc)) from None
    mounts = tuple(ArmMount(a.name, a.T_world_base, m) for a, m in zip(cell.arms, models, strict=True))
    return SceneSpec(mounts=mounts, box=box, pad=pad or PadSpec(), box_xy=o.xy, box_yaw=o.yaw,
                     riser_height=o.support_height,
                     T_world_camera=cell.camera.T_world_camera)


def pad_offsets(cell: Cell) -> list[tuple[float, float, float]]:
    """Each arm's pad offset on its face (object frame) [m]."""
    offsets = cell.grasp.offsets or ((0.0, 0.0, 0.0),)
    return list(offsets) * len(cell.arms) if len(offsets) == 1 else list(offsets)


def grasp_params(cell: Cell) -> GraspParams:
    """The carry's grasp settings with the cell's squeeze force."""
    return GraspParams(squeeze_force=cell.grasp.squeeze_force)


def check_cell(cell: Cell, models: list[ArmModel], pad: PadSpec, params: GraspParams) -> None:
    """Payload of every arm and the squeeze against the weight; CellError naming key and arm."""
    share = cell.object.mass / len(cell.arms)
    for a, m in zip(cell.arms, models, strict=True):
        rated = ratings(m.name).payload
        if share + pad.mass > rated:
            raise cell.error("object.mass", f"{a.preset} carries {share:.2f} kg of the "
                             f"{cell.object.mass:g} kg object plus a {pad.mass:g} kg tool, above its rated "
                             f"payload of {rated:g} kg",
                             a.name)
    normals = []
    for i, face in enumerate(cell.grasp.faces):
        try:
            S = face_stick(cell.object.size, face)
        except ConfigError as exc:
            raise cell.error(f"grasp.faces[{i}]", str(exc), cell.arms[i].name) from None
        n = -S[:3, 2]
        normals.append(n)
        o = np.asarray(pad_offsets(cell)[i])
        inside = np.abs(o) + pad.half_width <= np.asarray(cell.object.size) / 2 + 1e-9
        if abs(o @ n) > 1e-9 or not np.all(inside | (np.abs(n) > 0.5)):
            raise cell.error(f"grasp.offsets[{i}]", f"the pad must lie on face {face}: offset {o.tolist()} "
                             f"m leaves the face's plane or its {2 * pad.half_width:g} m pad overhangs the "
                             "face", cell.arms[i].name)
    friction = max(pad.friction, cell.object.friction)  # MuJoCo combines friction by the maximum
    try:
        check_grasp_holds(params, len(cell.arms), friction, cell.object.mass, normals=normals)
    except GraspError as exc:
        raise cell.error("grasp.squeeze_force", str(exc)) from None


#: The object phases of the cells planned in this process, by the cell's pickled bytes: a Monte
#: Carlo worker plans the same nominal cell before each trial, and a blended phase keeps its samples
#: (the carry's takes 35 ms to blend). The newest few are kept.
_PHASES: OrderedDict[bytes, list[tuple[str, Trajectory]]] = OrderedDict()
PHASES_KEPT = 4


def phases_of(cell: Cell) -> list[tuple[str, Trajectory]]:
    """:func:`~coopkin.cell.path.object_phases` of ``cell``, the same objects for an equal cell."""
    key = pickle.dumps(cell)
    if key not in _PHASES:
        _PHASES[key] = object_phases(cell)
        while len(_PHASES) > PHASES_KEPT:
            _PHASES.popitem(last=False)
    _PHASES.move_to_end(key)
    return list(_PHASES[key])


def _arm_of(cell: Cell, message: str) -> str:
    return next((a.name for a in cell.arms if message.startswith(f"{a.name}:")), "")


def plan(cell: Cell, team: Team, params: GraspParams, forces=None, observe=None
         ) -> tuple[CarryRunner, list, np.ndarray, list[np.ndarray]]:
    """Runner, phases, start pose and each arm's start configuration, every path checked."""
    runner = CarryRunner(team, params, forces or (lambda: [0.0] * len(team.members)), observe)
    T0 = object_start(cell)
    try:
        q0 = ready_configurations(team, params, T0, [Q_SEED] * len(team.members))
    except UnreachableError as exc:
        arm = _arm_of(cell, str(exc))
        raise cell.error("object.position", f"object out of reach: {exc}", arm) from None
    phases = phases_of(cell)
    try:
        check_plan(team, params, runner.samples, T0, phases, q0)
    except WorkspaceError as exc:
        arm = _arm_of(cell, str(exc))
        raise cell.error(f"path ({cell.path.kind})", str(exc), arm) from None
    return runner, phases, T0, q0


def controller_for(cell: Cell, model: ArmModel) -> ArmController:
    """The cell's control law, gains and inverse on one arm."""
    c = cell.controller
    damping = {"lambda0": c.lambda0, "w0": c.w0} if c.inverse == "damped" else {}
    return ArmController(model, make_law(c.law, c.kp, c.ki), make_inverse(c.inverse, **damping))


def build(cell: Cell, latency: LatencyModel | Sequence[LatencyModel] | None = None,
          pad: PadSpec | None = None, *, seed: int = 0, gains: CooperativeGains | None = None,
          compensate_delay: bool = False, params: GraspParams | None = None, truth: SceneSpec | None = None,
          encoder_offsets: Sequence[np.ndarray] | None = None, sensor: FTSensorSpec | None = None
          ) -> CarryWorld:
    """The cell on the simulation, checked; the arms are placed at their ready poses. ``latency``:
    one model for every arm or one per arm; ``seed``: the force sensors' noise; ``gains``: of the
    cooperative task space (default: the cell's kp on both tasks and its damping); ``compensate_delay``: the
    team compensates each arm's transport delay as stated in ``latency`` (:mod:`coopkin.delay`);
    ``params``: grasp settings (default: the cell's squeeze). For robustness studies the world may
    simulate ``truth`` (a perturbed scene: box, base poses) while the team plans with the cell, the
    encoders may read ``encoder_offsets`` [rad] high, and ``sensor`` replaces the cell's sensor model."""
    pad = pad or PadSpec()
    models = arm_models(cell, pad)
    params = params or grasp_params(cell)
    check_cell(cell, models, pad, params)
    scene = scene_of(cell, models, pad)
    simulated = scene if truth is None else replace(
        truth, mounts=tuple(replace(m, model=mm) for m, mm in zip(truth.mounts, models, strict=True)),
        riser_height=scene.riser_height)
    try:
        world = SimWorld(scene_spec(simulated), cell.controller.period)
    except PeriodError as exc:
        raise cell.error("controller.period", str(exc)) from None
    names = [a.name for a in cell.arms]
    robots = sim_arms(world, models, names, latency=latency)
    for r, m, offset in zip(robots, models, encoder_offsets or [], strict=False):
        r.encoder_offset = m.check_q(offset, "encoder offset")
    members = [Member(a.name, r, controller_for(cell, m), a.T_world_base, f, o)
               for a, r, m, f, o in zip(cell.arms, robots, models, cell.grasp.faces, pad_offsets(cell),
                                        strict=True)]
    lats = list(latency) if isinstance(latency, Sequence) else [latency or LatencyModel()] * len(names)
    c = cell.controller
    gains = gains if gains is not None else CooperativeGains(c.kp, c.kp, c.lambda0, c.w0)
    team = Team(members, cell.object.size, coordination=cell.controller.coordination, gains=gains,
                delay_cycles=[lat.delay_cycles for lat in lats] if compensate_delay else None)
    mj, d = world.mj_model, world.mj_data
    pads = [(f"{n}_pad", ["box_geom"]) for n in names]
    supports = ["table"] + (["riser"] if scene.riser_height > 0 else [])
    recorder = TruthRecorder(world, names, supports)
    tcp_ids = [mj.site(f"{n}_tcp").id for n in names]

    model_of_sensor = sensor or cell.controller.force_sensor
    sensed = (None if model_of_sensor == "exact" else
              PadSensors(mj, d, pads, tcp_ids, model_of_sensor, world.period, seed))
    contacts = ContactForces(mj, d, pads, version=lambda: world.state_version)

    def forces() -> list[float]:
        return contacts.read().normal.tolist()

    source = forces
    if sensed is not None:
        spec_s = sensed.spec
        source = ForceMonitor(sensed, names, world.period, spec_s.range_force,
                              frozen_s=0.05 if spec_s.noise_force > 0 else None)
    runner, phases, T0, q0 = plan(cell, team, params, source, recorder)
    runner.truth = recorder
    if sensed is not None:
        runner.tare, runner.wrenches = sensed.tare, sensed.wrenches
    for r, q in zip(robots, q0, strict=True):
        r.set_configuration(q)
    return CarryWorld(cell, scene, world, team, runner, phases, T0, models)


def with_document_run(cell: Cell, support_height: float, lift: float, radius: float) -> Cell:
    """The cell with one of the document's runs: the support under the object, lift and radius."""
    return replace(cell, object=replace(cell.object, support_height=support_height),
                   path=replace(cell.path, kind="document", lift=lift, radius=radius))
