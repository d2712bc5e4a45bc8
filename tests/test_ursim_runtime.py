"""The URScript built-ins on the simulated controller: pose maths, kinematics, IO and settings seen in
the RTDE state, sockets (loopback only), protective stops, and pathological scripts."""

from __future__ import annotations

import logging
import socket
import threading
import time

import numpy as np
import pytest

from coopkin.kinematics import ik_ur_all, kinematics, preset
from coopkin.spatial import pose_to_urpose, urpose_to_pose
from coopkin.ursim.controller import Controller, RuntimeState, SafetyMode
from coopkin.ursim.main import serve

#: Simulated controllers on the wall clock: run alone, after the other tests (scripts/test.sh).
pytestmark = pytest.mark.realtime


Q_HOME = [0.0, -1.571, 1.571, -1.571, -1.571, 0.0]


def run(src: str, cycles: int = 200, series: int = 3) -> Controller:
    """Run ``src`` on an offline controller (stepped here, no clock) until it ends or ``cycles`` pass."""
    c = Controller(preset("ur5" if series == 3 else "ur5e"), Q_HOME, series)
    assert c.submit_program(src), c.last_error
    for _ in range(cycles):
        c.step()
        if c.runtime_state is RuntimeState.STOPPED and c.cycles > 1:
            break
    return c


def values(c: Controller, n: int) -> list[float]:
    return [c.snapshot[f"output_double_register_{i}"] for i in range(n)]


def T(pose) -> np.ndarray:
    return urpose_to_pose(pose)


# -- pose maths --------------------------------------------------------------------------------
P1, P2 = [0.2, -0.1, 0.3, 0.4, -0.2, 1.1], [0.05, 0.2, -0.1, -1.0, 0.3, 0.2]


@pytest.mark.parametrize(("expr", "expected"), [
    ("pose_trans(p1, p2)", lambda: pose_to_urpose(T(P1) @ T(P2))),
    ("pose_inv(p1)", lambda: pose_to_urpose(np.linalg.inv(T(P1)))),
    ("pose_add(p1, p2)", lambda: np.r_[np.add(P1[:3], P2[:3]),
                                        pose_to_urpose(T([0, 0, 0, *P1[3:]]) @ T([0, 0, 0, *P2[3:]]))[3:]]),
    ("pose_add(pose_sub(p1, p2), p2)", lambda: np.array(P1)),
    ("interpolate_pose(p1, p2, 0.0)", lambda: np.array(P1)),
    ("interpolate_pose(p1, p2, 1.0)", lambda: np.array(P2)),
])
def test_pose_maths_match_the_transforms(expr, expected):
    c = run(f"def f():\n  p1 = p{P1}\n  p2 = p{P2}\n  r = {expr}\n"
            + "".join(f"  write_output_float_register({i}, r[{i}])\n" for i in range(6)) + "end\n")
    np.testing.assert_allclose(values(c, 6), expected(), atol=1e-9)


def test_pose_dist_and_the_interpolated_midpoint():
    c = run(f"def f():\n  p1 = p{P1}\n  p2 = p{P2}\n  write_output_float_register(0, pose_dist(p1, p2))\n"
            "  m = interpolate_pose(p1, p2, 0.5)\n  write_output_float_register(1, pose_dist(p1, m))\n"
            "  write_output_float_register(2, point_dist(p1, p2))\nend\n")
    d, half, point = values(c, 3)
    angle = np.linalg.norm(pose_to_urpose(np.linalg.inv(T(P1)) @ T(P2))[3:])
    assert d == pytest.approx(max(point, angle)) and half == pytest.approx(d / 2)
    assert point == pytest.approx(np.linalg.norm(np.subtract(P1[:3], P2[:3])))


def test_get_inverse_kin_returns_the_solution_nearest_qnear():
    model = preset("ur5")
    q_true = np.array([0.3, -1.2, 1.4, -1.8, -1.5, 0.4])
    pose = pose_to_urpose(kinematics(model, q_true).T_base_tool)
    others = ik_ur_all(model, kinematics(model, q_true).T_base_tool, -q_true)
    q_other = others[0]
    assert np.abs(q_other - q_true).max() > 0.5  # a different solution (elbow/wrist flipped)
    src = (f"def f():\n  x = p{pose.tolist()}\n"
           f"  a = get_inverse_kin(x, qnear={q_true.tolist()})\n"
           f"  b = get_inverse_kin(x, qnear={(-q_true).tolist()})\n"
           + "".join(f"  write_output_float_register({i}, a[{i}])\n"
                     f"  write_output_float_register({i + 6}, b[{i}])\n"
                     for i in range(6))
           + "  write_output_integer_register(0, get_inverse_kin_has_solution(p[2, 0, 0, 0, 0, 0]))\nend\n")
    c = run(src)
    out = values(c, 12)
    np.testing.assert_allclose(out[:6], q_true, atol=1e-9)
    np.testing.assert_allclose(out[6:], q_other, atol=1e-9)
    assert c.snapshot["output_int_register_0"] == 0  # 2 m away: no solution


