"""coopkin ursim's primary (30001) and secondary (30002) interfaces, read by a parser written here from
UR's C++ client library layouts (tag 2.14.0 primary/ parsers, PR 137 for joint data / cartesian info /
force mode / additional info), not from ursim's code. Values are checked against RTDE's view of the
same controller. The real-time interface (30003): tests/test_ursim_realtime.py."""

from __future__ import annotations

import socket
import struct
import time

import numpy as np
import pytest
from sockets import recv_exact

from coopkin.ursim.main import serve

#: Simulated controllers on the wall clock: run alone, after the other tests (scripts/test.sh).
pytestmark = pytest.mark.realtime


# sub-package payload layouts (after the uint32 size and uint8 type), big-endian, per generation
ROBOT_MODE = {3: ">Q7?Bbddd", 5: ">Q7?Bbddd"}  # e-Series: + the remainder (reserved), parsed apart
MASTERBOARD = ">IIBBddccddffffB??"  # then, without an immi interface: uint32, uint8, bool, uint8
MASTERBOARD_TAIL = ">IB?B"
KINEMATICS = ">6I24dI"
CONFIGURATION = ">12d12d5d24d4i"  # e-Series: + two optional int16
TOOL_COMMUNICATION = ">?iiiff"  # bool enabled, int32 baud rate, parity, stop bits, float rx/tx idle chars


def read_package(sock: socket.socket) -> tuple[int, bytes]:
    size, kind = struct.unpack(">iB", recv_exact(sock, 5))
    return kind, recv_exact(sock, size - 5)


def parse_state(body: bytes, series: int) -> dict[int, dict[str, object]]:
    """ROBOT_STATE sub-packages by type; every known sub-package must be consumed exactly (strict)."""
    out: dict[int, dict[str, object]] = {}
    at = 0
    while at < len(body):
        size, kind = struct.unpack_from(">IB", body, at)
        p = body[at + 5:at + size]
        at += size
        if kind == 0:
            n = struct.calcsize(ROBOT_MODE[series])
            v = struct.unpack_from(ROBOT_MODE[series], p)
            assert len(p) - n == (1 if series == 5 else 0)  # e-Series: one reserved byte
            out[0] = {"timestamp": v[0], "power_on": v[3], "protective": v[5], "running": v[6],
                      "paused": v[7], "robot_mode": v[8], "speed_fraction": v[10], "speed_scaling": v[11]}
        elif kind == 1:
            assert len(p) == 6 * 41
            joints = [struct.unpack_from(">dddffffB", p, 41 * j) for j in range(6)]
            out[1] = {"q": [j[0] for j in joints], "q_target": [j[1] for j in joints],
                      "qd": [j[2] for j in joints], "mode": [j[7] for j in joints]}
        elif kind == 3:
            head = struct.unpack_from(MASTERBOARD, p)
            n = struct.calcsize(MASTERBOARD)
            assert not head[16]  # no immi interface
            assert len(p) == n + struct.calcsize(MASTERBOARD_TAIL)
            out[3] = {"digital_in": head[0], "digital_out": head[1], "analog_out": head[8:10],
                      "safety_mode": head[14]}
        elif kind == 4:
            assert len(p) == 96
            v = struct.unpack(">12d", p)
            out[4] = {"tcp": v[:6], "tcp_offset": v[6:]}
        elif kind == 5:
            assert len(p) == struct.calcsize(KINEMATICS)
            v = struct.unpack(KINEMATICS, p)
            out[5] = {"theta": v[6:12], "a": v[12:18], "d": v[18:24], "alpha": v[24:30]}
        elif kind == 6:
            n = struct.calcsize(CONFIGURATION)
            assert len(p) == n + (4 if series == 5 else 0)
            v = struct.unpack_from(CONFIGURATION, p)
            out[6] = {"q_limits": v[:12], "a": v[29:35], "d": v[35:41], "robot_type": v[55]}
        elif kind == 7:
            assert len(p) == 56
            out[7] = {"wrench": struct.unpack(">7d", p)[:6]}
        elif kind == 8:
            assert len(p) == (4 if series == 5 else 3)
            out[8] = {}
        elif kind == 11:  # tool communication info (e-Series)
            assert len(p) == struct.calcsize(TOOL_COMMUNICATION)
            out[11] = dict(zip(("enabled", "baud_rate", "parity", "stop_bits", "rx_idle", "tx_idle"),
                               struct.unpack(TOOL_COMMUNICATION, p), strict=True))
        elif kind == 12:  # tool mode info (e-Series): uint8 output mode, uint8 mode of each digital output
            assert len(p) == 3
            out[12] = {"output_mode": p[0], "digital_output_modes": [p[1], p[2]]}
        else:
            out[kind] = {"size": len(p)}
    assert at == len(body)
    return out


@pytest.mark.parametrize(("series", "address", "version"),
                         [(3, "127.0.0.91", (3, 15)), (5, "127.0.0.92", (5, 11))])
