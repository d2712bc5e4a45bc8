"""A team of arms holding one object, all computed from one clock sample and commanded in the same
period. Two coordination schemes:

- ``sticks``: each arm follows its own target from the object reference through its virtual stick
  (eq. 4.6) with its own controller, open-loop with respect to the other arms (the document's scheme);
- ``cooperative``: the cooperative task space of :mod:`coopkin.coopspace` — the grasp (relative
  task) first, the object pose (absolute task, closed on the object pose the arms measure, optionally
  fused with a camera estimate) second, the joint limits scaling the whole team's command at once.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ._coop_kernel import grasp_errors
from ._period_kernel import tilt_stick
from .control.clik import ArmController, StepResult, TaskTarget
from .control.inverses import DampedLeastSquares
from .control.laws import ProportionalFeedforward
from .control.limits import TeamLimits
from .cooperative import face_stick, object_to_tcp
from .coopspace import CooperativeController, CooperativeGains
from .delay import DelayCompensation
from .errors import ConfigError, CoopkinError, SafetyStop
from .fusion import ObjectPoseFusion
from .monitor import TeamLimitCheck
from .robots.base import Robot, RobotState
from .spatial import transform_inverse

COORDINATIONS = ("sticks", "cooperative")


@dataclass
class Member:
    """One arm of the team: its robot, controller, base pose in the world and the box face it holds."""

    name: str
    robot: Robot
    controller: ArmController
    T_world_base: np.ndarray
    face: str
    #: Where the pad sits on its face: offset [m] of the face's centre in the object frame (in the
    #: face's plane).
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        self.T_base_world = transform_inverse(np.asarray(self.T_world_base, dtype=float))


def _gains_of(members: Sequence[Member]) -> CooperativeGains:
    """The cooperative gains the members' own controllers ask for: P + feedforward with one K_p, and
    the damped inverse's lambda0 and w0; any other law or inverse is refused (it would be ignored)."""
    laws = {m.name: m.controller.law for m in members}
    bad = [f"{n}: {law.name}" for n, law in laws.items() if not isinstance(law, ProportionalFeedforward)]
    if bad:
        raise ConfigError("the cooperative task space runs P + feedforward on the object; refused law(s) "
                          + ", ".join(bad) + " (use coordination 'sticks' for per-arm laws)")
    kps = {float(k) for law in laws.values() for k in law.kp}
    if len(kps) != 1:
        raise ConfigError(f"the cooperative task space needs one K_p for every arm and axis, "
                          f"got {sorted(kps)}")
    invs = [m.controller.inverse for m in members]
    bad = [f"{m.name}: {inv.name}" for m, inv in zip(members, invs, strict=True)
           if not isinstance(inv, DampedLeastSquares)]
    if bad:
        raise ConfigError("the cooperative task space uses the damped inverse; refused inverse(s) "
                          + ", ".join(bad))
    if len({(inv.lambda0, inv.w0) for inv in invs}) != 1:
        raise ConfigError("the cooperative task space needs one damping (lambda0, w0) for every arm")
    kp = kps.pop()
    return CooperativeGains(kp_absolute=kp, kp_relative=kp, lambda0=invs[0].lambda0, w0=invs[0].w0)


class ObjectTarget(NamedTuple):
    """The object reference of one period: pose and twist (v [m/s], omega [rad/s], world axes), and
    each pad's standoff outside its face [m] (negative: pressed in) with its rate [m/s]; ``tilts``
    (M, 3) [rad]: each pad turned about its contact face's centre (rotation vectors in its TCP
    frame, :mod:`coopkin.pad_alignment`; None: none)."""

    T_world_object: np.ndarray
    twist_world_object: np.ndarray
    standoffs: np.ndarray
    standoff_rates: np.ndarray
    tilts: np.ndarray | None = None


