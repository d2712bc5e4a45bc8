"""ur_rtde 1.6.5 (pip, unmodified) drives ursim: RTDEControlInterface uploads its own control script
(CB3 and e-Series variants), and every motion is read back through RTDEReceiveInterface, each
interface in its own process, as against a robot."""

from __future__ import annotations

import importlib.util
import threading
import time

import numpy as np
import pytest
from ur_rtde_peers import Peer, PeerError

from coopkin.kinematics import kinematics
from coopkin.spatial import pose_to_urpose
from coopkin.ursim.main import serve

#: Simulated controllers on the wall clock: run alone, after the other tests (scripts/test.sh).
pytestmark = [pytest.mark.realtime,
              pytest.mark.skipif(importlib.util.find_spec("rtde_control") is None,
                                 reason="ur_rtde is not installed (pip install ur-rtde)")]

Q_HOME = [0.0, -1.571, 1.571, -1.571, -1.571, 0.0]


@pytest.fixture(scope="module", params=[(3, "127.0.8.3"), (5, "127.0.8.5")], ids=["cb3", "e-series"])
def cell(request):
    """One ursim per generation, with a control and a receive interface (separate processes)."""
    series, address = request.param
    with serve(address, series, q0=Q_HOME) as sim:
        control = Peer("control", address)
        receive = Peer("receive", address)
        try:
            yield sim, control, receive
        finally:
            control.close()
            receive.close()


def settle(receive: Peer, period: float, cycles: int = 3, timeout: float = 5.0) -> None:
    """Wait until the arm has been at rest for ``cycles`` controller cycles (bounded)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if max(abs(v) for v in receive.call("getActualQd")) < 1e-6:
            time.sleep(cycles * period)
            if max(abs(v) for v in receive.call("getActualQd")) < 1e-6:
                return
        time.sleep(period)
    raise AssertionError("the arm did not come to rest")


def wait_controller_time(receive: Peer, seconds: float, timeout: float = 10.0) -> None:
    """Wait until the controller's clock (RTDE timestamp) advanced ``seconds`` (bounded in wall time)."""
    start, end = receive.call("getTimestamp"), time.monotonic() + timeout
    while receive.call("getTimestamp") - start < seconds:
        assert time.monotonic() < end, "the controller clock stalled"
        time.sleep(0.02)


def test_constructor_uploads_the_script_and_it_runs(cell):
    sim, control, receive = cell
    assert control.call("isProgramRunning") is True
    assert sim.controller.program_name == "rtde_control"
    assert receive.call("getRobotMode") == 7 and receive.call("getSafetyMode") == 1


def test_movej_and_movel_reach_their_targets(cell):
    sim, control, receive = cell
    q1 = [0.2, -1.4, 1.5, -1.7, -1.5, 0.3]
    assert control.call("moveJ", q1, 1.0, 2.0) is True
    settle(receive, sim.controller.period)
    np.testing.assert_allclose(receive.call("getActualQ"), q1, atol=1e-3)
    start = np.array(receive.call("getActualTCPPose"))
    goal = start + [0.05, -0.03, 0.04, 0, 0, 0]
    assert control.call("moveL", goal.tolist(), 0.2, 1.0) is True
    settle(receive, sim.controller.period)
    np.testing.assert_allclose(receive.call("getActualTCPPose")[:3], goal[:3], atol=1e-3)
    np.testing.assert_allclose(receive.call("getActualTCPPose")[3:], goal[3:], atol=1e-3)


