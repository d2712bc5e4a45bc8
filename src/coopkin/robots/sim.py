"""MuJoCo backend of the Robot interface: one or several arms in one simulated world, one clock.

The world steps when every arm in it has called ``wait_period`` for the current period, so arms
driven from one loop advance together. A watchdog zeroes an arm's command when no new command has
arrived for ``watchdog_periods`` periods.

Joints are finite-bandwidth servos by default. ``ideal_joints=True`` instead integrates the command
exactly (q += q_dot dt, kinematic mode), the idealised joints of the document's singularity study.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np
import numpy.typing as npt

from ..errors import ConfigError, PeriodError
from ..kinematics.forward import forward_kinematics
from ..kinematics.model import ArmModel
from ..sim.arm_mjcf import ServoParams, single_arm_spec
from ..spatial import transform_inverse
from .base import Robot, RobotState
from .latency import CommandPipe, LatencyModel

#: Largest physics step coopkin accepts [s].
MAX_TIMESTEP = 0.002


class SimWorld:
    """A compiled MuJoCo scene (an MjSpec, or MJCF text) advanced in control periods of ``period`` [s]."""

    def __init__(self, scene: mujoco.MjSpec | str, period: float = 0.008) -> None:
        try:
            self.mj_model = (scene.compile() if isinstance(scene, mujoco.MjSpec)
                             else mujoco.MjModel.from_xml_string(scene))
        except ValueError as exc:
            raise ConfigError(f"MuJoCo could not compile the scene: {exc}") from exc
        self.mj_data = mujoco.MjData(self.mj_model)
        #: The MJCF of the world (logged with a run so that viewers can rebuild it).
        self.xml = scene.to_xml() if isinstance(scene, mujoco.MjSpec) else scene
        timestep = float(self.mj_model.opt.timestep)
        if timestep > MAX_TIMESTEP + 1e-12:
            raise PeriodError(f"physics step {timestep} s exceeds {MAX_TIMESTEP} s")
        ratio = period / timestep
        if not (np.isfinite(period) and period > 0) or abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
            raise PeriodError(f"control period {period} s is not a whole multiple of the physics step "
                              f"{timestep} s; use e.g. 0.008 (125 Hz) or 0.002 (500 Hz)")
        self.period = float(period)
        self.substeps = round(ratio)
        self._arms: list[SimArm] = []
        self._arrived: set[int] = set()
        #: Bumped whenever the simulated state changes (each period, each placement of an arm): what
        #: is read from the state once per version (contact forces) is read again only after it.
        self.state_version = 0

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return float(self.mj_data.time)

    def register(self, arm: SimArm) -> None:
        """Add an arm to the clock barrier."""
        self._arms.append(arm)

    def arrive(self, arm: SimArm) -> None:
        """Called by an arm's ``wait_period``; steps the world once every arm has arrived."""
        self._arrived.add(id(arm))
        if len(self._arrived) >= len(self._arms):
            self._arrived.clear()
            self.advance()

    def advance(self) -> None:
        """Apply each arm's command and integrate one control period."""
        for arm in self._arms:
            arm.apply_command()
        mujoco.mj_step(self.mj_model, self.mj_data, nstep=self.substeps)
        self.state_version += 1
        if any(arm.ideal_joints for arm in self._arms):
            for arm in self._arms:
                arm.integrate_ideal()
            mujoco.mj_forward(self.mj_model, self.mj_data)
        if not np.isfinite(self.mj_data.qpos).all():
            raise FloatingPointError("MuJoCo state became non-finite")


