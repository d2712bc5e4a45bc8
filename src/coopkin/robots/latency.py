"""Command latency between the PC and an arm: a transport delay in control cycles (optionally with
jitter) and a speedj-like hold, where the controller only takes a new command when the previous
one's minimum time has run out (the document's controller-side speedj loop with t = 72 ms, §4.7.5)."""

from __future__ import annotations

import zlib
from dataclasses import dataclass

import numpy as np

from .._period_kernel import jitter_transport, pipe_push
from ..errors import ConfigError


@dataclass(frozen=True)
class LatencyModel:
    """``delay_cycles`` whole periods of transport delay; ``hold_s`` [s] minimum time per command.

    With ``jitter_cycles`` > 0 each command's delay is drawn uniformly from
    ``[max(0, delay_cycles - jitter_cycles), delay_cycles]`` (seeded by ``seed`` and the arm's name),
    so commands may overtake each other; the arm executes the newest command that has arrived."""

    delay_cycles: int = 0
    hold_s: float = 0.0
    jitter_cycles: int = 0
    seed: int = 0

    def __post_init__(self) -> None:
        if self.delay_cycles < 0:
            raise ConfigError(f"delay_cycles must be >= 0, got {self.delay_cycles}")
        if self.jitter_cycles < 0:
            raise ConfigError(f"jitter_cycles must be >= 0, got {self.jitter_cycles}")
        if not (np.isfinite(self.hold_s) and self.hold_s >= 0):
            raise ConfigError(f"hold_s must be >= 0 [s], got {self.hold_s}")


class CommandPipe:
    """Applies a :class:`LatencyModel` to a stream of commands, one ``push`` per control period;
    ``stream`` (the arm's name) gives each arm its own jitter sequence."""

    def __init__(self, latency: LatencyModel, period: float, dof: int, stream: str = "") -> None:
        self.latency = latency
        self.hold_cycles = max(1, int(np.ceil(latency.hold_s / period - 1e-9)))
        #: The fixed delay's commands in flight (a ring, ``head[0]`` the oldest), the held command
        #: and its age ``age[0]`` [periods]: updated in place by the compiled push
        #: (:func:`coopkin._period_kernel.pipe_push`), which the carry's compiled period also runs.
        self.ring = np.zeros((max(1, latency.delay_cycles), dof))
        self.head = np.zeros(1, dtype=np.int64)
        self.held = np.zeros(dof)
        self.age = np.full(1, self.hold_cycles, dtype=np.int64)
        self._rng = (np.random.default_rng([latency.seed, zlib.crc32(stream.encode())])
                     if latency.jitter_cycles else None)
        #: Jittered commands in flight (arrival and sent cycles, commands), [in flight, this cycle,
        #: newest sent that arrived] and the last arrived command
        #: (:func:`coopkin._period_kernel.jitter_transport`).
        self.arrival = np.zeros(latency.delay_cycles + 1, dtype=np.int64)
        self.sent = np.zeros(latency.delay_cycles + 1, dtype=np.int64)
        self.cmds = np.zeros((latency.delay_cycles + 1, dof))
        self.jitter_state = np.array([0, 0, -1], dtype=np.int64)
        self.arrived = np.zeros(dof)

    @property
    def jitter(self) -> bool:
        """Whether each command's delay is drawn (jitter), so commands may overtake each other."""
        return self._rng is not None

    def draw_delay(self) -> int:
        """This period's transport delay [periods] of a jittered pipe."""
        return int(self.draw_delays(1)[0])

    def draw_delays(self, n: int) -> np.ndarray:
        """The transport delays [periods] of the next ``n`` periods of a jittered pipe, in one draw:
        the same values, and the generator left in the same state, as ``n`` calls of
        :meth:`draw_delay` (numpy's bounded integers come from the same stream either way)."""
        lat = self.latency
        return self._rng.integers(max(0, lat.delay_cycles - lat.jitter_cycles), lat.delay_cycles + 1, size=n)

    def _jittered(self, cmd: np.ndarray) -> np.ndarray:
        jitter_transport(cmd, self.draw_delay(), self.arrival, self.sent, self.cmds, self.jitter_state,
                         self.arrived)
        return self.arrived

    def push(self, cmd: np.ndarray) -> np.ndarray:
        """Feed this period's command; returns what the arm executes this period."""
        out = np.empty(self.held.shape[0])
        cmd = np.ascontiguousarray(cmd, dtype=float)
        if self.jitter:
            pipe_push(self._jittered(cmd), self.ring, self.head, 0, self.held, self.age, self.hold_cycles,
                      out)
        else:
            pipe_push(cmd, self.ring, self.head, self.latency.delay_cycles, self.held, self.age,
                      self.hold_cycles, out)
        return out

    def clear(self) -> None:
        """Drop everything in flight (after a stop)."""
        self.ring[:] = 0.0
        self.jitter_state[0] = 0
        self.arrived[:] = 0.0
        self.held[:] = 0.0
        self.age[0] = self.hold_cycles
