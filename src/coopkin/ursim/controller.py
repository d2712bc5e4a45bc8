"""The simulated UR controller's real-time loop: clock, URScript program, registers, watchdog, safety.

One thread steps the controller every period (0.008 s CB3, 0.002 s e-Series), paced by
``time.perf_counter``; a step that ends after its deadline counts as an overrun and the clock
re-anchors instead of catching up in a burst. Each step runs queued calls from the servers, applies
RTDE inputs, checks RTDE watchdogs, runs the program one cycle, moves the arm one period and
publishes an immutable state snapshot (RTDE output names -> values). Other threads never touch the
program or the arm directly: they queue work with :meth:`Controller.call`.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping
from concurrent.futures import Future
from typing import Any

import numpy.typing as npt

from ..kinematics import ArmModel
from ..robots.sim import SimArm
from ..ur.rtde import MessageLevel
from ..ur.urscript import URScriptError, parse_program
from .arm import MotionLayer, make_arm
from .io_state import IOState
from .modes import SPECS, ControllerSpec, RobotMode, RuntimeState, SafetyMode
from .motion_hooks import ArmHooks
from .program_control import ProgramControl
from .registers import Registers
from .secondary import SecondaryPrograms, is_secondary
from .snapshot import cycle_outputs
from .tcp import log
from .watchdog import Watchdogs

__all__ = ["SPECS", "Controller", "ControllerSpec", "RobotMode", "RuntimeState", "SafetyMode"]

#: RTDE input packages kept per cycle; beyond it the oldest are merged (later values win).
MAX_PENDING_PACKAGES = 64
#: Cycles of snapshots kept for RTDE clients that wake late (they still get every package).
HISTORY = 16

class Controller(ArmHooks, IOState, Registers, ProgramControl):
    """A UR controller (CB3 ``series=3`` or e-Series ``series=5``) driving a MuJoCo arm.

    Public state, read from any thread: ``robot_mode``, ``safety_mode``, ``runtime_state``,
    ``program_name``, ``last_error`` (latest syntax/runtime/safety error text), ``messages``
    (textmsg lines and reports), ``cycles``, ``overruns``, ``execution_time`` and
    ``max_execution_time`` [s], ``snapshot`` (the latest RTDE output values).
    """

    def __init__(self, model: ArmModel, q0: npt.ArrayLike, series: int = 3, *, powered: bool = True,
                 max_messages: int = 10_000, sim_arm: SimArm | None = None,
                 extra_outputs: Callable[[], Mapping[str, object]] | None = None) -> None:
        self.spec = SPECS[series]
        self.period = self.spec.period
        self.model = model
        self.arm = MotionLayer(sim_arm if sim_arm is not None else make_arm(model, q0, self.period))
        self.init_arm_hooks()
        self.init_io()
        self.init_registers()
        self.extra_outputs = extra_outputs
        self.init_program_control(powered)
        self.last_error: str | None = None
        self.cycles = 0
        self.overruns = 0
        self.max_execution_time = 0.0
        self.speed_slider = 1.0
        self.execution_time = 0.0
        self._messages: deque[str] = deque(maxlen=max_messages)
        self._lock = threading.Lock()
        self._calls: list[tuple[Callable[[], Any], Future[Any]]] = []
        self._pending_inputs: list[dict[str, object]] = []  # RTDE input packages, in arrival order
        #: Extra control cycles RTDE inputs wait before they apply (a transport delay, for tests).
        self.input_delay_cycles = 0
        self._delayed: deque[list[dict[str, object]]] = deque()
        self._listeners: list[Callable[[str, MessageLevel], None]] = []
        self._stamps: dict[str, float] = {}  # controller time [s] of each RTDE input's last update
        self.watchdogs = Watchdogs()
        #: ``sec`` programs, running beside the main program.
        self.secondary = SecondaryPrograms(self, lambda text: self._report(text, error=True))
        self._cond = threading.Condition()
        self._seq = 0
        self._snapshot: Mapping[str, object] = cycle_outputs(self)
        self._history: deque[tuple[int, Mapping[str, object]]] = deque(maxlen=HISTORY)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    # -- lifecycle -----------------------------------------------------------------------------
    def start(self) -> None:
        """Start the real-time thread."""
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="ursim-controller", daemon=True)
            self._thread.start()

    def close(self) -> None:
        """Stop the real-time thread and wait for it."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        with self._lock:
            calls, self._calls = self._calls, []
        for _, fut in calls:
            fut.cancel()

    def _run(self) -> None:
        deadline = time.perf_counter()
        while not self._stop.is_set():
            started = time.perf_counter()
            try:
                self._step()
            except Exception as exc:  # the loop must survive a bug in one cycle
                log.exception("controller cycle %d failed", self.cycles)
                self._stop_program(f"controller fault: {exc}")
            now = time.perf_counter()
            self.execution_time = now - started
            self.max_execution_time = max(self.max_execution_time, self.execution_time)
            deadline += self.period
            if now > deadline:
                self.overruns += 1
                deadline = now
            else:
                time.sleep(deadline - now)

    def step(self) -> None:
        """Run one control cycle now, off the clock: deterministic use (tests) when not started."""
        if self._thread is not None:
            raise RuntimeError("step() drives a controller whose real-time thread is not started")
        self._step()

    def _step(self) -> None:
        with self._lock:
            calls, self._calls = self._calls, []
            inputs, self._pending_inputs = self._pending_inputs, []
        for fn, fut in calls:
            try:
                fut.set_result(fn())
            except Exception as exc:
                log.warning("queued call failed: %s", exc)
                fut.set_exception(exc)
        now = self.cycles * self.period
        if self.input_delay_cycles > 0 or self._delayed:
            self._delayed.append(inputs)
            inputs = []
            while len(self._delayed) > self.input_delay_cycles:
                inputs += self._delayed.popleft()
        for values in inputs:  # in order: each package's masks select what it writes
            self._apply_inputs(values, now)
        self._check_watchdogs(now)
        interp = self._interp
        if interp is not None and self.runtime_state is RuntimeState.PLAYING:
            try:
                interp.step()
            except URScriptError as exc:
                self._stop_program(str(exc))
            else:
                if not interp.running:
                    self._stop_program(None, ended=True)
        self.secondary.step()
        self._check_fault()
        self.arm.step()
        self._check_fault()
        self.record_cycle()
        self.cycles += 1
        snapshot = cycle_outputs(self)
        with self._cond:
            self._snapshot = snapshot
            self._seq += 1
            self._history.append((self._seq, snapshot))
            self._cond.notify_all()

    # -- thread-safe API for the servers -------------------------------------------------------
    def call(self, fn: Callable[[], Any], timeout: float = 2.0) -> Any:
        """Run ``fn()`` in the controller thread at the start of the next cycle and return its result
        (at once when the real-time thread was never started: then nothing runs concurrently)."""
        if self._thread is None:
            return fn()
        fut: Future[Any] = Future()
        with self._lock:
            self._calls.append((fn, fut))
        return fut.result(timeout)

    def submit_program(self, text: str, *, play: bool = True) -> bool:
        """Parse URScript ``text`` and make it the running program (with ``play`` False: the loaded one,
        started by :meth:`play`); False (error reported) if it does not parse."""
        try:
            program = parse_program(text)
        except URScriptError as exc:
            self._report(str(exc), error=True)
            return False
        start = (lambda: self.secondary.start(program)) if is_secondary(program) and play else (
            lambda: self._load(program, text, play))
        with self._lock:
            self._calls.append((start, Future()))
        return True

    def load_program(self, text: str) -> bool:
        """Load URScript ``text`` as the program :meth:`play` starts (the dashboard's ``load``)."""
        return self.submit_program(text, play=False)

    def report_error(self, text: str) -> None:
        """Report an error as the controller's own are (``last_error``, ``messages``, RTDE text)."""
        self._report(text, error=True)

    def apply_inputs(self, values: Mapping[str, object]) -> None:
        """Queue RTDE input values (one DATA_PACKAGE) for the next cycle, applied in arrival order
        (a later package's value of a name wins; a mask applies to its own package's values)."""
        with self._lock:
            pending = self._pending_inputs
            pending.append(dict(values))
            if len(pending) > MAX_PENDING_PACKAGES:  # a flooding client: merge its oldest two
                pending[0:2] = [{**pending[0], **pending[1]}]

    @property
    def sequence(self) -> int:
        """Number of the latest snapshot (a new client starts there, not in the history)."""
        return self._seq

    def snapshots_after(self, seq: int, timeout: float) -> list[tuple[int, Mapping[str, object]]]:
        """(cycle number, snapshot) of the cycles after ``seq`` (the last ``HISTORY`` at most), waiting up
        to ``timeout`` [s] for the next one; empty on timeout."""
        with self._cond:
            if self._seq <= seq:
                self._cond.wait(timeout)
            return [entry for entry in self._history if entry[0] > seq]

    @property
    def snapshot(self) -> Mapping[str, object]:
        """The latest RTDE output values, by name."""
        return self._snapshot

    @property
    def messages(self) -> list[str]:
        """textmsg output and error/safety reports, oldest first (bounded)."""
        with self._lock:
            return list(self._messages)

    def add_listener(self, fn: Callable[[str, MessageLevel], None]) -> None:
        """Call ``fn(text, level)`` (it must not block) for every error, warning or safety report."""
        with self._lock:
            self._listeners.append(fn)

    def remove_listener(self, fn: Callable[[str, MessageLevel], None]) -> None:
        """Undo :meth:`add_listener`."""
        with self._lock:
            if fn in self._listeners:
                self._listeners.remove(fn)

    def _report(self, text: str, level: MessageLevel = MessageLevel.ERROR_MESSAGE, *,
                error: bool = False) -> None:
        log.log(logging.WARNING if level <= MessageLevel.WARNING_MESSAGE else logging.INFO, "%s", text)
        with self._lock:
            self._messages.append(text)
            if error:
                self.last_error = text
            listeners = list(self._listeners)
        for fn in listeners:
            fn(text, level)

    # -- RTDE inputs and the watchdogs ---------------------------------------------------------
    def _apply_inputs(self, values: Mapping[str, object], now: float) -> None:
        self.apply_register_inputs(values)
        if values.get("speed_slider_mask") == 1 and "speed_slider_fraction" in values:
            fraction = float(values["speed_slider_fraction"])  # type: ignore[arg-type]
            self.speed_slider = min(max(fraction, 0.0), 1.0) if math.isfinite(fraction) else 1.0
            self.arm.speed_fraction = self.speed_slider
        self.apply_io_inputs(values)
        self._stamps.update(dict.fromkeys(values, now))

    def _check_watchdogs(self, now: float) -> None:
        for trip in self.watchdogs.check(now, self._stamps):
            self._report(f"RTDE watchdog: no update of {trip.name} for {trip.silent:.3f} s "
                         f"(min {trip.frequency:g} Hz), action {trip.action}", MessageLevel.WARNING_MESSAGE)
            if trip.action == "pause" and self._playing():
                self._pause("paused by the RTDE watchdog")
            elif trip.action == "stop":
                self._stop_program(None, halt=True)
                return

    # -- ControllerHooks: watchdog, textmsg (registers: Registers; motion: ArmHooks; IO: IOState) --
    def rtde_set_watchdog(self, variable_name: str, min_frequency: float, action: str) -> None:
        self.watchdogs.set(variable_name, min_frequency, action, self.cycles * self.period)

    def textmsg(self, message: str) -> None:
        log.info("textmsg: %s", message)
        with self._lock:
            self._messages.append(message)
