"""UR's external_control.urscript (the ROS 2 driver's program, client library 1.9.0, unmodified),
rendered as the driver renders it and sent to ursim's primary interface: it connects back to the
reverse / trajectory / script-command servers of tests/urcl_servers.py and follows streamed joint
positions (servoj), joint velocities (speedj), a forwarded trajectory and script commands (payload,
tool voltage, force mode)."""

from __future__ import annotations

import socket
import time

import numpy as np
import pytest
from urcl_render import render
from urcl_servers import (
    END_FORCE_MODE,
    MODE_SERVOJ,
    MODE_SPEEDJ,
    MODE_STOPPED,
    SET_PAYLOAD,
    SET_TOOL_VOLTAGE,
    START_FORCE_MODE,
    TRAJECTORY_RESULT_SUCCESS,
    ExternalControlServers,
)

from coopkin.ursim.controller import RuntimeState
from coopkin.ursim.main import serve

#: Simulated controllers on the wall clock: run alone, after the other tests (scripts/test.sh).
pytestmark = pytest.mark.realtime


Q_HOME = [0.0, -1.571, 1.571, -1.571, -1.571, 0.0]


def wait_for(c, predicate, what: str, timeout: float = 10.0) -> None:
    """Wait (bounded) for ``predicate()``; the failure shows the controller's messages."""
    end = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < end, f"timed out waiting for {what}: {c.messages[-8:]}, {c.last_error}"
        time.sleep(0.01)


def send_program(address: str, port: int, text: str) -> None:
    """Send a program to the primary interface as a driver does, reading the state packages it streams
    (a client that closes with them unread resets the connection, and the program may be lost)."""
    with socket.create_connection((address, port), timeout=5) as s:
        s.sendall(text.encode())
        s.shutdown(socket.SHUT_WR)
        end = time.monotonic() + 10.0
        while s.recv(65536) and time.monotonic() < end:
            pass


def at_rest(c) -> bool:
    return max(abs(v) for v in (*c.snapshot["actual_qd"], *c.snapshot["target_qd"])) < 1e-6


@pytest.mark.parametrize(("series", "address"), [(3, "127.0.8.13"), (5, "127.0.8.15")],
                         ids=["cb3", "e-series"])
def test_external_control_follows_servoj_speedj_and_a_forwarded_trajectory(series, address):
    with serve(address, series, q0=Q_HOME) as sim:
        c = sim.controller
        servers = ExternalControlServers(period=c.period)
        try:
            program = render("127.0.0.1", servers.reverse.port, servers.trajectory.port,
                             servers.script_command.port)
            send_program(address, sim.ports["primary"], program)
            wait_for(c, lambda: "ExternalControl: External control active" in c.messages, "the script")
            servers.connect()
            assert c.program_name == "externalControl" and c.last_error is None

            # streamed joint positions: a ramp on joints 1 and 6, then held
            start = np.array(c.snapshot["actual_q"])
            for k in range(1, 101):
                target = start + 0.002 * min(k, 60) * np.array([1, 0, 0, 0, 0, -1])
                servers.command(MODE_SERVOJ, target)
                time.sleep(c.period)
            wait_for(c, lambda: at_rest(c), "rest after servoj")
            np.testing.assert_allclose(c.snapshot["actual_q"], target, atol=1e-3)

            # streamed joint velocities
            qd = [0.0, 0.0, 0.0, 0.0, 0.1, 0.0]
            servers.command(MODE_SPEEDJ, qd)
            wait_for(c, lambda: np.allclose(c.snapshot["target_qd"], qd, atol=1e-9), "speedj")
            servers.command(MODE_SPEEDJ, [0.0] * 6)
            wait_for(c, lambda: at_rest(c), "rest after speedj")

            # a forwarded trajectory of two joint points, 1 s each
            q_a = np.array(Q_HOME) + [0.1, -0.1, 0.1, 0.0, 0.0, 0.1]
            q_b = np.array(Q_HOME) + [-0.1, 0.05, 0.0, 0.1, 0.0, 0.0]
            result = servers.forward_trajectory([(q_a, 1.0), (q_b, 1.0)])
            assert result == TRAJECTORY_RESULT_SUCCESS, c.messages
            wait_for(c, lambda: at_rest(c), "rest after the trajectory")
            np.testing.assert_allclose(c.snapshot["actual_q"], q_b, atol=1e-3)
            # and back along two cubic spline points (speedj along the spline, at rest at the end)
            result = servers.forward_trajectory([(q_a, 1.0), (Q_HOME, 1.0)], spline=True)
            assert result == TRAJECTORY_RESULT_SUCCESS, c.messages
            wait_for(c, lambda: at_rest(c), "rest after the spline")
            np.testing.assert_allclose(c.snapshot["actual_q"], Q_HOME, atol=1e-3)

            # script commands: payload, tool voltage, force mode (z compliant) and its end
            servers.send_script_command(SET_PAYLOAD, [2.5, 0.0, 0.0, 0.05])
            servers.send_script_command(SET_TOOL_VOLTAGE, [24])
            wait_for(c, lambda: c.snapshot["payload"] == 2.5 and c.snapshot["tool_output_voltage"] == 24,
                     "payload and tool voltage")
            assert c.snapshot["payload_cog"] == pytest.approx((0.0, 0.0, 0.05))
            z0 = c.snapshot["actual_TCP_pose"][2]
            servers.send_script_command(START_FORCE_MODE, [0] * 6 + [0, 0, 1, 0, 0, 0] + [0] * 6 + [2]
                                        + [0.1, 0.1, 0.1, 1.0, 1.0, 1.0] + [0.025, 0.5])
            wait_for(c, lambda: c.arm.force is not None, "force mode")
            c.call(lambda: c.apply_tcp_wrench([0.0, 0.0, 10.0, 0.0, 0.0, 0.0]))
            wait_for(c, lambda: c.snapshot["actual_TCP_pose"][2] - z0 > 0.005, "the tool to yield")
            c.call(lambda: c.apply_tcp_wrench([0.0] * 6))
            servers.send_script_command(END_FORCE_MODE, [])
            wait_for(c, lambda: c.arm.force is None, "the end of force mode")

            servers.command(MODE_STOPPED)
            wait_for(c, lambda: c.runtime_state is RuntimeState.STOPPED, "the script to end")
            assert "ExternalControl: All threads ended" in c.messages and c.last_error is None
        finally:
            servers.close()
