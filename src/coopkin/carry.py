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
its contact face's centre until its sensed centre of pressure is near there, so that it sits flat
on its face rather than on an edge (:mod:`coopkin.pad_alignment`); the pre-motion check follows the
untilted reference, the tilt being bounded by ``max_tilt``. The references and their pre-motion
check are :mod:`coopkin.carry_refs`."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Protocol

import numpy as np

from . import _period_kernel as kernel
from ._periods_kernel import TOUCHDOWN
from .carry_log import CarryLog
from .carry_loop import compiled_period
from .carry_refs import PhaseSamples, ramp, still
from .errors import CoopkinError, SafetyStop
from .grasp import GraspError, GraspParams
from .guards import TouchdownDetector, carried_load, touching
from .pad_alignment import PadAlignment
from .spatial import make_transform
from .squeeze import SqueezeController
from .team import ObjectTarget, Team
from .trajectory import Trajectory


class CarryTimeout(CoopkinError):
    """The carry ran past its wall-clock deadline."""


#: The most periods the compiled carry runs in one call (between deadline checks and progress).
STRETCH = 100


class PeriodHook(Protocol):
    """Called after periods of a carry (see :class:`CarryRunner`); acts only when due."""

    def __call__(self) -> None: ...

    def periods_left(self) -> int:
        """The periods (at least 1) after which it may be due next."""
        ...