# -- IO, tool and payload in the RTDE state ----------------------------------------------------
def test_io_tcp_and_payload_settings_show_in_the_rtde_state():
    c = run("""def io():
  set_standard_digital_out(3, True)
  set_configurable_digital_out(1, True)
  set_tool_digital_out(1, True)
  set_standard_analog_out(0, 0.25)
  set_tool_voltage(24)
  set_payload(1.5, [0.0, 0.0, 0.05])
  set_tcp(p[0, 0, 0.1, 0, 0, 0])
  rtde_set_watchdog("input_int_register_0", 10, "PAUSE")
  if get_standard_digital_out(3) and not get_standard_digital_out(2):
    write_output_integer_register(0, 1)
  end
  sync()
end
""")
    s = c.snapshot
    assert c.last_error is None
    assert s["actual_digital_output_bits"] == (1 << 3) | (1 << 9) | (1 << 17)
    assert s["standard_analog_output0"] == 0.25 and s["tool_output_voltage"] == 24
    assert s["payload"] == 1.5 and s["payload_cog"] == (0.0, 0.0, 0.05)
    assert s["output_int_register_0"] == 1
    np.testing.assert_allclose(s["tcp_offset"], [0, 0, 0.1, 0, 0, 0])
    flange = kinematics(preset("ur5"), s["actual_q"]).T_base_tool
    np.testing.assert_allclose(s["actual_TCP_pose"][:3], (flange @ [0, 0, 0.1, 1])[:3], atol=1e-6)


def test_rtde_io_inputs_set_the_masked_outputs_only():
    c = run("def idle():\n  sync()\nend\n", cycles=2)
    c.apply_inputs({"standard_digital_output_mask": 0b0110, "standard_digital_output": 0b1111,
                    "standard_analog_output_mask": 0b10, "standard_analog_output_1": 0.7})
    c.step()
    assert c.snapshot["actual_digital_output_bits"] == 0b0110
    assert (c.snapshot["standard_analog_output0"], c.snapshot["standard_analog_output1"]) == (0.0, 0.7)


# -- sockets -----------------------------------------------------------------------------------
def test_socket_client_talks_to_a_loopback_server_and_reads_time_out():
    server = socket.create_server(("127.0.0.1", 0))
    port = server.getsockname()[1]
    got: list[bytes] = []

    def peer() -> None:
        conn, _ = server.accept()
        with conn:
            conn.settimeout(5)
            got.append(conn.recv(64))
            conn.sendall(b"(1.5, -2.0)" + (7).to_bytes(4, "big") + (-3).to_bytes(4, "big", signed=True)
                         + b"<hello>")
            time.sleep(1.0)

    th = threading.Thread(target=peer, daemon=True)
    th.start()
    src = f"""def sock():
  if not socket_open("127.0.0.1", {port}, "s"):
    halt
  end
  socket_send_line("ping", "s")
  f = socket_read_ascii_float(2, "s")
  i = socket_read_binary_integer(2, "s")
  t = socket_read_string("s", prefix="<", suffix=">")
  n = socket_read_binary_integer(1, "s", 0.1)
  write_output_float_register(0, f[1])
  write_output_float_register(1, f[2])
  write_output_integer_register(0, i[1])
  write_output_integer_register(1, i[2])
  write_output_integer_register(2, n[0])
  write_output_boolean_register(0, t == "hello")
  socket_close("s")
end
"""
    with serve("127.0.8.23", 3) as sim:  # reads time out in controller time: run on the clock
        c = sim.controller
        c.submit_program(src)
        end = time.monotonic() + 10
        while c.program_name != "sock" or c.runtime_state is not RuntimeState.STOPPED:
            assert time.monotonic() < end, c.messages
            time.sleep(0.01)
    th.join(timeout=5)
    server.close()
    s = c.snapshot
    assert got == [b"ping\n"] and c.last_error is None, c.messages
    assert (s["output_double_register_0"], s["output_double_register_1"]) == (1.5, -2.0), c.messages
    assert (s["output_int_register_0"], s["output_int_register_1"], s["output_int_register_2"]) == (7, -3, 0)
    assert s["output_bit_registers0_to_31"] & 1


def test_socket_open_refuses_a_target_outside_loopback():
    c = run('def s():\n  socket_open("192.168.1.10", 30002, "x")\nend\n')
    assert c.last_error == ("runtime_error_on_line: 2: socket_open(): the simulated controller connects only "
                            "to 127.0.0.0/8, not 192.168.1.10")


