"""The full-resolution fit of a resting pose's yaw and position (coopkin.vision.resting_fit)."""

import numpy as np

from coopkin.spatial import make_transform, rot_x, rot_z
from coopkin.vision.camera import Intrinsics
from coopkin.vision.kinect import KinectNoise
from coopkin.vision.model import box_model
from coopkin.vision.resting_fit import pose_rows, refine_resting, segment_points
from coopkin.vision.verify import ModelRenderer, VerifyParams

K = Intrinsics.from_fov(640, 480)
SIZE = np.array([0.086, 0.086, 0.086])  # the cube of seed 136


def _noisy_view(distance: float, seed: int) -> tuple:
    """The renderer, a noisy depth image (Kinect model) of the cube alone seen 45 deg from above
    ``distance`` [m] away, its true pose, the support plane and the cube's pixels."""
    renderer = ModelRenderer(box_model(SIZE), VerifyParams(noise=KinectNoise()))
    T = make_transform(rot_x(np.radians(-135)) @ rot_z(np.radians(15)), [0.0, 0.0, distance])
    rows, cols = slice(0, K.height), slice(0, K.width)
    r, cos = renderer.render_incidence(T, K, rows, cols)
    depth = KinectNoise().apply(r, np.arccos(np.clip(cos, 0.0, 1.0)), 0.4, 5.0, np.random.default_rng(seed))
    n = T[:3, :3] @ np.array([0.0, 0.0, 1.0])
    plane = np.append(n, -n @ (T[:3, :3] @ np.array([0.0, 0.0, -SIZE[2] / 2]) + T[:3, 3]))
    return renderer, depth, T, plane, np.isfinite(r)


def _turned(T: np.ndarray, plane: np.ndarray, centre: np.ndarray, deg: float,
            shift: np.ndarray) -> np.ndarray:
    """The pose turned ``deg`` about the plane's normal through the model's ``centre`` and moved by
    ``shift`` [m] (camera frame)."""
    n = plane[:3]
    k = np.array([[0.0, -n[2], n[1]], [n[2], 0.0, -n[0]], [-n[1], n[0], 0.0]])
    a = np.radians(deg)
    turn = np.eye(3) + np.sin(a) * k + (1.0 - np.cos(a)) * k @ k
    out = np.eye(4)
    out[:3, :3] = turn @ T[:3, :3]
    c = T[:3, :3] @ centre + T[:3, 3]
    out[:3, 3] = c - out[:3, :3] @ centre + shift
    return out


def _yaw_deg(T: np.ndarray, T_true: np.ndarray) -> float:
    """The angle [deg] between two poses' rotations, modulo the cube's quarter turns about the normal."""
    d = np.degrees(np.arccos(np.clip((np.trace(T_true[:3, :3].T @ T[:3, :3]) - 1) / 2, -1.0, 1.0)))
    return float(min(d % 90.0, 90.0 - d % 90.0))


def test_a_pose_turned_by_5_deg_is_turned_back_and_stays_on_the_plane():
    # Measured on noise seeds 0-11, from 5 deg and 4 mm off: at 1.5 m yaw errors 0.1-1.33 deg (rms
    # 0.55, the modelled sigma 0.31), 0.3-2.5 mm; at 2.2 m 0.07-4.43 deg (median 1.2, rms 2.0, the
    # modelled sigma 0.88: the fit is about twice as uncertain as the model says there).
    for distance, worst, median in ((1.5, 1.5, 0.5), (2.2, 5.0, 1.5)):
        errors = []
        for seed in range(12):
            renderer, depth, T_true, plane, seg = _noisy_view(distance, seed)
            e1 = np.cross(plane[:3], [1.0, 0.0, 0.0])
            start = _turned(T_true, plane, renderer.centre, 5.0, 0.004 * e1 / np.linalg.norm(e1))
            T = refine_resting(renderer, depth, K, start, plane, seg)
            errors.append(_yaw_deg(T, T_true))
            assert np.linalg.norm(T[:3, 3] - T_true[:3, 3]) < 0.005
            # Turned about the normal and moved along the plane only: its height and tilt stay.
            assert abs(plane[:3] @ (T[:3, 3] - start[:3, 3])) < 1e-9
            assert abs(plane[:3] @ (T[:3, :3] - start[:3, :3]) @ [0.0, 0.0, 1.0]) < 1e-9
        assert max(errors) < worst and np.median(errors) < median, (distance, errors)


def test_the_plane_pixels_do_not_count_and_too_few_points_leave_the_pose_alone():
    renderer, depth, T_true, plane, seg = _noisy_view(1.2, 0)
    P = segment_points(renderer, depth, K, seg, plane)
    assert P.shape[0] > 100
    assert np.all(P @ plane[:3] + plane[3] > renderer.params.tolerance(P[:, 2]))
    assert pose_rows(renderer, P[:3], K, T_true, plane) is None
    far = T_true.copy()
    far[:3, 3] += 0.5 * plane[:3]  # half a metre above: no pixel within reach of the model
    assert pose_rows(renderer, P, K, far, plane) is None
    assert np.array_equal(refine_resting(renderer, depth, K, far, plane, seg), far)