class SimArm(Robot):
    """One arm of a :class:`SimWorld`, its joints, servos and TCP site named with ``prefix``."""

    def __init__(self, world: SimWorld, model: ArmModel, prefix: str = "", *,
                 watchdog_periods: int = 3, check_speed_limits: bool = True,
                 ideal_joints: bool = False, latency: LatencyModel | None = None,
                 encoder_offset: npt.ArrayLike | None = None) -> None:
        super().__init__(model, world.period, check_speed_limits=check_speed_limits)
        self.world = world
        self.name = prefix.rstrip("_") or "arm"
        self._pipe = CommandPipe(latency or LatencyModel(), world.period, model.dof, stream=self.name)
        #: Encoder zero errors [rad]: the arm reports q_true + offset and, like a UR, the TCP pose of
        #: its own kinematics at the reported q. None: exact encoders, TCP pose from the simulation.
        self.encoder_offset = None if encoder_offset is None else model.check_q(encoder_offset,
                                                                                "encoder_offset")
        self.ideal_joints = ideal_joints
        self._q_ideal = np.zeros(model.dof)
        m = world.mj_model
        names = [f"{prefix}joint{j + 1}" for j in range(model.dof)]
        try:
            joints = [m.joint(n) for n in names]
            self._act = np.array([m.actuator(f"{prefix}servo{j + 1}").id for j in range(model.dof)])
            self._site = m.site(f"{prefix}tcp").id
            self._base = m.body(f"{prefix}base").id
        except KeyError as exc:
            raise ConfigError(f"scene lacks an element of arm {prefix!r}: {exc}") from exc
        self._qadr = np.array([j.qposadr[0] for j in joints])
        self._vadr = np.array([j.dofadr[0] for j in joints])
        self._actadr = np.array([m.actuator_actadr[a] for a in self._act])
        #: Servo lag per unit speed kv / kp [s]: taking it off the reference on a stop brakes the joint
        #: where it is instead of letting it run on to the reference (which leads by that lag).
        self._lag = m.actuator_biasprm[self._act, 2] / m.actuator_biasprm[self._act, 1]
        self._cmd = np.zeros(model.dof)
        self._executed = np.zeros(model.dof)
        self._T_base_world: np.ndarray | None = None
        self._T_world_tcp = np.eye(4)
        self._idle = 0
        self.watchdog_periods = int(watchdog_periods)
        self.watchdog_trips = 0
        world.register(self)

    def set_configuration(self, q: npt.ArrayLike) -> None:
        """Place the arm at rest where it reports ``q`` [rad] (servo references included); before a
        run only."""
        q = self.model.check_q(q)
        violations = self.model.limits.violations(q)
        if violations:
            raise ConfigError("initial configuration outside the joint limits: " + "; ".join(violations))
        if self.encoder_offset is not None:
            q = q - self.encoder_offset
        d = self.world.mj_data
        d.qpos[self._qadr] = q
        d.qvel[self._vadr] = 0.0
        d.act[self._actadr] = q
        d.ctrl[self._act] = 0.0
        self._cmd[:] = 0.0
        self._q_ideal = q.copy()
        mujoco.mj_forward(self.world.mj_model, d)
        self.world.state_version += 1

    def read_state(self) -> RobotState:
        """Joint state and TCP pose from the simulation (not from coopkin's own kinematics); with
        an encoder offset, the offset joint state and the TCP pose of the model at it."""
        d = self.world.mj_data
        if self.encoder_offset is not None:
            q = d.qpos[self._qadr] + self.encoder_offset
            return RobotState(self.world.time, q, d.qvel[self._vadr].copy(),
                              forward_kinematics(self.model, q))
        T_world_tcp = self._T_world_tcp
        T_world_tcp[:3, :3] = d.site_xmat[self._site].reshape(3, 3)
        T_world_tcp[:3, 3] = d.site_xpos[self._site]
        T_base_tcp = self.T_base_world_sim() @ T_world_tcp
        return RobotState(d.time, d.qpos[self._qadr], d.qvel[self._vadr], T_base_tcp)

    def T_base_world_sim(self) -> np.ndarray:
        """The inverse of the simulated base's pose (computed by MuJoCo; the base is fixed, so it is
        inverted once the world has been placed or stepped)."""
        if self._T_base_world is not None:
            return self._T_base_world
        d = self.world.mj_data
        T_world_base = np.eye(4)
        T_world_base[:3, :3] = d.xmat[self._base].reshape(3, 3)
        T_world_base[:3, 3] = d.xpos[self._base]
        T_base_world = transform_inverse(T_world_base)
        if self.world.state_version > 0:
            self._T_base_world = T_base_world
        return T_base_world

    def joint_torque(self) -> np.ndarray:
        """Torque each joint's motor delivers [N m]: the servo's plus the gravity compensation
        (MuJoCo applies gravity compensation as a passive force; a real joint's motor supplies it)."""
        d = self.world.mj_data
        return d.qfrc_actuator[self._vadr] + d.qfrc_gravcomp[self._vadr]

    def _send_velocity(self, qd: np.ndarray) -> None:
        self._cmd = qd.copy()
        self._idle = 0

    def apply_command(self) -> None:
        """Write the command into the servos; the watchdog zeroes a stale one."""
        self._idle += 1
        if self._idle > self.watchdog_periods and np.any(self._cmd != 0.0):
            self._cmd[:] = 0.0
            self._pipe.clear()
            self._brake()
            self.watchdog_trips += 1
        self._executed = self._pipe.push(self._cmd)
        self.world.mj_data.ctrl[self._act] = self._executed

    def integrate_ideal(self) -> None:
        """Kinematic mode: overwrite the joint state with the exact integral of the command."""
        if not self.ideal_joints:
            return
        d = self.world.mj_data
        self._q_ideal = self._q_ideal + self._executed * self.period
        d.qpos[self._qadr] = self._q_ideal
        d.qvel[self._vadr] = self._executed
        d.act[self._actadr] = self._q_ideal

    def wait_period(self) -> None:
        """Advance the shared clock by one period (once every arm of the world has arrived)."""
        self.world.arrive(self)

    def _brake(self) -> None:
        d = self.world.mj_data
        d.act[self._actadr] -= self._lag * d.qvel[self._vadr]

    def stop(self) -> None:
        """Zero the command and brake: the servos hold where the joints are (a squeeze or a load
        they carry is kept: only the lag of the motion leaves the reference)."""
        moving = bool(np.any(self._executed != 0.0) or np.any(self._cmd != 0.0))
        self._cmd[:] = 0.0
        self._executed = np.zeros(self.model.dof)
        self._pipe.clear()
        if moving and not self.ideal_joints:  # once: a second stop must not move the reference again
            self._brake()
        self.world.mj_data.ctrl[self._act] = 0.0