def test_primary_and_secondary_send_the_version_then_robot_state_at_10_hz(series, address, version):
    with serve(address, series) as sim:
        for port in (30001, 30002):
            with socket.create_connection((address, port), timeout=3.0) as sock:
                kind, body = read_package(sock)
                assert kind == 20  # ROBOT_MESSAGE
                _, _, message_type, name_len = struct.unpack_from(">QBBb", body)
                assert message_type == 3  # version message
                name = body[11:11 + name_len].decode()
                major, minor, bugfix, build = struct.unpack_from(">BBii", body, 11 + name_len)
                assert name == "URControl" and (major, minor) == version and bugfix >= 0 and build > 0
                states = []
                while len(states) < 6:
                    kind, body = read_package(sock)
                    if kind == 16:
                        states.append(parse_state(body, series))
                q_rtde = np.array(sim.controller.snapshot["actual_q"])
        last = states[-1]
        assert set(last) == ({0, 1, 2, 3, 4, 5, 6, 7, 8} | ({11, 12} if series == 5 else set()))
        stamps = np.array([s[0]["timestamp"] for s in states]) * 1e-6
        period = sim.controller.period
        cycles = np.round(np.diff(stamps) / period)
        np.testing.assert_allclose(np.diff(stamps), cycles * period, atol=1e-6)
        assert set(cycles.astype(int)) <= ({12, 13} if series == 3 else {50})  # 10 Hz on the nearest cycles
        np.testing.assert_allclose(last[1]["q"], q_rtde, atol=1e-9)  # at rest: RTDE's joints
        np.testing.assert_allclose(last[1]["q_target"], q_rtde, atol=1e-6)
        assert last[0]["robot_mode"] == 7 and last[0]["power_on"] and not last[0]["running"]
        assert last[1]["mode"] == [253] * 6 and last[3]["safety_mode"] == 1
        np.testing.assert_allclose(last[4]["tcp"], sim.controller.snapshot["actual_TCP_pose"], atol=1e-9)
        model = sim.controller.model
        np.testing.assert_allclose(last[5]["a"], model.a)
        np.testing.assert_allclose(last[6]["d"], model.d)


def test_a_script_sent_to_the_primary_port_runs_and_shows_in_its_state():
    with serve("127.0.0.93", 3) as sim:
        with socket.create_connection(("127.0.0.93", 30001), timeout=3.0) as sock:
            read_package(sock)  # version
            sock.sendall(b"def moving():\n  speedj([0.1, 0, 0, 0, 0, 0], 1.0, 3.0)\nend\n")
            deadline = time.monotonic() + 5.0
            while time.monotonic() < deadline:
                kind, body = read_package(sock)
                if kind == 16:
                    state = parse_state(body, 3)
                    if state[0]["running"] and abs(state[1]["qd"][0] - 0.1) < 1e-9:
                        break
            else:
                pytest.fail("the program sent on 30001 never showed as running at 0.1 rad/s")
        assert sim.controller.program_name == "moving"


@pytest.mark.parametrize("series", [3, 5])
def test_the_e_series_tool_settings_show_in_its_state_and_are_refused_on_cb3(series):
    address = f"127.0.0.{140 + series}"
    with serve(address, series) as sim:
        _send(address, 30002, "set_tool_output_mode(1)\nset_tool_digital_output_mode(1, 3)\n"
                              "set_tool_communication(True, 1000000, 2, 2, 2.0, 4.5)\n")
        deadline = time.monotonic() + 5.0
        c = sim.controller
        while time.monotonic() < deadline and not c.tool_communication[0] and c.last_error is None:
            time.sleep(0.02)
        time.sleep(0.3)  # a new client's first state packages may come from the last cycles' history
        with socket.create_connection((address, 30002), timeout=3.0) as sock:
            read_package(sock)  # version
            kind, body = read_package(sock)
            while kind != 16:
                kind, body = read_package(sock)
            state = parse_state(body, series)
        error = sim.controller.last_error
    if series == 5:
        assert error is None
        np.testing.assert_allclose(list(state[11].values()), [True, 1000000, 2, 2, 2.0, 4.5])
        assert state[12] == {"output_mode": 1, "digital_output_modes": [1, 3]}
    else:
        assert 11 not in state and "e-Series only" in (error or "")


def _send(address: str, port: int, text: str) -> None:
    with socket.create_connection((address, port), timeout=3.0) as sock:
        sock.sendall(text.encode())
        sock.shutdown(socket.SHUT_WR)
        while sock.recv(65536):
            pass


def test_a_sec_program_runs_beside_the_running_program():
    with serve("127.0.0.95", 3) as sim:
        c = sim.controller
        _send("127.0.0.95", 30001, "def main_loop():\n  while True:\n    sync()\n  end\nend\n")
        deadline = time.monotonic() + 3.0
        while c.program_name != "main_loop" and time.monotonic() < deadline:
            time.sleep(0.01)
        _send("127.0.0.95", 30002, "sec marker():\n  write_output_integer_register(5, 7)\nend\n")
        while c.snapshot["output_int_register_5"] != 7 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert c.snapshot["output_int_register_5"] == 7
        assert c.program_name == "main_loop" and c.runtime_state.name == "PLAYING"  # not replaced
        _send("127.0.0.95", 30002, "sec slow():\n  sync()\nend\n")
        while "slow" not in (c.last_error or "") and time.monotonic() < deadline:
            time.sleep(0.01)
        assert "secondary program slow: line 2: sync() takes physical time" in c.last_error
        assert c.program_name == "main_loop" and c.runtime_state.name == "PLAYING"


def test_a_script_error_comes_back_on_the_primary_port_as_a_runtime_exception_message():
    with serve("127.0.0.96", 5) as sim, socket.create_connection(("127.0.0.96", 30001), timeout=3.0) as sock:
        read_package(sock)  # version
        sock.sendall(b"def bad():\n  x = 1\n  if x ==:\n    sync()\n  end\nend\n")
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline:
            kind, body = read_package(sock)
            if kind == 20 and body[9] == 10:  # ROBOT_MESSAGE, runtime exception
                line, column = struct.unpack_from(">II", body, 10)
                text = body[18:].decode()
                break
        else:
            pytest.fail("no runtime exception message")
    assert line == 3 and text.startswith("syntax_error_on_line: 3:") and text == sim.controller.last_error
    assert column == 0 or f"(column {column})" in text
