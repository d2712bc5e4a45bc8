"""Compiled (numba) kernel of one control period of a cooperative carry on the simulation: the pads'
force sensors, their monitor, the phase's force law, the arms' state, the cooperative step, the
joint limits, the command checks and transport, the command written to ``mjData.ctrl`` and one row
of the carry's log — one call on arrays (views of ``mjData``), after which the caller steps MuJoCo.

The pieces are the same compiled functions the Python objects call (:mod:`coopkin.ftsensor`,
:mod:`coopkin.monitor`, :mod:`coopkin.squeeze`, :mod:`coopkin.robots.latency`,
:mod:`coopkin._coop_kernel`, :mod:`coopkin.control._kernels`): each equation is written once.
:mod:`coopkin.carry_loop` builds the inputs from those objects and turns a status code into the
error the Python path raises."""

from __future__ import annotations

import numpy as np
from numba import njit

from ._coop_kernel import command, damping, grasp_errors, measure, relative_manipulability
from ._small_linalg import matmul
from .control._kernels import team_limit
from .kinematics._kernels import dh_frames
from .sim._contact_kernel import contact_wrenches

#: Phase laws: standoffs given; given unless a pad touches (it then stays); squeeze until settled;
#: hold (the squeeze regulated, contact watched).
GIVEN, TOUCH, SQUEEZE, HOLD = 0, 1, 2, 3
#: Status codes (``status[1]`` names the arm, ``status[2]`` the joint where it applies).
OK, SATURATED, FROZEN, AT_LIMIT, NOT_FINITE, ARM_NOT_FINITE, OVER_SPEED, LOST, SETTLED = range(9)

#: Rows of the per-arm constant table ``arm_c`` (M, 6 each) and of the state table ``arm_s``.
C_D, C_A, C_ALPHA, C_OFFSET, C_QMIN, C_QMAX, C_QDMAX, C_QDDMAX, C_ENCODER = range(9)
S_CMD, S_EXECUTED, S_HELD, S_QD_PREV = range(4)


@njit(cache=True)
def ft_measure(w, bias, sigma, limit, noise, alpha, state, history, counters, offset,
               last):  # pragma: no cover - compiled
    """One reading of ``C`` alike sensors (rows of ``w`` (C, 6), the true wrenches): clipped to the
    range ``limit`` (6,), plus the bias and ``noise`` (C, 6, standard normal) times ``sigma``, through
    the first-order filter ``alpha`` (``state``), kept in the ring ``history`` (H, C, 6); ``last``
    gets the reading minus the tare ``offset``. ``counters``: [filter started, readings kept, next
    slot]. Returns whether any axis saturated."""
    saturated = False
    first = counters[0] == 0
    slot = counters[2]
    for c in range(w.shape[0]):
        for k in range(6):
            x = w[c, k]
            r = limit[k]
            if abs(x) > r:
                saturated = True
            raw = (np.minimum(np.maximum(x, -r), r) + bias[c, k]) + noise[c, k] * sigma[k]
            s = raw if first else state[c, k] + alpha * (raw - state[c, k])
            state[c, k] = s
            history[slot, c, k] = s
            last[c, k] = s - offset[c, k]
    counters[0] = 1
    counters[1] = min(counters[1] + 1, history.shape[0])
    counters[2] = (slot + 1) % history.shape[0]
    return saturated


@njit(cache=True)
def ft_tare(history, counters, offset):  # pragma: no cover - compiled
    """offset = the mean of the kept readings, summed oldest first (as ``np.mean`` of them)."""
    n, H = counters[1], history.shape[0]
    start = (counters[2] - n) % H
    offset[:] = 0.0
    for j in range(n):
        offset += history[(start + j) % H]
    offset /= n


@njit(cache=True)
def force_check(F, limit, frozen_periods, last, same, counters, status):  # pragma: no cover - compiled
    """A reading at or above ``limit`` [N] (SATURATED) or one that repeated bit for bit for
    ``frozen_periods`` readings (FROZEN; <= 0: not checked); ``counters[0]``: a reading is kept in
    ``last``. Writes status (code, arm); returns the code."""
    for i in range(F.shape[0]):
        if abs(F[i]) >= limit:
            status[0], status[1] = SATURATED, i
            return SATURATED
    if counters[0] == 1 and frozen_periods > 0:
        worst = 0
        for i in range(F.shape[0]):
            same[i] = same[i] + 1 if last[i] == F[i] else 0
            if same[i] > same[worst]:
                worst = i
        if same[worst] >= frozen_periods - 1:
            status[0], status[1] = FROZEN, worst
            return FROZEN
    last[:] = F
    counters[0] = 1
    return OK


