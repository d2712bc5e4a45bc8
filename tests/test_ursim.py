"""coopkin.ursim: the protocol-level simulated UR controller (RTDE, URScript ports, dashboard).

Network tests run each server on its own loopback address (127.0.0.21 ...); motion-model tests step
a Controller off the clock, which is deterministic.
"""

from __future__ import annotations

import importlib.util
import json
import logging
import random
import socket
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from coopkin.cli import main as cli_main
from coopkin.errors import ConfigError
from coopkin.experiments.common import start_configuration
from coopkin.kinematics import forward_kinematics, ur5
from coopkin.spatial import pose_to_urpose
from coopkin.ur import rtde
from coopkin.ur.rtde import FieldType, PackageType
from coopkin.ur.rtde_framing import PacketReader
from coopkin.ursim.controller import Controller, RuntimeState, SafetyMode
from coopkin.ursim.main import serve
from coopkin.ursim.script_server import ProgramAssembler

#: Simulated controllers on the wall clock: run alone, after the other tests (scripts/test.sh).
pytestmark = pytest.mark.realtime


CB3_PERIOD = 0.008
REGS = ", ".join(f"read_input_float_register({24 + j})" for j in range(6))


# ------------------------------------------------------------------------------------------ helpers
class Client:
    """A minimal RTDE client written with the codec."""

    def __init__(self, address: str, port: int = rtde.RTDE_PORT) -> None:
        self.sock = socket.create_connection((address, port), timeout=3.0)
        self.reader = PacketReader()
        self.texts: list[rtde.TextMessage] = []

    def packet(self) -> rtde.Packet:
        while (p := self.reader.next_packet()) is None:
            data = self.sock.recv(65536)
            if not data:
                raise ConnectionError("server closed the connection")
            self.reader.feed(data)
        return p

    def reply(self, request: bytes, kind: PackageType) -> bytes:
        """Send ``request``; the payload of the first reply of ``kind`` (text messages are kept)."""
        self.sock.sendall(request)
        while True:
            p = self.packet()
            if p.package_type is PackageType.TEXT_MESSAGE:
                self.texts.append(rtde.decode_text_message(p.payload))
            elif p.package_type is kind:
                return p.payload

    def handshake(self) -> rtde.ControllerVersion:
        assert rtde.decode_protocol_version_reply(
            self.reply(rtde.encode_request_protocol_version(2), PackageType.REQUEST_PROTOCOL_VERSION))
        return rtde.decode_urcontrol_version_reply(
            self.reply(rtde.encode_get_urcontrol_version(), PackageType.GET_URCONTROL_VERSION))

    def outputs(self, names: list[str], hz: float) -> rtde.SetupReply:
        self.output_names = names
        payload = self.reply(rtde.encode_setup_outputs(hz, names), PackageType.CONTROL_PACKAGE_SETUP_OUTPUTS)
        self.setup = rtde.decode_setup_outputs_reply(payload)
        return self.setup

    def inputs(self, names: list[str]) -> rtde.SetupReply:
        payload = self.reply(rtde.encode_setup_inputs(names), PackageType.CONTROL_PACKAGE_SETUP_INPUTS)
        return rtde.decode_setup_inputs_reply(payload)

    def start(self) -> None:
        self.recipe = rtde.Recipe.from_setup_reply(self.output_names, self.setup)
        assert rtde.decode_start_reply(self.reply(rtde.encode_start(), PackageType.CONTROL_PACKAGE_START))

    def data(self) -> dict[str, object]:
        while True:
            p = self.packet()
            if p.package_type is PackageType.TEXT_MESSAGE:
                self.texts.append(rtde.decode_text_message(p.payload))
            elif p.package_type is PackageType.DATA_PACKAGE:
                return rtde.decode_data_package(p.payload, self.recipe).values

    def close(self) -> None:
        self.sock.close()


def streaming(address: str, names: list[str], hz: float = 125, port: int = rtde.RTDE_PORT) -> Client:
    client = Client(address, port)
    client.handshake()
    client.outputs(names, hz)
    client.start()
    return client


def upload(address: str, program: str, port: int = 30002) -> None:
    with socket.create_connection((address, port), timeout=3.0) as sock:
        sock.sendall(program.encode())
        sock.shutdown(socket.SHUT_WR)
        while sock.recv(65536):  # the port streams state; read it all so closing does not reset
            pass


