import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from coopkin.errors import ConfigError
from coopkin.kinematics import forward_kinematics, ur5
from coopkin.spatial import make_transform, rot_z, transform_inverse
from coopkin.vision import handeye as he
from coopkin.vision.camera import look_at
from coopkin.vision.handeye_sim import (
    L_BLOCK_BOXES,
    L_BLOCK_FLIP,
    CalibrationSetup,
    calibration_scene,
    simulate_calibration,
)
from coopkin.vision.model import l_block_model

T_BASE_CAMERA = look_at([1.8, 0.4, 0.9], [0.5, 0.0, 0.35])
T_TOOL_MARKER = make_transform(Rotation.from_rotvec([0.3, -0.4, 0.2]).as_matrix(), [0.01, -0.02, 0.3])
SIGMA_P, SIGMA_R = 1e-3, np.radians(0.1)


def synthetic_views(n: int, sigma_p: float, sigma_r: float, seed: int,
                    outliers: tuple[int, ...] = ()) -> tuple[np.ndarray, np.ndarray]:
    """Marker poses 1.2-1.6 m in front of the camera, tilted up to +-0.6 rad per axis, the arm poses
    that put them there, and camera observations with per-axis noise (outliers get 20 mm / 3 deg)."""
    rng = np.random.default_rng(seed)
    A, B = [], []
    flip = Rotation.from_euler("x", np.pi).as_matrix()
    for i in range(n):
        p = [rng.uniform(-0.15, 0.15), rng.uniform(-0.15, 0.15), rng.uniform(1.2, 1.6)]
        T_cm = make_transform(Rotation.from_rotvec(rng.uniform(-0.6, 0.6, 3)).as_matrix() @ flip, p)
        A.append(T_BASE_CAMERA @ T_cm @ transform_inverse(T_TOOL_MARKER))
        s_p, s_r = (0.02 / np.sqrt(3), np.radians(3.0) / np.sqrt(3)) if i in outliers else (sigma_p, sigma_r)
        noise = make_transform(Rotation.from_rotvec(rng.normal(0, s_r, 3)).as_matrix(), rng.normal(0, s_p, 3))
        B.append(T_cm @ noise)
    return np.array(A), np.array(B)


@pytest.mark.parametrize("method", he.METHODS)
def test_every_solver_recovers_both_transforms_from_noise_free_views(method):
    A, B = synthetic_views(10, 0.0, 0.0, seed=1)
    X, Y = he.solve_closed_form(A, B, method)
    assert np.abs(X - T_BASE_CAMERA).max() < 1e-9
    assert np.abs(Y - T_TOOL_MARKER).max() < 1e-9
    res = he.calibrate(A, B, method)
    assert np.abs(res.T_base_camera - T_BASE_CAMERA).max() < 1e-9
    assert np.abs(res.T_tool_marker - T_TOOL_MARKER).max() < 1e-9
    assert res.inliers.all() and res.residual_mm.max() < 1e-6 and res.residual_deg.max() < 1e-6


def test_noisy_views_meet_the_propagated_error_bound():
    """1 mm / 0.1 deg per axis, 20 views. First-order propagation through the refinement (its
    Gauss-Newton covariance) predicts the RMS error. By hand: the rotation of X comes from the 20
    orientation measurements, RMS ~ k sigma_r sqrt(3 / N) = 0.039 k deg, with k ~ 2 for the coupling
    with the unknown T_tool_marker at this +-0.6 rad spread; the camera position then moves by the
    lever arm (~1.4 m from the markers) times that angle, ~1.9 mm. The Monte Carlo RMS must agree with
    the prediction, which must agree with the hand estimate, and every run stays within 3x the
    prediction (a Gaussian error exceeds 3x its RMS with probability < 0.3 %)."""
    errors, predicted = [], []
    for seed in range(30):
        A, B = synthetic_views(20, SIGMA_P, SIGMA_R, seed)
        res = he.calibrate(A, B)
        e_mm, e_deg = he.transform_error(res.T_base_camera, T_BASE_CAMERA)
        assert e_mm < 3 * res.predicted_error_mm and e_deg < 3 * res.predicted_error_deg
        errors.append((e_mm, e_deg))
        predicted.append((res.predicted_error_mm, res.predicted_error_deg))
    rms = np.sqrt(np.mean(np.square(errors), axis=0))
    pred = np.sqrt(np.mean(np.square(predicted), axis=0))
    np.testing.assert_allclose(rms, pred, rtol=0.3)
    hand_deg = 2 * np.degrees(SIGMA_R) * np.sqrt(3 / 20)
    np.testing.assert_allclose(pred, [1e3 * 1.4 * np.radians(hand_deg), hand_deg], rtol=0.5)


