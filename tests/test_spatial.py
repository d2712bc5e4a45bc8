import numpy as np
import pytest

from coopkin import spatial as sp
from coopkin.errors import ConfigError

rng = np.random.default_rng(42)


def random_rotations(n):
    q = rng.normal(size=(n, 4))
    return [sp.quaternion_to_matrix(x) for x in q]


def special_rotations():
    axes = [np.array(a, float) / np.linalg.norm(a) for a in
            ([1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0], [1, -2, 3], [0, -1, 1])]
    out = [np.eye(3)]
    for a in axes:
        for th in (np.pi, np.pi - 1e-9, 1e-9, 1e-5, np.pi / 2):
            out.append(sp.rotvec_to_matrix(th * a))
    return out


@pytest.mark.parametrize("R", random_rotations(200) + special_rotations())
def test_quaternion_and_rotvec_round_trip(R):
    q = sp.matrix_to_quaternion(R)
    assert q[0] >= 0 and abs(np.linalg.norm(q) - 1) < 1e-12
    np.testing.assert_allclose(sp.quaternion_to_matrix(q), R, atol=1e-12)
    w = sp.matrix_to_rotvec(R)
    assert np.linalg.norm(w) <= np.pi + 1e-12
    np.testing.assert_allclose(sp.rotvec_to_matrix(w), R, atol=1e-10)
    back = sp.quaternion_to_rotvec(sp.rotvec_to_quaternion(w))
    if abs(np.linalg.norm(w) - np.pi) < 1e-9:  # a half turn: w and -w are the same rotation, and the
        back = back if back @ w > 0 else -back  # quaternion's w ~ 1e-17 takes either sign by rounding
    np.testing.assert_allclose(back, w, atol=1e-10)


def test_quaternions_of_a_stack_are_each_ones():
    R = np.array(random_rotations(50) + special_rotations())
    q = sp.matrix_to_quaternion(R)
    assert q.shape == (R.shape[0], 4) and np.all(q[:, 0] >= 0)
    for Ri, qi in zip(R, q, strict=True):
        np.testing.assert_allclose(qi, sp.matrix_to_quaternion(Ri), atol=1e-15)
    np.testing.assert_allclose(sp.quaternion_to_matrix(q), R, atol=1e-12)
    # (w, x, y, z): a quarter turn about z
    np.testing.assert_allclose(sp.matrix_to_quaternion(sp.rot_z(np.pi / 2)),
                               [np.sqrt(0.5), 0.0, 0.0, np.sqrt(0.5)], atol=1e-15)


def test_rotvec_at_zero_and_pi():
    np.testing.assert_array_equal(sp.matrix_to_rotvec(np.eye(3)), np.zeros(3))
    for axis in np.eye(3):
        R = sp.rotvec_to_matrix(np.pi * axis)
        w = sp.matrix_to_rotvec(R)
        assert abs(np.linalg.norm(w) - np.pi) < 1e-12
        assert abs(abs(w @ axis) - np.pi) < 1e-12
    # Shepperd keeps precision where the eps0-division of eq. 1.43-1.46 fails.
    R = sp.rot_x(np.pi) @ sp.rot_z(1e-7)
    np.testing.assert_allclose(sp.rotvec_to_matrix(sp.matrix_to_rotvec(R)), R, atol=1e-12)


@pytest.mark.parametrize("R", random_rotations(200))
def test_euler_zyx_round_trip(R):
    ang = sp.matrix_to_euler_zyx(R)
    np.testing.assert_allclose(sp.euler_zyx_to_matrix(ang), R, atol=1e-12)


@pytest.mark.parametrize("beta", [np.pi / 2, -np.pi / 2, np.pi / 2 - 1e-12])
def test_euler_zyx_at_singularity(beta):
    R = sp.euler_zyx_to_matrix([0.7, beta, -0.3])
    ang = sp.matrix_to_euler_zyx(R)
    assert np.isfinite(ang).all()
    np.testing.assert_allclose(sp.euler_zyx_to_matrix(ang), R, atol=1e-9)


def test_euler_rate_matrix_matches_finite_difference():
    ang = np.array([0.3, -0.4, 1.1])
    rate = np.array([0.2, -0.5, 0.7])
    h = 1e-7
    R0 = sp.euler_zyx_to_matrix(ang)
    R1 = sp.euler_zyx_to_matrix(ang + h * rate)
    omega = sp.vee((R1 - R0) @ R0.T) / h
    np.testing.assert_allclose(sp.euler_zyx_rate_matrix(ang) @ rate, omega, atol=1e-6)


def test_transform_inverse_and_compose():
    for R in random_rotations(20):
        T = sp.make_transform(R, rng.normal(size=3))
        np.testing.assert_allclose(sp.compose(T, sp.transform_inverse(T)), np.eye(4), atol=1e-12)
        np.testing.assert_allclose(sp.urpose_to_pose(sp.pose_to_urpose(T)), T, atol=1e-10)


def test_orientation_error_forms():
    R_e = random_rotations(1)[0]
    w = np.array([0.01, -0.02, 0.015])
    R_d = sp.rotvec_to_matrix(w) @ R_e
    e_sin = sp.orientation_error(R_d, R_e)
    th = np.linalg.norm(w)
    np.testing.assert_allclose(e_sin, w / th * np.sin(th), atol=1e-14)
    np.testing.assert_allclose(sp.orientation_error(R_d, R_e, full=True), w, atol=1e-14)
    # Near pi the u sin(theta) form vanishes while the full form keeps the angle.
    R_far = sp.rotvec_to_matrix([0, 0, np.pi - 1e-3]) @ R_e
    assert np.linalg.norm(sp.orientation_error(R_far, R_e)) < 2e-3
    assert abs(np.linalg.norm(sp.orientation_error(R_far, R_e, full=True)) - (np.pi - 1e-3)) < 1e-9


def test_bad_shapes_are_refused():
    with pytest.raises(ConfigError, match="shape"):
        sp.matrix_to_quaternion(np.eye(4))
    with pytest.raises(ConfigError, match="non-zero"):
        sp.quaternion_to_matrix([0, 0, 0, 0])
    with pytest.raises(ConfigError):
        sp.rotvec_to_matrix([1, 2])


def test_transform_inverse_of_a_stack_equals_each_inverse():
    from coopkin.spatial import make_transform, rotvec_to_matrix, transform_inverse

    rng = np.random.default_rng(3)
    T = np.array([make_transform(rotvec_to_matrix(rng.normal(size=3)), rng.normal(size=3)) for _ in range(5)])
    stacked = transform_inverse(T)
    for k in range(5):
        np.testing.assert_allclose(stacked[k], transform_inverse(T[k]), atol=1e-15)
        np.testing.assert_allclose(stacked[k] @ T[k], np.eye(4), atol=1e-12)