def wait_for(condition, timeout: float = 3.0) -> None:
    end = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < end, "condition not met in time"
        time.sleep(0.005)


class Dashboard:
    def __init__(self, address: str, port: int = 29999) -> None:
        self.sock = socket.create_connection((address, port), timeout=3.0)
        self.file = self.sock.makefile("rb")
        self.greeting = self.line()

    def line(self) -> str:
        return self.file.readline().decode().rstrip("\n")

    def __call__(self, command: str) -> str:
        self.sock.sendall(f"{command}\n".encode())
        return self.line()

    def close(self) -> None:
        self.file.close()
        self.sock.close()


def stepped(program: str, cycles: int, inputs=None, series: int = 3) -> tuple[Controller, np.ndarray]:
    """Run ``program`` for ``cycles`` control cycles off the clock; rows of target_qd per cycle."""
    model = ur5()
    c = Controller(model, start_configuration(model), series)
    assert c.submit_program(program)
    rows = []
    for k in range(cycles):
        if inputs is not None:
            c.apply_inputs(inputs(k))
        c.step()
        rows.append(c.arm.target_qd.copy())
    return c, np.array(rows)


# ------------------------------------------------------------------------------------------ RTDE
def test_rtde_session_by_hand_streams_125_hz_with_increasing_timestamps():
    with serve("127.0.0.21", 3) as sim:
        client = Client("127.0.0.21")
        assert not rtde.decode_protocol_version_reply(
            client.reply(rtde.encode_request_protocol_version(1), PackageType.REQUEST_PROTOCOL_VERSION))
        version = client.handshake()
        assert (version.major, version.minor) == (3, 15)
        names = ["timestamp", "actual_q", "target_q", "actual_TCP_pose", "target_TCP_pose", "actual_qd",
                 "actual_TCP_force", "robot_mode", "safety_mode", "runtime_state", "joint_mode",
                 "speed_scaling", "robot_status_bits", "safety_status_bits", "output_int_register_24",
                 "input_double_register_24"]
        setup = client.outputs(names, 125)
        assert setup.recipe_id > 0 and setup.types[:2] == (FieldType.DOUBLE, FieldType.VECTOR6D)
        assert client.inputs(["input_double_register_24"]).recipe_id > 0
        client.start()
        t0 = time.monotonic()
        rows = [client.data() for _ in range(25)]
        elapsed = time.monotonic() - t0
        stamps = np.array([r["timestamp"] for r in rows])
        assert np.all(np.diff(stamps) > 0)
        np.testing.assert_allclose(np.diff(stamps), CB3_PERIOD, atol=1e-9)  # no gap at 125 Hz
        assert elapsed > 0.1  # paced by the clock, not sent as fast as possible
        last = rows[-1]
        assert (last["robot_mode"], last["safety_mode"], last["runtime_state"]) == (7, 1, 1)
        assert last["joint_mode"] == (253,) * 6 and last["speed_scaling"] == 1.0
        assert last["robot_status_bits"] == 1 and last["safety_status_bits"] == 1
        assert last["actual_TCP_force"] == (0.0,) * 6
        np.testing.assert_allclose(last["actual_TCP_pose"],
                                   pose_to_urpose(forward_kinematics(sim.controller.model, last["actual_q"])),
                                   atol=1e-9)
        client.close()


def test_rtde_output_frequency_any_rate_up_to_the_controller_rate_on_the_nearest_cycles():
    with serve("127.0.0.22", 3):
        client = Client("127.0.0.22")
        client.handshake()
        refused = client.outputs(["timestamp"], 126)
        assert refused.recipe_id == 0 and refused.types == (FieldType.NOT_FOUND,)
        assert client.texts and "126 Hz is not supported" in client.texts[-1].message
        assert client.outputs(["timestamp", "no_such_output"], 25).types[1] is FieldType.NOT_FOUND
        client.outputs(["timestamp"], 50)  # 2.5 cycles per package: 16 and 24 ms, as UR does
        client.start()
        other = streaming("127.0.0.22", ["timestamp", "actual_q"], 125)  # both stream at once
        stamps = np.array([client.data()["timestamp"] for _ in range(11)])
        steps = np.round(np.diff(stamps) / CB3_PERIOD).astype(int)
        assert set(steps) == {2, 3} and steps.sum() == 25, steps  # 10 intervals of 20 ms on average
        np.testing.assert_allclose(np.diff(stamps) / CB3_PERIOD, steps, atol=1e-9)
        fast = np.array([other.data()["timestamp"] for _ in range(20)])
        np.testing.assert_allclose(np.diff(fast), CB3_PERIOD, atol=1e-9)
        client.close()
        other.close()


