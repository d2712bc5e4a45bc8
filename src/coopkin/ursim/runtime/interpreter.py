"""URScript interpreter: every thread is a generator that yields once per control cycle it uses.

This module schedules the threads (:class:`Interpreter`); statements are executed in
:mod:`.statements`, expressions and calls evaluated in :mod:`.expressions`, thread records kept in
:mod:`.threads`. The execution model (which calls take how many cycles, scheduling order, the
statement budget, scoping and value semantics) is described in the package docstring.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

from ...errors import ConfigError
from ...ur.urscript import ast as nodes
from ...ur.urscript.lexer import URScriptError, URScriptSyntaxError
from .builtins import PURE_BUILTINS, ControllerHooks, robot_builtins
from .sockets import SocketTable, socket_builtins
from .statements import StatementExecutor
from .threads import MAX_STATEMENTS_PER_STEP, Frame, Halted, Killed, ScriptThread
from .values import Builtin, Value


class Interpreter(StatementExecutor):
    """Runs a parsed ``Program`` against ``hooks``, one control cycle per ``step()``.

    ``extra_builtins`` adds or replaces built-in functions (a blocking one returns a ``Wait``).
    Construction annotates ``program`` in place with which calls block under this builtin table.
    """

    def __init__(
        self,
        program: nodes.Program,
        hooks: ControllerHooks,
        *,
        extra_builtins: Mapping[str, Builtin] | None = None,
        max_statements_per_step: int = MAX_STATEMENTS_PER_STEP,
    ) -> None:
        period = float(hooks.get_steptime())
        if not period > 0:
            raise ConfigError(f"control period must be > 0 s, got {period}")
        if max_statements_per_step < 1:
            raise ConfigError(f"max_statements_per_step must be >= 1, got {max_statements_per_step}")
        self.program, self.hooks, self.period = program, hooks, period
        self._sockets = SocketTable()
        self._builtins = {**PURE_BUILTINS, **robot_builtins(hooks, period),
                          **socket_builtins(self._sockets, period),
                          **(extra_builtins or {})}
        _check_functions(program, self._builtins)
        nodes.annotate_blocking(program, frozenset(n for n, b in self._builtins.items() if b.blocking))
        self._functions = program.functions
        self._budget = max_statements_per_step
        self._globals: dict[str, Value] = {}
        self._live: dict[int, ScriptThread] = {}
        self._next_id = 1
        self._current: ScriptThread | None = None
        self._running = True
        self._cycles = 0
        self._init_expressions()
        self._init_statements()
        main = program.main
        body = main.body if main is not None else program.body
        self._main = self._spawn(main.name if main is not None else "main", body, None, is_main=True)

    # -- public API ----------------------------------------------------------------------------
    @property
    def running(self) -> bool:
        """False once the program has ended (returned, halted, stopped or failed)."""
        return self._running

    @property
    def cycles(self) -> int:
        """Number of ``step()`` calls that ran the program."""
        return self._cycles

    @property
    def globals(self) -> Mapping[str, Value]:
        """Read-only view of the global variables."""
        return MappingProxyType(self._globals)

    @property
    def live_threads(self) -> tuple[str, ...]:
        """Names of the threads still alive, main first."""
        return tuple(t.name for t in self._live.values())

    def step(self) -> None:
        """Advance every live thread by one control cycle; re-raises a runtime error after stopping."""
        if not self._running:
            return
        self._cycles += 1
        for thr in list(self._live.values()):
            if not thr.alive:
                continue
            thr.count = 0
            self._current = thr
            try:
                next(thr.gen)
            except StopIteration:
                self._close([thr])
                if thr is self._main:
                    self._finish()
            except Killed:
                pass
            except Halted:
                self._finish()
            except URScriptError:
                self._finish()
                raise
            finally:
                self._current = None
            if not self._running:
                thr.gen.close()
                return

    def run(self, max_steps: int) -> int:
        """Step until the program ends or ``max_steps`` steps ran; returns the steps taken."""
        start = self._cycles
        while self._running and self._cycles - start < max_steps:
            self.step()
        return self._cycles - start

    def stop(self) -> None:
        """End the program and kill every thread (from a hook: before the caller's next statement)."""
        self._finish()

    # -- threads -------------------------------------------------------------------------------
    def _spawn(self, name: str, body: list[nodes.Stmt], parent: ScriptThread | None, *, is_main: bool = False
               ) -> ScriptThread:
        thr = ScriptThread(self._next_id, name, self._budget)
        self._next_id += 1
        thr.gen = self._run_block(body, Frame(thr, self._globals if is_main else {}))
        if parent is not None:
            parent.children.append(thr)
        self._live[thr.id] = thr
        return thr

    def _close(self, doomed: list[ScriptThread]) -> None:
        for thr in doomed:
            thr.alive, thr.limit = False, -1
            self._live.pop(thr.id, None)
            if thr is not self._current:
                thr.gen.close()

    def _finish(self) -> None:
        self._running = False
        self._close(list(self._live.values()))
        self._sockets.close_all()

    def _kill(self, target: ScriptThread) -> None:
        doomed, stack = [], [target]
        while stack:
            thr = stack.pop()
            if thr.alive:
                doomed.append(thr)
                stack.extend(thr.children)
        self._close(doomed)
        if self._current in doomed:
            raise Killed


def _check_functions(program: nodes.Program, builtins: Mapping[str, Builtin]) -> None:
    """Refuse, before anything runs, a call of a function that is neither defined nor built in."""
    roots: list[nodes.Node] = list(program.body)
    for f in program.functions.values():
        roots += [*f.body, *(p.default for p in f.params if p.default is not None)]
    for node in nodes.walk_calls(roots):
        if isinstance(node, nodes.Call) and node.func not in program.functions and node.func not in builtins:
            raise URScriptSyntaxError(f"unknown function '{node.func}'", node.line, node.col)
