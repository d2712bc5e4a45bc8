"""The UR backend against the protocol-level simulated controller on loopback addresses."""

import contextlib
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
from sockets import ursim_process

from coopkin.errors import CoopkinError
from coopkin.experiments import strategies
from coopkin.experiments.common import start_configuration
from coopkin.kinematics import ur5_document
from coopkin.robots.ur import URControl, URRobot, upload_script
from coopkin.ur.client import ConnectionLost, RTDEClient
from coopkin.ur.control_script import STALE_CYCLES
from coopkin.ursim.main import serve

#: Simulated controllers on the wall clock: run alone, after the other tests (scripts/test.sh).
pytestmark = pytest.mark.realtime


@pytest.fixture(scope="module")
def model():
    return ur5_document()


def test_strategies_over_ur_match_the_simulation(model, tmp_path):
    sim_metrics = strategies.run(model, tmp_path / "sim", laws=("PFF",))
    q0 = " ".join(f"{q:.9f}" for q in start_configuration(model) + 0.03)
    with ursim_process("127.0.0.51", "--arm", "ur5_document", "--q0", q0):
        ur_metrics = strategies.run(model, tmp_path / "ur", backend="ur", host="127.0.0.51", laws=("PFF",))
    a, b = sim_metrics["PFF"], ur_metrics["PFF"]
    assert b["stopped"] == ""
    for key in ("steady_error_mm", "peak_error_mm", "rms_error_mm"):
        assert abs(a[key] - b[key]) < 0.5, (key, a[key], b[key])


def test_killed_client_stops_the_arm_within_the_watchdog_period(model):
    """A dead PC: its last speed goes stale after STALE_CYCLES cycles and the arm decelerates (timed
    on the controller's own clock, from an RTDE recorder); the RTDE watchdog (0.1 s) ends the program."""
    client = textwrap.dedent("""
        import numpy as np, sys, time
        from coopkin.kinematics import ur5_document
        from coopkin.robots.ur import URRobot
        r = URRobot(ur5_document(), "127.0.0.52", period=0.008)
        print("ready", flush=True)
        while True:
            r.command_velocity(np.array([0.3, 0, 0, 0, 0, 0]))
            r.wait_period()
    """)
    with serve("127.0.0.52", 3, arm="ur5_document", q0=start_configuration(model)) as sim:
        recorder = RTDEClient("127.0.0.52", ("timestamp", "actual_qd", "output_int_register_24"),
                              frequency_hz=125).connect()
        rows: list[tuple[float, float, int]] = []
        recorder.on_data.append(lambda v, _: rows.append((v["timestamp"], v["actual_qd"][0],
                                                          v["output_int_register_24"])))
        proc = subprocess.Popen([sys.executable, "-c", client], stdout=subprocess.PIPE, text=True)
        try:
            assert proc.stdout.readline().strip() == "ready"
            time.sleep(0.5)
            assert abs(sim.controller.snapshot["actual_qd"][0] - 0.3) < 0.02
            proc.kill()
            killed = time.perf_counter()
            proc.wait(timeout=5)
            stopped = None
            while time.perf_counter() - killed < 2.0:
                if abs(sim.controller.snapshot["actual_qd"][0]) < 1e-3:
                    stopped = time.perf_counter() - killed
                    break
                time.sleep(0.002)
        finally:
            proc.kill()
            recorder.close()
        assert stopped is not None and stopped < 0.5
        t, qd, echo = (np.array(c) for c in zip(*rows, strict=True))
        last_command = t[np.argmax(echo == echo.max())]  # the cycle that applied the last command
        slowing = t[(t > last_command) & (qd < 0.25)][0]
        # Stale STALE_CYCLES cycles after the last command, decelerating in the next one.
        assert round((slowing - last_command) / 0.008) <= STALE_CYCLES + 2, (slowing - last_command)
        deadline = time.perf_counter() + 1.0
        while not any("watchdog" in m for m in sim.controller.messages) and time.perf_counter() < deadline:
            time.sleep(0.01)
        trips = [m for m in sim.controller.messages if "watchdog" in m]
        assert trips, "the RTDE watchdog never fired"
        assert float(trips[-1].split("for ")[1].split(" s")[0]) <= 0.1 + 0.008


def test_second_client_claiming_the_registers_gets_in_use(model):
    with serve("127.0.0.53", 3, arm="ur5_document", q0=start_configuration(model)):
        first = URControl("127.0.0.53", 0.008)
        try:
            with pytest.raises(ConnectionLost, match="IN_USE"):
                URControl("127.0.0.53", 0.008)
        finally:
            first.close()


def test_dropped_connection_is_reported_and_commands_refused(model):
    sim = serve("127.0.0.54", 3, arm="ur5_document", q0=start_configuration(model))
    robot = URRobot(model, "127.0.0.54", period=0.008)
    robot.command_velocity(np.zeros(6))
    sim.close()
    time.sleep(0.3)
    for _ in range(2):
        with pytest.raises(CoopkinError):
            robot.command_velocity(np.zeros(6))
            robot.wait_period()
    assert not robot.receive.rtde.connected


