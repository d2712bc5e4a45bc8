import mujoco
import numpy as np
import pytest

from coopkin.errors import ConfigError, PeriodError, SafetyStop
from coopkin.experiments.common import start_configuration
from coopkin.kinematics import forward_kinematics, ur5_document
from coopkin.kinematics.presets import PRESETS, preset, ratings
from coopkin.robots.sim import SimArm, SimWorld, make_sim_arm
from coopkin.sim.arm_mjcf import single_arm_spec
from coopkin.sim.inertia import PUBLISHED, inertia_for

rng = np.random.default_rng(11)


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_mujoco_tool_frame_equals_dh_forward_kinematics(name):
    model = preset(name)
    world = SimWorld(single_arm_spec(model))
    arm = SimArm(world, model)
    for _ in range(50):
        q = rng.uniform(-2 * np.pi, 2 * np.pi, 6)
        arm.set_configuration(q)
        T_sim = arm.read_state().T_base_tcp
        T_dh = forward_kinematics(model, q)
        assert np.abs(T_sim - T_dh).max() < 1e-6


def test_mujoco_arm_follows_perturbed_dh_including_joint_offsets():
    """An arm as built (DH lengths, twists and joint offsets all off, as the hand-eye routine's
    simulated arm is) is simulated with the same kinematics its DH table gives."""
    from coopkin.vision.handeye_sim import perturbed_arm

    model = perturbed_arm(preset("ur5"), (0.001, np.radians(0.1)), np.random.default_rng(3))
    assert np.abs(model.theta_offset).max() > np.radians(0.01)
    world = SimWorld(single_arm_spec(model))
    arm = SimArm(world, model)
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, 6)
        arm.set_configuration(q)
        assert np.abs(arm.read_state().T_base_tcp - forward_kinematics(model, q)).max() < 1e-6


def test_model_compiles_steps_without_warnings_and_has_published_masses():
    m = ur5_document()
    arm = make_sim_arm(m, start_configuration(m))
    mj = arm.world.mj_model
    masses = [mj.body(f"link{j + 1}").mass[0] for j in range(6)]
    np.testing.assert_allclose(masses, [li.mass for li in inertia_for("ur5_document")])
    assert mj.opt.timestep <= 0.002
    for _ in range(250):
        arm.command_velocity(np.zeros(6))
        arm.wait_period()
    assert all(w.number == 0 for w in arm.world.mj_data.warning)


def test_gravity_compensated_arm_holds_still():
    m = ur5_document()
    q0 = start_configuration(m)
    arm = make_sim_arm(m, q0)
    for _ in range(250):  # 2 s
        arm.command_velocity(np.zeros(6))
        arm.wait_period()
    assert np.abs(arm.read_state().q - q0).max() < 1e-4


def test_velocity_servo_tracks_a_constant_command():
    m = ur5_document()
    arm = make_sim_arm(m, start_configuration(m))
    cmd = np.array([0.2, -0.1, 0.15, 0.3, -0.2, 0.4])
    speeds = []
    for _ in range(125):  # 1 s
        arm.command_velocity(cmd)
        arm.wait_period()
        speeds.append(arm.read_state().qd)
    speeds = np.array(speeds)
    np.testing.assert_allclose(speeds[-25:].mean(axis=0), cmd, atol=2e-3)
    # Finite bandwidth: the first period does not reach the command yet.
    assert np.all(np.abs(speeds[0]) < np.abs(cmd))


def test_watchdog_stops_a_silent_client():
    m = ur5_document()
    arm = make_sim_arm(m, start_configuration(m))
    arm.command_velocity(np.full(6, 0.2))
    for _ in range(60):
        arm.wait_period()
    assert arm.watchdog_trips == 1
    assert np.abs(arm.read_state().qd).max() < 1e-3


def test_bad_commands_stop_the_arm():
    m = ur5_document()
    arm = make_sim_arm(m, start_configuration(m))
    arm.command_velocity(np.full(6, 0.2))
    arm.wait_period()
    with pytest.raises(SafetyStop, match="non-finite"):
        arm.command_velocity([0, 0, np.nan, 0, 0, 0])
    assert np.all(arm.world.mj_data.ctrl == 0)
    with pytest.raises(SafetyStop, match="exceeds the limit"):
        arm.command_velocity([0, 0, 4.0, 0, 0, 0])
    with pytest.raises(ConfigError, match="shape"):
        arm.command_velocity([0, 0])


def test_periods():
    m = ur5_document()
    assert make_sim_arm(m, start_configuration(m), period=0.002).period == 0.002
    with pytest.raises(PeriodError, match="whole multiple"):
        make_sim_arm(m, start_configuration(m), period=0.005)
    with pytest.raises(PeriodError, match="exceeds"):
        make_sim_arm(m, start_configuration(m), period=0.008, timestep=0.004)
    with pytest.raises(ConfigError, match="outside the joint limits"):
        make_sim_arm(m, np.full(6, 7.0))


def test_ideal_joints_integrate_exactly():
    m = ur5_document()
    q0 = start_configuration(m)
    arm = make_sim_arm(m, q0, ideal_joints=True, check_speed_limits=False)
    cmd = np.array([0.1, 0.2, -0.3, 0.4, 10.0, -0.6])
    for _ in range(10):
        arm.command_velocity(cmd)
        arm.wait_period()
    np.testing.assert_allclose(arm.read_state().q, q0 + 10 * 0.008 * cmd, atol=1e-12)
    assert isinstance(arm.world.mj_model, mujoco.MjModel)


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_every_preset_has_published_masses_and_holds_still_under_gravity(name):
    """Each preset's links carry UR's published masses; the gravity-compensated arm holds its pose
    with no MuJoCo warning, and the gravity torques it needs are within the rated joint torques."""
    model = preset(name)
    q0 = np.array([0.3, -1.2, 1.4, -1.6, -1.57, 0.2])
    arm = make_sim_arm(model, q0)
    mj, d = arm.world.mj_model, arm.world.mj_data
    masses = [mj.body(f"link{j + 1}").mass[0] for j in range(6)]
    np.testing.assert_allclose(masses, PUBLISHED[name].masses)
    for _ in range(125):
        arm.command_velocity(np.zeros(6))
        arm.wait_period()
    assert all(w.number == 0 for w in d.warning)
    assert np.abs(arm.read_state().q - q0).max() < 1e-4
    gravity = np.abs(d.qfrc_gravcomp[:6])
    assert gravity[1] > 5.0  # the shoulder carries the arm
    assert np.all(gravity < np.asarray(ratings(name).torque))


def test_unknown_preset_is_refused_with_the_choices():
    with pytest.raises(ConfigError, match=r"unknown arm preset 'ur7'.*ur10e.*ur16e"):
        preset("ur7")