def test_input_register_in_use_by_another_client_until_it_disconnects():
    with serve("127.0.0.23", 3):
        first, second = Client("127.0.0.23"), Client("127.0.0.23")
        first.handshake()
        second.handshake()
        granted = first.inputs(["input_double_register_24", "input_int_register_24"])
        assert granted.recipe_id > 0 and granted.types == (FieldType.DOUBLE, FieldType.INT32)
        assert first.inputs(["input_double_register_24"]).recipe_id > 0  # its own: fine
        refused = second.inputs(["input_double_register_25", "input_double_register_24"])
        assert refused.recipe_id == 0 and refused.types == (FieldType.DOUBLE, FieldType.IN_USE)
        assert second.inputs(["input_double_register_25"]).types == (FieldType.DOUBLE,)
        first.close()
        wait_for(lambda: second.inputs(["input_double_register_24"]).types == (FieldType.DOUBLE,))
        second.close()


def test_uploaded_speedj_program_follows_input_registers_written_over_rtde():
    program = f"def follow():\n  while True:\n    speedj([{REGS}], 4.0, get_steptime())\n  end\nend\n"
    qd = [0.1, -0.1, 0.05, 0.0, 0.15, -0.2]
    with serve("127.0.0.24", 5) as sim:
        client = streaming("127.0.0.24", ["timestamp", "actual_qd", "target_qd", "runtime_state"], 500)
        setup = client.inputs([f"input_double_register_{24 + j}" for j in range(6)])
        recipe = rtde.Recipe.from_setup_reply([f"input_double_register_{24 + j}" for j in range(6)], setup)
        upload("127.0.0.24", program)
        wait_for(lambda: sim.controller.runtime_state is RuntimeState.PLAYING)
        client.sock.sendall(rtde.encode_data_package(recipe, qd))
        t_end = time.monotonic() + 0.8
        while time.monotonic() < t_end:
            row = client.data()
        np.testing.assert_allclose(row["target_qd"], qd, atol=1e-12)
        np.testing.assert_allclose(row["actual_qd"], qd, atol=5e-3)
        assert row["runtime_state"] == 2 and sim.controller.program_name == "follow"
        client.close()


# ------------------------------------------------------------------------------------------ motion
def test_speedj_ramps_with_leading_axis_acceleration_and_holds_while_renewed():
    program = f"def p():\n  while True:\n    speedj([{REGS}], 2.0, 0.072)\n  end\nend\n"
    goal = np.array([0.3, -0.15, 0.0, 0.0, 0.0, 0.075])
    regs = {f"input_double_register_{24 + j}": float(v) for j, v in enumerate(goal)}
    c, qd = stepped(program, 100, lambda k: regs)
    dqd = np.diff(qd, axis=0)
    np.testing.assert_allclose(dqd[:10, 0], 2.0 * CB3_PERIOD)  # leading axis at a = 2 rad/s^2
    np.testing.assert_allclose(dqd[:10] / dqd[:10, :1], np.tile(goal / goal[0], (10, 1)), atol=1e-12)
    np.testing.assert_allclose(qd[30:], np.tile(goal, (70, 1)), atol=1e-15)  # renewed every 9 cycles
    assert c.last_error is None


def test_speedj_that_runs_out_decelerates_at_a_and_stutters():
    renewed = "    speedj([0.3, 0, 0, 0, 0, 0], 2.0, 0.072)\n"
    late = renewed + "    sync()\n"  # renewed every 10 cycles: one cycle without a fresh command
    _, on_time = stepped(f"def p():\n  while True:\n{renewed}  end\nend\n", 200)
    _, stutter = stepped(f"def p():\n  while True:\n{late}  end\nend\n", 200)
    assert np.ptp(on_time[50:, 0]) == 0.0
    assert stutter[50:, 0].min() == pytest.approx(0.3 - 2.0 * CB3_PERIOD)  # one cycle of braking at a
    _, once = stepped("def p():\n  speedj([0.3, 0, 0, 0, 0, 0], 2.0, 0.2)\n  sleep(1.0)\nend\n", 100)
    brake = np.diff(once[25:50, 0])
    assert once[24, 0] == pytest.approx(0.3) and np.all(brake[brake < 0] >= -2.0 * CB3_PERIOD - 1e-12)
    assert np.all(once[45:, 0] == 0.0)