class CarryRunner:
    """Runs the phases on a :class:`Team` with a force source (one normal force per arm [N]) and an
    optional observer called once per period (for ground truth in simulation). ``tare`` zeroes the
    force sensors before contact; ``wrenches`` gives the last sensed wrench of each arm (M, 6) [N,
    N m, TCP frame] for the log.

    ``truth`` (a :class:`~coopkin.sim.truth.TruthRecorder`, scores only) records every period; when
    ``observe`` is the recorder itself (no other per-period hook) and the team allows it, each
    period is one compiled call (:mod:`coopkin.carry_loop`), otherwise it runs in Python; both
    run the same compiled equations. ``deadline``: a ``time.perf_counter()`` time past which the
    carry raises :class:`CarryTimeout`. ``hook`` (a :class:`PeriodHook`, e.g. the camera's frames)
    is called after every period in Python and after every compiled stretch, which ends at the
    latest at the period its ``periods_left()`` names: it sees the world after the same periods."""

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
        self.log = CarryLog(len(team.members), squeeze_target=params.squeeze_force)
        self.truth = None
        self.deadline: float | None = None
        self.hook: PeriodHook | None = None
        self._states: list = []  # the last clock sample of every arm
        self.t = 0.0
        self._compiled = None
        self.samples = PhaseSamples(team.period)
        n = len(team.members)  # the phase laws' state, shared by both paths
        self._held, self._standoffs, self._lost = np.zeros(n, dtype=bool), np.zeros(n), np.zeros(n, dtype=int)
        self._recent = np.zeros((max(1, round(params.squeeze_settle / team.period)), n))
        self._depth = np.zeros(n)
        sticks = team.sticks(np.zeros(len(team.members)))
        self.squeeze = SqueezeController(-team.normals, sticks[:, :3, 3], params.squeeze_force,
                                         params.force_gain, params.force_integral_gain, params.max_depth,
                                         per_pad=True)
        self.align = PadAlignment(n, params.max_tilt, params.flat_radius, params.tilt_ramp)

    def _record(self, phase: str, T_obj: np.ndarray, forces: np.ndarray, standoffs: np.ndarray,
                states: list, results: list) -> None:
        lg = self.log
        lg.reserve(1)
        n, a = lg.n, lg.arrays
        a["t"][n] = self.t
        lg._phase[n] = phase
        a["p_object_d"][n] = T_obj[:3, 3]
        a["R_object_d"][n] = T_obj[:3, :3]
        if self.team.T_world_object_measured is not None:
            lg.measured = True
            a["T_object_measured"][n] = self.team.T_world_object_measured
        if self.wrenches is not None:
            lg.sensed = True
            a["wrenches"][n] = self.wrenches()
        a["forces"][n] = forces
        a["standoff"][n] = standoffs
        a["e"][n] = [r.error for r in results]
        a["qd_cmd"][n] = [r.qd for r in results]
        a["q"][n] = [s.q for s in states]
        lg.n = n + 1
        if self.truth is not None:
            self.truth.record()
        if self.observe is not None:
            out = self.observe()
            if self.truth is None:
                lg.observed_rows.append(out)
        if self.hook is not None:
            self.hook()

    def _tick(self, phase: str, T_obj: np.ndarray, twist_obj: np.ndarray, standoffs: np.ndarray,
              rates: np.ndarray, forces: np.ndarray, T_obj_now: np.ndarray | None = None) -> None:
        """One period; the reference is the one :attr:`Team.lead` periods ahead, ``T_obj_now`` the
        current one (logged, scored; the same when nothing is compensated)."""
        states = self.team.read()
        self._states = states
        results = self.team.step(states, ObjectTarget(T_obj, twist_obj, standoffs, rates,
                                                      self.align.tilts if self.align.tilts.any() else None))
        self._record(phase, T_obj if T_obj_now is None else T_obj_now, forces, standoffs, states, results)
        self.t += self.team.period

    def _period(self, mode: int, k: int, phase: str, s: np.ndarray, ds: np.ndarray, T: np.ndarray,
                twist: np.ndarray, T_now: np.ndarray) -> int:
        """One period under the phase law ``mode`` (:mod:`coopkin._period_kernel`: GIVEN standoffs
        ``s`` [m] and rates ``ds``; TOUCH: given until a pad touches; SQUEEZE: the squeeze law, or
        SETTLED with nothing sent; HOLD: the squeeze law with contact watched), compiled or in
        Python. ``T``/``twist``: the reference ahead, ``T_now`` the current one."""
        if self._compiled is not None:
            return self._periods(mode, k, phase, s[None], ds[None], T[None], twist[None], T_now[None])[1]
        self._check_deadline()
        p, dt = self.params, self.team.period
        F = np.asarray(self.forces(), float)
        rates = np.zeros(len(self.team.members))
        if mode == kernel.GIVEN:
            standoffs, rates = s, ds
        elif mode == kernel.TOUCH:
            self._held |= touching(F, p.touch_force)
            self._standoffs[:] = np.where(self._held, self._standoffs, s)
            standoffs, rates = self._standoffs.copy(), np.where(self._held, 0.0, ds)
        elif mode == kernel.SQUEEZE:
            recent, target = self._recent, np.asarray(p.squeeze_force, dtype=float)
            recent[k % recent.shape[0]] = F
            tolerance = p.squeeze_tolerance * target
            if k + 1 >= recent.shape[0] and np.all(np.abs(recent.mean(axis=0) - target) <= tolerance) \
                    and np.all(np.abs(recent - target) <= 2 * tolerance):
                return kernel.SETTLED
            self._depth[:] = self.squeeze.update(F, dt, balance=p.squeeze_balance)
            standoffs = -self._depth
            self._align(p.tilt_gain)
        else:
            self._lost[:] = np.where(np.asarray(p.touch_force) > F, self._lost + 1, 0)
            if (self._lost >= p.lost_periods).any():
                self._contact_lost(int(np.argmax(self._lost)), phase, F)
            self._depth[:] = self.squeeze.update(F, dt)
            standoffs = -self._depth
            # Slow once held: only the path's slowly changing kinematic errors need following, and a fast
            # turn shakes the squeeze (measured on the document carry, README).
            self._align(p.carry_tilt_gain)
        self._tick(phase, T, twist, standoffs, rates, F, T_now)
        return kernel.OK

    def _periods(self, mode: int, k0: int, phase: str, s: np.ndarray, ds: np.ndarray, T: np.ndarray,
                 twist: np.ndarray, T_now: np.ndarray, total: int = 0, guard: np.ndarray | None = None
                 ) -> tuple[int, int]:
        """Periods ``k0``, ``k0 + 1``... of ``phase``, one per row of the references (as
        :meth:`_period`: ``s``, ``ds`` (n, M), ``T``, ``T_now`` (n, 4, 4), ``twist`` (n, 6)), in
        stretches of at most ``STRETCH`` periods (the deadline is checked and, with ``total`` the
        phase's periods, the progress told between them; ``guard``: a compiled run's touchdown guard,
        :func:`coopkin._periods_kernel.periods`). Returns (periods done, the code of the last: OK when
        every row ran)."""
        done = 0
        while done < s.shape[0]:
            end = min(s.shape[0], done + STRETCH)
            if self._compiled is not None:
                self._check_deadline()
                if self.hook is not None:
                    end = min(end, done + self.hook.periods_left())
                ran, code = self._compiled.run(mode, k0 + done, s[done:end], ds[done:end], T[done:end],
                                               twist[done:end], T_now[done:end], phase, guard)
                done += ran
                if self.hook is not None:
                    self.hook()
                if code == kernel.LOST:
                    self._contact_lost(int(self._compiled.status[1]), phase, self._compiled.monitor.last)
            else:
                code = kernel.OK
                while done < end and code == kernel.OK:
                    code = self._period(mode, k0 + done, phase, s[done], ds[done], T[done], twist[done],
                                        T_now[done])
                    done += code == kernel.OK
            if code != kernel.OK:
                return done, code
            if self.progress and total:
                self.progress(phase, (k0 + done) / total)
        return done, kernel.OK

    def _check_deadline(self) -> None:
        if self.deadline is not None and time.perf_counter() > self.deadline:
            raise CarryTimeout("the carry ran past its time limit")

    def _align(self, gain: float) -> None:
        """Turn every touching pad at ``gain`` towards sitting flat on its face (needs the sensed
        torques)."""
        if self.wrenches is not None and gain > 0:
            self.align.update(self.wrenches(), self.params.touch_force, gain, self.team.period)

    def _contact_lost(self, i: int, phase: str, F: np.ndarray) -> None:
        raise GraspError(f"contact lost on {self.team.members[i].name} during {phase} at t = {self.t:.3f} s "
                         f"(normal force {F.min():.2f} N): both arms stopped")

    def _carried_load(self) -> float:
        """The object's weight the pads carry [N] from the sensed wrenches, rotated by the arms' FK."""
        if self._compiled is not None:
            return self._compiled.carried_load()
        R = [(m.T_world_base @ st.T_base_tcp)[:3, :3] for m, st in zip(self.team.members, self._states,
                                                                         strict=True)]
        return carried_load(self.wrenches(), R)

    def _capacity(self, obj_phases: Sequence[tuple[str, Trajectory]]) -> int:
        """Periods the run may take at most (every phase to its time-out)."""
        p = self.params
        t = (p.approach_time + p.pregrasp_time + p.squeeze_timeout + p.release_time
             + p.place_search / p.search_speed + sum(traj.duration for _, traj in obj_phases))
        return int(np.ceil(t / self.team.period)) + len(obj_phases) + 16

    def run(self, T_world_object0: np.ndarray, obj_phases: Sequence[tuple[str, Trajectory]]) -> CarryLog:
        """Execute every phase; the arms are stopped however it ends. A lost contact or a failed
        squeeze stops the team and is reported in ``log.stopped``."""
        p, dt = self.params, self.team.period
        n = len(self.team.members)
        ahead = self.team.lead  # periods of look-ahead on every reference (delay compensation)
        T0 = np.ascontiguousarray(T_world_object0, dtype=float)
        self.log.reserve(self._capacity(obj_phases))
        self.log.truth = self.truth
        if self.truth is not None:
            self.truth.reserve(self._capacity(obj_phases))
        self._compiled = compiled_period(self)
        if self._compiled is not None:
            self.log.measured = self.log.sensed = True
        try:
            self.log.phases["approach"] = self.t
            s, ds = ramp([p.ready_standoff] * n, p.pregrasp_standoff, p.approach_time, dt, ahead)
            self._periods(kernel.GIVEN, 0, "approach", s, ds, *still(T0, s.shape[0]))
            self.log.phases["pre-grasp"] = self.t
            if self.tare is not None:
                self.tare()
            self._held[:] = False
            self._standoffs[:] = p.pregrasp_standoff
            s, ds = ramp([p.pregrasp_standoff] * n, p.contact_standoff, p.pregrasp_time, dt, ahead)
            self._periods(kernel.TOUCH, 0, "pre-grasp", s, ds, *still(T0, s.shape[0]))
            self.log.phases["squeeze"] = self.t
            self._squeeze(T0, self._standoffs.copy())
            T_end = self._carry(obj_phases, ahead) if obj_phases else T0
            self.log.phases["release"] = self.t
            s, ds = ramp(self.log.standoff[-1], p.release_standoff, p.release_time, dt, ahead)
            self._periods(kernel.GIVEN, 0, "release", s, ds, *still(T_end, s.shape[0]))
        except SafetyStop as exc:
            self.log.stopped = str(exc)
        finally:
            if self._compiled is not None:
                self._compiled.scatter()
                self._compiled = None
            try:
                self.team.stop()
            except SafetyStop as exc:  # an arm that cannot be reached stops on its own watchdog
                if str(exc) not in self.log.stopped:
                    self.log.stopped = f"{self.log.stopped} ({exc})" if self.log.stopped else str(exc)
        return self.log

    def _carry(self, obj_phases: Sequence[tuple[str, Trajectory]], ahead: int) -> np.ndarray:
        """Every object phase with the squeeze regulated and contact watched; the place phase (the
        last) ends once the support has taken the object. Returns the object pose it ends at."""
        p, dt, n = self.params, self.team.period, len(self.team.members)
        self._lost[:] = 0
        guard = self.wrenches is not None
        for i, (name, traj) in enumerate(obj_phases):
            self.log.phases[name] = self.t
            place = guard and i == len(obj_phases) - 1
            touchdown = TouchdownDetector(p.touchdown_fraction)
            poses, twists = self.samples(traj)
            N = poses.shape[0]
            j = np.minimum(np.arange(N) + ahead, N - 1)
            if not place:  # in stretches: nothing is checked between periods
                self._periods(kernel.HOLD, 0, name, np.zeros((N, n)), np.zeros((N, n)), poses[j], twists[j],
                              poses, total=N)
                continue
            k = self._until_touchdown(name, poses[j], twists[j], poses, touchdown, N)
            if k is not None:
                return self._held_pose(poses[k])
        end = obj_phases[-1][1].at(obj_phases[-1][1].duration)
        T_end = make_transform(end.R, end.p)
        if not guard:
            return T_end
        v = np.array([0.0, 0.0, -p.search_speed, 0.0, 0.0, 0.0])
        K = int(np.ceil(p.place_search / (p.search_speed * dt)))  # lower on, period by period
        T = np.ascontiguousarray(np.broadcast_to(T_end, (K, 4, 4)))
        T[:, :3, 3] = end.p + v[:3] * np.arange(1, K + 1)[:, None] * dt
        k = self._until_touchdown(obj_phases[-1][0], T, np.tile(v, (K, 1)), T, touchdown)
        if k is not None:
            return self._held_pose(T[k])
        raise GraspError(f"the support was not found within {1e3 * p.place_search:.0f} mm below the "
                         f"planned place pose (the pads still carry {self._carried_load():.2f} N): "
                         "both arms stopped")

    def _until_touchdown(self, phase: str, T: np.ndarray, twist: np.ndarray, T_now: np.ndarray,
                         touchdown: TouchdownDetector, total: int = 0) -> int | None:
        """Periods of the place ``phase`` (references as :meth:`_periods`, ``total``: periods told
        to the progress) until the support has taken the object (``touchdown``, fed every period's
        carried load); returns the row after which it had, or None. Once the detector knows its
        reference load a compiled run goes on in stretches that the same test ends in the kernel."""
        zeros, k = np.zeros(len(self.team.members)), 0
        while k < T.shape[0]:
            threshold = touchdown.threshold
            if self._compiled is not None and threshold is not None:
                guard = np.array([threshold, touchdown.periods, touchdown.below], dtype=float)
                rows = np.zeros((T.shape[0] - k, len(zeros)))
                done, code = self._periods(kernel.HOLD, k, phase, rows, rows, T[k:], twist[k:], T_now[k:],
                                           total, guard)
                touchdown.below = int(guard[2])
                return k + done - 1 if code == TOUCHDOWN else None
            self._period(kernel.HOLD, k, phase, zeros, zeros, T[k], twist[k], T_now[k])
            if touchdown.update(self._carried_load()):
                return k
            if self.progress and total and k % 100 == 0:
                self.progress(phase, k / total)
            k += 1
        return None

    def _held_pose(self, T_ref: np.ndarray) -> np.ndarray:
        """Where the arms hold the object now (their measured object pose, else the reference)."""
        return self.log.T_object_measured[-1].copy() if len(self.log.T_object_measured) else T_ref

    def _squeeze(self, T_obj: np.ndarray, standoffs: np.ndarray) -> None:
        """Press, each pad seeking its own face from its ``standoffs`` [m], the pads' forces evened
        out (``squeeze_balance``), until, over the last ``squeeze_settle`` seconds, every pad's mean
        force is within the tolerance of the target and every sample within twice it (a noisy
        sensor's samples stray beyond the tolerance; an oscillating squeeze strays beyond twice it).
        From then on the squeeze may move each pad up to ``max_depth`` from where it settled."""
        p, dt = self.params, self.team.period
        n = len(self.team.members)
        target = np.asarray(p.squeeze_force, dtype=float)
        self.squeeze.reset(-np.asarray(standoffs, float), bound=p.search_depth)
        self._depth[:] = -np.asarray(standoffs, float)
        self._recent[:] = 0.0
        N = int(np.ceil(p.squeeze_timeout / dt))
        if self._periods(kernel.SQUEEZE, 0, "squeeze", np.zeros((N, n)), np.zeros((N, n)),
                         *still(T_obj, N))[1] == kernel.SETTLED:
            self.squeeze.reset(self._depth, center=self._depth.copy())
            return
        F, depth = self.log.forces[-1], self._depth
        tolerance = p.squeeze_tolerance * target
        i = int(np.argmin(np.abs(F - target) <= tolerance))
        raise GraspError(f"squeeze did not reach {np.round(p.squeeze_force, 1)} N within "
                         f"{p.squeeze_timeout:.1f} s ({self.team.members[i].name} at {F[i]:.2f} N, "
                         f"{1e3 * depth[i]:+.1f} mm from the model's face, searched to "
                         f"+-{1e3 * p.search_depth:.0f} mm)")
