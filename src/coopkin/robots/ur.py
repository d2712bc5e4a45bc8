"""Universal Robots backend of the Robot interface, over RTDE and a controller-side URScript program.

Receive (state, no control authority), control (registers + program) and IO are separate objects,
each with its own RTDE connection, as ur_rtde does. The loop follows the robot's clock: wait_period()
returns when the next state package arrives (125 Hz on CB3, 500 Hz on e-Series)."""

from __future__ import annotations

import contextlib
import socket
import threading
import time

import numpy as np
import numpy.typing as npt

from ..errors import ConfigError, PeriodError, SafetyStop
from ..kinematics.model import ArmModel
from ..spatial import urpose_to_pose
from ..ur.client import ConnectionLost, RTDEClient
from ..ur.control_script import (
    INPUTS,
    MODE_MOVEJ,
    MODE_QUIT,
    MODE_SERVOJ,
    MODE_SPEEDJ,
    MODE_STOP,
    STALE_CYCLES,
    control_program,
)
from .base import Robot, RobotState

RUNTIME_PLAYING = 2
STATE_OUTPUTS = ("timestamp", "actual_q", "actual_qd", "actual_TCP_pose", "actual_TCP_force", "robot_mode",
                 "safety_mode", "runtime_state")
SCRIPT_PORT = 30002


class URReceive:
    """Monitoring only: the latest robot state at the controller rate."""

    def __init__(self, host: str, port_offset: int = 0) -> None:
        self.rtde = RTDEClient(host, STATE_OUTPUTS, port=30004 + port_offset).connect()
        self._last = 0

    @property
    def rate_hz(self) -> float:
        """Controller rate [Hz]."""
        return float(self.rtde.frequency_hz)

    def state(self) -> dict:
        """The newest package."""
        return self.rtde.latest()

    def wait_next(self) -> dict:
        """Block until the next package (the robot's clock tick)."""
        values, self._last = self.rtde.wait_next(self._last)
        return values

    def close(self) -> None:
        """Close the connection."""
        self.rtde.close()