def test_speedj_renewed_every_cycle_follows_a_changing_register_and_every_9_cycles_lags():
    def reference(k: int) -> float:
        return 0.3 * np.sin(2 * np.pi * k * CB3_PERIOD)

    rms = {}
    for t in (0.008, 0.072):
        _, qd = stepped(f"def p():\n  while True:\n    speedj([{REGS}], 10.0, {t})\n  end\nend\n", 400,
                        lambda k: {"input_double_register_24": reference(k)})
        ref = np.array([reference(k) for k in range(400)])
        rms[t] = float(np.sqrt(np.mean((qd[100:, 0] - ref[100:]) ** 2)))
    assert rms[0.008] < 1e-12
    assert rms[0.072] > 0.03  # a 9-cycle staircase


def test_servoj_tracks_a_moving_target_with_the_lookahead_lag():
    model = ur5()
    q0 = start_configuration(model)
    speed = 0.2

    def target(k: int) -> dict[str, float]:
        q = q0.copy()
        q[0] += speed * min(k * CB3_PERIOD, 2.0)
        q[2] -= 0.1 * np.sin(2 * np.pi * 0.5 * min(k * CB3_PERIOD, 2.0))
        return {f"input_double_register_{24 + j}": float(q[j]) for j in range(6)}

    program = f"def p():\n  while True:\n    servoj([{REGS}], 0, 0, 0.008, 0.1, 300)\n  end\nend\n"
    c = Controller(model, q0, 3)
    c.submit_program(program)
    lag = []
    for k in range(500):
        c.apply_inputs(target(k))
        c.step()
        lag.append(target(k)["input_double_register_24"] - c.arm.target_q[0])
    # ramp: steady lag lookahead * speed (minus the step just taken), the model in coopkin.ursim.arm
    assert lag[200] == pytest.approx(0.1 * speed - speed * CB3_PERIOD, rel=0.02)
    assert abs(lag[-1]) < 1e-6  # target stopped at 2 s: settled
    final = target(499)
    np.testing.assert_allclose(c.arm.state.q, [final[f"input_double_register_{24 + j}"] for j in range(6)],
                               atol=1e-4)
    assert c.last_error is None


def test_stopj_decelerates_at_a_and_the_program_continues_at_rest():
    program = ("def p():\n  speedj([0.5, 0.25, 0, 0, 0, 0], 5.0)\n  stopj(2.0)\n"
               "  textmsg(\"stopped\")\nend\n")
    c, qd = stepped(program, 150)
    start = int(np.argmax(qd[:, 0] >= 0.5))
    braking = np.diff(qd[start:, 0])
    braking = braking[braking < 0]
    np.testing.assert_allclose(braking[:-1], -2.0 * CB3_PERIOD)
    assert len(braking) == pytest.approx(0.5 / (2.0 * CB3_PERIOD), abs=1)
    moving = qd[start:, 0] > 0
    np.testing.assert_allclose(qd[start:, 1][moving] / qd[start:, 0][moving], 0.5, atol=1e-12)
    assert "stopped" in c.messages and c.runtime_state is RuntimeState.STOPPED
    assert np.all(qd[-10:] == 0.0)


def test_movej_reaches_its_target_and_a_joint_limit_causes_a_protective_stop():
    model = ur5()
    q0 = start_configuration(model)
    goal = q0 + np.array([0.3, -0.2, 0.1, 0.0, 0.2, -0.4])
    c, _ = stepped(f"def p():\n  movej({goal.tolist()}, 1.0, 0.5)\n  textmsg(\"there\")\nend\n", 400)
    np.testing.assert_allclose(c.arm.target_q, goal, atol=1e-12)
    assert "there" in c.messages
    c, qd = stepped("def p():\n  speedj([0, 0, 0, 0, 0, 3.0], 10.0)\n  sleep(5)\nend\n", 400)
    assert c.safety_mode is SafetyMode.PROTECTIVE_STOP and c.runtime_state is RuntimeState.STOPPED
    assert "Protective stop" in c.last_error and "joint 6" in c.last_error
    assert c.arm.target_q[5] <= model.limits.q_max[5] and np.all(qd[-1] == 0.0)
    assert c.submit_program("def p():\n  textmsg(1)\nend\n")
    c.step()
    assert "protective stop" in c.last_error and c.runtime_state is RuntimeState.STOPPED
    c.unlock_protective_stop()
    assert c.safety_mode is SafetyMode.NORMAL


