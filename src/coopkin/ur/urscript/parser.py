"""URScript parser: text -> ``Program``, by recursive descent over statements (expressions:
:mod:`.expressions`, precedence climbing).

Statements end at a newline, or where the next token can only start a new statement (a name or a
statement keyword on the same line, as in ur_rtde's ``x = # comment`` / ``0    global y = ...``).
``def``, ``thread`` and ``sec`` define functions, threads and secondary programs. Leading
``stop program`` lines (UR's drivers send them before a program) are skipped. Pathological texts get
a syntax error, never a Python recursion error: blocks, brackets and unary operators nest at most
:data:`.cursor.MAX_NESTING` deep, and an expression tree is at most ``MAX_EXPR_DEPTH`` nodes deep.
"""

from __future__ import annotations

from .ast import (
    Assign,
    Break,
    Continue,
    Critical,
    Expr,
    ExprStmt,
    FuncDef,
    Halt,
    If,
    Index,
    IndexAssign,
    Join,
    Kill,
    Name,
    Param,
    Program,
    Return,
    RunExpr,
    Stmt,
    While,
    deepest_expression,
)
from .expressions import ExpressionParser
from .lexer import Token, TokenKind, URScriptSyntaxError, tokenize

MAX_EXPR_DEPTH = 120
_BLOCK_END = ("end", "elif", "else")
_STATEMENT_KEYWORDS = frozenset({"def", "sec", "thread", "if", "while", "return", "global", "local", "run",
                                 "join", "kill", "halt", "break", "continue", "enter_critical",
                                 "exit_critical", "True", "False"})


def parse_program(source: str) -> Program:
    """Parse URScript text; raises URScriptSyntaxError with the offending line and column."""
    return _Parser(tokenize(source)).program(source)


