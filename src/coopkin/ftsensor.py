"""A six-axis force/torque sensor model (on a wrist or behind a pad): saturation at the measuring
range, a constant bias, white noise, a first-order low-pass filter, and a tare (zeroing) that removes
the bias before contact, as on a real sensor. The squeeze loop reads this, never the simulator's
exact contact force (which only scores the run)."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import numpy.typing as npt

from ._period_kernel import ft_measure, ft_tare
from .errors import ConfigError
from .sim.contacts import ContactForces


@dataclass(frozen=True)
class FTSensorSpec:
    """Force [N] and torque [N m] noise (standard deviation per sample) and measuring range, bias
    magnitude (each axis drawn uniformly in +-bias), low-pass cut-off [Hz] (0 = none).

    Defaults are of the order of a pad-size six-axis sensor's datasheet (e.g. Robotiq FT 300-S:
    0.1 N signal noise, +-300 N range); :data:`SENSORS` also holds a wrist sensor like UR e-Series'
    built-in one (3.5 N precision, 50 N range on a UR5e)."""

    noise_force: float = 0.1
    noise_torque: float = 0.005
    bias_force: float = 2.0
    bias_torque: float = 0.05
    range_force: float = 300.0
    range_torque: float = 30.0
    cutoff_hz: float = 50.0

    def __post_init__(self) -> None:
        for name in ("noise_force", "noise_torque", "bias_force", "bias_torque", "cutoff_hz"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ConfigError(f"force/torque sensor {name} must be finite and >= 0, got {v}")
        for name in ("range_force", "range_torque"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ConfigError(f"force/torque sensor {name} must be positive, got {v}")


SENSORS = {
    "pad": FTSensorSpec(),
    "ur-e-series": FTSensorSpec(noise_force=1.2, noise_torque=0.05, bias_force=5.0, bias_torque=0.3,
                                range_force=50.0, range_torque=10.0, cutoff_hz=20.0),
}


class FTSensor:
    """One sensor (or ``count`` alike sensors read together, readings (count, 6)) sampled once per
    control period ``dt`` [s]; ``rng`` draws the bias and noise (sensor by sensor, so a batch of
    ``count`` reads exactly as ``count`` single sensors sharing ``rng``). :meth:`tare` zeroes it on
    its last ``tare_samples`` readings. ``noise_block``: readings whose noise is drawn at once (the
    same values as one draw per reading when nothing else draws from ``rng`` meanwhile)."""

    def __init__(self, spec: FTSensorSpec, dt: float, rng: np.random.Generator,
                 tare_samples: int = 32, count: int | None = None, noise_block: int = 1) -> None:
        if not (np.isfinite(dt) and dt > 0):
            raise ConfigError(f"sensor period must be positive [s], got {dt}")
        if count is not None and count < 1:
            raise ConfigError(f"a sensor batch needs count >= 1, got {count}")
        if noise_block < 1:
            raise ConfigError(f"noise_block must be >= 1, got {noise_block}")
        self.spec = spec
        self.rng = rng
        self._shape = (6,) if count is None else (count, 6)
        C = 1 if count is None else count
        #: Every array below is (C, 6), updated in place by the compiled reading
        #: (:func:`coopkin._period_kernel.ft_measure`); the public ones are shown in ``_shape``.
        self.bias2 = np.array([np.concatenate([rng.uniform(-spec.bias_force, spec.bias_force, 3),
                                               rng.uniform(-spec.bias_torque, spec.bias_torque, 3)])
                               for _ in range(C)])
        self.sigma = np.array([spec.noise_force] * 3 + [spec.noise_torque] * 3)
        self.range = np.array([spec.range_force] * 3 + [spec.range_torque] * 3)
        self.alpha = 1.0 if spec.cutoff_hz <= 0 else 1.0 - np.exp(-2 * np.pi * spec.cutoff_hz * dt)
        self.state = np.zeros((C, 6))
        self.offset2 = np.zeros((C, 6))
        self.last2 = np.zeros((C, 6))
        self.history = np.zeros((max(1, int(tare_samples)), C, 6))
        #: [filter started, readings kept, next history slot, next noise row]
        self.counters = np.zeros(4, dtype=np.int64)
        self.noise = np.zeros((int(noise_block), C, 6))
        self.counters[3] = self.noise.shape[0]
        self.saturated = False

    @property
    def bias(self) -> np.ndarray:
        """The bias of every axis [N, N m]."""
        return self.bias2.reshape(self._shape)

    @property
    def offset(self) -> np.ndarray:
        """The tare offset [N, N m]."""
        return self.offset2.reshape(self._shape)

    @property
    def last(self) -> np.ndarray:
        """The last reading (tare removed) [N, N m]."""
        return self.last2.reshape(self._shape)

    def refill(self) -> None:
        """Draw the next block of noise once the current one is used up."""
        if self.counters[3] >= self.noise.shape[0]:
            self.noise[:] = self.rng.normal(0.0, 1.0, self.noise.shape)
            self.counters[3] = 0

    def measure(self, wrench_true: npt.ArrayLike) -> np.ndarray:
        """This period's reading (force, torque in the sensor frame) of the true wrench, tare removed."""
        w = np.ascontiguousarray(np.broadcast_to(np.asarray(wrench_true, dtype=float), self._shape))
        self.refill()
        row = self.counters[3]
        self.saturated = bool(ft_measure(w.reshape(-1, 6), self.bias2, self.sigma, self.range,
                                         self.noise[row], self.alpha, self.state, self.history, self.counters,
                                         self.offset2, self.last2))
        self.counters[3] = row + 1
        return self.last.copy()

    def tare(self) -> None:
        """Zero the sensor: the mean of its recent readings (taken without contact) becomes the offset."""
        if self.counters[1] == 0:
            raise ConfigError("a sensor can only be tared after it has been read")
        ft_tare(self.history, self.counters, self.offset2)


