"""Grasp settings of the cooperative carry (:mod:`coopkin.carry`) and the check that a squeeze's
friction can carry the object."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .errors import ConfigError, SafetyStop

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
    s)], ``max_tilt`` [rad], ``flat_radius`` and ``tilt_ramp`` [m]: how fast each pad turns to sit
    flat on its face during the squeeze and once the object is held (lift-off, carry, place), how
    far, how near its centre the sensed centre of pressure must be for flat, and the offset beyond
    that at which the rate per metre is the gain, slower nearer, faster further
    (:mod:`coopkin.pad_alignment`; needs the sensors' torques; gains 0: the pads keep their
    orientation)."""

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
    tilt_ramp: float = 0.02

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
        for name in ("tilt_gain", "carry_tilt_gain", "max_tilt", "flat_radius", "tilt_ramp"):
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