class Team:
    """M >= 1 arms that share one object reference and one clock."""

    def __init__(self, members: Sequence[Member], box_size: Sequence[float], *,
                 coordination: str = "sticks", gains: CooperativeGains | None = None,
                 delay_cycles: Sequence[int] | None = None) -> None:
        """``delay_cycles``: each arm's known transport delay [periods], compensated by
        :class:`coopkin.delay.DelayCompensation` (the caller takes the reference :attr:`lead`
        periods ahead); None compensates nothing."""
        if not members:
            raise ConfigError("a team needs at least one arm")
        if coordination not in COORDINATIONS:
            raise ConfigError(f"unknown coordination {coordination!r}; choose one of {list(COORDINATIONS)}")
        periods = {m.robot.period for m in members}
        if len(periods) != 1:
            raise ConfigError(f"all arms of a team must share one control period, got {sorted(periods)}")
        self.members = list(members)
        self.box_size = np.asarray(box_size, dtype=float)
        self.period = periods.pop()
        self.coordination = coordination
        self._sticks = np.array([face_stick(self.box_size, m.face) for m in self.members])
        self._normals = -self._sticks[:, :3, 2]  # the TCP's z points into the face
        self._sticks[:, :3, 3] += np.array([m.offset for m in self.members], dtype=float)
        self.coop = None
        self._T_world_bases = np.array([np.asarray(m.T_world_base, dtype=float) for m in self.members])
        self._T_base_worlds = np.array([m.T_base_world for m in self.members])
        self._limits = TeamLimits([m.controller.model.limits for m in self.members])
        self._at_limit = TeamLimitCheck([m.controller.model.limits for m in self.members])
        if coordination == "cooperative":
            self.coop = CooperativeController([m.controller.model for m in self.members],
                                              [m.T_world_base for m in self.members],
                                              gains or _gains_of(members))
        self.delay = (DelayCompensation([m.controller.model for m in self.members], delay_cycles, self.period)
                      if delay_cycles is not None else None)
        #: Object pose the cooperative loop closed on in the last step (None for ``sticks``).
        self.T_world_object_measured: np.ndarray | None = None
        #: Optional fusion of a camera's object estimate into the arms' (``cooperative`` only); feed it
        #: with ``fusion.add_camera(T_world_object, t_capture)``.
        self.fusion: ObjectPoseFusion | None = None

    @property
    def normals(self) -> np.ndarray:
        """Outward unit normals (M, 3) of the faces the arms hold (object frame)."""
        return self._normals.copy()

    @property
    def lead(self) -> int:
        """Periods ahead the reference must be given (the largest compensated delay; 0 without)."""
        return 0 if self.delay is None else self.delay.lead

    def stick(self, i: int, standoff: float) -> np.ndarray:
        """Virtual stick T_object_tcp of arm i with the pad ``standoff`` [m] outside its face."""
        S = self._sticks[i].copy()
        S[:3, 3] += standoff * self._normals[i]
        return S

    def sticks_of(self, i: int, standoffs: np.ndarray) -> np.ndarray:
        """Arm i's stick (N, 4, 4) at each of ``standoffs`` (N,) [m]."""
        S = np.tile(self._sticks[i], (len(standoffs), 1, 1))
        S[:, :3, 3] += np.asarray(standoffs, float)[:, None] * self._normals[i]
        return S

    def sticks(self, standoffs: Sequence[float], tilts: np.ndarray | None = None) -> np.ndarray:
        """Every arm's stick (M, 4, 4) at ``standoffs`` [m], each TCP turned by its ``tilts`` (M, 3)
        [rad, rotation vectors in the TCP frame] about its own origin."""
        S = self._sticks.copy()
        S[:, :3, 3] += np.asarray(standoffs, float)[:, None] * self._normals
        if tilts is not None:
            for i, tilt in enumerate(np.asarray(tilts, dtype=float)):
                tilt_stick(S[i], np.ascontiguousarray(tilt))
        return S

    def tcp_targets(self, target: ObjectTarget) -> list[TaskTarget]:
        """Each arm's target in its base frame (eq. 4.6) with its twist: the rigid-body map of the
        object's twist plus the standoff's rate along the face normal."""
        T_w, twist_w = object_to_tcp(target.T_world_object, target.twist_world_object,
                                     self.sticks(target.standoffs, target.tilts),
                                     np.asarray(target.standoff_rates, float)[:, None] * self._normals)
        out = []
        for i, m in enumerate(self.members):
            R = m.T_base_world[:3, :3]
            out.append(TaskTarget(m.T_base_world @ T_w[i],
                                  np.concatenate([R @ twist_w[i, :3], R @ twist_w[i, 3:]])))
        return out

    def read(self) -> list[RobotState]:
        """One clock sample: the state of every arm. An arm whose state cannot be read (link lost) or
        with a joint at its position limit stops every arm (protective stop) and raises SafetyStop."""
        states = []
        for m in self.members:
            try:
                states.append(m.robot.read_state())
            except CoopkinError as exc:
                self._stop_all(f"{m.name}: {exc}: every arm stopped")
        for i, at in self._at_limit.at_limit([s.q for s in states]):
            self._stop_all(f"protective stop: {self.members[i].name} {'; '.join(at)}: every arm stopped")
        return states

    def _stop_all(self, reason: str) -> None:
        try:
            self.stop()
        except SafetyStop as exc:
            reason = f"{reason} ({exc})"
        raise SafetyStop(reason)

    def step(self, states: Sequence[RobotState], target: ObjectTarget) -> list[StepResult]:
        """Compute every arm's command from the same sample, send them all, then advance the clock.

        With delay compensation the loop closes on each arm's predicted state and ``target`` must be
        the reference :attr:`lead` periods ahead. If any arm's step fails, every arm is stopped before
        the error propagates."""
        try:
            if self.delay is not None:
                states = self.delay.predict(states)
            if self.coop is None:
                results = [m.controller.step(s.q, tg, self.period, s.T_base_tcp)
                           for m, s, tg in zip(self.members, states, self.tcp_targets(target), strict=True)]
            else:
                results = self._cooperative(states, target)
            for i, (m, r) in enumerate(zip(self.members, results, strict=True)):
                m.robot.init_period()
                m.robot.command_velocity(r.qd if self.delay is None else self.delay.dispatch(i, r.qd))
        except Exception:
            self.stop()
            raise
        for m in self.members:
            m.robot.wait_period()
        return results

    def _cooperative(self, states: Sequence[RobotState], target: ObjectTarget) -> list[StepResult]:
        T_base_tcps = np.array([s.T_base_tcp for s in states])
        sticks = self.sticks(target.standoffs, target.tilts)
        rates = np.asarray(target.standoff_rates, float)[:, None] * self._normals
        fusion = self.fusion
        estimate = None if fusion is None else (lambda T: fusion.fuse(T, states[0].t))
        qs = np.array([s.q for s in states])
        cs = self.coop.step(qs, self._T_world_bases @ T_base_tcps, sticks, rates, target.T_world_object,
                            target.twist_world_object, estimate)
        self.T_world_object_measured = cs.T_world_object
        # Joint limits: the largest common factor every arm admits keeps the team's direction; an arm
        # whose acceleration limit refuses that factor is limited on its own (direction not kept).
        qd, scales = self._limits.apply(cs.qd, qs, np.array([m.controller.qd_prev for m in self.members]),
                                        self.period)
        e = np.empty((len(self.members), 6))
        grasp_errors(np.ascontiguousarray(target.T_world_object, dtype=float), sticks, self._T_base_worlds,
                     T_base_tcps, e)
        results = []
        for i, (m, s) in enumerate(zip(self.members, states, strict=True)):
            m.controller.qd_prev = qd[i]
            results.append(StepResult(qd[i], cs.qd[i], e[i], s.T_base_tcp, float("nan"), cs.lam,
                                      float(scales[i])))
        return results

    def stop(self) -> None:
        """Stop every arm (each stop is attempted even if another one fails)."""
        if self.delay is not None:
            self.delay.clear()
        errors = []
        for m in self.members:
            try:
                m.robot.stop()
            except Exception as exc:
                errors.append(f"{m.name}: {exc}")
        if errors:
            raise SafetyStop("stopping the team failed: " + "; ".join(errors))