def contact_wrench(model: mujoco.MjModel, data: mujoco.MjData, geom: int, others: set[int],
                   T_world_frame: np.ndarray) -> np.ndarray:
    """Wrench (force [N], torque [N m] about the frame's origin) that the ``others`` geoms exert on
    ``geom``, in the axes of ``T_world_frame`` — what a sensor at that frame measures from contact."""
    c = ContactForces(model, data, [(geom, sorted(others))]).read()
    R, o = T_world_frame[:3, :3], T_world_frame[:3, 3]
    return np.concatenate([R.T @ c.force[0], R.T @ (c.torque[0] - np.cross(o, c.force[0]))])


class PadSensors:
    """One sensor per pad of a MuJoCo world, read once per period: each pad geom against the object's
    geoms (``pads``: (pad, others) pairs of geom ids or names) and the pads' TCP sites. Call it for
    the normal forces [N] the squeeze loop reads (the object pushes the pad back along -z of the
    TCP); :meth:`tare` zeroes every sensor; :meth:`wrenches` returns the last readings (M, 6) [N,
    N m, TCP frame]. ``sensor`` is a key of :data:`SENSORS` or a spec."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, pads: list, tcp_sites: list[int],
                 sensor: str | FTSensorSpec, dt: float, seed: int = 0, noise_block: int = 256) -> None:
        if isinstance(sensor, str) and sensor not in SENSORS:
            raise ConfigError(f"unknown force sensor {sensor!r}; choose one of {sorted(SENSORS)}")
        self.model, self.data, self.sites = model, data, np.asarray(tcp_sites, dtype=int)
        self.contacts = ContactForces(model, data, pads, self.sites)
        self.spec = SENSORS[sensor] if isinstance(sensor, str) else sensor
        self.sensors = FTSensor(self.spec, dt, np.random.default_rng(seed), count=len(pads),
                                noise_block=noise_block)  # its own generator: drawn ahead, same noise

    def __call__(self) -> np.ndarray:
        return -self.sensors.measure(self.contacts.read().local)[:, 2]

    def tare(self) -> None:
        """Zero every sensor on its recent readings (call without contact)."""
        self.sensors.tare()

    def wrenches(self) -> np.ndarray:
        """The last reading of every sensor (M, 6)."""
        return self.sensors.last.copy()