def make_sim_arm(model: ArmModel, q0: npt.ArrayLike, *, period: float = 0.008, timestep: float = 0.002,
                 servo: ServoParams | None = None, check_speed_limits: bool = True,
                 ideal_joints: bool = False) -> SimArm:
    """A one-arm world with the arm at rest at ``q0``. ``check_speed_limits=False`` removes every
    speed limit (command check and servo saturation), for the document's idealised joints only."""
    world = SimWorld(single_arm_spec(model, timestep, servo, speed_limited=check_speed_limits), period)
    arm = SimArm(world, model, check_speed_limits=check_speed_limits, ideal_joints=ideal_joints)
    arm.set_configuration(q0)
    return arm


def sim_arms(world: SimWorld, models: ArmModel | Sequence[ArmModel], names: Sequence[str],
             latency: LatencyModel | Sequence[LatencyModel] | None = None) -> list[SimArm]:
    """Arms ``names`` (prefix ``name_``) of a multi-arm world, in the order given; ``models`` and
    ``latency`` are one model for every arm or one per arm."""
    per_arm = [models] * len(names) if isinstance(models, ArmModel) else list(models)
    lats = list(latency) if isinstance(latency, Sequence) else [latency] * len(names)
    if len(per_arm) != len(names) or len(lats) != len(names):
        raise ConfigError(f"{len(per_arm)} arm models and {len(lats)} latency models for {len(names)} arms")
    return [SimArm(world, m, f"{n}_", latency=lat) for m, n, lat in zip(per_arm, names, lats, strict=True)]
