"""The carry's control periods compiled: each period one call of :func:`coopkin._period_kernel.period`
(sensing to the log row), then MuJoCo's ``mj_step`` for the physics substeps and the ground truth's
row, a whole stretch of a phase in one compiled call (:mod:`coopkin._periods_kernel`).

The Python objects (team, members, simulated arms, pad sensors, their monitor, the squeeze law) stay
the authoring layer: :func:`compiled_period` reads their settings and state into the kernel's
arrays when a run begins and writes the state back when it ends, so the Python path and this one
share every equation (the kernel calls the same compiled functions) and may follow each other. It
applies to a cooperative team of simulated arms in one world, read by pad sensors through a
:class:`~coopkin.monitor.ForceMonitor`, with no per-period hook; anything else runs the Python
path (:func:`unsupported` says why)."""

from __future__ import annotations

import numpy as np

from . import _period_kernel as kernel
from . import _periods_kernel as kernel_loop
from ._period_kernel import AT_LIMIT, LOST, NOT_FINITE, OK, OVER_SPEED, SETTLED
from .coopspace import LAMBDA_FLOOR
from .errors import SafetyStop
from .ftsensor import PadSensors
from .monitor import ForceMonitor
from .robots.sim import SimArm
from .sim import native


def unsupported(runner) -> str:
    """Why the runner's carry cannot run compiled ('' when it can)."""
    team = runner.team
    robots = [m.robot for m in team.members]
    monitor = runner.forces
    patched = {"read_state", "_send_velocity", "stop", "command_velocity", "apply_command"}
    checks = [
        (lambda: team.coop is None, "the team is not cooperative"),
        (lambda: vars(team.coop).get("step") is not None, "the cooperative step is replaced"),
        (lambda: team.delay is not None, "delay compensation runs in Python"),
        (lambda: team.fusion is not None, "a camera fusion runs in Python"),
        (lambda: runner.truth is None or runner.observe is not runner.truth,
         "a per-period observer is attached"),
        (lambda: not isinstance(monitor, ForceMonitor) or not isinstance(monitor.source, PadSensors),
         "the forces are not pad sensors behind a monitor"),
        (lambda: not all(type(r) is SimArm and not vars(r).keys() & patched for r in robots),
         "an arm is not a plain simulated arm"),
        (lambda: len({id(r.world) for r in robots}) != 1, "the arms are not in one world"),
        (lambda: native.layout() is None, "MuJoCo's C structs are not laid out as declared"),
        (lambda: any(r.ideal_joints or not r.check_speed_limits or r.watchdog_periods < 1 for r in robots),
         "ideal joints, unchecked speeds or no watchdog"),
        (lambda: any(m.robot.model.dof != 6 for m in team.members), "arms without 6 joints"),
    ]
    return next((why for bad, why in checks if bad()), "")


