"""URScript statements, executed for the interpreter (:class:`StatementExecutor`).

A block runs its statements in order and counts each one (and each loop iteration) against the
thread's budget for this control cycle. A statement with no blocking call runs at once, through a
table of one function per node class; a blocking one (``if``/``while`` with a blocking condition,
``join``, a statement with blocking calls) is a generator that yields once per cycle it waits.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from ...ur.urscript import ast as nodes
from ...ur.urscript.lexer import URScriptRuntimeError
from . import values as rt
from .expressions import ExpressionEvaluator
from .threads import BREAK, CONTINUE, MAX_CRITICAL_STATEMENTS, RETURN, Frame, Gen, Halted, ScriptThread
from .values import ThreadHandle, Value

_COPIED_EXPRS = (nodes.Name, nodes.Index, nodes.Call)


class StatementExecutor(ExpressionEvaluator):
    """Statement execution over the interpreter's state; call :meth:`_init_statements` once."""

    _budget: int
    _live: dict[int, ScriptThread]
    _running: bool
    _kill: Callable[[ScriptThread], None]

    def _init_statements(self) -> None:
        self._simple: dict[type, Any] = {
            nodes.ExprStmt: self._exec_expr, nodes.Assign: self._exec_assign, nodes.Return: self._exec_return,
            nodes.IndexAssign: self._exec_index_assign, nodes.Kill: self._exec_kill,
            nodes.Halt: self._exec_halt, nodes.Critical: self._exec_critical,
            nodes.FuncDef: lambda s, f: None, nodes.Break: lambda s, f: BREAK,
            nodes.Continue: lambda s, f: CONTINUE,
        }
        self._compound: dict[type, Any] = {
            nodes.If: self._exec_if, nodes.While: self._exec_while, nodes.Join: self._exec_join}

    def _over_budget(self, thr: ScriptThread, line: int) -> None:
        if not self._running:
            raise Halted
        where = " inside a critical section" if thr.critical else ""
        raise URScriptRuntimeError(
            f"runtime too much behind: thread '{thr.name}' ran {thr.count - 1} statements{where} in one "
            "control cycle without sync(), sleep() or a motion command", line)

    def _run_block(self, body: list[nodes.Stmt], frame: Frame) -> Gen:
        thr = frame.thread
        for stmt in body:
            thr.count += 1
            if thr.count > thr.limit:
                self._over_budget(thr, stmt.line)
            try:
                if stmt.blocks:
                    sig = yield from self._compound.get(type(stmt), self._exec_pending)(stmt, frame)
                else:
                    sig = self._simple[type(stmt)](stmt, frame)
            except URScriptRuntimeError as exc:
                if exc.line is None:
                    exc.line = stmt.line
                raise
            except RecursionError:
                raise URScriptRuntimeError("call stack too deep (runaway recursion)", stmt.line) from None
            if sig is not None:
                return sig
        return None

    def _exec_pending(self, stmt: nodes.Stmt, frame: Frame) -> Gen:
        for call in stmt.pending:
            frame.memo[id(call)] = yield from self._call_gen(call, frame)
        return self._simple[type(stmt)](stmt, frame)

    def _exec_expr(self, s: nodes.ExprStmt, frame: Frame) -> None:
        self._eval(s.expr, frame)

    def _assigned(self, e: nodes.Expr, frame: Frame, target: str) -> Value:
        v = self._eval(e, frame)
        if v is None:
            raise URScriptRuntimeError(f"the value assigned to '{target}' is void (the call returns nothing)")
        return rt.copy_value(v) if isinstance(v, list) and isinstance(e, _COPIED_EXPRS) else v

    def _exec_assign(self, s: nodes.Assign, frame: Frame) -> None:
        v = self._assigned(s.value, frame, s.name)
        if s.scope == "global":
            self._globals[s.name] = v
        elif s.scope == "local" or s.name in frame.locals or s.name not in self._globals:
            frame.locals[s.name] = v
        else:
            self._globals[s.name] = v

    def _exec_index_assign(self, s: nodes.IndexAssign, frame: Frame) -> None:
        container = self._lookup(s.name, frame)
        indices = [self._eval(i, frame) for i in s.indices]
        value = self._assigned(s.value, frame, f"{s.name}[...]")
        for i in indices[:-1]:
            container = rt.index(container, i)
        if not isinstance(container, list):
            raise URScriptRuntimeError(f"cannot assign an element of a {rt.type_name(container)}")
        rt.index(container, indices[-1])
        container[indices[-1]] = value

    def _exec_return(self, s: nodes.Return, frame: Frame) -> object:
        frame.retval = None if s.value is None else self._eval(s.value, frame)
        return RETURN

    def _exec_halt(self, s: nodes.Halt, frame: Frame) -> None:
        raise Halted

    def _exec_kill(self, s: nodes.Kill, frame: Frame) -> None:
        target = self._thread_of(self._eval(s.handle, frame), "kill")
        if target is not None:
            self._kill(target)

    def _exec_critical(self, s: nodes.Critical, frame: Frame) -> None:
        thr = frame.thread
        if s.enter:
            if thr.critical == 0:
                thr.saved = thr.count
            thr.critical += 1
        elif thr.critical:
            thr.critical -= 1
            if thr.critical == 0:
                thr.count = min(thr.count, thr.saved)
        if self._running:
            thr.limit = MAX_CRITICAL_STATEMENTS if thr.critical else self._budget

    def _exec_if(self, s: nodes.If, frame: Frame) -> Gen:
        for cond, body in s.branches:
            if rt.truth((yield from self._gen_eval(cond, frame)) if cond.blocks else self._eval(cond, frame)):
                return (yield from self._run_block(body, frame))
        return (yield from self._run_block(s.orelse, frame))

    def _exec_while(self, s: nodes.While, frame: Frame) -> Gen:
        thr, cond, body = frame.thread, s.cond, s.body
        while rt.truth((yield from self._gen_eval(cond, frame)) if cond.blocks else self._eval(cond, frame)):
            sig = yield from self._run_block(body, frame)
            if sig is BREAK:
                break
            if sig is RETURN:
                return sig
            thr.count += 1
            if thr.count > thr.limit:
                self._over_budget(thr, s.line)
        return None

    def _exec_join(self, s: nodes.Join, frame: Frame) -> Gen:
        h = (yield from self._gen_eval(s.handle, frame)) if s.handle.blocks else self._eval(s.handle, frame)
        target = self._thread_of(h, "join")
        if target is frame.thread:
            raise URScriptRuntimeError("a thread cannot join itself")
        while target is not None and target.alive:
            yield
        return None

    def _thread_of(self, h: Value, what: str) -> ScriptThread | None:
        if isinstance(h, ThreadHandle):
            return self._live.get(h.id)
        if type(h) is int:
            return None
        raise URScriptRuntimeError(f"{what} needs a thread handle, got {rt.type_name(h)}")
