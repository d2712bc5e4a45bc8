"""The Kinect noise model's random draws: each pixel's own standard normal draws (16-bit uniforms
looked up in the normal's quantiles), independent of its neighbours', new every frame."""

import numpy as np

from coopkin.vision.camera import Intrinsics
from coopkin.vision.kinect import NORMAL_QUANTILES, KinectNoise
from coopkin.vision.render import incidence_angles


def test_axial_draws_are_standard_normal_and_independent_between_pixels_and_frames():
    noise = KinectNoise(inv_depth_step=1e-9, lateral_px=0.0, lateral_angle=0.0)  # axial noise alone
    z = np.full((480, 640), 1.0)
    rng = np.random.default_rng(7)
    sigma = float(noise.axial_sigma(np.array(1.0), np.array(0.0)))
    e = (noise.apply(z, np.zeros_like(z), 0.5, 4.5, rng) - 1.0) / sigma
    assert np.isfinite(e).all()
    assert abs(e.mean()) < 0.01 and abs(e.std() - 1.0) < 0.01
    assert abs(np.mean(e**4) - 3.0) < 0.05  # normal tails, not uniform ones
    assert abs(np.mean(np.abs(e) > 2.0) - 0.0455) < 0.003
    for a, b in ((e[:, 1:], e[:, :-1]), (e[1:], e[:-1])):  # row and column neighbours
        assert abs(np.corrcoef(a.ravel(), b.ravel())[0, 1]) < 0.01
    f = (noise.apply(z, np.zeros_like(z), 0.5, 4.5, rng) - 1.0) / sigma
    assert abs(np.corrcoef(e.ravel(), f.ravel())[0, 1]) < 0.01


def test_lateral_shifts_follow_the_lateral_sigma():
    noise = KinectNoise(inv_depth_step=1e-9, a=0.0, b=0.0)  # lateral resampling alone
    ramp = np.tile(1.0 + 1e-3 * np.arange(640.0), (480, 1))  # depth encodes the column
    out = noise.apply(ramp, np.zeros_like(ramp), 0.5, 4.5, np.random.default_rng(8))
    shift = np.rint((out - ramp) / 1e-3)[:, 20:-20]
    p = np.mean(shift == 0)
    # |N(0, 0.8)| < 0.5: P = 2 Phi(0.625) - 1
    assert abs(p - 0.468) < 0.01
    assert abs(shift.mean()) < 0.01 and abs(shift.std() - 0.85) < 0.02  # rint(N(0, 0.8)): 0.85


def test_a_pixels_row_and_column_shifts_are_independent_and_widen_with_the_incidence():
    noise = KinectNoise(inv_depth_step=1e-9, a=0.0, b=0.0, c=0.0)  # lateral resampling alone
    r, c = np.mgrid[0:480, 0:640]
    depth = 1.0 + 0.04 * (r % 16) + 0.002 * (c % 16)  # depth encodes the row and the column (mod 16)
    theta = np.full(depth.shape, np.radians(60.0))
    out = noise.apply(depth, theta, 0.5, 4.5, np.random.default_rng(9)).astype(float) - 1.0
    rows = np.floor(out / 0.04 + 0.1)
    dr, dc = rows - r % 16, np.rint((out - 0.04 * rows) / 0.002) - c % 16
    inner = ((r % 16 >= 4) & (r % 16 <= 11) & (c % 16 >= 4) & (c % 16 <= 11)
             & (r >= 20) & (r < 460) & (c >= 20) & (c < 620))  # no wrap, no clipping at the border
    dr, dc = dr[inner], dc[inner]
    sigma = float(noise.lateral_sigma_px(np.radians(60.0)))  # 0.87 px
    expected = np.sqrt(sigma**2 + 1 / 12)  # rint(N(0, sigma)): 0.917
    assert abs(dr.std() - expected) < 0.015 and abs(dc.std() - expected) < 0.015
    assert abs(dr.mean()) < 0.01 and abs(dc.mean()) < 0.01
    assert abs(np.corrcoef(dr, dc)[0, 1]) < 0.015