class URControl:
    """Control authority: uploads the program and writes its registers (24-32)."""

    def __init__(self, host: str, period_s: float, speedj_time_s: float | None = None,
                 port_offset: int = 0, acceleration: float = 15.0, watchdog_s: float = 0.1) -> None:
        if not period_s < watchdog_s <= 1.0:
            raise ConfigError(f"watchdog_s must lie in ({period_s}, 1] s (longer than one cycle), "
                              f"got {watchdog_s}")
        self.host, self.port_offset = host, port_offset
        self.acceleration = float(acceleration)
        self.rtde = RTDEClient(host, ("timestamp", "output_int_register_24", "output_int_register_25",
                                      "runtime_state", "safety_mode"), inputs=INPUTS,
                               port=30004 + port_offset).connect()
        self.counter = 0
        self.period_s = period_s
        self._lock = threading.Lock()
        self._echo_lock = threading.Lock()
        self._last_write = time.perf_counter()
        self._closing = False
        self._sent: dict[int, float] = {}
        #: Command round trips [s]: from the write of a counter to the arrival of its echo, timed in
        #: the receive thread as each package arrives.
        self.latencies_s: list[float] = []
        self.rtde.on_data.append(self._echo)
        self._values = {n: 0 for n in INPUTS}
        self._values.update({f"input_double_register_{i}": 0.0 for i in range(24, 33)})
        self._write(MODE_STOP, np.zeros(6))
        # A stale command (2 silent cycles) decelerates the arm; the watchdog ends the program.
        upload_script(host, control_program(period_s, speedj_time_s, watchdog_hz=1.0 / watchdog_s),
                      SCRIPT_PORT + port_offset)
        self._wait_playing()
        self._heart = threading.Thread(target=self._heartbeat, name=f"ur-heartbeat-{host}", daemon=True)
        self._heart.start()

    def _heartbeat(self) -> None:
        """While no command is being streamed, send stopj each cycle, so the program stays alive
        (its watchdog) with the arm at rest. The program itself decelerates a stale target after
        STALE_CYCLES cycles; the heartbeat starts a cycle later, so a control loop that is a few
        milliseconds late goes on. If this process dies, the controller's watchdog ends the program."""
        n = 0
        while not self._closing:
            try:
                _, n = self.rtde.wait_next(n)
                if time.perf_counter() - self._last_write > (STALE_CYCLES + 1) * self.period_s:
                    self._write(MODE_STOP, np.zeros(6))
            except (ConnectionLost, OSError):
                return

    def _wait_playing(self, timeout_s: float = 2.0) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.rtde.latest().get("runtime_state") == RUNTIME_PLAYING:
                return
            self._write(MODE_STOP, np.zeros(6))
            time.sleep(0.004)
        raise ConnectionLost(f"{self.host}: the control program did not start "
                             f"(controller messages: {self.rtde.messages[-3:]})")

    def check_running(self) -> None:
        """Raise SafetyStop when the controller-side program is no longer running."""
        s = self.rtde.latest()
        if s.get("runtime_state") != RUNTIME_PLAYING:
            raise SafetyStop(f"{self.host}: the control program is not running (runtime state "
                             f"{s.get('runtime_state')}); last messages: {self.rtde.messages[-3:]}")
        if s.get("safety_mode", 1) not in (0, 1):
            raise SafetyStop(f"{self.host} is not in normal safety mode ({s.get('safety_mode')}): "
                             "command refused")

    def _write(self, mode: int, target: np.ndarray, extra: tuple[float, float] = (0.1, 300.0)) -> None:
        with self._lock:
            self._write_locked(mode, target, extra)

    def _write_locked(self, mode: int, target: np.ndarray, extra: tuple[float, float]) -> None:
        self._last_write = time.perf_counter()
        self.counter = (self.counter + 1) % (1 << 31)
        v = self._values
        v["input_int_register_24"], v["input_int_register_25"] = self.counter, mode
        for i, x in enumerate(target):
            v[f"input_double_register_{24 + i}"] = float(x)
        v["input_double_register_30"] = self.acceleration
        v["input_double_register_31"], v["input_double_register_32"] = extra
        with self._echo_lock:
            self._sent[self.counter] = time.perf_counter()
        self.rtde.send(v)

    def _echo(self, values: dict, arrived: float) -> None:
        """Receive thread: the package echoing counter c times the round trip of c's write."""
        echo = values.get("output_int_register_24", 0)
        with self._echo_lock:
            for c in [c for c in self._sent if c <= echo]:
                if c == echo:
                    self.latencies_s.append(arrived - self._sent[c])
                del self._sent[c]

    def speedj(self, qd: np.ndarray) -> None:
        """Joint speeds [rad/s] for this cycle."""
        self._write(MODE_SPEEDJ, qd)

    def servoj(self, q: np.ndarray, lookahead_time: float = 0.1, gain: float = 300.0) -> None:
        """Joint position target [rad] for this cycle, tracked by the controller's servoj."""
        if not (0.03 <= lookahead_time <= 0.2 and 100 <= gain <= 2000):
            raise ConfigError(f"servoj needs lookahead_time in [0.03, 0.2] s and gain in [100, 2000], "
                              f"got {lookahead_time}, {gain}")
        self._write(MODE_SERVOJ, q, (lookahead_time, gain))

    def stopj(self) -> None:
        """Decelerate to rest."""
        self._write(MODE_STOP, np.zeros(6))

    def movej(self, q: np.ndarray, speed: float = 0.5) -> None:
        """Start a joint move to ``q`` [rad] at ``speed`` [rad/s]."""
        self._write(MODE_MOVEJ, q, (speed, 0.0))

    def quit(self) -> None:
        """End the controller-side program."""
        self._write(MODE_QUIT, np.zeros(6))

    def close(self) -> None:
        """Stop the arm (best effort), end the heartbeat and close the connection."""
        self._closing = True
        with contextlib.suppress(ConnectionLost):
            self.stopj()
        self.rtde.close()


class URIO:
    """Digital outputs, on a connection of their own (no control authority needed)."""

    def __init__(self, host: str, port_offset: int = 0) -> None:
        self.rtde = RTDEClient(host, ("timestamp", "actual_digital_output_bits"),
                               inputs=("standard_digital_output_mask", "standard_digital_output"),
                               port=30004 + port_offset).connect()

    def set_digital_out(self, index: int, value: bool) -> None:
        """Set standard digital output ``index`` (0-7)."""
        if not 0 <= index < 8:
            raise ConfigError(f"standard digital output index must be 0-7, got {index}")
        self.rtde.send({"standard_digital_output_mask": 1 << index,
                        "standard_digital_output": (1 << index) if value else 0})

    def close(self) -> None:
        """Close the connection."""
        self.rtde.close()