class _Parser(ExpressionParser):
    def __init__(self, tokens: list[Token]) -> None:
        super().__init__(tokens)
        self.loop_depth = 0
        self.functions: dict[str, FuncDef] = {}

    # -- statement boundaries ------------------------------------------------------------------
    def starts_statement(self, tok: Token) -> bool:
        if tok.kind is TokenKind.KEYWORD:
            return tok.text in _STATEMENT_KEYWORDS
        return tok.kind is TokenKind.NAME

    def end_of_statement(self) -> None:
        if self.tok.kind is TokenKind.NEWLINE:
            self.advance()
        elif not (self.tok.kind is TokenKind.EOF or self.tok.is_keyword(*_BLOCK_END)
                  or self.starts_statement(self.tok)):
            raise self.error(f"unexpected {self.describe(self.tok)} after statement")

    def skip_stop_program(self) -> None:
        while (self.tok.kind is TokenKind.NAME and self.tok.text == "stop" and self.peek().text == "program"
               and self.peek(2).kind in (TokenKind.NEWLINE, TokenKind.EOF)):
            self.advance()
            self.advance()
            self.skip_newlines()

    # -- program and blocks --------------------------------------------------------------------
    def program(self, source: str) -> Program:
        body: list[Stmt] = []
        self.skip_newlines()
        self.skip_stop_program()
        while self.tok.kind is not TokenKind.EOF:
            if self.tok.is_keyword(*_BLOCK_END):
                raise self.error(f"unexpected '{self.tok.text}' outside a block")
            body.append(self.statement())
            self.skip_newlines()
        defs = [s for s in body if isinstance(s, FuncDef) and not s.is_thread]
        only_defs = all(isinstance(s, FuncDef) for s in body)
        main = defs[-1] if only_defs and defs else None
        program = Program(body=body, functions=self.functions, main=main, source=source)
        deepest = deepest_expression(program, MAX_EXPR_DEPTH)
        if deepest is not None:
            raise URScriptSyntaxError(f"expression nested more than {MAX_EXPR_DEPTH} levels deep",
                                      deepest.line, deepest.col)
        return program

    def block(self, opener: Token, what: str) -> list[Stmt]:
        body: list[Stmt] = []
        self.enter()
        self.skip_newlines()
        while not self.tok.is_keyword(*_BLOCK_END):
            if self.tok.kind is TokenKind.EOF:
                raise self.error(f"expected 'end' to close {what} opened on line {opener.line}")
            body.append(self.statement())
            self.skip_newlines()
        self.nesting -= 1
        return body

    # -- statements ----------------------------------------------------------------------------
    def statement(self) -> Stmt:
        tok = self.tok
        if tok.kind is TokenKind.KEYWORD:
            handler = getattr(self, f"stmt_{tok.text}", None)
            if handler is not None:
                return handler()
        stmt = self.simple_statement()
        self.end_of_statement()
        return stmt

    def stmt_def(self) -> Stmt:
        return self.function(is_thread=False)

    def stmt_sec(self) -> Stmt:
        return self.function(is_thread=False)

    def stmt_thread(self) -> Stmt:
        return self.function(is_thread=True)

    def function(self, *, is_thread: bool) -> FuncDef:
        opener = self.advance()
        kind = {"def": "function", "sec": "secondary program", "thread": "thread"}[opener.text]
        name = self.expect_name(f"a {kind} name")
        self.expect_op("(")
        params: list[Param] = []
        while not self.tok.is_op(")"):
            if params:
                self.expect_op(",")
            pname = self.expect_name("a parameter name")
            default = None
            if self.tok.is_op("="):
                self.advance()
                default = self.expression()
            elif params and params[-1].default is not None:
                raise self.error(f"parameter '{pname}' without a default follows one with a default")
            params.append(Param(pname, default))
        self.expect_op(")")
        if is_thread and params:
            raise self.error(f"thread '{name}' cannot take parameters", opener)
        self.expect_op(":")
        saved_depth, self.loop_depth = self.loop_depth, 0
        body = self.block(opener, f"{opener.text} '{name}'")
        self.loop_depth = saved_depth
        self.expect_keyword("end")
        self.end_of_statement()
        if name in self.functions:
            first = self.functions[name].line
            raise self.error(f"'{name}' is already defined on line {first}", opener)
        node = FuncDef(line=opener.line, col=opener.col, name=name, params=params, body=body,
                       is_thread=is_thread, is_secondary=opener.text == "sec")
        self.functions[name] = node
        return node

    def stmt_if(self) -> Stmt:
        opener = self.advance()
        branches = [(self.condition(), self.block(opener, "'if'"))]
        orelse: list[Stmt] = []
        while self.tok.is_keyword("elif"):
            self.advance()
            branches.append((self.condition(), self.block(opener, "'if'")))
        if self.tok.is_keyword("else"):
            self.advance()
            self.expect_op(":")
            orelse = self.block(opener, "'if'")
        self.expect_keyword("end", f"to close 'if' opened on line {opener.line}")
        self.end_of_statement()
        return If(line=opener.line, branches=branches, orelse=orelse)

    def stmt_while(self) -> Stmt:
        opener = self.advance()
        cond = self.condition()
        self.loop_depth += 1
        body = self.block(opener, "'while'")
        self.loop_depth -= 1
        self.expect_keyword("end", f"to close 'while' opened on line {opener.line}")
        self.end_of_statement()
        return While(line=opener.line, cond=cond, body=body)

    def condition(self) -> Expr:
        cond = self.expression()
        self.expect_op(":")
        return cond

    def simple_statement(self) -> Stmt:
        tok = self.tok
        line = tok.line
        if tok.is_keyword("global", "local"):
            self.advance()
            name = self.expect_name("a variable name")
            self.expect_op("=")
            return Assign(line=line, name=name, value=self.assigned_value(), scope=tok.text)
        if tok.is_keyword("return"):
            self.advance()
            at_end = self.tok.kind in (TokenKind.NEWLINE, TokenKind.EOF) or self.tok.is_keyword("end")
            return Return(line=line, value=None if at_end else self.expression())
        if tok.is_keyword("break", "continue"):
            self.advance()
            if self.loop_depth == 0:
                raise self.error(f"'{tok.text}' outside a loop", tok)
            return Break(line=line) if tok.text == "break" else Continue(line=line)
        if tok.is_keyword("halt"):
            self.advance()
            return Halt(line=line)
        if tok.is_keyword("join", "kill"):
            self.advance()
            handle = self.expression()
            return Join(line=line, handle=handle) if tok.text == "join" else Kill(line=line, handle=handle)
        if tok.is_keyword("enter_critical", "exit_critical"):
            self.advance()
            if self.tok.is_op("("):
                self.advance()
                self.expect_op(")")
            return Critical(line=line, enter=tok.text == "enter_critical")
        if tok.is_keyword("run"):
            return ExprStmt(line=line, expr=self.run_expr())
        target = self.expression()
        if not self.tok.is_op("="):
            return ExprStmt(line=line, expr=target)
        self.advance()
        value = self.assigned_value()
        if isinstance(target, Name):
            return Assign(line=line, name=target.name, value=value)
        indices: list[Expr] = []
        while isinstance(target, Index):
            indices.insert(0, target.index)
            target = target.target
        if not (indices and isinstance(target, Name)):
            raise self.error("cannot assign to this expression", tok)
        return IndexAssign(line=line, name=target.name, indices=indices, value=value)

    def assigned_value(self) -> Expr:
        return self.run_expr() if self.tok.is_keyword("run") else self.expression()

    def run_expr(self) -> Expr:
        line = self.advance().line
        name = self.expect_name("a thread name after 'run'")
        self.expect_op("(")
        self.expect_op(")")
        return RunExpr(line=line, thread=name)