# ------------------------------------------------------------------------------------------ watchdog
def test_rtde_watchdog_stops_the_arm_within_three_periods_of_its_deadline():
    program = ("def guarded():\n  rtde_set_watchdog(\"input_int_register_24\", 10, \"stop\")\n"
               "  while True:\n    speedj([0.1, 0, 0, 0, 0, 0], 5.0, 0.008)\n  end\nend\n")
    with serve("127.0.0.25", 3) as sim:
        client = streaming("127.0.0.25", ["timestamp", "target_qd", "actual_qd", "runtime_state",
                                          "input_int_register_24"])
        names = ["input_int_register_24"]
        recipe = rtde.Recipe.from_setup_reply(names, client.inputs(names))
        upload("127.0.0.25", program)
        rows, counter = [], 0
        while len(rows) < 120:  # ~1 s: a fresh input every cycle
            rows.append(client.data())
            if sim.controller.runtime_state is RuntimeState.PLAYING:
                counter += 1
                client.sock.sendall(rtde.encode_data_package(recipe, [counter]))
        assert counter > 60
        while len(rows) < 200:  # then silence
            rows.append(client.data())
        stamps = np.array([r["timestamp"] for r in rows])
        speed = np.array([np.abs(r["target_qd"]).max() for r in rows])
        applied = stamps[[r["input_int_register_24"] == counter for r in rows].index(True)] - CB3_PERIOD
        deadline = applied + 1 / 10
        assert np.all(speed[(stamps > deadline - 0.05) & (stamps <= deadline)] == pytest.approx(0.1))
        assert np.all(speed[stamps >= deadline + 3 * CB3_PERIOD] < 1e-3)
        assert rows[-1]["runtime_state"] == 1
        assert any("RTDE watchdog" in m for m in sim.controller.messages)
        wait_for(lambda: np.abs(sim.controller.snapshot["actual_qd"]).max() < 1e-3, timeout=1.0)
        client.close()


def test_rtde_watchdog_pause_keeps_the_program_for_play():
    program = ("def p():\n  rtde_set_watchdog(\"input_double_register_30\", 50, \"pause\")\n"
               "  while True:\n    speedj([0.1, 0, 0, 0, 0, 0], 5.0, 0.008)\n  end\nend\n")
    c, qd = stepped(program, 40)
    assert c.runtime_state is RuntimeState.PAUSED and np.all(qd[-5:] == 0.0)
    assert any("action pause" in m for m in c.messages)


# ------------------------------------------------------------------------------------------ scripts
def test_syntax_error_is_reported_with_its_line_and_not_run():
    with serve("127.0.0.26", 3) as sim:
        client = streaming("127.0.0.26", ["timestamp"])
        client.data()
        upload("127.0.0.26", "def bad():\n  textmsg(\"must not run\")\n  x = = 1\nend\n")
        wait_for(lambda: sim.controller.last_error is not None)
        assert sim.controller.last_error.startswith("syntax_error_on_line: 3:")
        wait_for(lambda: (client.data() and any(t.message.startswith("syntax_error_on_line: 3")
                                               for t in client.texts)))
        assert "must not run" not in sim.controller.messages
        assert sim.controller.runtime_state is RuntimeState.STOPPED
        client.close()


def test_unknown_function_is_refused_before_the_program_runs():
    with serve("127.0.0.27", 3) as sim:
        upload("127.0.0.27", "def p():\n  textmsg(\"before\")\n  no_such_function(1)\n"
                             "  textmsg(\"after\")\nend\n", port=30001)
        wait_for(lambda: sim.controller.last_error is not None)
        assert sim.controller.last_error == ("syntax_error_on_line: 3: unknown function 'no_such_function' "
                                             "(column 3)")
        assert "before" not in sim.controller.messages and "after" not in sim.controller.messages
        assert sim.controller.runtime_state is RuntimeState.STOPPED


