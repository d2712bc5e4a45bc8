"""Centre-of-pressure admittance: each pad turns about its contact face's centre until it sits flat
on the object's face.

A flat, rigid pad that meets its face at a small angle (base-pose or encoder errors the controller
does not know) touches it on an edge or a corner only: the grasp then holds on a point, about which
the object can pivot out of the pads. The pad's force/torque sensor, whose frame is the TCP at the
centre of the pad's contact face, sees where it touches: with the object pushing the pad back by
F (along -z) at the point r = (r_x, r_y) of the face, the torque about the TCP is
tau = (-F r_y, F r_x). Turning the pad at the rate omega = k (tau_x, tau_y) / F = k (-r_y, r_x)
(about its own x and y axes) moves the touching point away from the face, omega x r has z = -k |r|^2,
and brings the opposite side in: the pad yields to the torque the object puts on it, as a compliant
wrist would. It turns until the centre of pressure is within ``flat_radius`` of the pad's centre
(the rate acts on the offset beyond that radius): near flat, a hundredth of a degree moves the
centre of pressure of a stiff contact across the whole pad, so a loop that chased the exact centre
would keep rocking the pad between its edges. For the same reason the rate per metre of offset
grows with the offset (times the offset beyond ``flat_radius`` over ``ramp``): slow near flat, fast
on an edge or a corner, where the contact cannot rock and a pad left there lets the object pivot
(0: the same rate per metre everywhere). Each pad's tilt is the
integral of that rate, clipped to ``max_tilt`` about either axis (so it leaves the bound as soon as
the torque reverses), and changes only while the pad is in contact."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ._period_kernel import align_update
from ._period_kernel import centre_of_pressure as _centre_of_pressure
from .errors import ConfigError


def centre_of_pressure(wrenches: npt.ArrayLike, min_force: npt.ArrayLike) -> np.ndarray:
    """Where each pad touches its face (M, 2) [m, TCP x and y] from its sensed wrench (M, 6) (the
    object's force and torque on the pad, TCP frame); zero where the normal force is below
    ``min_force`` [N]."""
    w = np.ascontiguousarray(wrenches, dtype=float)
    f = np.broadcast_to(np.asarray(min_force, dtype=float), (w.shape[0],))
    return np.array([_centre_of_pressure(w[i], f[i]) for i in range(w.shape[0])]).reshape(-1, 2)


class PadAlignment:
    """The tilts (M, 3) [rad, rotation vectors in each TCP frame, z = 0] that turn the pads flat on
    their faces; ``max_tilt`` [rad]: the largest tilt about either axis; ``flat_radius`` [m]: how
    far from the pad's centre its centre of pressure may be for flat; ``ramp`` [m]: the offset beyond
    it at which the rate per metre is the gain (0: everywhere)."""

    def __init__(self, n_pads: int, max_tilt: float, flat_radius: float = 0.0, ramp: float = 0.0) -> None:
        for name, v in (("max tilt", max_tilt), ("flat radius", flat_radius), ("ramp", ramp)):
            if not (np.isfinite(v) and v >= 0):
                raise ConfigError(f"pad alignment {name} must be finite and >= 0, got {v}")
        self.max_tilt, self.flat_radius, self.ramp = float(max_tilt), float(flat_radius), float(ramp)
        self.tilts = np.zeros((n_pads, 3))

    def update(self, wrenches: npt.ArrayLike, min_force: npt.ArrayLike, gain: float, dt: float) -> np.ndarray:
        """Advance by ``dt`` [s] on this period's sensed wrenches (M, 6) at ``gain`` [rad/(m s)]:
        turning rate per metre of centre-of-pressure offset beyond ``flat_radius`` (at ``ramp``
        beyond it); pads sensing
        less than ``min_force`` [N] hold their tilt. Returns the tilts (M, 3)."""
        if not (np.isfinite(gain) and gain >= 0):
            raise ConfigError(f"pad alignment gain must be finite and >= 0, got {gain}")
        M = self.tilts.shape[0]
        align_update(np.ascontiguousarray(wrenches, dtype=float),
                     np.broadcast_to(np.asarray(min_force, dtype=float), (M,)).copy(), float(gain),
                     self.flat_radius, self.ramp, self.max_tilt, float(dt), self.tilts)
        return self.tilts.copy()
