"""URScript grammar as UR's manual and UR's own clients write it: continued lines, ``sec``, drivers'
``stop program`` lines, errors with line and column, and pathological texts refused cleanly."""

from pathlib import Path

import pytest
from urcl_render import render

from coopkin.ur.urscript import URScriptSyntaxError, parse_program
from coopkin.ur.urscript import ast as nodes
from coopkin.ur.urscript.cursor import MAX_NESTING
from coopkin.ur.urscript.lexer import MAX_SOURCE_CHARS
from coopkin.ur.urscript.parser import MAX_EXPR_DEPTH

DATA = Path(__file__).parent / "data"


@pytest.mark.parametrize("name", ["rtde_control_cb3.script", "rtde_control_eseries.script"])
def test_ur_rtde_control_scripts_parse(name):
    # The exact texts ur_rtde 1.6.5 uploads (captured from its RTDEControlInterface).
    program = parse_program((DATA / "ur_rtde" / name).read_text())
    assert program.main is not None and program.main.name == "rtde_control"
    assert {"process_cmd", "rtde_cmd", "servo_thread", "force_thread"} <= set(program.functions)
    # "global reg_offset_float = # comment" then "0    global reg_offset_int = ..." on the next line
    first = program.main.body[:3]
    assert [(s.name, s.scope, s.value.value) for s in first] == [
        ("reg_offset_float", "global", 0), ("reg_offset_int", "global", 0), ("force_mode_type", "global", 2)]


def test_external_control_script_parses_as_the_driver_sends_it():
    program = parse_program(render("127.0.0.1", 50001, 50003, 50004))
    assert program.main is not None and program.main.name == "externalControl"
    assert {"servoThread", "trajectoryThread", "script_commands"} <= set(program.functions)


def test_expressions_continue_across_lines_and_statements_may_share_a_line():
    program = parse_program("x = 1 +\n  2 *\n  3\ny = x ==\n 7 and\n True\nz = 1  w = 2\n")
    x, y, z, w = program.body
    assert isinstance(x.value, nodes.Binary) and x.value.op == "+" and x.line == 1
    assert isinstance(y.value, nodes.Logic) and y.value.op == "and"
    assert (z.name, w.name, z.line, w.line) == ("z", "w", 7, 7)


def test_sec_defines_a_secondary_program():
    program = parse_program("sec io():\n  set_standard_digital_out(0, True)\nend\n")
    assert program.main is not None and program.main.is_secondary and not program.main.is_thread


@pytest.mark.parametrize(("src", "line", "column", "text"), [
    ("def prog():\n  x = = 1\nend\n", 2, 7, "unexpected '='"),
    ("def prog():\n  y = 3 @ 2\nend\n", 2, 9, "unexpected character '@'"),
    ("x = (1 +\n 2\ny = 3\n", 3, 1, "expected ')'"),
    ("stop program\nx = 1 2\n", 2, 7, "after statement"),
])
def test_syntax_errors_carry_line_and_column(src, line, column, text):
    with pytest.raises(URScriptSyntaxError) as info:
        parse_program(src)
    assert (info.value.line, info.value.column) == (line, column)
    assert text in str(info.value) and str(info.value).endswith(f"(column {column})")


@pytest.mark.parametrize(("src", "text"), [
    ("x = " + "(" * 5000 + "1" + ")" * 5000 + "\n", f"nested more than {MAX_NESTING} levels"),
    ("x = " + "[" * 5000 + "]" * 5000 + "\n", f"nested more than {MAX_NESTING} levels"),
    ("x = " + "-" * 5000 + "1\n", f"nested more than {MAX_NESTING} levels"),
    ("x = " + "not " * 5000 + "True\n", f"nested more than {MAX_NESTING} levels"),
    ("if True:\n" * 5000 + "end\n" * 5000, f"nested more than {MAX_NESTING} levels"),
    ("x = 1" + " + 1" * 5000 + "\n", f"expression nested more than {MAX_EXPR_DEPTH} levels"),
    ("x = 1\n" * (MAX_SOURCE_CHARS // 6 + 1), "longer than"),
])
def test_pathological_scripts_get_a_syntax_error_not_a_recursion_error(src, text):
    with pytest.raises(URScriptSyntaxError, match=text):
        parse_program(src)


def test_an_expression_at_the_depth_limit_still_parses():
    parse_program("x = " + "(" * (MAX_NESTING - 1) + "1" + ")" * (MAX_NESTING - 1) + "\n")
    parse_program("x = 1" + " + 1" * (MAX_EXPR_DEPTH - 1) + "\n")
