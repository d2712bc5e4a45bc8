"""The seeded perturbation distribution of a Monte Carlo trial and one draw from it.

Every quantity is drawn uniformly from its range (a base pose, and the camera mount: each of its three
offsets and each of its three rotation-vector components on its own). The controller never sees a
draw: it plans with the nominal cell, while the simulated world holds the perturbed box, bases and
camera mount, the encoders read with their zero errors, the commands travel with the drawn delay and
the force readings carry noise and bias. The camera mount is drawn last, and only for trials with
the camera in the loop, so that every other quantity of trial k is the same with or without it."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields, replace

import numpy as np

from ..errors import ConfigError
from ..sim.scene import BoxSpec, SceneSpec
from ..spatial import make_transform, rotvec_to_matrix


@dataclass(frozen=True)
class Spread:
    """Ranges of the perturbation (half-widths unless a (low, high) pair). Units: fraction, m, rad,
    control cycles, N; the camera mount's (m, rad) act only with the camera in the loop."""

    mass_fraction: float = 0.5
    pad_friction: tuple[float, float] = (0.5, 1.2)
    box_friction: tuple[float, float] = (0.5, 1.0)
    box_size_m: float = 0.002
    base_position_m: float = 0.005
    base_angle_rad: float = float(np.radians(0.5))
    encoder_offset_rad: float = float(np.radians(0.2))
    delay_cycles: tuple[int, int] = (0, 3)
    delay_jitter_cycles: int = 1
    force_noise_n: float = 0.3
    force_bias_n: float = 3.0
    camera_position_m: float = 0.010
    camera_angle_rad: float = float(np.radians(1.0))

    def __post_init__(self) -> None:
        for f in fields(self):
            v = np.asarray(getattr(self, f.name), dtype=float)
            if not np.isfinite(v).all() or np.any(v < 0):
                raise ConfigError(f"spread {f.name} must be finite and non-negative, "
                                  f"got {getattr(self, f.name)}")
            if v.ndim == 1 and (v.shape != (2,) or v[0] > v[1]):
                raise ConfigError(f"spread {f.name} must be a range (low, high) with low <= high, "
                                  f"got {getattr(self, f.name)}")
        if self.mass_fraction >= 1.0:
            raise ConfigError(f"spread mass_fraction must be below 1 (the mass stays positive), "
                              f"got {self.mass_fraction}")

    @classmethod
    def none(cls) -> Spread:
        """No perturbation at all (every draw is the nominal cell)."""
        return cls(0.0, (0.0, 0.0), (0.0, 0.0), 0.0, 0.0, 0.0, 0.0, (0, 0), 0, 0.0, 0.0, 0.0, 0.0)

    def as_dict(self) -> dict:
        """The spread as plain values (recorded next to the results)."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}


@dataclass(frozen=True)
class Perturbation:
    """One draw. Base errors are (dx, dy, dz [m], rotation vector [rad]) per arm; encoder offsets
    [rad] per arm and joint; the force sensors' noise (standard deviation) and bias bound [N] (each
    sensor draws its bias in +-bound per axis, seeded); ``camera_error`` the camera mount's error in
    the same form as a base's (None: not drawn, the camera is not in the loop) and
    ``encoder_tolerance_rad`` the half-width the encoder offsets were drawn from (what a calibration
    may assume of them, not the draw)."""

    mass_kg: float
    pad_friction: float
    box_friction: float
    box_size_m: tuple[float, float, float]
    base_error: tuple[tuple[float, ...], ...]
    encoder_offset_rad: tuple[tuple[float, ...], ...]
    delay_cycles: int
    jitter_cycles: int
    force_noise_n: float
    force_bias_n: float
    names: tuple[str, ...] = field(default=())
    camera_error: tuple[float, ...] | None = None
    encoder_tolerance_rad: float = 0.0

    def scene(self, nominal: SceneSpec) -> SceneSpec:
        """The perturbed world: box, pads, every base and (when drawn) the camera mount moved by its
        error (about its own origin)."""
        mounts = tuple(replace(m, T_world_base=_moved(m.T_world_base, e))
                       for m, e in zip(nominal.mounts, self.base_error, strict=True))
        box = BoxSpec(tuple(float(s) for s in self.box_size_m), self.mass_kg, self.box_friction,
                      nominal.box.mesh)
        pad = type(nominal.pad)(**{**asdict(nominal.pad), "friction": self.pad_friction})
        camera = nominal.T_world_camera
        if self.camera_error is not None:
            if camera is None:
                raise ConfigError("a camera mount error was drawn for a scene without a camera")
            camera = _moved(camera, self.camera_error)
        return type(nominal)(**{**{f.name: getattr(nominal, f.name) for f in fields(nominal)},
                                "mounts": mounts, "box": box, "pad": pad, "T_world_camera": camera})

    def row(self) -> dict[str, float | int]:
        """Flat columns for the results table (see the README for their meaning)."""
        out: dict[str, float | int] = {
            "mass_kg": self.mass_kg, "pad_friction": self.pad_friction, "box_friction": self.box_friction,
            "box_size_x_m": self.box_size_m[0], "box_size_y_m": self.box_size_m[1],
            "box_size_z_m": self.box_size_m[2], "delay_cycles": self.delay_cycles,
            "jitter_cycles": self.jitter_cycles, "force_noise_n": self.force_noise_n,
            "force_bias_n": self.force_bias_n}
        for i, n in enumerate(self.names):
            e = np.asarray(self.base_error[i])
            for axis, v in zip("xyz", e[:3], strict=True):
                out[f"{n}_base_d{axis}_mm"] = float(1e3 * v)
            for axis, v in zip("xyz", e[3:], strict=True):
                out[f"{n}_base_r{axis}_deg"] = float(np.degrees(v))
            out[f"{n}_encoder_offset_max_deg"] = float(np.degrees(np.abs(self.encoder_offset_rad[i]).max()))
        if self.camera_error is not None:
            for axis, v in zip("xyz", self.camera_error[:3], strict=True):
                out[f"camera_d{axis}_mm"] = float(1e3 * v)
            for axis, v in zip("xyz", self.camera_error[3:], strict=True):
                out[f"camera_r{axis}_deg"] = float(np.degrees(v))
        return out


def _moved(T_world_frame: np.ndarray, error) -> np.ndarray:
    """A frame moved by ``error`` = (dx, dy, dz [m], rotation vector [rad], world axes) about its
    own origin."""
    T = np.asarray(T_world_frame, dtype=float)
    e = np.asarray(error, dtype=float)
    return make_transform(rotvec_to_matrix(e[3:]) @ T[:3, :3], T[:3, 3] + e[:3])


def trial_seed(seed: int, trial: int) -> np.random.SeedSequence:
    """The seed of trial ``trial`` of a run seeded ``seed``: each trial reproducible alone."""
    if seed < 0 or trial < 0:
        raise ConfigError(f"seed and trial index must be >= 0, got {seed} and {trial}")
    return np.random.SeedSequence([seed, trial])


def _sym(rng: np.random.Generator, half: float, size: int | None = None) -> np.ndarray | float:
    return rng.uniform(-half, half, size) if half > 0 else (np.zeros(size) if size else 0.0)


def draw(spread: Spread, nominal: SceneSpec, rng: np.random.Generator, dof: int = 6,
         camera: bool = False) -> Perturbation:
    """One perturbation of ``nominal`` from ``spread``; with ``camera`` the camera mount too (drawn
    after everything else)."""
    names = tuple(m.name for m in nominal.mounts)
    b = nominal.box
    if b.mesh is not None and spread.box_size_m > 0:
        raise ConfigError(f"the object is a mesh ({b.mesh}): its size cannot be perturbed; set the "
                          "spread box_size_m to 0")
    mass = b.mass * (1.0 + _sym(rng, spread.mass_fraction))
    pad_mu = float(rng.uniform(*spread.pad_friction)) if spread.pad_friction[1] > 0 else nominal.pad.friction
    box_mu = float(rng.uniform(*spread.box_friction)) if spread.box_friction[1] > 0 else b.friction
    size = tuple(float(s + _sym(rng, spread.box_size_m)) for s in b.size)
    base = tuple(tuple(np.concatenate([_sym(rng, spread.base_position_m, 3),
                                       _sym(rng, spread.base_angle_rad, 3)])) for _ in names)
    enc = tuple(tuple(_sym(rng, spread.encoder_offset_rad, dof)) for _ in names)
    delay = int(rng.integers(spread.delay_cycles[0], spread.delay_cycles[1] + 1))
    noise = float(rng.uniform(0.0, spread.force_noise_n)) if spread.force_noise_n > 0 else 0.0
    bias = float(rng.uniform(0.0, spread.force_bias_n)) if spread.force_bias_n > 0 else 0.0
    cam = None
    if camera:
        if nominal.T_world_camera is None:
            raise ConfigError("the camera mount cannot be perturbed: the cell has no camera")
        cam = tuple(float(v) for v in np.concatenate([_sym(rng, spread.camera_position_m, 3),
                                                      _sym(rng, spread.camera_angle_rad, 3)]))
    return Perturbation(float(mass), pad_mu, box_mu, size, base, enc, delay, int(spread.delay_jitter_cycles),
                        noise, bias, names, cam, spread.encoder_offset_rad)
