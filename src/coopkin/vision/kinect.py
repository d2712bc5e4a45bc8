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
              rng: np.random.Generator, scratch: np.ndarray | None = None) -> np.ndarray:
        """Noisy, quantized depth (NaN = no return) from the true depth and incidence angles; one
        64-bit key drawn from ``rng`` seeds the frame's per-pixel draws. ``scratch``: a float32
        (2, H, W) array the pixels' sigmas are kept in (default: one allocated here; reusing one
        spares the memory's page faults of a new one every frame)."""
        if not self.enabled:
            out = depth.astype(np.float32).copy()
            out[~np.isfinite(out) | (out < z_min) | (out > z_max)] = np.nan
            return out
        key = rng.integers(0, 2**64, dtype=np.uint64)
        depth = np.ascontiguousarray(depth, dtype=np.float32)
        if scratch is None or scratch.shape != (2, *depth.shape) or scratch.dtype != np.float32:
            scratch = np.empty((2, *depth.shape), np.float32)
        return _apply_kernel(depth, np.ascontiguousarray(theta, dtype=np.float32), key, NORMAL_QUANTILES,
                             self.a, self.b, self.z0,
                             self.c, self.lateral_px, self.lateral_angle, self.inv_depth_step,
                             np.radians(self.max_incidence_deg), z_min, z_max, scratch[0], scratch[1])


#: splitmix64's increment and finalizer constants (Steele, Lea & Flood 2014).
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1, _MIX2 = np.uint64(0xBF58476D1CE4E5B9), np.uint64(0x94D049BB133111EB)


@njit(cache=True, inline="always")
def _draw(key, n):  # pragma: no cover - compiled
    """The ``n``-th 64-bit draw of the counter-based generator keyed ``key`` (splitmix64 of
    key + n golden-ratio increments): each pixel's own, in any order."""
    x = key + np.uint64(n) * _GOLDEN
    x = (x ^ (x >> np.uint64(30))) * _MIX1
    x = (x ^ (x >> np.uint64(27))) * _MIX2
    return x ^ (x >> np.uint64(31))


@njit(cache=True, parallel=True)
def _apply_kernel(depth, theta, key, normal, a, b, z0, c, lat_px, lat_ang, step, max_inc, z_min,
                  z_max, ratio, sigma):  # pragma: no cover - compiled
    """Per pixel: lateral resampling, axial noise, 1/z quantization, dropouts (see KinectNoise);
    each pixel's three standard normal draws are ``normal`` at three 16-bit fields of its own
    draw of the generator keyed ``key``. In float32, in three passes over the rows (in parallel),
    so that the divisions and square roots of the first and the last run on whole vectors: each
    pixel's lateral and axial sigma (NaN: no return there), the resampled noisy depth, its
    quantization and range. ``ratio`` and ``sigma`` (H, W) receive each pixel's th / (pi/2 - th)
    (th capped at 89 deg) and its axial sigma [m] (NaN beyond max_inc)."""
    h, w = depth.shape
    f32 = np.float32
    cap, half_pi, max_th = f32(np.radians(89.0)), f32(HALF_PI), f32(max_inc)
    a, b, z0, c = f32(a), f32(b), f32(z0), f32(c)
    nan = f32(np.nan)
    for i in prange(h):  # in two loops over the row: each runs as vectors (together they do not)
        t_row, z_row, q_row, s_row = theta[i], depth[i], ratio[i], sigma[i]
        for j in range(w):
            th = min(t_row[j], cap)
            q_row[j] = th / (half_pi - th)
        for j in range(w):
            q, z = q_row[j], z_row[j]
            s = a + b * (z - z0) * (z - z0) + c * q * q / np.sqrt(z)
            s_row[j] = s if t_row[j] <= max_th else nan
    out = np.empty((h, w), dtype=np.float32)
    m16 = np.uint64(0xFFFF)
    lat_px, lat_ang = f32(lat_px), f32(lat_ang)
    for i in prange(h):
        for j in range(w):
            if not np.isfinite(depth[i, j]):
                out[i, j] = np.nan
                continue
            r = _draw(key, i * w + j)
            sig_l = lat_px + lat_ang * ratio[i, j]
            ii = min(max(i + int(np.rint(normal[r & m16] * sig_l)), 0), h - 1)
            jj = min(max(j + int(np.rint(normal[(r >> np.uint64(16)) & m16] * sig_l)), 0), w - 1)
            out[i, j] = depth[ii, jj] + normal[(r >> np.uint64(32)) & m16] * sigma[ii, jj]
    inv_step, step, lo, hi, one = f32(1.0 / step), f32(step), f32(z_min), f32(z_max), f32(1.0)
    for i in prange(h):
        for j in range(w):
            z = out[i, j]
            zq = one / (np.rint(inv_step / z) * step)
            out[i, j] = zq if z > 0 and lo <= zq <= hi else f32(np.nan)
    return out
