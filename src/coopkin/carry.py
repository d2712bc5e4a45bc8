"""The cooperative carry: approach -> pre-grasp -> squeeze (until the target normal force) -> carry
-> place -> release, with the internal (squeeze) force regulated during squeeze, carry and place.

The force loop is an admittance on the virtual-sticks' lengths: a PI law on the internal part of the
measured normal forces (the null space of the object motion, :mod:`coopkin.squeeze`) sets how deep
the pads sit inside their faces. The forces come from a sensor (``forces``), tared before contact.

Contact is guarded, because the faces and the support are not exactly where the model says (base,
encoder and object-size errors): a pad that touches its face during the pre-grasp stops there; the
squeeze seeks each face within ``search_depth`` of the model's, regulating each pad's own force
while the object rests on its support; and, with the sensors' wrenches, the place phase stops
lowering once the support has taken the object (or lowers on slowly, up to ``place_search``, until
it has) :mod:`coopkin.guards`. From the squeeze to the release each touching pad also turns about
its contact face's centre until its sensed centre of pressure is there, so that it sits flat on its
face rather than on an edge (:mod:`coopkin.pad_alignment`); the pre-motion check follows the
untilted reference, the tilt being bounded by ``max_tilt``."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from .errors import ConfigError, SafetyStop, UnreachableError
from .guards import TouchdownDetector, carried_load, touching
from .kinematics.inverse import ik_ur_all
from .pad_alignment import PadAlignment
from .spatial import make_transform
from .squeeze import SqueezeController
from .team import ObjectTarget, Team
from .trajectory import Trajectory, minjerk, sample
from .workspace import pose_path

GRAVITY = 9.81


class GraspError(SafetyStop):
    """The grasp could not be made or was lost."""


@dataclass(frozen=True)
class GraspParams:
    """Grasp and force-loop settings. Forces [N], lengths [m], speeds [m/s], times [s], gain [m/N].
    The squeeze force is one target for every pad or a tuple of one per arm. ``max_depth``: how far
    the squeeze may move a pad from where its force first settled; ``search_depth``: how far from
    the model's face (either way) a pad seeks the real one;
    ``squeeze_balance``: the gain fraction (0-1) with which the squeeze evens out the pads' forces
    while the object rests on its support (:mod:`coopkin.squeeze`); ``touchdown_fraction``: the
    support has taken the object when the pads carry less than this fraction of the load they
    carried as the place phase began; ``place_search``: how far below the planned end the object is
    lowered (at ``search_speed``) to find its support; ``tilt_gain`` and ``carry_tilt_gain`` [rad/(m
    s)], ``max_tilt`` [rad] and ``flat_radius`` [m]: how fast each pad turns to sit flat on its face
    during the squeeze and once the object is held (lift-off, carry, place), how far, and how near
    its centre the sensed centre of pressure must be for flat (:mod:`coopkin.pad_alignment`; needs
    the sensors' torques; gains 0: the pads keep their orientation)."""

    squeeze_force: float | tuple[float, ...] = 15.0
    force_gain: float = 1e-4
    force_integral_gain: float = 5e-4
    max_depth: float = 0.004
    ready_standoff: float = 0.12
    pregrasp_standoff: float = 0.02
    contact_standoff: float = 0.002
    approach_time: float = 1.5
    pregrasp_time: float = 0.8
    squeeze_timeout: float = 5.0
    squeeze_tolerance: float = 0.1
    squeeze_settle: float = 0.2
    release_standoff: float = 0.05
    release_time: float = 1.0
    safety_factor: float = 2.0
    lost_fraction: float = 0.2
    lost_periods: int = 3
    search_depth: float = 0.015
    squeeze_balance: float = 0.25
    search_speed: float = 0.01
    touchdown_fraction: float = 0.5
    place_search: float = 0.01
    tilt_gain: float = 0.5
    carry_tilt_gain: float = 0.2
    max_tilt: float = 0.05
    flat_radius: float = 0.01

    def __post_init__(self) -> None:
        for name in ("squeeze_force", "force_gain", "max_depth", "approach_time", "pregrasp_time",
                     "squeeze_timeout", "release_time", "safety_factor", "search_depth", "search_speed",
                     "place_search"):
            v = getattr(self, name)
            if not (np.all(np.isfinite(v)) and np.all(np.asarray(v) > 0)):
                raise ConfigError(f"grasp parameter {name} must be positive, got {v}")
        if not self.ready_standoff > self.pregrasp_standoff > self.contact_standoff >= 0:
            raise ConfigError("standoffs must satisfy ready > pregrasp > contact >= 0")
        if not 0 <= self.squeeze_balance <= 1:
            raise ConfigError(f"grasp parameter squeeze_balance must be in [0, 1], got "
                              f"{self.squeeze_balance}")
        for name in ("tilt_gain", "carry_tilt_gain", "max_tilt", "flat_radius"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ConfigError(f"grasp parameter {name} must be finite and >= 0, got {v}")
        if not 0 < self.touchdown_fraction < 1:
            raise ConfigError(f"grasp parameter touchdown_fraction must be in (0, 1), got "
                              f"{self.touchdown_fraction}")

    @property
    def touch_force(self) -> np.ndarray | float:
        """Normal force [N] at which a pad is in contact (``lost_fraction`` of its squeeze target)."""
        return self.lost_fraction * np.asarray(self.squeeze_force, dtype=float)


def check_grasp_holds(params: GraspParams, n_arms: int, friction: float, mass: float,
                      peak_accel: float = 0.0, normals: Sequence[np.ndarray] | None = None) -> float:
    """Refuse a squeeze whose friction cannot carry the object: the friction the pads can give
    towards the force they must supply, m (g + a) up minus the pads' net push, must exceed
    ``safety_factor`` times that force. ``normals`` are the held faces' outward normals in the
    world (upright object; default: opposite horizontal faces, where the need is m (g + a)).
    Returns the margin (capacity / need)."""
    F = np.broadcast_to(np.asarray(params.squeeze_force, dtype=float), (n_arms,))
    n = (np.array([[1.0, 0, 0], [-1.0, 0, 0]] * n_arms)[:n_arms] if normals is None
         else np.asarray(normals, dtype=float))
    f = np.array([0.0, 0.0, mass * (GRAVITY + peak_accel)]) + F @ n
    need_n = float(np.linalg.norm(f))
    u = f / need_n
    capacity = sum(friction * Fi * float(np.linalg.norm(u - (u @ ni) * ni))
                   for Fi, ni in zip(F, n, strict=True))
    need = params.safety_factor * need_n
    if capacity < need:
        each = f"{F[0]:.1f}" if np.all(F[0] == F) else "(" + ", ".join(f"{x:.1f}" for x in F) + ")"
        raise GraspError(f"squeeze cannot hold the box: {n_arms} pads x mu {friction:.2f} x "
                         f"{each} N give {capacity:.1f} N of friction where needed, need "
                         f"{need:.1f} N ({params.safety_factor:.1f} x {need_n:.2f} N: weight "
                         f"{mass * GRAVITY:.2f} N and the pads' net push)")
    return capacity / need


def _minjerk(a: float, b: float, duration: float, t: float) -> tuple[float, float]:
    s, ds = minjerk(duration, t)
    return a + (b - a) * s, (b - a) * ds


@dataclass
class CarryLog:
    """Per-period record of the carry; ``phases`` maps each phase to its start time [s]."""

    t: list[float] = field(default_factory=list)
    phase: list[str] = field(default_factory=list)
    p_object_d: list[np.ndarray] = field(default_factory=list)
    R_object_d: list[np.ndarray] = field(default_factory=list)
    T_object_measured: list[np.ndarray] = field(default_factory=list)
    wrenches: list[np.ndarray] = field(default_factory=list)
    forces: list[np.ndarray] = field(default_factory=list)
    standoff: list[np.ndarray] = field(default_factory=list)
    e: list[np.ndarray] = field(default_factory=list)
    qd_cmd: list[np.ndarray] = field(default_factory=list)
    q: list[np.ndarray] = field(default_factory=list)
    observed: list[dict] = field(default_factory=list)
    phases: dict[str, float] = field(default_factory=dict)
    stopped: str = ""
    squeeze_target: float = 0.0


class CarryRunner:
    """Runs the phases on a :class:`Team` with a force source (one normal force per arm [N]) and an
    optional observer called once per period (for ground truth in simulation). ``tare`` zeroes the
    force sensors before contact; ``wrenches`` gives the last sensed wrench of each arm (M, 6) [N,
    N m, TCP frame] for the log."""

    def __init__(self, team: Team, params: GraspParams, forces: Callable[[], Sequence[float]],
                 observe: Callable[[], dict] | None = None,
                 progress: Callable[[str, float], None] | None = None,
                 tare: Callable[[], None] | None = None,
                 wrenches: Callable[[], np.ndarray] | None = None) -> None:
        self.team = team
        self.params = params
        self.forces = forces
        self.observe = observe
        self.progress = progress
        self.tare = tare
        self.wrenches = wrenches
        self.log = CarryLog(squeeze_target=params.squeeze_force)
        self._states: list = []  # the last clock sample of every arm
        self.t = 0.0
        sticks = team.sticks(np.zeros(len(team.members)))
        self.squeeze = SqueezeController(-team.normals, sticks[:, :3, 3], params.squeeze_force,
                                         params.force_gain, params.force_integral_gain, params.max_depth,
                                         per_pad=True)
        self.align = PadAlignment(len(team.members), params.max_tilt, params.flat_radius)
        self._tilts: np.ndarray | None = None  # the pads' turn to sit flat (none before contact)

    def start_configurations(self, T_world_object: np.ndarray,
                             seeds: Sequence[np.ndarray]) -> list[np.ndarray]:
        """Each arm's configuration at its ready pose (IK nearest its seed), or UnreachableError."""
        out = []
        for i, m in enumerate(self.team.members):
            T = m.T_base_world @ T_world_object @ self.team.stick(i, self.params.ready_standoff)
            sols = ik_ur_all(m.robot.model, T, seeds[i])
            if sols.shape[0] == 0:
                raise UnreachableError(f"{m.name}: the ready pose for the box at "
                                       f"{np.round(T_world_object[:3, 3], 3)} m is out of reach "
                                       f"(tool at {np.round(T[:3, 3], 3)} m in its base frame)")
            out.append(sols[0])
        return out

    def check_plan(self, T_world_object0: np.ndarray, obj_phases: Sequence[tuple[str, Trajectory]],
                   q0: Sequence[np.ndarray], w_min: float = 0.01) -> dict[str, np.ndarray]:
        """Follow every arm's whole reference (approach to release) in IK before any motion.
        Raises WorkspaceError naming the arm, time and position of the first bad sample."""
        p, dt = self.params, self.team.period
        deepest = p.search_depth + p.max_depth
        standoffs = np.concatenate([
            np.linspace(p.ready_standoff, p.contact_standoff, int((p.approach_time + p.pregrasp_time) / dt)),
            np.linspace(p.contact_standoff, -deepest, int(p.squeeze_timeout / dt))])
        held = [sample(traj, dt).poses() for _, traj in obj_phases]
        if obj_phases:  # the place phase may lower on to find the support
            end = held[-1][-1]
            dz = np.linspace(0.0, p.place_search, max(2, int(p.place_search / (p.search_speed * dt))))
            search = np.broadcast_to(end, (dz.shape[0], 4, 4)).copy()
            search[:, 2, 3] -= dz
            held.append(search)
        objects = np.concatenate([np.broadcast_to(T_world_object0, (standoffs.shape[0], 4, 4)), *held])
        standoffs = np.concatenate([standoffs, np.full(len(objects) - standoffs.shape[0], -deepest)])
        rel = np.linspace(-deepest, p.release_standoff, int(p.release_time / dt))
        objects = np.concatenate([objects, np.broadcast_to(objects[-1], (rel.shape[0], 4, 4))])
        standoffs = np.concatenate([standoffs, rel])
        t = np.arange(len(objects)) * dt
        paths = {}
        for i, m in enumerate(self.team.members):
            poses = m.T_base_world @ objects @ self.team.sticks_of(i, standoffs)
            paths[m.name] = pose_path(m.robot.model, t, poses, q0[i], w_min=w_min, label=m.name)
        return paths

    def _record(self, phase: str, T_obj: np.ndarray, forces: np.ndarray, standoffs: np.ndarray,
                states: list, results: list) -> None:
        lg = self.log
        lg.t.append(self.t)
        lg.phase.append(phase)
        lg.p_object_d.append(T_obj[:3, 3].copy())
        lg.R_object_d.append(T_obj[:3, :3].copy())
        if self.team.T_world_object_measured is not None:
            lg.T_object_measured.append(self.team.T_world_object_measured.copy())
        if self.wrenches is not None:
            lg.wrenches.append(np.array(self.wrenches(), dtype=float))
        lg.forces.append(forces)
        lg.standoff.append(standoffs.copy())
        lg.e.append(np.array([r.error for r in results]))
        lg.qd_cmd.append(np.array([r.qd for r in results]))
        lg.q.append(np.array([s.q for s in states]))
        if self.observe is not None:
            lg.observed.append(self.observe())

    def _tick(self, phase: str, T_obj: np.ndarray, twist_obj: np.ndarray, standoffs: np.ndarray,
              rates: np.ndarray, forces: np.ndarray, T_obj_now: np.ndarray | None = None) -> None:
        """One period; the reference is the one :attr:`Team.lead` periods ahead, ``T_obj_now`` the
        current one (logged, scored; the same when nothing is compensated)."""
        states = self.team.read()
        self._states = states
        results = self.team.step(states, ObjectTarget(T_obj, twist_obj, standoffs, rates, self._tilts))
        self._record(phase, T_obj if T_obj_now is None else T_obj_now, forces, standoffs, states, results)
        self.t += self.team.period

    def _carried_load(self) -> float:
        """The object's weight the pads carry [N] from the sensed wrenches, rotated by the arms' FK."""
        R = [(m.T_world_base @ st.T_base_tcp)[:3, :3] for m, st in zip(self.team.members, self._states,
                                                                         strict=True)]
        return carried_load(self.wrenches(), R)

    def _force_standoffs(self, forces: np.ndarray) -> np.ndarray:
        return -self.squeeze.update(forces, self.team.period)

    def _align(self, gain: float) -> None:
        """Turn every touching pad at ``gain`` towards sitting flat on its face (needs the sensed
        torques)."""
        if self.wrenches is not None and gain > 0:
            self._tilts = self.align.update(self.wrenches(), self.params.touch_force, gain, self.team.period)

    def run(self, T_world_object0: np.ndarray, obj_phases: Sequence[tuple[str, Trajectory]]) -> CarryLog:
        """Execute every phase; the arms are stopped however it ends. A lost contact or a failed
        squeeze stops the team and is reported in ``log.stopped``."""
        p, dt = self.params, self.team.period
        n = len(self.team.members)
        zero = np.zeros(6)
        ahead = self.team.lead  # periods of look-ahead on every reference (delay compensation)
        try:
            self.log.phases["approach"] = self.t
            steps = int(np.ceil(p.approach_time / dt))
            for k in range(steps):
                s, ds = _minjerk(p.ready_standoff, p.pregrasp_standoff, p.approach_time, (k + ahead) * dt)
                self._tick("approach", T_world_object0, zero, np.full(n, s), np.full(n, ds),
                           np.asarray(self.forces(), float))
            self.log.phases["pre-grasp"] = self.t
            if self.tare is not None:
                self.tare()
            start = self._pregrasp(T_world_object0, ahead)
            self.log.phases["squeeze"] = self.t
            self._squeeze(T_world_object0, start)
            T_end = self._carry(obj_phases, ahead) if obj_phases else T_world_object0
            self.log.phases["release"] = self.t
            start = self.log.standoff[-1]
            for k in range(int(np.ceil(p.release_time / dt))):
                vals = [_minjerk(s0, p.release_standoff, p.release_time, (k + ahead) * dt) for s0 in start]
                self._tick("release", T_end, zero, np.array([v[0] for v in vals]),
                           np.array([v[1] for v in vals]), np.asarray(self.forces(), float))
        except SafetyStop as exc:
            self.log.stopped = str(exc)
        finally:
            try:
                self.team.stop()
            except SafetyStop as exc:  # an arm that cannot be reached stops on its own watchdog
                if str(exc) not in self.log.stopped:
                    self.log.stopped = f"{self.log.stopped} ({exc})" if self.log.stopped else str(exc)
        return self.log

    def _pregrasp(self, T_obj: np.ndarray, ahead: int) -> np.ndarray:
        """Close to the contact standoff; a pad that already touches its face stops where it is.
        Returns every pad's standoff [m] at the end."""
        p, dt, n = self.params, self.team.period, len(self.team.members)
        held = np.zeros(n, dtype=bool)
        standoffs = np.full(n, p.pregrasp_standoff)
        for k in range(int(np.ceil(p.pregrasp_time / dt))):
            F = np.asarray(self.forces(), float)
            held |= touching(F, p.touch_force)
            s, ds = _minjerk(p.pregrasp_standoff, p.contact_standoff, p.pregrasp_time, (k + ahead) * dt)
            standoffs = np.where(held, standoffs, s)
            self._tick("pre-grasp", T_obj, np.zeros(6), standoffs, np.where(held, 0.0, ds), F)
        return standoffs

    def _carry(self, obj_phases: Sequence[tuple[str, Trajectory]], ahead: int) -> np.ndarray:
        """Every object phase with the squeeze regulated and contact watched; the place phase (the
        last) ends once the support has taken the object. Returns the object pose it ends at."""
        p, dt, n = self.params, self.team.period, len(self.team.members)
        lost = np.zeros(n, dtype=int)
        lost_below = np.asarray(p.touch_force)  # [N]
        zeros = np.zeros(n)
        guard = self.wrenches is not None

        def tick(name: str, T: np.ndarray, twist: np.ndarray, T_now: np.ndarray) -> None:
            nonlocal lost
            F = np.asarray(self.forces(), float)
            lost = np.where(lost_below > F, lost + 1, 0)
            if (lost >= p.lost_periods).any():
                arm = self.team.members[int(np.argmax(lost))].name
                raise GraspError(f"contact lost on {arm} during {name} at t = {self.t:.3f} s "
                                 f"(normal force {F.min():.2f} N): both arms stopped")
            # Slow once held: only the path's slowly changing kinematic errors need following, and a fast
            # turn shakes the squeeze (measured on the document carry, README).
            self._align(p.carry_tilt_gain)
            self._tick(name, T, twist, self._force_standoffs(F), zeros, F, T_now)

        for i, (name, traj) in enumerate(obj_phases):
            self.log.phases[name] = self.t
            place = guard and i == len(obj_phases) - 1
            touchdown = TouchdownDetector(p.touchdown_fraction)
            s = sample(traj, dt)
            poses, twists = s.poses(), np.concatenate([s.v, s.w], axis=1)
            last = s.t.shape[0] - 1
            for k in range(s.t.shape[0]):
                j = min(k + ahead, last)
                tick(name, poses[j], twists[j], poses[k])
                if place and touchdown.update(self._carried_load()):
                    return self._held_pose(poses[k])
                if self.progress and k % 100 == 0:
                    self.progress(name, k / s.t.shape[0])
        end = obj_phases[-1][1].at(obj_phases[-1][1].duration)
        T_end = make_transform(end.R, end.p)
        if not guard:
            return T_end
        v = np.array([0.0, 0.0, -p.search_speed, 0.0, 0.0, 0.0])
        for k in range(int(np.ceil(p.place_search / (p.search_speed * dt)))):
            T = make_transform(end.R, end.p + v[:3] * (k + 1) * dt)
            tick(obj_phases[-1][0], T, v, T)
            if touchdown.update(self._carried_load()):
                return self._held_pose(T)
        raise GraspError(f"the support was not found within {1e3 * p.place_search:.0f} mm below the "
                         f"planned place pose (the pads still carry {self._carried_load():.2f} N): "
                         "both arms stopped")

    def _held_pose(self, T_ref: np.ndarray) -> np.ndarray:
        """Where the arms hold the object now (their measured object pose, else the reference)."""
        T = self.team.T_world_object_measured
        return T_ref if T is None else T.copy()

    def _squeeze(self, T_obj: np.ndarray, standoffs: np.ndarray) -> None:
        """Press, each pad seeking its own face from its ``standoffs`` [m], the pads' forces evened
        out (``squeeze_balance``), until, over the last ``squeeze_settle`` seconds, every pad's mean
        force is within the tolerance of the target and every sample within twice it (a noisy
        sensor's samples stray beyond the tolerance; an oscillating squeeze strays beyond twice it).
        From then on the squeeze may move each pad up to ``max_depth`` from where it settled."""
        p, dt = self.params, self.team.period
        n = len(self.team.members)
        window = max(1, round(p.squeeze_settle / dt))
        recent = np.zeros((window, n))
        target = np.asarray(p.squeeze_force, dtype=float)
        self.squeeze.reset(-np.asarray(standoffs, float), bound=p.search_depth)
        depth = -np.asarray(standoffs, float)
        for k in range(int(np.ceil(p.squeeze_timeout / dt))):
            F = np.asarray(self.forces(), float)
            recent[k % window] = F
            tolerance = p.squeeze_tolerance * target
            if k + 1 >= window and np.all(np.abs(recent.mean(axis=0) - target) <= tolerance) \
                    and np.all(np.abs(recent - target) <= 2 * tolerance):
                self.squeeze.reset(depth, center=depth)
                return
            depth = self.squeeze.update(F, dt, balance=p.squeeze_balance)
            self._align(p.tilt_gain)
            self._tick("squeeze", T_obj, np.zeros(6), -depth, np.zeros(n), F)
        i = int(np.argmin(np.abs(F - target) <= tolerance))
        raise GraspError(f"squeeze did not reach {np.round(p.squeeze_force, 1)} N within "
                         f"{p.squeeze_timeout:.1f} s ({self.team.members[i].name} at {F[i]:.2f} N, "
                         f"{1e3 * depth[i]:+.1f} mm from the model's face, searched to "
                         f"+-{1e3 * p.search_depth:.0f} mm)")