def test_refinement_beats_every_closed_form_method_on_average():
    closed = {m: [] for m in he.METHODS}
    refined = []
    for seed in range(10):
        A, B = synthetic_views(20, SIGMA_P, SIGMA_R, seed)
        for m in he.METHODS:
            closed[m].append(he.transform_error(he.solve_closed_form(A, B, m)[0], T_BASE_CAMERA)[0])
        refined.append(he.transform_error(he.calibrate(A, B).T_base_camera, T_BASE_CAMERA)[0])
    assert np.sqrt(np.mean(np.square(refined))) < min(np.sqrt(np.mean(np.square(v))) for v in closed.values())


def test_outlier_views_are_rejected_and_reported():
    A, B = synthetic_views(20, SIGMA_P, SIGMA_R, seed=3, outliers=(4, 11))
    res = he.calibrate(A, B)
    assert list(res.rejected) == [4, 11]
    assert res.residual_mm[[4, 11]].min() > 5.0
    e_mm, e_deg = he.transform_error(res.T_base_camera, T_BASE_CAMERA)
    assert e_mm < 3 * res.predicted_error_mm and e_deg < 3 * res.predicted_error_deg


def test_degenerate_input_is_refused_with_a_clear_error():
    A, B = synthetic_views(10, 0.0, 0.0, seed=2)
    with pytest.raises(ConfigError, match="at least 3 views"):
        he.calibrate(A[:2], B[:2])
    with pytest.raises(ConfigError, match="poses but"):
        he.calibrate(A, B[:5])
    with pytest.raises(ConfigError, match="unknown hand-eye method"):
        he.solve_closed_form(A, B, "magic")
    # Tool turning about one fixed axis only (joint 6 spinning, the arm translating).
    T0 = A[0]
    A_axis = np.array([T0 @ make_transform(rot_z(0.3 * k), [0.02 * k, 0.0, 0.0]) for k in range(8)])
    B_axis = np.array([transform_inverse(T_BASE_CAMERA) @ T @ T_TOOL_MARKER for T in A_axis])
    with pytest.raises(ConfigError, match="about one axis"):
        he.calibrate(A_axis, B_axis)


def test_marker_geoms_are_the_l_block_model_and_follow_the_tool():
    model = l_block_model()
    inside = np.zeros(len(model.points), dtype=bool)
    for c, h in L_BLOCK_BOXES:
        inside |= np.all(np.abs(model.points - c) <= np.asarray(h) + 1e-9, axis=1)
    assert inside.all()
    lo = np.min([np.subtract(c, h) for c, h in L_BLOCK_BOXES], axis=0)
    hi = np.max([np.add(c, h) for c, h in L_BLOCK_BOXES], axis=0)
    np.testing.assert_allclose(lo, model.points.min(axis=0), atol=2e-3)
    np.testing.assert_allclose(hi, model.points.max(axis=0), atol=2e-3)
    # The near symmetry maps the block's bounding box onto itself.
    corners = np.array(np.meshgrid(*zip(lo, hi, strict=True))).reshape(3, -1).T
    moved = corners @ L_BLOCK_FLIP[:3, :3].T + L_BLOCK_FLIP[:3, 3]
    assert np.abs(np.sort(moved, axis=0) - np.sort(corners, axis=0)).max() < 1e-9

    setup = CalibrationSetup()
    arm, T_tool_marker = ur5(), setup.T_tool_marker()
    m = calibration_scene(arm, setup.T_world_base, T_tool_marker).compile()
    d = mujoco.MjData(m)
    q = np.array([0.3, -1.2, 1.4, -0.5, 1.2, 0.4])
    d.qpos[:6] = q
    mujoco.mj_forward(m, d)
    T_world_marker = setup.T_world_base @ forward_kinematics(arm, q) @ T_tool_marker
    for i, (c, _) in enumerate(L_BLOCK_BOXES):
        g = m.geom(f"marker_{i}").id
        p_world = T_world_marker[:3, :3] @ c + T_world_marker[:3, 3]
        np.testing.assert_allclose(d.geom_xpos[g], p_world, atol=1e-9)
        np.testing.assert_allclose(d.geom_xmat[g].reshape(3, 3), T_world_marker[:3, :3], atol=1e-9)
    assert T_tool_marker[2, 3] - np.abs(T_tool_marker[2, :3]) @ (hi - lo) / 2 == pytest.approx(0.15)


