"""URScript expressions and calls, evaluated for the interpreter (:class:`ExpressionEvaluator`).

A node with no blocking call is evaluated at once, through a table of one function per node class.
A blocking one first runs its pending blocking calls as generators (yielding once per control cycle
they use) and memoizes their values in the frame; a user function runs its body as statements.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from ...ur.urscript import ast as nodes
from ...ur.urscript.lexer import URScriptRuntimeError
from . import values as rt
from .threads import RETURN, Frame, Gen, ScriptThread
from .values import Builtin, ThreadHandle, Value, Wait


class ExpressionEvaluator:
    """Expression evaluation over the interpreter's state; call :meth:`_init_expressions` once."""

    _builtins: dict[str, Builtin]
    _functions: Mapping[str, nodes.FuncDef]
    _globals: dict[str, Value]
    _run_block: Callable[[list[nodes.Stmt], Frame], Gen]
    _spawn: Callable[[str, list[nodes.Stmt], ScriptThread | None], ScriptThread]

    def _init_expressions(self) -> None:
        self._params = {name: tuple(p.name for p in f.params) for name, f in self._functions.items()}
        tbl: dict[type, Any] = {}
        binary, unary = rt.binary, rt.unary
        tbl.update({
            nodes.Const: lambda e, f: e.value,
            nodes.Name: lambda e, f: f.locals[e.name] if e.name in f.locals else self._lookup(e.name, f),
            nodes.Call: self._eval_call, nodes.Logic: self._eval_logic,
            nodes.Binary: lambda e, f: binary(e.op, tbl[e.left.__class__](e.left, f),
                                              tbl[e.right.__class__](e.right, f)),
            nodes.Index: lambda e, f: rt.index(tbl[e.target.__class__](e.target, f),
                                                 tbl[e.index.__class__](e.index, f)),
            nodes.ListExpr: lambda e, f: [tbl[x.__class__](x, f) for x in e.items],
            nodes.PoseExpr: lambda e, f: rt.make_pose([tbl[x.__class__](x, f) for x in e.items]),
            nodes.Unary: lambda e, f: unary(e.op, tbl[e.operand.__class__](e.operand, f)),
            nodes.RunExpr: self._eval_run,
        })
        self._eval_table = tbl

    # -- expressions ---------------------------------------------------------------------------
    def _eval(self, e: nodes.Expr, frame: Frame) -> Value:
        return self._eval_table[e.__class__](e, frame)

    def _gen_eval(self, e: nodes.Expr, frame: Frame) -> Gen:
        if isinstance(e, nodes.Call) and e.self_blocks:
            return (yield from self._call_gen(e, frame))
        for call in e.pending:
            frame.memo[id(call)] = yield from self._call_gen(call, frame)
        return self._eval(e, frame)

    def _lookup(self, name: str, frame: Frame) -> Value:
        try:
            return frame.locals[name]
        except KeyError:
            pass
        try:
            return self._globals[name]
        except KeyError:
            raise URScriptRuntimeError(f"variable '{name}' is not defined") from None

    def _eval_logic(self, e: nodes.Logic, frame: Frame) -> bool:
        left = rt.truth(self._eval(e.left, frame))
        if left is (e.op == "or"):
            return left
        return rt.truth(self._eval(e.right, frame))

    def _eval_run(self, e: nodes.RunExpr, frame: Frame) -> ThreadHandle:
        func = self._functions.get(e.thread)
        if func is None or not func.is_thread:
            what = "is a function, not a thread" if func is not None else "is not a defined thread"
            raise URScriptRuntimeError(f"cannot run '{e.thread}': it {what}")
        return self._spawn(func.name, func.body, frame.thread).handle

    # -- calls ---------------------------------------------------------------------------------
    def _arguments(self, call: nodes.Call, frame: Frame) -> tuple[list[Value], dict[str, Value] | None]:
        tbl = self._eval_table
        args = [tbl[a.__class__](a, frame) for a in call.args]
        return args, ({k: tbl[v.__class__](v, frame) for k, v in call.kwargs} if call.kwargs else None)

    def _eval_call(self, call: nodes.Call, frame: Frame) -> Value:
        if call.self_blocks:
            return frame.memo.pop(id(call))
        args, kwargs = self._arguments(call, frame)
        func = self._functions.get(call.func)
        if func is not None:
            gen = self._user_call(func, args, kwargs, frame.thread)
            try:
                gen.send(None)
            except StopIteration as done:
                return done.value
            raise AssertionError(f"non-blocking call '{call.func}' tried to wait")
        return self._apply(call.func, self._builtins[call.func], args, kwargs)

    def _call_gen(self, call: nodes.Call, frame: Frame) -> Gen:
        for inner in call.pending:
            frame.memo[id(inner)] = yield from self._call_gen(inner, frame)
        args, kwargs = self._arguments(call, frame)
        func = self._functions.get(call.func)
        if func is not None:
            return (yield from self._user_call(func, args, kwargs, frame.thread))
        result = self._apply(call.func, self._builtins[call.func], args, kwargs)
        if not isinstance(result, Wait):
            return result
        for _ in range(result.cycles):
            yield
        if result.until is not None:
            while not result.until():
                yield
        return None if result.result is None else result.result()

    @staticmethod
    def _apply(name: str, builtin: Builtin, args: list[Value], kwargs: dict[str, Value] | None) -> Value:
        try:
            return builtin.fn(*builtin.bind(name, args, kwargs))
        except (ArithmeticError, ValueError, TypeError, IndexError) as exc:
            raise URScriptRuntimeError(f"{name}(): {exc}") from exc

    def _user_call(
        self, func: nodes.FuncDef, args: list[Value], kwargs: dict[str, Value] | None, thread: ScriptThread
    ) -> Gen:
        if func.is_thread:
            raise URScriptRuntimeError(f"'{func.name}' is a thread: start it with 'run {func.name}()'")
        names = self._params[func.name]
        if kwargs or len(args) != len(names):
            args = rt.bind_arguments(func.name, names, args, kwargs)
        frame = Frame(thread, {})
        for param, value in zip(func.params, args, strict=True):
            if value is rt.MISSING:
                d = param.default
                if d is None:
                    raise URScriptRuntimeError(f"{func.name}() is missing argument '{param.name}'")
                value = (yield from self._gen_eval(d, frame)) if d.blocks else self._eval(d, frame)
            frame.locals[param.name] = rt.copy_value(value)
        sig = yield from self._run_block(func.body, frame)
        return frame.retval if sig is RETURN else None