def upload_script(host: str, program: str, port: int = SCRIPT_PORT, timeout_s: float = 2.0) -> None:
    """Send a URScript program to the controller's script port, as a real PC client does.

    The port streams state packages; closing with some unread would reset the connection (and can
    drop the program), so the sender half-closes and reads until the controller closes."""
    try:
        with socket.create_connection((host, port), timeout=timeout_s) as s:
            s.sendall(program.encode() + b"\n")
            s.shutdown(socket.SHUT_WR)
            while s.recv(65536):
                pass
    except OSError as exc:
        raise ConnectionLost(f"cannot send the program to {host}:{port}: {exc}") from exc


class URRobot(Robot):
    """A UR arm driven with speedj streamed by the controller-side program (a command older than three
    cycles decelerates the arm; ``watchdog_s`` [s] of silence ends the program)."""

    def __init__(self, model: ArmModel, host: str, *, period: float | None = None,
                 speedj_time_s: float | None = None, port_offset: int = 0, watchdog_s: float = 0.1) -> None:
        self.host, self.port_offset, self.speedj_time_s = host, port_offset, speedj_time_s
        self.receive = URReceive(host, port_offset)
        rate = self.receive.rate_hz
        actual = 1.0 / rate
        if period is not None and abs(period - actual) > 1e-9:
            self.receive.close()
            raise PeriodError(f"{host} runs controller {self.receive.rtde.version.major}.x at {rate:.0f} Hz "
                              f"(period {actual} s); the requested period {period} s cannot be honoured")
        super().__init__(model, actual)
        try:
            self.control = URControl(host, actual, speedj_time_s, port_offset, watchdog_s=watchdog_s)
        except Exception:
            self.receive.close()
            raise

    def read_state(self) -> RobotState:
        """State from the receive interface (the controller's own TCP pose)."""
        s = self.receive.state()
        return RobotState(float(s["timestamp"]), np.array(s["actual_q"]), np.array(s["actual_qd"]),
                          urpose_to_pose(np.array(s["actual_TCP_pose"])))

    def servoj(self, q: npt.ArrayLike, lookahead_time: float = 0.1, gain: float = 300.0) -> None:
        """Stream a joint position target [rad] (checked against the position limits) for this cycle."""
        q = self.model.check_q(q)
        bad = self.model.limits.violations(q)
        if bad:
            self.stop()
            raise SafetyStop("servoj target outside the joint limits: " + "; ".join(bad))
        self.control.check_running()
        self.control.servoj(q, lookahead_time, gain)

    def tcp_force(self) -> np.ndarray:
        """The controller's TCP wrench estimate (force [N], torque [N m]) in the base frame."""
        return np.array(self.receive.state()["actual_TCP_force"])

    def _send_velocity(self, qd: np.ndarray) -> None:
        self.control.check_running()
        self.control.speedj(qd)

    def wait_period(self) -> None:
        """Wait for the robot's next state package."""
        self.receive.wait_next()

    def stop(self) -> None:
        """Decelerate to rest (refused commands raise ConnectionLost if the link is down)."""
        self.control.stopj()

    def move_to(self, q: npt.ArrayLike, speed: float = 0.5, timeout_s: float = 30.0) -> None:
        """Joint move to ``q`` [rad]; blocks until the arm is there and at rest."""
        q = self.model.check_q(q)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            self.control.check_running()
            self.control.movej(q, speed)
            s = self.receive.wait_next()
            err = np.abs(np.array(s["actual_q"]) - q).max()
            if err < 1e-3 and np.abs(np.array(s["actual_qd"])).max() < 1e-3:
                self.control.stopj()
                return
        raise SafetyStop(f"{self.host}: move to the start configuration did not finish in {timeout_s} s")

    def command_latency_s(self) -> dict:
        """Measured command round trip (register write to echo) [s]: median and 95th percentile."""
        lat = np.asarray(self.control.latencies_s)
        if lat.size == 0:
            return {"samples": 0}
        return {"samples": int(lat.size), "median_s": float(np.median(lat)),
                "p95_s": float(np.percentile(lat, 95))}

    def close(self) -> None:
        """Stop, end the program and close every connection."""
        with contextlib.suppress(ConnectionLost):
            self.control.quit()
        self.control.close()
        self.receive.close()
