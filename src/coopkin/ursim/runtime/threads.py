"""URScript threads as the interpreter keeps them: a thread's record, a call frame, the statement
budgets and the signals that unwind a thread (``break``/``continue``/``return``, halt, kill)."""

from __future__ import annotations

from collections.abc import Generator
from typing import Any

from .values import ThreadHandle, Value

MAX_STATEMENTS_PER_STEP = 10_000
MAX_CRITICAL_STATEMENTS = 1_000_000

BREAK, CONTINUE, RETURN = object(), object(), object()
#: A running thread or statement: yields once per control cycle it uses, returns a signal or value.
Gen = Generator[None, None, Any]


class Halted(Exception):
    """Unwinds the running thread when the program ends."""


class Killed(Exception):
    """Unwinds the running thread when it killed itself or an ancestor."""


class ScriptThread:
    """One URScript thread: its generator, the statements it ran this cycle (``count``) against its
    budget (``limit``), its critical-section depth and the threads it started."""

    __slots__ = ("alive", "children", "count", "critical", "gen", "handle", "id", "limit", "name", "saved")

    def __init__(self, tid: int, name: str, limit: int) -> None:
        self.id, self.name, self.limit, self.handle = tid, name, limit, ThreadHandle(tid, name)
        self.alive = True
        self.children: list[ScriptThread] = []
        self.count = self.critical = self.saved = 0
        self.gen: Gen = iter(())  # type: ignore[assignment]


class Frame:
    """A function call's (or the main program's) local variables, the values of the blocking calls
    already run for the statement at hand (``memo``, by node id) and the returned value."""

    __slots__ = ("locals", "memo", "retval", "thread")

    def __init__(self, thread: ScriptThread, local_vars: dict[str, Value]) -> None:
        self.thread, self.locals = thread, local_vars
        self.memo: dict[int, Value] = {}
        self.retval: Value = None
