"""A simulated depth camera: the MuJoCo scene rendered by MuJoCo's own OpenGL renderer (every geom
occludes: arms, pads, box, table; :mod:`coopkin.vision.render`) followed by the Kinect noise model.
Seeded, so a run repeats exactly."""

from __future__ import annotations

import mujoco
import numpy as np

from .camera import DepthFrame, Intrinsics
from .kinect import KinectNoise
from .render import DepthRenderer, Window, incidence_angles


class SimDepthCamera:
    """A fixed camera at ``T_world_camera`` rendering depth frames of a MuJoCo world."""

    def __init__(self, mj_model: mujoco.MjModel, mj_data: mujoco.MjData, T_world_camera: np.ndarray,
                 intrinsics: Intrinsics | None = None, noise: KinectNoise | None = None, seed: int = 0,
                 rate_hz: float = 30.0) -> None:
        self.model, self.data = mj_model, mj_data
        self.K = intrinsics or Intrinsics.from_fov()
        self.noise = noise or KinectNoise()
        self.rng = np.random.default_rng(seed)
        self.rate_hz = float(rate_hz)
        self.T_world_camera = np.asarray(T_world_camera, dtype=float)
        self.renderer = DepthRenderer(mj_model, self.K)
        # kept between whole frames: the padded image of the incidence angles, the noise's sigmas
        self._pad = np.empty((self.K.height + 2, self.K.width + 2), np.float32)
        self._sigmas = np.empty((2, self.K.height, self.K.width), np.float32)

    def true_depth(self, window: Window | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Noise-free depth [m] (NaN where no geom is seen) and incidence angle [rad] per pixel, of
        the whole image or of ``window``."""
        depth = self.renderer.depth(self.data, self.T_world_camera, window=window)
        if window is None:
            return depth, incidence_angles(depth, self.K, self._pad)
        return depth, incidence_angles(depth, window.intrinsics(self.K))

    def geom_ids(self, geomgroup: np.ndarray | None = None) -> np.ndarray:
        """Id of the geom each pixel sees first (-1 for none), shape (H, W); ``geomgroup``
        (six 0/1 flags) limits the geoms that count, as in ``mujoco.mj_multiRay``."""
        return self.renderer.depth_and_geoms(self.data, self.T_world_camera, geomgroup)[1]

    def capture(self, t: float, truth: dict | None = None, window: Window | None = None) -> DepthFrame:
        """One frame at time ``t`` [s] with the ground truth given by the caller; with ``window``
        only that part of the image is simulated (the rest is NaN: no return), for a consumer that
        reads nothing else."""
        depth, theta = self.true_depth(window)
        noisy = self.noise.apply(depth, theta, self.K.z_min, self.K.z_max, self.rng,
                                 self._sigmas if window is None else None)
        if window is not None:
            whole = np.full((self.K.height, self.K.width), np.nan, np.float32)
            whole[window.slices] = noisy
            noisy = whole
        return DepthFrame(t, noisy, self.K, self.T_world_camera.copy(), dict(truth or {}))