def test_bare_statements_run_as_one_program_and_a_new_program_replaces_the_running_one():
    with serve("127.0.0.28", 3) as sim:
        upload("127.0.0.28", "textmsg(\"one\")\nx = 2\ntextmsg(x)\n", port=30003)
        wait_for(lambda: "2" in sim.controller.messages)
        upload("127.0.0.28", "def forever():\n  while True:\n    sync()\n  end\nend\n")
        wait_for(lambda: sim.controller.program_name == "forever")
        upload("127.0.0.28", "def next_one():\n  textmsg(\"replaced\")\n  sleep(10)\nend\n")
        wait_for(lambda: "replaced" in sim.controller.messages)
        assert sim.controller.program_name == "next_one"


def test_program_assembler_cuts_def_blocks_at_their_end():
    a = ProgramAssembler()
    assert a.feed("def p():\n  if True:\n    textmsg(1)\n  e") == []
    assert a.feed("nd\nend\ndef q():\n") == ["def p():\n  if True:\n    textmsg(1)\n  end\nend\n"]
    assert a.idle() is None  # inside q
    assert a.feed("end\n# c\nx = 1\n") == ["def q():\nend\n"]
    assert a.idle() == "x = 1\n"
    assert a.finish() is None


# ------------------------------------------------------------------------------------------ robustness
def _fuzz_packet(rng: random.Random) -> bytes:
    kinds = b"VvMUOISP"
    valid = [rtde.encode_request_protocol_version(2), rtde.encode_get_urcontrol_version(),
             rtde.encode_text_message("fuzz", "test"), rtde.encode_setup_outputs(125, ["timestamp"]),
             rtde.encode_setup_inputs(["input_int_register_40"]), rtde.encode_start(), rtde.encode_pause()]
    r = rng.random()
    if r < 0.3:
        return rng.randbytes(rng.randrange(0, 64))
    if r < 0.5:
        payload = rng.randbytes(rng.randrange(0, 40))
        return (len(payload) + 3).to_bytes(2, "big") + bytes([rng.choice(kinds)]) + payload
    if r < 0.65:
        packet = rng.choice(valid)
        return packet[: rng.randrange(1, len(packet))]
    if r < 0.75:
        return rng.randrange(4097, 65536).to_bytes(2, "big") + bytes([rng.choice(kinds)]) + rng.randbytes(16)
    return rng.choice(valid)


def test_random_and_truncated_packets_do_not_crash_or_hang_the_server(caplog):
    rng = random.Random(20240601)
    caplog.set_level(logging.WARNING, logger="coopkin.ursim")
    with serve("127.0.0.29", 3) as sim:
        sent = 0
        for _ in range(50):
            with socket.create_connection(("127.0.0.29", 30004), timeout=3.0) as sock:
                blob = b"".join(_fuzz_packet(rng) for _ in range(200))
                sent += 200
                try:
                    sock.sendall(blob)
                    sock.shutdown(socket.SHUT_WR)
                    while sock.recv(65536):  # the server answers, then closes: never hangs
                        pass
                except (ConnectionResetError, BrokenPipeError):
                    pass
        assert sent >= 10_000
        cycles = sim.controller.cycles
        client = streaming("127.0.0.29", ["timestamp", "actual_q"])
        assert client.data()["timestamp"] > 0
        wait_for(lambda: sim.controller.cycles > cycles)  # the real-time loop still runs
        client.close()
        assert not [r for r in caplog.records if r.levelno >= logging.ERROR]
        assert any("bad package" in r.getMessage() for r in caplog.records)