class CompiledPeriod:
    """The kernel's arrays for one run of ``runner`` (see :func:`compiled_period`)."""

    def __init__(self, runner) -> None:
        team, p = runner.team, runner.params
        self.runner, self.team = runner, team
        robots: list[SimArm] = [m.robot for m in team.members]
        self.robots = robots
        world = robots[0].world
        self.world, self.m, self.d = world, world.mj_model, world.mj_data
        M = len(robots)
        monitor: ForceMonitor = runner.forces
        self.monitor = monitor
        sensors: PadSensors = monitor.source
        self.sensors = sensors.sensors
        self.contacts = sensors.contacts
        limits = [m.controller.model.limits for m in team.members]
        models = [m.controller.model for m in team.members]
        self.arm_c = np.zeros((9, M, 6))
        for i, (mod, lim, r) in enumerate(zip(models, limits, robots, strict=True)):
            offset = np.zeros(6) if r.encoder_offset is None else r.encoder_offset
            self.arm_c[:, i] = [mod.d, mod.a, mod.alpha, mod.theta_offset, lim.q_min, lim.q_max, lim.qd_max,
                                lim.qdd_max, offset]
        self.has_encoder = np.array([r.encoder_offset is not None for r in robots])
        self.T_flange_tool = np.array([mod.T_flange_tool for mod in models])
        self.T_base_world = np.array([r.T_base_world_sim() for r in robots])
        self.idx = np.array([[r._qadr, r._act] for r in robots]).transpose(1, 0, 2).copy()
        self.delays = [r._pipe.latency.delay_cycles for r in robots]
        self.ring = np.zeros((M, max(1, *self.delays), 6))
        self.ints = np.zeros((M, 4), dtype=np.int64)
        self.hold = np.array([r._pipe.hold_cycles for r in robots], dtype=np.int64)
        P = max(r._pipe.arrival.shape[0] for r in robots)
        self.jittered = [i for i, r in enumerate(robots) if r._pipe.jitter]
        self.offsets = native.layout()
        self._no_guard = np.zeros(3)
        self._drawn = False
        self.jit = (np.full(M, -1, dtype=np.int64), np.zeros((M, P), dtype=np.int64),
                    np.zeros((M, P), dtype=np.int64), np.zeros((M, P, 6)), np.zeros((M, 3), dtype=np.int64),
                    np.zeros((M, 6)))
        self.arm_s = np.zeros((4, M, 6))
        g = team.coop.gains
        self.gains = np.array([g.kp_absolute, g.kp_relative, g.lambda0, g.w0, LAMBDA_FLOOR])
        self.sticks0 = team.sticks(np.zeros(M))
        self.normals = np.ascontiguousarray(team._normals)
        self.work = [np.zeros(s) for s in ((M, 8, 4, 4), (M, 6, 6), (M, 6, 6), (M,), (M, 4, 4), (4, 4),
                                            (M - 1, 6), (M, 6, 6), (6, 6 * M), (6 * (M - 1), 6 * M), (6,),
                                            (M, 6), (M, 6), (M,), (M, 6), (M, 4, 4), (M, 4, 4), (M, 4, 4),
                                            (M, 3), (M, 6), (1,))]
        self.w_T_mean, self.w_load = self.work[5], self.work[20]
        sq = runner.squeeze
        self.touch = np.broadcast_to(np.asarray(p.touch_force, dtype=float), (M,)).copy()
        self.tolerance = p.squeeze_tolerance * np.broadcast_to(np.asarray(p.squeeze_force, float), (M,))
        # the phase laws' state is the runner's own (the Python path uses the same arrays)
        self.held, self.standoffs, self.recent = runner._held, runner._standoffs, runner._recent
        self.lost, self.depth = runner._lost, runner._depth
        self.status = np.zeros(4, dtype=np.int64)
        self._law = (sq.f_target, sq.regulated, sq.integral, sq.center, sq.bound, sq.kp, sq.ki,
                     float(p.squeeze_balance), self.depth)
        self.align = np.array([p.tilt_gain, p.carry_tilt_gain, p.max_tilt, p.flat_radius, p.tilt_ramp])
        self._gather()
        self._bind()

    def _gather(self) -> None:
        """Read the arms' command state (commands, transport, previous commands) into the arrays."""
        for i, (r, m) in enumerate(zip(self.robots, self.team.members, strict=True)):
            pipe, D = r._pipe, self.delays[i]
            self.arm_s[kernel.S_CMD, i], self.arm_s[kernel.S_EXECUTED, i] = r._cmd, r._executed
            self.arm_s[kernel.S_HELD, i], self.arm_s[kernel.S_QD_PREV, i] = pipe.held, m.controller.qd_prev
            self.ring[i, :D] = pipe.ring[:D]
            self.ints[i] = (r._site, D, pipe.head[0], pipe.age[0])
            _, arrival, sent, cmds, state, arrived = self.jit
            P = pipe.arrival.shape[0]
            arrival[i, :P], sent[i, :P], cmds[i, :P] = pipe.arrival, pipe.sent, pipe.cmds
            state[i], arrived[i] = pipe.jitter_state, pipe.arrived

    def scatter(self) -> None:
        """Write the arms' command state back into the Python objects (when the run ends)."""
        for i, (r, m) in enumerate(zip(self.robots, self.team.members, strict=True)):
            pipe, D = r._pipe, self.delays[i]
            r._cmd, r._executed = self.arm_s[kernel.S_CMD, i].copy(), self.arm_s[kernel.S_EXECUTED, i].copy()
            r._idle = 1
            pipe.held[:] = self.arm_s[kernel.S_HELD, i]
            pipe.ring[:D] = self.ring[i, :D]
            pipe.head[0], pipe.age[0] = self.ints[i, 2], self.ints[i, 3]
            _, arrival, sent, cmds, state, arrived = self.jit
            P = pipe.arrival.shape[0]
            pipe.arrival[:], pipe.sent[:], pipe.cmds[:] = arrival[i, :P], sent[i, :P], cmds[i, :P]
            pipe.jitter_state[:], pipe.arrived[:] = state[i], arrived[i]
            m.controller.qd_prev = self.arm_s[kernel.S_QD_PREV, i].copy()
        self.team.T_world_object_measured = self.w_T_mean.copy()

    def _bind(self) -> None:
        """The kernel's arguments after the contacts (fixed-size views of mjData, the objects' state
        and the log's arrays, which a growing log replaces)."""
        d, sen, c, mon, team = self.d, self.sensors, self.contacts, self.monitor, self.team
        log = self.runner.log
        self._capacity = log.arrays["t"].shape[0]
        self._args = (
            d.qpos, d.site_xpos, d.site_xmat, d.ctrl,
            c._pyramidal, c.geoms, c.others, c.sites, c.normal, c.force, c.torque, c.local,
            sen.bias2, sen.sigma, sen.range, sen.noise, sen.alpha, sen.state, sen.history, sen.counters,
            sen.offset2, sen.last2, mon.limit, mon.frozen_periods or 0, mon.last, mon.same, mon.counters,
            *self._law, self.touch, self.held, self.standoffs, self.recent, self.tolerance, self.lost,
            self.runner.params.lost_periods, self.runner.align.tilts, self.align, self.idx, self.has_encoder,
            self.arm_c, self.arm_s,
            self.T_flange_tool, self.T_base_world, self.ring, self.ints, self.hold, team.period, *self.jit,
            team._T_world_bases, team._T_base_worlds, team.coop._R_bases, self.sticks0, self.normals,
            self.gains, team._limits.margin, *self.work,
            *(log.arrays[f] for f in ("t", "p_object_d", "R_object_d", "T_object_measured", "wrenches",
                                      "forces", "standoff", "e", "qd_cmd", "q")),
            self.status)

    def run(self, mode: int, k0: int, s: np.ndarray, ds: np.ndarray, T_ref: np.ndarray, twist: np.ndarray,
            T_now: np.ndarray, phase: str, guard: np.ndarray | None = None) -> tuple[int, int]:
        """Periods ``k0``, ``k0 + 1``... of ``phase``, one per row of the references (``s``, ``ds``
        (n, M), ``T_ref`` (n, 4, 4), ``twist`` (n, 6), ``T_now`` (n, 4, 4), C-contiguous), each the
        compiled control (sensing to the log row) then the physics, in as few compiled calls as the
        buffers allow (the jittered arms' delays drawn in Python before each call); ``guard``: the
        place phase's touchdown guard (see :func:`coopkin._periods_kernel.periods`, updated).
        Returns (periods done, code): OK when every row ran, SETTLED (the squeeze settled) or LOST
        (contact lost, ``status[1]`` names the arm) at the period that sent nothing, TOUCHDOWN after
        the period at which the guard fired; raises the Python path's error otherwise."""
        done, n = 0, s.shape[0]
        guard = self._no_guard if guard is None else guard
        while done < n:
            ran, code = self._stretch(mode, k0 + done, s[done:], ds[done:], T_ref[done:], twist[done:],
                                      T_now[done:], phase, guard)
            done += ran
            if code != OK:
                return done, code
        return done, OK

    def _stretch(self, mode: int, k0: int, s: np.ndarray, ds: np.ndarray, T_ref: np.ndarray,
                 twist: np.ndarray, T_now: np.ndarray, phase: str, guard: np.ndarray) -> tuple[int, int]:
        """As many of the rows as the sensors' drawn noise and the logs' room allow, in one call."""
        runner, log, sen, truth = self.runner, self.runner.log, self.sensors, self.runner.truth
        if sen.counters[3] >= sen.noise.shape[0]:
            sen.refill()
        if log.n >= self._capacity:
            log.reserve(1)
            self._bind()
        truth.reserve(1)
        n = min(s.shape[0], sen.noise.shape[0] - sen.counters[3], self._capacity - log.n,
                truth.T_box.shape[0] - truth.n)
        delays = self._draw(n)
        n0 = self.status[3] = log.n
        try:
            done, code, t = kernel_loop.periods(
                mode, k0, runner.t, self.team.period, s[:n], ds[:n], T_ref[:n], twist[:n], T_now[:n], delays,
                self.jit[0], self.m._address, self.d._address, self.offsets, self.world.substeps, self._args,
                truth.n, truth._args, guard, self.w_load)
        except np.linalg.LinAlgError:  # as CooperativeController.step
            self._account(int(self.status[3]) - n0, phase, None)
            self.team.stop()
            raise SafetyStop("cooperative task Jacobian is singular: raise lambda0 or w0") from None
        self._drawn_for(done, code not in (OK, kernel_loop.NONFINITE_STATE, kernel_loop.TOUCHDOWN))
        self._account(done, phase, t)
        if code == kernel_loop.NONFINITE_STATE:
            raise FloatingPointError("MuJoCo state became non-finite")
        if code in (OK, SETTLED, LOST, kernel_loop.TOUCHDOWN):  # the runner's own outcomes
            return done, code
        self.raise_for(code)
        return done, code

    def _account(self, done: int, phase: str, t: float | None) -> None:
        """Take ``done`` periods run by the kernel into the log, the world, the truth and the clock
        (``t`` [s]: the clock after them; None: advanced here)."""
        runner, log, truth = self.runner, self.runner.log, self.runner.truth
        log._phase[log.n:log.n + done] = phase
        log.n += done
        truth.n += done
        self.world.state_version += done
        truth.mark_recorded()
        if t is None:
            for _ in range(done):
                runner.t += self.team.period
        else:
            runner.t = t

    def _draw(self, n: int) -> np.ndarray:
        """Each jittered arm's transport delay [periods] for the next ``n`` commands sent (n, M; -1:
        the arm's fixed delay), drawn as the Python path draws them, one period after the other
        (the generators' states are kept to be set by :meth:`_drawn_for`)."""
        if not self.jittered:
            return np.empty((0, len(self.robots)), dtype=np.int64)
        pipes = [self.robots[i]._pipe for i in self.jittered]
        self._rng_states = [pipe._rng.bit_generator.state for pipe in pipes]
        delays = np.full((n, len(self.robots)), -1, dtype=np.int64)
        first = int(self._drawn)
        if self._drawn:  # the period that sent nothing keeps its draws
            delays[0] = self.jit[0]
        for i, pipe in zip(self.jittered, pipes, strict=True):
            delays[first:, i] = pipe.draw_delays(n - first)
        self._rng_states_drawn, self._delays = first, delays
        return delays

    def _drawn_for(self, done: int, stopped: bool) -> None:
        """Leave the jittered arms' generators as the Python path leaves them after ``done`` periods
        sent their commands and, when ``stopped``, one more drew and sent nothing (its draws kept
        for the next)."""
        if not self.jittered:
            return
        periods, first, delays = done + stopped, self._rng_states_drawn, self._delays
        if periods < delays.shape[0]:  # fewer periods than drawn for: draw again as far as they went
            pipes = [self.robots[i]._pipe for i in self.jittered]
            for pipe, state in zip(pipes, self._rng_states, strict=True):
                pipe._rng.bit_generator.state = state
                pipe.draw_delays(max(0, periods - first))
        if periods > first:
            self.jit[0][self.jittered] = delays[periods - 1, self.jittered]
        self._drawn = stopped

    def raise_for(self, code: int) -> None:
        """Stop every arm and raise what the Python path raises for status ``code``."""
        i, j = int(self.status[1]), int(self.status[2])
        names = [m.name for m in self.team.members]
        if code == AT_LIMIT:
            q = self.work[19]
            at = self.team._at_limit.at_limit(q)
            self.team._stop_all(f"protective stop: {names[at[0][0]]} {'; '.join(at[0][1])}: every arm "
                                "stopped")
        self.team.stop()
        if code == NOT_FINITE:
            raise SafetyStop("cooperative joint velocity command is not finite")
        qd = self.work[12][i]
        if code == OVER_SPEED:
            raise SafetyStop(f"joint {j + 1} speed {qd[j]:.3f} rad/s exceeds the limit "
                             f"{self.arm_c[kernel.C_QDMAX, i, j]:.3f} rad/s: arm stopped")
        if code == kernel.ARM_NOT_FINITE:
            raise SafetyStop(f"non-finite joint velocity command {qd}: arm stopped")
        self.monitor.raise_for(-self.sensors.last2[:, 2], code, i)  # the reading it refused [N]

    def carried_load(self) -> float:
        """The load the pads carried this period [N] (computed with the period)."""
        return float(self.w_load[0])


def compiled_period(runner) -> CompiledPeriod | None:
    """The compiled period for ``runner``'s carry, or None where it runs in Python."""
    return None if unsupported(runner) else CompiledPeriod(runner)
