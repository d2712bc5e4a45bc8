"""The expected yaw error of a resting pose from its points' information (coopkin.vision.uncertainty)."""

import numpy as np

from coopkin.spatial import make_transform, rot_x, rot_z
from coopkin.vision.camera import Intrinsics
from coopkin.vision.kinect import KinectNoise
from coopkin.vision.model import box_model
from coopkin.vision.uncertainty import yaw_sigma_deg
from coopkin.vision.verify import ModelRenderer, VerifyParams

K = Intrinsics.from_fov(640, 480)
SIZE = np.array([0.2, 0.1, 0.08])


def _seen(angle_deg: float, distance: float) -> tuple:
    """The renderer, a noise-free depth image of the box alone, the intrinsics, its pose, the
    support plane and the box's pixels, the camera ``angle_deg`` above the table (180: straight down)."""
    renderer = ModelRenderer(box_model(SIZE), VerifyParams(noise=KinectNoise()))
    T = make_transform(rot_x(np.radians(-angle_deg)) @ rot_z(np.radians(30)), [0.0, 0.0, distance])
    rows, cols = slice(0, K.height), slice(0, K.width)
    r = renderer.render(T, K, rows, cols)
    n = T[:3, :3] @ np.array([0.0, 0.0, 1.0])
    plane = np.append(n, -n @ (T[:3, :3] @ np.array([0.0, 0.0, -SIZE[2] / 2]) + T[:3, 3]))
    return renderer, np.where(np.isfinite(r), r, np.nan), K, T, plane, np.isfinite(r)


def test_the_yaw_is_known_worse_far_away_and_not_at_all_from_the_top_face_alone():
    # Measured: 0.035 deg at 1.2 m, 0.24 at 2.4 m, inf straight down (noise-free depth, the noise
    # model's variances).
    near = yaw_sigma_deg(*_seen(135, 1.2))
    far = yaw_sigma_deg(*_seen(135, 2.4))
    assert 0.0 < near < far < 2.0, (near, far)
    # Straight down only the top face is seen: point-to-plane residuals do not change with the yaw.
    assert yaw_sigma_deg(*_seen(180, 1.2)) > 20.0
    renderer, depth, _, T, plane, seg = _seen(135, 1.2)
    assert yaw_sigma_deg(renderer, depth, K, T, plane, np.zeros_like(seg)) == float("inf")
