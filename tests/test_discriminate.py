"""Two poses of one object told apart by their depth residuals (coopkin.vision.discriminate)."""

import numpy as np
import pytest

from coopkin.spatial import make_transform, rot_x, rot_z
from coopkin.vision.camera import Intrinsics
from coopkin.vision.discriminate import pose_z, shape_z
from coopkin.vision.kinect import KinectNoise
from coopkin.vision.model import box_model, l_block_model
from coopkin.vision.scenes import judge, render, sample_scene
from coopkin.vision.verified import VerifiedLocalizer
from coopkin.vision.verify import ModelRenderer, VerifyParams, lookalikes

K = Intrinsics.from_fov(320, 240)


def _scene(T: np.ndarray, renderer: ModelRenderer, seed: int, K: Intrinsics = K) -> np.ndarray:
    """Depth of the model at T in front of a wall 0.5 m behind it, with the noise model's axial
    noise and quantization, seen with intrinsics ``K``."""
    rows, cols = slice(0, K.height), slice(0, K.width)
    r = renderer.render(T, K, rows, cols)
    depth = np.where(np.isfinite(r), r, T[2, 3] + 0.5)
    n = renderer.params.noise
    rng = np.random.default_rng(seed)
    depth = depth + rng.normal(size=depth.shape) * n.axial_sigma(depth, np.zeros_like(depth))
    return 1.0 / (np.rint(1.0 / (depth * n.inv_depth_step)) * n.inv_depth_step)


def test_the_l_blocks_half_turn_loses_far_away_where_agreement_counts_could_not_tell():
    renderer = ModelRenderer(l_block_model(), VerifyParams(noise=KinectNoise()))
    # 2.3 m away, seen from 30 deg above, the notch towards the camera's side.
    T = make_transform(rot_x(np.radians(-120)) @ rot_z(np.radians(60)), [0.0, 0.0, 2.3])
    flip_axis = np.array([-1.0, 0.0, 1.0]) / np.sqrt(2.0)
    R_flip = 2 * np.outer(flip_axis, flip_axis) - np.eye(3)  # swaps the legs (0.10 / 0.08 m thick)
    p = np.array([0.10, 0.0, -0.10])
    T_flip = T @ make_transform(R_flip, p - R_flip @ p)
    # Measured (the jitter-aware likelihood, lturn): 13.6, 13.4, 13.1 (the paired residual test
    # before it: 4-6).
    for seed in range(3):
        depth = _scene(T, renderer, seed)
        z = pose_z(renderer, depth, K, T, T_flip)
        assert z > 10.0, (seed, z)
        assert pose_z(renderer, depth, K, T_flip, T) == -z
    same = pose_z(renderer, _scene(T, renderer, 0), K, T, T.copy())
    assert same == 0.0  # nothing differs: no evidence either way
    with pytest.raises(ValueError, match="outlier"):
        pose_z(renderer, depth, K, T, T_flip, outlier=0.0)


def test_the_l_blocks_slid_half_turn_is_told_apart_far_away_by_its_silhouette():
    # Seed 282: the L block 2.1 m away at 22 deg elevation; its half turn (12 mm, 180 deg off) is
    # slid to 0.962 against the best's 0.979. The paired residual test gave it 5.5, below
    # decisive_z (ambiguous); the likelihood with the Kinect's lateral jitter and the support
    # plane beside the object (free space where the half turn puts surface) gives 29.3 (lturn,
    # bench_localization.py --seeds 282): ok, and right.
    scene = sample_scene(282)
    model = scene.model()
    loc = VerifiedLocalizer(model)
    res = loc.localize(render(scene))
    same = [r for r in res.rivals if r.same]
    assert same and same[0].z > 2 * loc.params.decisive_z, [r.z for r in same]
    assert res.status == "ok", res.status
    assert judge(scene, res.status, res.T_camera_object, model.symmetries)["right"]


def test_a_box_40_mm_longer_is_told_from_the_model_far_away_and_the_model_is_not():
    # 2.3 m away at 640 x 480, the long side in view: the look-alike's far end shows 40 mm beyond
    # the model's (9 px; the look-alike 20 mm longer explains half of it). Measured: 9.3 and -9.2.
    params = VerifyParams(noise=KinectNoise())
    model = box_model([0.16, 0.08, 0.06])
    longer = ModelRenderer(box_model([0.20, 0.08, 0.06]), params)
    renderer = ModelRenderer(model, params)
    variants = lookalikes(model, 0.02, params)
    T = make_transform(rot_x(np.radians(-120)) @ rot_z(np.radians(30)), [0.0, 0.0, 2.3])
    T_model = T @ make_transform(np.eye(3), [0.02, 0.0, 0.0])  # anchored at the look-alike's end
    wide = Intrinsics.from_fov(640, 480)
    for seed in range(3):
        z_other = shape_z(renderer, variants, _scene(T, longer, seed, wide), wide, T_model)
        z_self = shape_z(renderer, variants, _scene(T, renderer, seed, wide), wide, T)
        assert z_other > 6.0 and z_self < 0.0, (seed, z_other, z_self)
    assert shape_z(renderer, [], _scene(T, renderer, 0, wide), wide, T) == 0.0