def test_program_with_a_syntax_error_is_reported_with_its_line(model):
    with serve("127.0.0.55", 3, arm="ur5_document", q0=start_configuration(model)) as sim:
        upload_script("127.0.0.55", "def bad():\n  x = 1\n  if x ==:\n    sync()\n  end\nend\n")
        deadline = time.monotonic() + 2.0
        while sim.controller.last_error is None and time.monotonic() < deadline:
            time.sleep(0.01)
        assert sim.controller.last_error is not None
        assert "syntax_error_on_line: 3" in sim.controller.last_error


def test_two_arms_carry_over_rtde_and_the_speedj_hold_lag(model, tmp_path):
    from coopkin.experiments import dual_arm, dual_arm_ur

    short = dual_arm.RunSpec("short", "short lift", 0.0, 0.05, 0.0)
    fixed = dual_arm_ur.run_network(model, tmp_path / "fix", short, ("127.0.0.56", "127.0.0.57"))
    assert not fixed["dropped"] and fixed["stopped"] == ""
    assert fixed["object_position_peak_mm"] < 5.0 and fixed["relative_tcp_drift_mm"] < 1.0
    for lat in fixed["command_latency"].values():
        assert lat["samples"] > 100 and lat["median_s"] < 0.05
    held = dual_arm_ur.run_network(model, tmp_path / "hold", short, ("127.0.0.58", "127.0.0.59"),
                                   speedj_hold=0.072)
    peak = max(fixed["arm_tracking_error_peak_mm"].values())
    assert max(held["arm_tracking_error_peak_mm"].values()) > peak


def test_servoj_streaming_follows_a_moving_target(model):
    q0 = start_configuration(model)
    with serve("127.0.0.60", 3, arm="ur5_document", q0=q0):
        robot = URRobot(model, "127.0.0.60", period=0.008)
        try:
            reach = 0.0
            for k in range(250):
                target = q0 + np.array([0.2 * np.sin(2 * np.pi * 0.5 * k * 0.008), 0, 0, 0, 0, 0])
                robot.servoj(target, lookahead_time=0.05, gain=500)
                robot.wait_period()
                reach = max(reach, robot.read_state().q[0] - q0[0])
            # servoj lags a ramp by about lookahead x speed (0.05 s x 0.63 rad/s here).
            err = abs(robot.read_state().q[0] - target[0])
            assert reach > 0.15 and err < 0.05 + 0.02
            with pytest.raises(CoopkinError, match="lookahead"):
                robot.servoj(q0, lookahead_time=1.0)
        finally:
            robot.close()


def test_client_survives_random_and_truncated_packets():
    import socket
    import threading

    from coopkin.ur import rtde
    from coopkin.ur.client import RTDEClient
    from coopkin.ur.rtde_framing import PacketReader

    rng = np.random.default_rng(0)
    srv = socket.socket()
    srv.bind(("127.0.0.61", 0))
    srv.listen(1)
    port = srv.getsockname()[1]

    def fake_controller() -> None:
        conn, _ = srv.accept()
        reader = PacketReader()
        P = rtde.PackageType
        replies = {P.REQUEST_PROTOCOL_VERSION: rtde.encode_protocol_version_reply(True),
                   P.GET_URCONTROL_VERSION: rtde.encode_urcontrol_version_reply((3, 15, 7, 1)),
                   P.CONTROL_PACKAGE_SETUP_OUTPUTS: rtde.encode_setup_outputs_reply(1, ["DOUBLE"]),
                   P.CONTROL_PACKAGE_START: rtde.encode_start_reply(True)}
        done = False
        while not done:
            reader.feed(conn.recv(4096))
            for pkt in reader:
                conn.sendall(replies[pkt.package_type])
                done = pkt.package_type == rtde.PackageType.CONTROL_PACKAGE_START
        blobs = []
        for _ in range(10_000):
            good = rtde.encode_packet(rtde.PackageType.DATA_PACKAGE, b"\x01" + rng.bytes(8))
            blobs.append(good[: rng.integers(0, len(good) + 1)] if rng.random() < 0.5 else rng.bytes(12))
        with contextlib.suppress(OSError):
            conn.sendall(b"".join(blobs))
        conn.close()

    t = threading.Thread(target=fake_controller, daemon=True)
    t.start()
    client = RTDEClient("127.0.0.61", ["timestamp"], frequency_hz=125, port=port).connect()
    with pytest.raises(ConnectionLost):
        for _ in range(20_000):
            client.wait_next(-1, timeout_s=2.0)
            client.wait_next(client._count, timeout_s=2.0)
    assert not client.connected
    client.close()
    t.join(timeout=5)
    srv.close()


def _median_latency_cycles(model, address: str, delay_cycles: int) -> float:
    with serve(address, 3, arm="ur5_document", q0=start_configuration(model)) as sim:
        sim.controller.input_delay_cycles = delay_cycles
        robot = URRobot(model, address, period=0.008)
        try:
            robot.control.latencies_s.clear()
            for _ in range(150):
                robot.command_velocity(np.zeros(6))
                robot.wait_period()
            lat = robot.command_latency_s()
        finally:
            robot.close()
    assert lat["samples"] > 100
    return lat["median_s"] / 0.008


def test_command_latency_is_timed_at_echo_arrival_and_reads_an_injected_3_cycle_delay(model):
    base = _median_latency_cycles(model, "127.0.0.61", 0)
    delayed = _median_latency_cycles(model, "127.0.0.62", 3)
    assert 0.0 < base < 1.5  # applied on the next cycle, echoed in the same one
    assert abs((delayed - base) - 3.0) <= 0.5, (base, delayed)