def test_speedj_and_speedl_move_at_the_commanded_speeds_and_stop(cell):
    sim, control, receive = cell
    control.call("moveJ", Q_HOME, 1.0, 2.0)
    qd = [0.1, 0.0, 0.0, 0.0, 0.0, -0.1]
    assert control.call("speedJ", qd, 1.0, 0.0) is True
    time.sleep(0.3)
    np.testing.assert_allclose(receive.call("getTargetQd"), qd, atol=1e-9)
    assert control.call("speedStop", 2.0) is True
    settle(receive, sim.controller.period)
    xd = [0.0, 0.0, 0.05, 0.0, 0.0, 0.0]
    assert control.call("speedL", xd, 0.5, 0.0) is True
    time.sleep(0.3)
    # one period's change of the Jacobian: J(q_k+1) qd_k differs from the commanded twist by ~1e-4
    np.testing.assert_allclose(receive.call("getTargetTCPSpeed"), xd, atol=2e-4)
    assert control.call("speedStop", 1.0) is True
    settle(receive, sim.controller.period)


def test_servoj_and_servol_follow_a_streamed_target(cell):
    sim, control, receive = cell
    control.call("moveJ", Q_HOME, 1.0, 2.0)
    q = np.array(receive.call("getActualQ"))
    dt = sim.controller.period
    for k in range(1, 101):  # a 0.1 rad ramp, then the last target held
        target = q + [0.002 * min(k, 50), 0, 0, 0, 0, -0.002 * min(k, 50)]
        control.call("servoJ", target.tolist(), 0.0, 0.0, dt, 0.1, 300)
        time.sleep(dt)
    settle(receive, dt)
    np.testing.assert_allclose(receive.call("getActualQ"), target, atol=1e-3)
    control.call("servoStop", 10.0)
    pose = np.array(receive.call("getActualTCPPose"))
    for k in range(1, 101):  # 20 mm up
        goal = pose + [0.0, 0.0, 0.0004 * min(k, 50), 0, 0, 0]
        control.call("servoL", goal.tolist(), 0.0, 0.0, dt, 0.1, 300)
        time.sleep(dt)
    settle(receive, dt)
    np.testing.assert_allclose(receive.call("getActualTCPPose"), goal, atol=1e-3)
    control.call("servoStop", 10.0)


def test_stopj_and_stopl_end_asynchronous_moves_early(cell):
    sim, control, receive = cell
    control.call("moveJ", Q_HOME, 1.0, 2.0)
    far = [1.2, -1.571, 1.571, -1.571, -1.571, 0.0]
    assert control.call("moveJ", far, 0.5, 1.0, True) is True  # asynchronous
    time.sleep(0.5)
    control.call("stopJ", 2.0)  # void in ur_rtde 1.6
    settle(receive, sim.controller.period)
    assert 0.0 < receive.call("getActualQ")[0] < 1.1
    start = np.array(receive.call("getActualTCPPose"))
    assert control.call("moveL", (start + [0, 0, 0.2, 0, 0, 0]).tolist(), 0.05, 0.5, True) is True
    time.sleep(0.5)
    control.call("stopL", 1.0)
    settle(receive, sim.controller.period)
    assert 0.0 < receive.call("getActualTCPPose")[2] - start[2] < 0.15


def test_inverse_kinematics_and_flange_pose_match_the_model(cell):
    sim, control, receive = cell
    model = sim.controller.model
    q_near = [0.1, -1.5, 1.6, -1.6, -1.5, 0.1]
    pose = pose_to_urpose(kinematics(model, [0.15, -1.45, 1.55, -1.65, -1.55, 0.12]).T_base_tool)
    q = control.call("getInverseKinematics", pose.tolist(), q_near, 1e-10, 1e-10)
    np.testing.assert_allclose(pose_to_urpose(kinematics(model, q).T_base_tool), pose, atol=1e-9)
    np.testing.assert_allclose(q, [0.15, -1.45, 1.55, -1.65, -1.55, 0.12], atol=1e-6)  # the one near q_near
    # ur_rtde 1.6.5 reads the flange pose from the output registers without waiting for the script:
    # the value the script wrote for the previous call (as against a real controller).
    control.call("getActualToolFlangePose")
    time.sleep(0.2)  # the script answers within a cycle or two; 0.2 s leaves room on a loaded machine
    flange = control.call("getActualToolFlangePose")
    expected = pose_to_urpose(kinematics(model.with_tool(np.eye(4)), receive.call("getActualQ")).T_base_tool)
    np.testing.assert_allclose(flange, expected, atol=1e-6)


