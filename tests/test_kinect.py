"""The Kinect noise model's random draws: each pixel's own standard normal draws (16-bit uniforms
looked up in the normal's quantiles), independent of its neighbours', new every frame."""

import numpy as np

from coopkin.vision.kinect import KinectNoise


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