@njit(cache=True)
def squeeze_update(f_target, forces, regulated, integral, center, bound, kp, ki, dt, balance,
                   out):  # pragma: no cover - compiled
    """PI law of :class:`coopkin.squeeze.SqueezeController` (see there): depths ``out`` (M,) [m];
    updates ``integral`` in place (clamping anti-windup)."""
    M = forces.shape[0]
    e0 = f_target - forces
    e = np.empty(M)
    for i in range(M):
        s = 0.0
        for j in range(M):
            s += regulated[i, j] * e0[j]
        e[i] = s + balance * (e0[i] - s) if balance != 0.0 else s
    trial = integral + ki * e * dt
    lo, hi = center - bound, center + bound
    u = trial + kp * e
    free = ~(((u > hi) & (e > 0)) | ((u < lo) & (e < 0)))
    if balance != 0.0:
        for i in range(M):
            if free[i]:
                integral[i] = trial[i]
    elif free.all():
        integral[:] = trial
    out[:] = np.minimum(np.maximum(integral + kp * e, lo), hi)


@njit(cache=True)
def centre_of_pressure(wrench, min_force):  # pragma: no cover - compiled
    """Where one pad touches its face (x, y) [m, TCP frame] from its sensed wrench (6,) (the
    object's force and torque on the pad about the TCP): the object pushes it back by F = -f_z at r,
    so tau = (-F r_y, F r_x). (0, 0) below ``min_force`` [N]."""
    F = -wrench[2]
    if min_force > F:
        return 0.0, 0.0
    return wrench[4] / F, -wrench[3] / F


@njit(cache=True)
def align_update(wrench, min_force, gain, flat_radius, ramp, max_tilt, dt,
                 tilts):  # pragma: no cover - compiled
    """Centre-of-pressure admittance of :class:`coopkin.pad_alignment.PadAlignment` (see there):
    each pad's tilt (M, 3) [rad] advanced in place by ``dt`` at ``gain`` [rad/(m s)] on the offset
    of its centre of pressure beyond ``flat_radius`` [m], times that offset over ``ramp`` [m] (0:
    times 1), within +-``max_tilt``."""
    for i in range(tilts.shape[0]):
        cx, cy = centre_of_pressure(wrench[i], min_force[i])
        r = np.sqrt(cx * cx + cy * cy)
        if r <= flat_radius:
            continue
        beyond = 1.0 - flat_radius / r
        if ramp > 0.0:
            beyond *= (r - flat_radius) / ramp
        cx, cy = cx * beyond, cy * beyond
        tilts[i, 0] = min(max(tilts[i, 0] + gain * -cy * dt, -max_tilt), max_tilt)
        tilts[i, 1] = min(max(tilts[i, 1] + gain * cx * dt, -max_tilt), max_tilt)


@njit(cache=True)
def tilt_stick(S, tilt):  # pragma: no cover - compiled
    """Turn the stick ``S`` (4, 4) in place about its TCP by the rotation vector ``tilt`` (3,) [rad,
    TCP frame]: S[:3, :3] <- S[:3, :3] R(tilt), R by Rodrigues' formula (compiled here for the carry;
    :func:`coopkin.spatial.rotvec_to_matrix` is the library's)."""
    theta = np.sqrt(tilt[0] ** 2 + tilt[1] ** 2 + tilt[2] ** 2)
    K = np.array([[0.0, -tilt[2], tilt[1]], [tilt[2], 0.0, -tilt[0]], [-tilt[1], tilt[0], 0.0]])
    K2 = matmul(K, K)  # a plain loop: numba's @ calls BLAS, costly at 3 x 3
    if theta < 1e-8:
        a, b = 1.0, 0.5
    else:
        a, b = np.sin(theta) / theta, (1.0 - np.cos(theta)) / theta ** 2
    R = np.eye(3) + a * K + b * K2
    top = S[:3, :3].copy()
    for r in range(3):
        for c in range(3):
            S[r, c] = top[r, 0] * R[0, c] + top[r, 1] * R[1, c] + top[r, 2] * R[2, c]