def test_force_mode_yields_to_a_force_applied_in_the_simulation(cell):
    sim, control, receive = cell
    c = sim.controller
    control.call("moveJ", Q_HOME, 1.0, 2.0)
    settle(receive, c.period)
    start = np.array(receive.call("getActualTCPPose"))
    # z compliant (base frame), zero wrench, 0.1 m/s limit
    assert control.call("forceMode", [0.0] * 6, [0, 0, 1, 0, 0, 0], [0.0] * 6, 2, [0.1, 0.1, 0.1, 1, 1, 1])
    time.sleep(0.2)
    np.testing.assert_allclose(receive.call("getActualTCPPose"), start, atol=1e-4)  # no force: it stays
    c.call(lambda: c.apply_tcp_wrench([4.0, 0.0, 10.0, 0.0, 0.0, 0.0]))  # 10 N up, 4 N along x
    wait_controller_time(receive, 0.5)
    moved = np.array(receive.call("getActualTCPPose")) - start
    c.call(lambda: c.apply_tcp_wrench([0.0] * 6))
    assert control.call("forceModeStop") is True
    assert moved[2] > 0.01  # the compliant axis yields to the push
    np.testing.assert_allclose(moved[[0, 1]], 0.0, atol=1e-4)  # the others hold
    np.testing.assert_allclose(receive.call("getActualTCPForce")[:3], [0.0] * 3, atol=1e-9)


def test_a_blended_movel_path_passes_its_waypoint_without_stopping(cell):
    sim, control, receive = cell
    assert control.call("moveJ", Q_HOME, 1.0, 2.0) is True
    settle(receive, sim.controller.period)
    start = np.array(receive.call("getActualTCPPose"))
    via, goal = start + [0.1, 0, 0, 0, 0, 0], start + [0.1, 0.1, 0, 0, 0, 0]
    samples: dict[float, tuple[float, ...]] = {}
    done = threading.Event()

    def sample() -> None:  # the simulation's own state, every cycle (scoring only)
        while not done.is_set():
            snapshot = sim.controller.snapshot
            samples[snapshot["timestamp"]] = snapshot["actual_TCP_pose"][:3]
            time.sleep(sim.controller.period / 4)

    sampler = threading.Thread(target=sample)
    sampler.start()
    try:
        path = [[*via.tolist(), 0.1, 1.0, 0.03], [*goal.tolist(), 0.1, 1.0, 0.0]]  # ... v, a, blend
        assert control.call("moveL", path) is True
        settle(receive, sim.controller.period)
    finally:
        done.set()
        sampler.join()
    t = np.array(sorted(samples))
    p = np.array([samples[k] for k in t])
    d = np.linalg.norm(p - via[:3], axis=1)
    k = int(np.argmin(d))
    speed = np.linalg.norm(np.diff(p, axis=0), axis=1) / np.diff(t)
    assert d[k] < 0.03  # within the blend radius of the waypoint
    assert speed[max(k - 10, 0):k + 10].min() > 0.05  # and it does not stop there
    np.testing.assert_allclose(receive.call("getActualTCPPose")[:3], goal[:3], atol=1e-3)


def test_reconnect_uploads_the_script_again(cell):
    sim, control, receive = cell
    control.call("disconnect")
    assert control.call("isConnected") is False
    assert control.call("reconnect") is True
    assert control.call("isProgramRunning") is True
    q1 = [0.1, -1.5, 1.5, -1.6, -1.6, 0.1]
    assert control.call("moveJ", q1, 1.0, 2.0) is True
    settle(receive, sim.controller.period)
    np.testing.assert_allclose(receive.call("getActualQ"), q1, atol=1e-3)
    with pytest.raises(PeerError):
        control.call("no_such_method")
