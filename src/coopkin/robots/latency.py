"""Command latency between the PC and an arm: a transport delay in control cycles (optionally with
jitter) and a speedj-like hold, where the controller only takes a new command when the previous
one's minimum time has run out (the document's controller-side speedj loop with t = 72 ms, §4.7.5)."""

from __future__ import annotations

import zlib
from dataclasses import dataclass

import numpy as np

from .._period_kernel import pipe_push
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
        self._pending: list[tuple[int, int, np.ndarray]] = []  # (arrival cycle, sent cycle, command)
        self._cycle = 0
        self._newest = -1
        self._arrived = np.zeros(dof)

    @property
    def jitter(self) -> bool:
        """Whether each command's delay is drawn (jitter), so commands may overtake each other."""
        return self._rng is not None

    def _jittered(self, cmd: np.ndarray) -> np.ndarray:
        lat = self.latency
        lo = max(0, lat.delay_cycles - lat.jitter_cycles)
        delay = int(self._rng.integers(lo, lat.delay_cycles + 1))
        self._pending.append((self._cycle + delay, self._cycle, cmd.copy()))
        keep = []
        for arrival, sent, c in self._pending:
            if arrival > self._cycle:
                keep.append((arrival, sent, c))
            elif sent > self._newest:
                self._newest, self._arrived = sent, c
        self._pending = keep
        self._cycle += 1
        return self._arrived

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
        self._pending.clear()
        self._arrived = np.zeros_like(self.held)
        self.held[:] = 0.0
        self.age[0] = self.hold_cycles