@njit(cache=True)
def pipe_push(cmd, ring, head, delay, held, age, hold_cycles, out):  # pragma: no cover - compiled
    """A fixed transport delay of ``delay`` periods (the ring (>= delay, n) of commands in flight,
    ``head[0]`` its oldest) and a hold of ``hold_cycles`` periods per command (``held``, ``age[0]``):
    ``out`` = what the arm executes this period."""
    if delay == 0:
        arrived = cmd.copy()
    else:
        h = head[0]
        arrived = ring[h].copy()
        ring[h] = cmd
        head[0] = (h + 1) % delay
    if age[0] >= hold_cycles:
        held[:] = arrived
        age[0] = 0
    age[0] += 1
    out[:] = held


@njit(cache=True)
def jitter_transport(cmd, delay, arrival, sent, cmds, state, arrived):  # pragma: no cover - compiled
    """A command sent now that arrives ``delay`` periods later, among those in flight (``arrival``,
    ``sent`` cycles and ``cmds``, ``state`` = [in flight, this cycle, newest sent that arrived]):
    ``arrived`` becomes the newest-sent command that has arrived (commands may overtake each other)."""
    n, cycle = state[0], state[1]
    arrival[n], sent[n] = cycle + delay, cycle
    cmds[n] = cmd
    keep = 0
    for e in range(n + 1):
        if arrival[e] > cycle:
            arrival[keep], sent[keep] = arrival[e], sent[e]
            cmds[keep] = cmds[e]
            keep += 1
        elif sent[e] > state[2]:
            state[2] = sent[e]
            arrived[:] = cmds[e]
    state[0], state[1] = keep, cycle + 1


@njit(cache=True)
def within_limits(q, lo, hi):  # pragma: no cover - compiled
    """Every joint strictly inside (lo, hi)."""
    return bool((q > lo).all() and (q < hi).all())