def test_simulated_calibration_meets_the_target_with_kinect_noise():
    # The arm exactly as the calibration models it (hand-eye alone, 20 views); DH and encoder errors:
    # test_handeye_kinematic.py and benchmarks/bench_handeye.py.
    sim = simulate_calibration(CalibrationSetup(seed=0, dh_error=(0.0, 0.0), encoder_sigma=0.0, views=20,
                                                estimate_dh=False))
    cal = sim.calibration
    lines = [f"simulated hand-eye: {sim.position_error_mm:.2f} mm, {sim.rotation_error_deg:.3f} deg "
             f"(predicted {cal.predicted_error_mm:.2f} mm, {cal.predicted_error_deg:.3f} deg), "
             f"{sim.views_used}/{sim.views_found} views kept, {sim.poses_tried} poses tried, "
             f"{sim.time_s:.1f} s"]
    for m in he.METHODS:
        closed = he.transform_error(he.solve_closed_form(sim.T_base_tool, sim.T_camera_marker, m)[0],
                                    sim.T_base_camera_true)
        ref = he.transform_error(he.calibrate(sim.T_base_tool, sim.T_camera_marker, m).T_base_camera,
                                 sim.T_base_camera_true)
        lines.append(f"  {m:10s} closed form {closed[0]:5.2f} mm {closed[1]:.3f} deg | "
                     f"refined {ref[0]:5.2f} mm {ref[1]:.3f} deg")
        assert ref[0] <= 2.0 and ref[1] <= 0.2
    print("\n".join(lines))
    assert sim.position_error_mm <= 2.0 and sim.rotation_error_deg <= 0.2
    assert he.transform_error(sim.T_base_camera, sim.T_base_camera_true)[0] == sim.position_error_mm
    # Outliers are views beyond 3x the median residual, a bound that tightens as the frames get cleaner
    # (16 of 20 kept on ray-cast frames, 12 on rendered ones, 0.35 / 0.33 mm): at least half are kept,
    # and every view rejected was localized worse than the median kept one.
    assert sim.views_found == 20 and sim.views_used >= 10
    assert cal.residual_mm.shape == (sim.views_found,) and np.median(cal.residual_mm) < 1.0
    loc = np.array([he.transform_error(b, t) for b, t in zip(sim.T_camera_marker, sim.T_camera_marker_true,
                                                             strict=True)])
    assert np.median(loc[:, 0]) < 2.0 and np.median(loc[:, 1]) < 0.5
    kept = cal.inliers
    assert loc[~kept, 0].min() > np.median(loc[kept, 0])


def test_same_seed_gives_a_bit_identical_calibration_with_dh_and_encoder_errors():
    # Few views, yet enough inliers for the joint hand-eye + DH fit (28 unknowns: at least 10 views).
    setup = CalibrationSetup(seed=3, views=14)
    a, b = simulate_calibration(setup), simulate_calibration(setup)
    assert a.calibration.method == "shah+dh" and len(a.q) == 14
    np.testing.assert_array_equal(a.T_base_camera, b.T_base_camera)
    np.testing.assert_array_equal(a.T_camera_marker, b.T_camera_marker)
    np.testing.assert_array_equal(a.arm.a, b.arm.a)
    assert a.position_error_mm == b.position_error_mm
    assert a.observable_error_mm == b.observable_error_mm


def test_the_floor_under_the_marker_is_removed_and_the_marker_kept():
    from coopkin.vision.handeye_sim import floor_pixels

    rng = np.random.default_rng(0)
    up = np.array([0.0, -np.sin(0.5), -np.cos(0.5)])  # a camera looking down 30 deg (y down, z ahead)
    e1 = np.array([1.0, 0.0, 0.0])
    e2 = np.cross(up, e1)
    floor = rng.uniform(-0.25, 0.25, (4000, 2)) @ np.array([e1, e2]) + [0.0, 0.0, 1.3]
    floor += rng.normal(0, 0.001, floor.shape) * up  # 1 mm depth noise
    marker = rng.uniform(-0.08, 0.08, (2000, 3)) + [0.0, 0.0, 1.3] + 0.12 * up
    pts = np.concatenate([floor, marker])[:, None, :]
    drop = floor_pixels(pts, np.ones(pts.shape[:2], bool), up)[:, 0]
    assert drop[:4000].mean() > 0.99 and drop[4000:].mean() < 0.02
    alone = marker[:, None, :]  # no floor in view: nothing is taken for one
    assert not floor_pixels(alone, np.ones(alone.shape[:2], bool), up).any()