def _reference(noise: KinectNoise, depth: np.ndarray, theta: np.ndarray, key: np.uint64,
               z_min: float, z_max: float) -> np.ndarray:
    """The noise model of KinectNoise.apply written out in NumPy, in the kernel's float32
    operations and order: each pixel's sigmas, its SplitMix64 draw, the resampled noisy depth, the
    1/z quantization and range."""
    f32, u64 = np.float32, np.uint64
    h, w = depth.shape
    th = np.minimum(theta, f32(np.radians(89.0)))
    q = th / (f32(np.pi / 2) - th)
    a, b, z0, c = (f32(v) for v in (noise.a, noise.b, noise.z0, noise.c))
    sigma = a + b * (depth - z0) * (depth - z0) + c * q * q / np.sqrt(depth)
    sigma[~(theta <= f32(np.radians(noise.max_incidence_deg)))] = np.nan
    with np.errstate(over="ignore"):
        x = key + np.arange(h * w, dtype=u64).reshape(h, w) * u64(0x9E3779B97F4A7C15)
        x = (x ^ (x >> u64(30))) * u64(0xBF58476D1CE4E5B9)
        x = (x ^ (x >> u64(27))) * u64(0x94D049BB133111EB)
    r = x ^ (x >> u64(31))
    n = [NORMAL_QUANTILES[(r >> u64(s)) & u64(0xFFFF)] for s in (0, 16, 32)]
    sig_l = f32(noise.lateral_px) + f32(noise.lateral_angle) * q
    i, j = np.mgrid[0:h, 0:w]
    with np.errstate(divide="ignore", invalid="ignore"):  # no return: NaN shifts, NaN depth
        ii = np.clip(i + np.rint(n[0] * sig_l).astype(int), 0, h - 1)
        jj = np.clip(j + np.rint(n[1] * sig_l).astype(int), 0, w - 1)
        z = np.where(np.isfinite(depth), depth[ii, jj] + n[2] * sigma[ii, jj], np.nan).astype(f32)
        zq = f32(1.0) / (np.rint(f32(1.0 / noise.inv_depth_step) / z) * f32(noise.inv_depth_step))
        return np.where((z > 0) & (zq >= f32(z_min)) & (zq <= f32(z_max)), zq, np.nan).astype(f32)


def test_the_compiled_noise_is_bit_for_bit_its_model_written_out():
    rng = np.random.default_rng(11)
    r, c = np.mgrid[0:120, 0:160]
    depth = (0.45 + 0.03 * r + 0.002 * c + rng.normal(0.0, 0.01, r.shape)).astype(np.float32)
    depth[rng.random(r.shape) < 0.1] = np.nan  # no return
    theta = rng.uniform(0.0, np.radians(88.0), r.shape).astype(np.float32)  # some beyond 80 deg
    theta[np.isnan(depth)] = np.nan
    noise = KinectNoise()
    key = np.random.default_rng(3).integers(0, 2**64, dtype=np.uint64)
    out = noise.apply(depth, theta, 0.5, 4.5, np.random.default_rng(3))
    ref = _reference(noise, depth, theta, key, 0.5, 4.5)
    assert 0.05 < np.isnan(out).mean() < 0.5  # dropouts, out of range and no return all occur
    np.testing.assert_array_equal(out, ref)


def test_a_reused_scratch_gives_the_frame_a_new_one_gives():
    rng = np.random.default_rng(12)
    depth = rng.uniform(0.6, 3.0, (60, 80)).astype(np.float32)
    depth[:5] = np.nan
    K = Intrinsics.from_fov(80, 60)
    theta = incidence_angles(depth, K)
    dirty = np.full((62, 82), 7.0, np.float32)  # a border that is not NaN: the kernel resets it
    np.testing.assert_array_equal(incidence_angles(depth, K, dirty), theta)
    sigmas = np.full((2, 60, 80), 5.0, np.float32)
    noise = KinectNoise()
    np.testing.assert_array_equal(noise.apply(depth, theta, 0.5, 4.5, np.random.default_rng(4), sigmas),
                                  noise.apply(depth, theta, 0.5, 4.5, np.random.default_rng(4)))