@njit(cache=True)
def period(mode, k, t, s_in, ds_in, T_ref, twist_ref, T_now,  # this period's reference
           geom1, geom2, efc_address, dim, frame, pos, friction, efc_force,  # the contacts (views)
           qpos, site_xpos, site_xmat, ctrl,  # mjData (views)
           pyramidal, probe_geom, probe_others, probe_site, normal, force, torque, local,  # contact read
           f_bias, f_sigma, f_limit, f_noise, f_alpha, f_state, f_history, f_counters, f_offset, f_last,
           m_limit, m_frozen, m_last, m_same, m_counters,  # force monitor
           law_f, law_P, law_int, law_center, law_bound, law_kp, law_ki, law_balance, law_depth,
           touch, held, standoffs, recent, tolerance, lost, lost_periods,  # phase laws
           tilts, align,  # the pads' tilts and (squeeze gain, held gain, max tilt, flat radius, ramp)
           idx, has_encoder, arm_c, arm_s, T_flange_tool, T_base_world, ring, ints, hold_cycles, dt,
           jit_delay, jit_arrival, jit_sent, jit_cmds, jit_state, jit_arrived,  # jittered transport
           T_world_bases, T_base_worlds, R_bases, sticks0, normals, gains, margin,  # team
           w_frames, w_J_base, w_J_world, w_w, w_T_o, w_T_mean, w_e_r, w_G, w_J_a, w_J_r, w_e_a,
           w_qd_raw, w_qd, w_scales, w_e, w_T_tcp, w_T_wtcp, w_sticks, w_rates, w_q, w_load,
           log_t, log_p, log_R, log_T, log_wrench, log_F, log_standoff, log_e, log_qd, log_q,
           status):  # pragma: no cover - compiled
    """One control period (see the module docstring); returns the status code (OK: the command is
    in ``ctrl`` and the log row ``status[3]`` written; SETTLED: the squeeze settled, nothing sent).
    ``idx`` (2, M, 6): each arm's qpos addresses and actuators; ``ints`` (M, 4): site,
    delay, ring head, hold age; ``arm_s`` (4, M, 6): command, executed,
    held and previous command (read and written); ``jit_delay`` (M,): this period's drawn delay of
    each arm with a jittered transport (-1: its fixed delay), the rest as :func:`jitter_transport`."""
    M = s_in.shape[0]
    # the pads' sensors and their monitor
    contact_wrenches(geom1, geom2, efc_address, dim, frame, pos, friction, efc_force, pyramidal,
                     probe_geom, probe_others, probe_site, site_xpos, site_xmat, normal, force, torque,
                     local)
    cursor = f_counters[3]
    ft_measure(local[:M], f_bias, f_sigma, f_limit, f_noise[cursor], f_alpha, f_state, f_history,
               f_counters, f_offset, f_last)
    f_counters[3] = cursor + 1
    F = np.empty(M)
    for i in range(M):
        F[i] = -f_last[i, 2]
    if force_check(F, m_limit, m_frozen, m_last, m_same, m_counters, status) != OK:
        return status[0]
    # the phase's law: each pad's standoff [m] and its rate
    rates = np.zeros(M)
    if mode == GIVEN:
        standoffs[:] = s_in
        rates[:] = ds_in
    elif mode == TOUCH:
        for i in range(M):
            held[i] = held[i] or F[i] >= touch[i]
            if not held[i]:
                standoffs[i] = s_in[i]
                rates[i] = ds_in[i]
    elif mode == SQUEEZE:
        W = recent.shape[0]
        recent[k % W] = F
        if k + 1 >= W:
            settled = True
            for i in range(M):
                mean = 0.0
                for r in range(W):
                    mean += recent[r, i]
                settled = settled and abs(mean / W - law_f[i]) <= tolerance[i]
                for r in range(W):
                    settled = settled and abs(recent[r, i] - law_f[i]) <= 2 * tolerance[i]
            if settled:
                status[0] = SETTLED
                return SETTLED
        squeeze_update(law_f, F, law_P, law_int, law_center, law_bound, law_kp, law_ki, dt, law_balance,
                       law_depth)
        standoffs[:] = -law_depth
        if align[0] > 0.0:
            align_update(f_last, touch, align[0], align[3], align[4], align[2], dt, tilts)
    else:
        worst = 0
        for i in range(M):
            lost[i] = lost[i] + 1 if touch[i] > F[i] else 0
            if lost[i] > lost[worst]:
                worst = i
        if lost[worst] >= lost_periods:
            status[0], status[1] = LOST, worst
            return LOST
        squeeze_update(law_f, F, law_P, law_int, law_center, law_bound, law_kp, law_ki, dt, 0.0, law_depth)
        standoffs[:] = -law_depth
        if align[1] > 0.0:
            align_update(f_last, touch, align[1], align[3], align[4], align[2], dt, tilts)
    # the arms' state: reported joints and TCP pose
    for i in range(M):
        for j in range(6):
            w_q[i, j] = qpos[idx[0, i, j]] + (arm_c[C_ENCODER, i, j] if has_encoder[i] else 0.0)
        if has_encoder[i]:  # a UR reports the TCP of its own kinematics at the reported joints
            dh_frames(arm_c[C_D, i], arm_c[C_A, i], arm_c[C_ALPHA, i], arm_c[C_OFFSET, i], T_flange_tool[i],
                      w_q[i], w_frames[i])
            w_T_tcp[i] = w_frames[i, 7]
        else:
            st = ints[i, 0]  # T_base_world (the simulated base) @ T_world_tcp (the TCP site)
            for r in range(3):
                for c in range(3):
                    s = 0.0
                    for kk in range(3):
                        s += T_base_world[i, r, kk] * site_xmat[st, 3 * kk + c]
                    w_T_tcp[i, r, c] = s
                s = 0.0
                for kk in range(3):
                    s += T_base_world[i, r, kk] * site_xpos[st, kk]
                w_T_tcp[i, r, 3] = s + T_base_world[i, r, 3]
            w_T_tcp[i, 3] = T_base_world[i, 3]
    for i in range(M):
        if not within_limits(w_q[i], arm_c[C_QMIN, i] + margin, arm_c[C_QMAX, i] - margin):
            status[0], status[1] = AT_LIMIT, i
            return AT_LIMIT
    # the cooperative step (as :meth:`coopkin.coopspace.CooperativeController.step`)
    for i in range(M):
        w_sticks[i] = sticks0[i]
        if tilts[i, 0] != 0.0 or tilts[i, 1] != 0.0 or tilts[i, 2] != 0.0:
            tilt_stick(w_sticks[i], tilts[i])
        for r in range(3):
            w_sticks[i, r, 3] += standoffs[i] * normals[i, r]
            w_rates[i, r] = rates[i] * normals[i, r]
        w_T_wtcp[i] = matmul(T_world_bases[i], w_T_tcp[i])
    measure(arm_c[C_D], arm_c[C_A], arm_c[C_ALPHA], arm_c[C_OFFSET], T_flange_tool, w_q, R_bases, w_T_wtcp,
            w_sticks, w_frames, w_J_base, w_J_world, w_w, w_T_o, w_T_mean, w_e_r, w_G, w_J_a, w_J_r)
    lam = damping(gains[2], gains[3], w_w.min())
    lam_r = damping(gains[2], gains[3], relative_manipulability(w_J_r)) if lam > 0.0 else 0.0
    floor = gains[4]
    if not command(w_G, w_J_a, w_J_r, w_e_r, w_T_mean[:3, :3], w_T_mean, T_ref, twist_ref, w_rates,
                   gains[0], gains[1], max(lam_r, floor) ** 2, max(lam, floor) ** 2, w_e_a, w_qd_raw):
        status[0] = NOT_FINITE
        return NOT_FINITE
    team_limit(w_qd_raw, w_q, arm_s[S_QD_PREV], arm_c[C_QMIN], arm_c[C_QMAX], arm_c[C_QDMAX],
               arm_c[C_QDDMAX], dt, margin, w_qd, w_scales)
    grasp_errors(T_ref, w_sticks, T_base_worlds, w_T_tcp, w_e)
    # each arm's command checks (as :meth:`coopkin.robots.base.Robot.command_velocity`)
    for i in range(M):
        arm_s[S_QD_PREV, i] = w_qd[i]
        for j in range(6):
            if not np.isfinite(w_qd[i, j]):
                status[0], status[1] = ARM_NOT_FINITE, i
                return ARM_NOT_FINITE
        for j in range(6):
            if abs(w_qd[i, j]) > arm_c[C_QDMAX, i, j] * (1.0 + 1e-9):
                status[0], status[1], status[2] = OVER_SPEED, i, j
                return OVER_SPEED
    # transport and the servos' references (as :meth:`coopkin.robots.sim.SimArm.apply_command`)
    for i in range(M):
        arm_s[S_CMD, i] = w_qd[i]  # a command every period: the watchdog never goes stale here
        head = ints[i, 2:3]
        age = ints[i, 3:4]
        if jit_delay[i] >= 0:  # a jittered delay, drawn for this period
            jitter_transport(arm_s[S_CMD, i], jit_delay[i], jit_arrival[i], jit_sent[i], jit_cmds[i],
                             jit_state[i], jit_arrived[i])
            pipe_push(jit_arrived[i], ring[i], head, 0, arm_s[S_HELD, i], age, hold_cycles[i],
                      arm_s[S_EXECUTED, i])
        else:
            pipe_push(arm_s[S_CMD, i], ring[i], head, ints[i, 1], arm_s[S_HELD, i], age, hold_cycles[i],
                      arm_s[S_EXECUTED, i])
        for j in range(6):
            ctrl[idx[1, i, j]] = arm_s[S_EXECUTED, i, j]
    # the carried load (the place phase's guard) and the log row
    load = 0.0
    for i in range(M):
        for r in range(3):
            load -= w_T_wtcp[i, 2, r] * f_last[i, r]
    w_load[0] = load
    n = status[3]
    log_t[n] = t
    for r in range(3):
        log_p[n, r] = T_now[r, 3]
        for c in range(3):
            log_R[n, r, c] = T_now[r, c]
    log_T[n] = w_T_mean
    log_wrench[n] = f_last
    log_F[n] = F
    log_standoff[n] = standoffs
    log_e[n] = w_e
    log_qd[n] = w_qd
    log_q[n] = w_q
    status[3] = n + 1
    status[0] = OK
    return OK

