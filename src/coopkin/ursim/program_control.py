"""The simulated controller's program and safety states and their transitions: robot mode (power,
brakes), safety mode (protective stop) and runtime state (program playing, paused or stopped),
as the dashboard, the script ports, RTDE watchdogs and faults change them. Transitions run in the
controller thread; the public methods queue theirs with ``call``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from ..kinematics import ArmModel
from ..ur.urscript import Program, URScriptError, parse_program
from .arm import MotionLayer
from .modes import RobotMode, RuntimeState, SafetyMode
from .runtime import Interpreter
from .tcp import log
from .watchdog import Watchdogs


class ProgramControl:
    """Program and safety states of ``self``; call :meth:`init_program_control` once.

    ``robot_mode``, ``safety_mode``, ``runtime_state`` and ``program_name`` are public state."""

    arm: MotionLayer
    model: ArmModel
    period: float
    cycles: int
    watchdogs: Watchdogs
    call: Callable[[Callable[[], Any]], Any]
    _report: Callable[..., None]

    def init_program_control(self, powered: bool) -> None:
        self.robot_mode = RobotMode.RUNNING if powered else RobotMode.POWER_OFF
        self.safety_mode = SafetyMode.NORMAL
        self.runtime_state = RuntimeState.STOPPED
        self.program_name = "<unnamed>"
        self._program: Program | None = None  # parsed and not yet run
        self._source = ""  # the loaded program's text
        self._interp: Interpreter | None = None

    # -- thread-safe API -----------------------------------------------------------------------
    def play(self) -> bool:
        """Resume a paused program or restart the loaded one (the dashboard's ``play``)."""
        return bool(self.call(self._play))

    def pause(self) -> bool:
        """Pause the running program and stop the arm."""
        return bool(self.call(lambda: self._pause("paused") if self._playing() else False))

    def stop_program(self) -> bool:
        """Stop the program and the arm (the dashboard's ``stop``); stopping when nothing runs succeeds,
        as on a UR (ur_rtde's reconnect stops its script, then sends ``stop`` and expects "Stopped")."""
        return bool(self.call(lambda: self._stop_program(None, halt=True)))

    def set_power(self, mode: RobotMode) -> None:
        """Power off, power on (IDLE, brakes engaged) or release the brakes (RUNNING)."""
        self.call(lambda: self._set_power(mode))

    def unlock_protective_stop(self) -> None:
        """Leave a protective stop (the arm stays at rest)."""
        self.call(self._unlock)

    # -- transitions (controller thread) -------------------------------------------------------
    def _playing(self) -> bool:
        return self._interp is not None and self.runtime_state is RuntimeState.PLAYING

    def _ready(self) -> str | None:
        if self.safety_mode is not SafetyMode.NORMAL:
            return "robot is in a protective stop"
        if self.robot_mode is not RobotMode.RUNNING:
            return f"robot is not running (mode {self.robot_mode.name})"
        return None

    def _load(self, program: Program, source: str, play: bool = True) -> None:
        self._stop_program(None)
        self._program, self._source = program, source
        self.program_name = program.main.name if program.main is not None else "<unnamed>"
        if play:
            self._play()

    def _play(self) -> bool:
        if not self._source:
            return False
        if (why := self._ready()) is not None:
            self._report(f"cannot start program {self.program_name}: {why}", error=True)
            return False
        if self._interp is not None and self.runtime_state is RuntimeState.PAUSED:
            self.watchdogs.rearm(self.cycles * self.period)
        elif self.runtime_state is RuntimeState.STOPPED:
            program, self._program = self._program, None
            try:
                self._interp = Interpreter(program or parse_program(self._source), self)
            except URScriptError as exc:
                self._report(str(exc), error=True)
                return False
        self.runtime_state = RuntimeState.PLAYING
        return True

    def _pause(self, why: str) -> bool:
        self.runtime_state = RuntimeState.PAUSED
        self.arm.halt(float(self.model.limits.qdd_max.max()))
        log.info("program %s %s", self.program_name, why)
        return True

    def _stop_program(self, error: str | None, *, halt: bool = False, ended: bool = False) -> bool:
        """End the program; ``error`` reports why. The arm stops at its command's deceleration when the
        program is replaced, at the joint acceleration limit after an error or an explicit stop; a
        move still running when the program ``ended`` (a last move with a blend radius) runs on."""
        if self._interp is not None:
            self._interp.stop()
        self._interp = None
        self.watchdogs.clear()
        was = self.runtime_state
        self.runtime_state = RuntimeState.STOPPED
        if error is not None:
            self._report(error, error=True)
        if error is not None or halt:
            self.arm.halt(float(self.model.limits.qdd_max.max()))
        elif was is not RuntimeState.STOPPED and not (ended and self.arm.moving_to_target):
            self.arm.halt()
        return True

    def protective_stop(self, reason: str) -> None:
        """Enter a protective stop now (clock thread only): the program ends, the reference freezes."""
        if self.arm.fault is None:
            self.arm.fault = reason
        self._check_fault()

    def _check_fault(self) -> None:
        if self.arm.fault is not None and self.safety_mode is SafetyMode.NORMAL:
            self.safety_mode = SafetyMode.PROTECTIVE_STOP
            self._stop_program(f"Protective stop: {self.arm.fault}")
            self.arm.hard_stop()

    def _set_power(self, mode: RobotMode) -> None:
        if mode is RobotMode.POWER_OFF:
            self._stop_program(None)
            self.arm.hard_stop()
            self.robot_mode = mode
        elif mode is RobotMode.RUNNING or self.robot_mode is RobotMode.POWER_OFF:
            self.robot_mode = mode

    def _unlock(self) -> None:
        self.safety_mode = SafetyMode.NORMAL
        self.arm.clear_fault()