# ------------------------------------------------------------------------------------------ dashboard
def test_dashboard_commands():
    with serve("127.0.0.30", 3) as sim:
        d = Dashboard("127.0.0.30")
        assert d.greeting == "Connected: Universal Robots Dashboard Server"
        assert d("robotmode") == "Robotmode: RUNNING"
        assert d("programState") == "STOPPED <unnamed>"
        assert d("running") == "Program running: false"
        assert d("play") == "Failed to execute: play"
        upload("127.0.0.30", "def loop():\n  while True:\n    sync()\n  end\nend\n")
        wait_for(lambda: d("running") == "Program running: true")
        assert d("programState") == "PLAYING loop"
        assert d("pause") == "Pausing program" and d("programState") == "PAUSED loop"
        assert d("play") == "Starting program" and d("programState") == "PLAYING loop"
        assert d("stop") == "Stopped" and d("programState") == "STOPPED loop"
        assert d("stop") == "Stopped"  # nothing to stop: still "Stopped" (ur_rtde's reconnect relies on it)
        assert d("power off") == "Powering off" and d("robotmode") == "Robotmode: POWER_OFF"
        assert d("play") == "Failed to execute: play"
        assert d("power on") == "Powering on" and d("robotmode") == "Robotmode: IDLE"
        assert d("brake release") == "Brake releasing" and d("robotmode") == "Robotmode: RUNNING"
        assert d("play") == "Starting program" and d("running") == "Program running: true"
        assert d("PolyscopeVersion").startswith("URSoftware 3.15")
        assert d("safetymode") == "Safetymode: NORMAL" and d("safetystatus") == "Safetystatus: NORMAL"
        assert d("unlock protective stop") == "Protective stop releasing"
        assert d("close safety popup") == "closing safety popup"
        assert d("make coffee") == "could not understand: 'make coffee'"
        assert d("quit") == "Disconnected" and d.file.read() == b""
        d.close()
        assert sim.controller.runtime_state is RuntimeState.PLAYING


# ------------------------------------------------------------------------------------------ ur_rtde
UR_RTDE_CLIENT = """
import json, sys, time
import rtde_receive
r = rtde_receive.RTDEReceiveInterface(sys.argv[1])
stamps = [r.getTimestamp()]
time.sleep(0.2)
stamps.append(r.getTimestamp())
print(json.dumps({"q": r.getActualQ(), "mode": r.getRobotMode(), "safety": r.getSafetyMode(),
                  "stamps": stamps, "tcp": r.getActualTCPPose()}))
r.disconnect()
"""


@pytest.mark.skipif(importlib.util.find_spec("rtde_receive") is None,
                    reason="ur_rtde is not installed (pip install ur-rtde)")
@pytest.mark.parametrize(("series", "address"), [(5, "127.0.0.31"), (3, "127.0.0.32")])
def test_ur_rtde_receive_interface_reads_the_simulated_arm(series, address):
    # ur_rtde's constructor blocks holding the GIL, so it runs in its own process, as against a robot.
    with serve(address, series) as sim:
        out = subprocess.run([sys.executable, "-c", UR_RTDE_CLIENT, address], capture_output=True, text=True,
                             timeout=20, check=True)
        data = json.loads(out.stdout)
        np.testing.assert_allclose(data["q"], sim.controller.snapshot["actual_q"], atol=1e-9)
        np.testing.assert_allclose(data["tcp"], sim.controller.snapshot["actual_TCP_pose"], atol=1e-9)
        assert (data["mode"], data["safety"]) == (7, 1)
        assert data["stamps"][1] - data["stamps"][0] == pytest.approx(0.2, abs=0.1)


# ------------------------------------------------------------------------------------------ lifecycle
def test_serve_refuses_non_loopback_and_main_runs_for_a_duration(capsys):
    with pytest.raises(ConfigError, match="not a loopback"):
        serve("192.168.1.5")
    assert cli_main(["ursim", "--address", "10.1.2.3", "--duration", "0.1"]) == 2
    assert cli_main(["ursim", "--address", "127.0.0.33", "--version", "3", "--arm", "ur5",
                     "--duration", "0.3", "--q0", "0 -1.57 1.57 -1.57 -1.57 0"]) == 0
    out = capsys.readouterr().out
    assert "125 Hz on 127.0.0.33" in out and "overruns" in out


def test_close_joins_every_thread_and_closes_every_port():
    sim = serve("127.0.0.34", 5, port_offset=100)
    assert sim.ports["rtde"] == 30104 and sim.ports["dashboard"] == 30099
    client = streaming("127.0.0.34", ["timestamp"], 500, port=30104)
    dashboard = Dashboard("127.0.0.34", 30099)
    client.data()
    with socket.create_connection(("127.0.0.34", 30102), timeout=3.0):  # an idle script client
        sim.close()
    client.close()
    dashboard.close()
    assert not [t for t in threading.enumerate() if t.name.startswith("ursim")]
    for port in sim.ports.values():
        with pytest.raises(ConnectionRefusedError):
            socket.create_connection(("127.0.0.34", port), timeout=1.0)
