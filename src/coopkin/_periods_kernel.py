"""Compiled (numba) loop of many control periods of a carry with their physics: each period is
:func:`coopkin._period_kernel.period` (sensing to the log row), then MuJoCo's own ``mj_step`` for
the physics substeps and the ground truth's row (:func:`coopkin.sim.truth.record_row`, scores
only), all in one call (:mod:`coopkin.sim.native` reaches the physics and the contacts).
:mod:`coopkin.carry_loop` drives it a stretch of a phase at a time.

numba's cache keys this file's compiled code on this file alone: after a change in a function it
calls (:mod:`coopkin._period_kernel`, :mod:`coopkin.sim.truth`...), delete
``__pycache__/_periods_kernel.*.nb[ic]``, or it runs the old one (seen once: the compiled carry then
no longer matched the Python path bit for bit)."""

from __future__ import annotations

from numba import njit

from ._period_kernel import OK, period
from .sim.native import contacts, step
from .sim.truth import record_row

#: Status of a stretch whose last physics step left a non-finite state (its rows are written).
NONFINITE_STATE = 100
#: Status of a stretch that ended at the period after which the support had taken the object.
TOUCHDOWN = 101


@njit(cache=True)
def periods(mode, k0, t, dt, s, ds, T_ref, twist, T_now, delays, jit_delay, m, d, offsets, substeps, args,
            truth_n, truth_args, guard, load):  # pragma: no cover - compiled
    """Periods ``k0``, ``k0 + 1``... of a phase under the law ``mode``, one per row of the references
    (``s``, ``ds`` (n, M) standoffs [m] and rates, ``T_ref`` (n, 4, 4) and ``twist`` (n, 6) the
    reference ahead, ``T_now`` (n, 4, 4) the current one), from time ``t`` [s] by ``dt``; ``delays``
    (n, M) each period's jittered transport delays, copied into ``jit_delay`` (the period's own
    argument; no rows: no jittered arm); ``m``,
    ``d``: the mjModel's and mjData's addresses, ``offsets`` :func:`coopkin.sim.native.layout`,
    ``args`` the period's arguments after the contacts, ``truth_n`` the truth's next row and
    ``truth_args`` its arguments after the contacts. ``guard`` (3,): the touchdown guard of the
    place phase, as :meth:`coopkin.guards.TouchdownDetector.update` (threshold [N] on the carried
    load ``load[0]`` that each period computes, periods needed in a row (0: no guard), periods in a
    row so far, updated). Stops at the first period that sends no command, or after the one at which
    the guard fires (TOUCHDOWN). Returns (periods done, the status code: OK when every row ran, t
    after them)."""
    done = 0
    for j in range(s.shape[0]):
        if delays.shape[0]:
            jit_delay[:] = delays[j]
        c = contacts(d, offsets)
        code = period_with(mode, k0 + j, t, s[j], ds[j], T_ref[j], twist[j], T_now[j], c, args)
        if code != OK:
            return done, code, t
        step(m, d, substeps)
        done += 1
        if not record_row(truth_n + j, *contacts(d, offsets), *truth_args):
            return done, NONFINITE_STATE, t
        t += dt
        if guard[1] > 0:
            guard[2] = guard[2] + 1 if load[0] < guard[0] else 0
            if guard[2] >= guard[1]:
                return done, TOUCHDOWN, t
    return done, OK, t


@njit(cache=True)
def period_with(mode, k, t, s, ds, T_ref, twist, T_now, c, args):  # pragma: no cover - compiled
    """One :func:`coopkin._period_kernel.period` on the contacts ``c`` and the other arguments ``args``."""
    return period(mode, k, t, s, ds, T_ref, twist, T_now, *c, *args)
