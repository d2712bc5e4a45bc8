"""Kinect v1 depth noise (Nguyen, Izadi & Lovell 2012) and disparity quantization, seeded."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit, prange
from scipy.special import ndtri

HALF_PI = np.pi / 2
#: The 65,536 quantiles (k + 1/2) / 65536 of the standard normal: a uniform 16-bit draw looked up here
#: is a standard normal draw (|N| <= 4.3), at a tenth of the cost of sampling one with NumPy.
NORMAL_QUANTILES = ndtri((np.arange(65536) + 0.5) / 65536).astype(np.float32)


@dataclass(frozen=True)
class KinectNoise:
    """Noise model parameters. Axial sigma_z = a + b (z - z0)^2 + c / sqrt(z) * th^2 / (pi/2 - th)^2 [m];
    lateral sigma_L = 0.8 + 0.035 th / (pi/2 - th) [px]; 1/z quantized in steps of ``inv_depth_step``
    [1/m] (depth step ~ inv_depth_step * z^2); no return beyond ``max_incidence_deg``."""

    enabled: bool = True
    a: float = 0.0012
    b: float = 0.0019
    z0: float = 0.4
    c: float = 0.0001
    lateral_px: float = 0.8
    lateral_angle: float = 0.035
    inv_depth_step: float = 2.9e-3
    max_incidence_deg: float = 80.0

    def axial_sigma(self, z: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """Axial standard deviation [m] at depth z [m] and incidence angle theta [rad]."""
        th = np.minimum(theta, np.radians(89.0))
        return self.a + self.b * (z - self.z0) ** 2 + self.c / np.sqrt(z) * th**2 / (HALF_PI - th) ** 2

    def lateral_sigma_px(self, theta: np.ndarray) -> np.ndarray:
        """Lateral standard deviation [px] at incidence angle theta [rad]."""
        th = np.minimum(theta, np.radians(89.0))
        return self.lateral_px + self.lateral_angle * th / (HALF_PI - th)

    def apply(self, depth: np.ndarray, theta: np.ndarray, z_min: float, z_max: float,
              rng: np.random.Generator) -> np.ndarray:
        """Noisy, quantized depth (NaN = no return) from the true depth and incidence angles."""
        if not self.enabled:
            out = depth.astype(np.float32).copy()
            out[~np.isfinite(out) | (out < z_min) | (out > z_max)] = np.nan
            return out
        draws = rng.integers(0, 65536, size=(3, *depth.shape), dtype=np.uint16)
        return _apply_kernel(np.ascontiguousarray(depth, dtype=np.float32),
                             np.ascontiguousarray(theta, dtype=np.float32), draws, NORMAL_QUANTILES,
                             self.a, self.b, self.z0,
                             self.c, self.lateral_px, self.lateral_angle, self.inv_depth_step,
                             np.radians(self.max_incidence_deg), z_min, z_max)


@njit(cache=True, parallel=True)
def _apply_kernel(depth, theta, draws, normal, a, b, z0, c, lat_px, lat_ang, step, max_inc, z_min,
                  z_max):  # pragma: no cover - compiled
    """Per pixel: lateral resampling, axial noise, 1/z quantization, dropouts (see KinectNoise);
    ``normal[draws]`` are the standard normal draws; rows in parallel (each pixel its own draws)."""
    h, w = depth.shape
    out = np.empty((h, w), dtype=np.float32)
    cap = np.radians(89.0)
    for i in prange(h):
        for j in range(w):
            z = depth[i, j]
            if not np.isfinite(z):
                out[i, j] = np.nan
                continue
            th = min(theta[i, j], cap)
            sig_l = lat_px + lat_ang * th / (HALF_PI - th)
            ii = min(max(i + int(np.rint(normal[draws[0, i, j]] * sig_l)), 0), h - 1)
            jj = min(max(j + int(np.rint(normal[draws[1, i, j]] * sig_l)), 0), w - 1)
            z = depth[ii, jj]
            th = min(theta[ii, jj], cap)
            if not np.isfinite(z) or th > max_inc:
                out[i, j] = np.nan
                continue
            sig_z = a + b * (z - z0) ** 2 + c / np.sqrt(z) * th * th / (HALF_PI - th) ** 2
            z = z + normal[draws[2, i, j]] * sig_z
            if z <= 0:
                out[i, j] = np.nan
                continue
            z = 1.0 / (np.rint((1.0 / z) / step) * step)
            out[i, j] = z if z_min <= z <= z_max else np.nan
    return out
