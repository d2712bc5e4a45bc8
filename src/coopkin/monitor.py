"""Run-time checks of what the arms and sensors report, before a control step uses it: a force sensor
that freezes or saturates, a joint at its position limit, an arm whose state stops arriving. Each one
raises :class:`~coopkin.errors.SafetyStop` so the loop stops every arm."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from ._period_kernel import SATURATED, force_check, within_limits
from .errors import ConfigError, SafetyStop
from .kinematics.model import JointLimits

#: A joint this close [rad] to a position limit is at the limit (a protective stop, as on a UR).
LIMIT_MARGIN = 1e-3


class ForceMonitor:
    """Wraps the pad force readings [N] (one per arm): a reading at ``saturation`` times the sensor's
    range, or one that repeats bit for bit for ``frozen_s`` [s] (a live sensor always shows noise;
    ``frozen_s=None`` for a noiseless sensor model), raises SafetyStop naming the arm."""

    def __init__(self, source: Callable[[], Sequence[float]], names: Sequence[str], period: float,
                 range_n: float, frozen_s: float | None = 0.05, saturation: float = 0.98) -> None:
        if not (range_n > 0 and period > 0 and (frozen_s is None or frozen_s > 0) and 0 < saturation <= 1):
            raise ConfigError("force monitor needs a positive range, period and frozen time")
        self.source = source
        self.names = list(names)
        self.period = float(period)
        self.limit = saturation * float(range_n)
        self.frozen_periods = None if frozen_s is None else max(2, int(np.ceil(frozen_s / period)))
        #: The compiled check's state (:func:`coopkin._period_kernel.force_check`): the last reading,
        #: how often each arm's repeated, [a reading is kept], and the status (code, arm).
        self.last = np.zeros(len(self.names))
        self.same = np.zeros(len(self.names), dtype=np.int64)
        self.counters = np.zeros(1, dtype=np.int64)
        self._status = np.zeros(4, dtype=np.int64)

    def __call__(self) -> np.ndarray:
        F = np.ascontiguousarray(self.source(), dtype=float)
        if force_check(F, self.limit, self.frozen_periods or 0, self.last, self.same, self.counters,
                       self._status):
            self.raise_for(F, int(self._status[0]), int(self._status[1]))
        return F

    def raise_for(self, F: np.ndarray, code: int, i: int) -> None:
        """Raise the SafetyStop of the reading ``F`` [N] the compiled check refused with ``code``
        (SATURATED or FROZEN) for arm ``i``."""
        if code == SATURATED:
            raise SafetyStop(f"force sensor of {self.names[i]} saturated ({F[i]:.1f} N, range "
                             f"{self.limit:.0f} N): every arm stopped")
        raise SafetyStop(f"force sensor of {self.names[i]} frozen (the same reading {F[i]:.3f} N "
                         f"for {self.frozen_periods * self.period:.3f} s): every arm stopped")


class TeamLimitCheck:
    """:func:`joints_at_limit` for every arm of a team at once: one test per period, the readable
    names built only for an arm with a joint at a limit."""

    def __init__(self, limits: Sequence[JointLimits], margin: float = LIMIT_MARGIN) -> None:
        self.limits, self.margin = list(limits), margin
        self._lo = np.array([lim.q_min for lim in self.limits]) + margin
        self._hi = np.array([lim.q_max for lim in self.limits]) - margin

    def at_limit(self, qs: Sequence[np.ndarray]) -> list[tuple[int, list[str]]]:
        """(arm index, joints at a limit) of every arm (rows of ``qs`` [rad]) with one."""
        q = np.ascontiguousarray(qs, dtype=float)
        if within_limits(q, self._lo, self._hi):
            return []
        return [(i, at) for i, (lim, qi) in enumerate(zip(self.limits, q, strict=True))
                if (at := joints_at_limit(lim, qi, self.margin))]


def joints_at_limit(limits: JointLimits, q: np.ndarray, margin: float = LIMIT_MARGIN) -> list[str]:
    """The joints of ``q`` [rad] at (or beyond) a position limit, as readable strings."""
    q = np.asarray(q, dtype=float)
    if within_limits(q, limits.q_min + margin, limits.q_max - margin):
        return []
    bad = np.flatnonzero((q <= limits.q_min + margin) | (q >= limits.q_max - margin))
    return [f"joint {j + 1} at {q[j]:.4f} rad (limits [{limits.q_min[j]:.4f}, {limits.q_max[j]:.4f}])"
            for j in bad]