# -- protective stops --------------------------------------------------------------------------
@pytest.mark.parametrize("move", [
    "movel(p[1.5, 0.2, 0.3, 0, 3.14, 0], a=1.0, v=0.2)",  # 1.5 m away: beyond the UR5's reach
    "movej([0.0, -1.571, 1.571, -1.571, -1.571, 7.0], a=1.0, v=1.0)",  # joint 6 beyond its 2 pi limit
    "speedj([0, 0, 0, 0, 0, 3.0], 10.0, 5.0)",  # runs into joint 6's limit
])
def test_unreachable_targets_and_joint_limits_raise_a_protective_stop(move):
    with serve("127.0.8.21", 3, q0=[0.0, -1.571, 1.571, -1.571, -1.571, 5.0]) as sim:
        c = sim.controller
        c.submit_program(f"def bad():\n  {move}\n  textmsg(\"after\")\nend\n")
        end = time.monotonic() + 10
        while c.safety_mode is not SafetyMode.PROTECTIVE_STOP:
            assert time.monotonic() < end, c.last_error
            time.sleep(0.01)
        with socket.create_connection(("127.0.8.21", sim.ports["dashboard"]), timeout=5) as d:
            f = d.makefile("rw")
            f.readline()
            f.write("safetymode\n")
            f.flush()
            assert f.readline().strip() == "Safetymode: PROTECTIVE_STOP"
        time.sleep(0.1)
        s = c.snapshot
        assert s["safety_mode"] == 3 and c.runtime_state is RuntimeState.STOPPED
        assert "after" not in c.messages and c.last_error.startswith("Protective stop: ")
        lim = c.model.limits
        assert np.all(np.array(s["actual_q"]) >= lim.q_min) and np.all(np.array(s["actual_q"]) <= lim.q_max)
        assert max(abs(v) for v in s["target_qd"]) == 0.0


# -- pathological scripts ----------------------------------------------------------------------
@pytest.mark.parametrize("src", [
    "def deep():\n  x = " + "(" * 5000 + "1" + ")" * 5000 + "\nend\n",
    "def long():\n  x = 1" + " + 1" * 20000 + "\nend\n",
    "def nest():\n" + "  if True:\n" * 3000 + "  end\n" * 3000 + "end\n",
])
def test_pathological_scripts_get_a_syntax_error_and_no_traceback(src, caplog):
    with serve("127.0.8.22", 3) as sim, caplog.at_level(logging.DEBUG):
        with socket.create_connection(("127.0.8.22", sim.ports["secondary"]), timeout=5) as s:
            s.sendall(src.encode())
            s.shutdown(socket.SHUT_WR)
            while s.recv(65536):
                pass
        end = time.monotonic() + 10
        while sim.controller.last_error is None:
            assert time.monotonic() < end
            time.sleep(0.01)
        assert sim.controller.last_error.startswith("syntax_error_on_line: ")
        assert "nested more than" in sim.controller.last_error
        assert sim.controller.runtime_state is RuntimeState.STOPPED
    assert not any(r.exc_info for r in caplog.records) and "Traceback" not in caplog.text


def test_an_endless_loop_without_sync_is_stopped_as_ur_does():
    c = run("def spin():\n  x = 0\n  while True:\n    x = x + 1\n  end\nend\n", cycles=5)
    assert c.last_error.startswith("runtime_error_on_line: 4: runtime too much behind")
    assert c.runtime_state is RuntimeState.STOPPED


def test_a_blocking_popup_waits_for_the_dashboards_close_popup():
    c = run('def ask():\n  popup("continue?", blocking=True)\n  textmsg("went on")\nend\n', cycles=20)
    assert c.popup_text == "continue?" and "went on" not in c.messages
    c.close_popup()
    for _ in range(3):
        c.step()
    assert "went on" in c.messages


def test_teach_mode_makes_every_axis_yield_to_a_push():
    c = run("def teach():\n  teach_mode()\n  while True:\n    sync()\n  end\nend\n", cycles=5)
    start = np.array(c.snapshot["actual_TCP_pose"])
    c.apply_tcp_wrench([0.0, 8.0, 0.0, 0.0, 0.0, 0.0])
    for _ in range(60):
        c.step()
    moved = np.array(c.snapshot["actual_TCP_pose"]) - start
    assert moved[1] > 0.01 and abs(moved[0]) < 1e-3 and abs(moved[2]) < 1e-3
    assert c.get_freedrive_status() == 1


def test_movec_passes_through_its_via_point_and_movep_reaches_its_target():
    model = preset("ur5")
    start = pose_to_urpose(kinematics(model, Q_HOME).T_base_tool)
    via = start + [0.05, 0.05, 0, 0, 0, 0]
    to = start + [0.1, 0, 0, 0, 0, 0]
    c = Controller(model, Q_HOME, 3)
    assert c.submit_program(f"def arc():\n  movec(p{via.tolist()}, p{to.tolist()}, a=0.5, v=0.1)\n"
                            f"  movep(p{start.tolist()}, a=0.5, v=0.1)\nend\n")
    path = []
    for _ in range(1000):
        c.step()
        path.append(c.snapshot["target_TCP_pose"][:3])
        if c.runtime_state is RuntimeState.STOPPED and c.cycles > 1:
            break
    path = np.array(path)
    assert c.last_error is None
    center = start[:3] + [0.05, 0, 0]  # the circle through start, via and to
    arc = path[: int(np.argmin(np.linalg.norm(path - to[:3], axis=1))) + 1]
    np.testing.assert_allclose(np.linalg.norm(arc - center, axis=1), 0.05, atol=1e-4)
    assert np.linalg.norm(arc - via[:3], axis=1).min() < 1e-3
    np.testing.assert_allclose(path[-1], start[:3], atol=1e-4)
