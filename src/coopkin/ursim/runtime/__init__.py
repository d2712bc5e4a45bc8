"""The URScript runtime of the simulated UR controller: a cycle-stepped interpreter and its built-ins.

The language (lexer, parser, AST) lives in :mod:`coopkin.ur.urscript`; this runtime acts on an arm
through a ``ControllerHooks`` object.

Typical use::

    program = parse_program(text)           # URScriptSyntaxError on bad text
    interp = Interpreter(program, hooks)    # hooks: a ControllerHooks implementation
    while interp.running:
        interp.step()                       # one control cycle; URScriptRuntimeError on faults

Execution model. ``Interpreter.step()`` advances all live threads by exactly one control cycle,
in creation order (main first). A thread runs until it reaches a point that uses physical time
and then yields; ``period`` is ``hooks.get_steptime()``:

* ``sync()``: the rest of this cycle (1 cycle);
* ``sleep(t)``: ceil(t / period) cycles;
* ``speedj(qd, a, t)``: calls ``hooks.speedj`` once, then ceil(t / period) cycles (at least 1);
  without ``t`` (or t = 0) at least 1 cycle and then until ``hooks.motion_done()``;
* ``servoj(...)``: calls ``hooks.servoj``, then ceil(t / period) cycles (at least 1);
* ``speedl(xd, a, t)``: as speedj;
* ``stopj``, ``stopl``, ``movej``, ``movel``, ``movep``, ``movec``, ``servoc``: call the hook, then at
  least 1 cycle and until ``hooks.motion_done()``;
* ``socket_read_*``: 0 cycles when enough bytes have arrived, else one poll per cycle until they
  have or the timeout ran out (:mod:`.sockets`); a blocking ``popup``: until it is closed;
* ``join h``: until thread ``h`` has ended.

The built-ins are grouped by topic: :mod:`.pure` (maths, strings, lists), :mod:`.pose_math`,
:mod:`.motion`, :mod:`.state` (getters, kinematics), :mod:`.io` (registers, IO, TCP, payload,
watchdog, messages) and :mod:`.sockets`; :mod:`.hooks` is what they need from the controller. A call
of a function that is neither defined nor built in is refused before the program runs.

``run`` starts a thread on the next step. A thread that runs ``max_statements_per_step``
statements (loop iterations included) in one cycle fails with "runtime too much behind"; inside
``enter_critical ... exit_critical`` the budget is ``MAX_CRITICAL_STATEMENTS``. The program ends
when the main code returns, on ``halt``, on ``Interpreter.stop()`` or on a runtime error; all of
its threads die with it.

Scoping follows the manual: variables assigned in the main program are global; elsewhere a free
variable is the global of that name if one exists, else local; ``global``/``local`` force it.
Lists and poses are values (assignment and argument passing copy them). Blocking calls inside a
larger expression run before the rest of that expression is evaluated.
"""

from .builtins import (
    PURE_BUILTINS,
    Builtin,
    ControllerHooks,
    Pose,
    ThreadHandle,
    Wait,
    robot_builtins,
    to_str,
)
from .interpreter import Interpreter
from .threads import MAX_CRITICAL_STATEMENTS, MAX_STATEMENTS_PER_STEP

__all__ = [
    "MAX_CRITICAL_STATEMENTS",
    "MAX_STATEMENTS_PER_STEP",
    "PURE_BUILTINS",
    "Builtin",
    "ControllerHooks",
    "Interpreter",
    "Pose",
    "ThreadHandle",
    "Wait",
    "robot_builtins",
    "to_str",
]
