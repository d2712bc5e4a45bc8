"""URScript expressions, parsed by precedence climbing (:class:`ExpressionParser`).

Operator precedence, lowest first (all binary operators associate to the left):
``or``/``xor``, ``and``, ``not``, comparisons (``== != < > <= >=``), ``+ -``, ``* / %``,
unary ``-``/``+``, then calls and indexing. ``p[...]`` with six elements is a pose literal; with one
element it indexes a variable named ``p``. A negated number literal folds into one constant.
"""

from __future__ import annotations

from .ast import Binary, Call, Const, Expr, Index, ListExpr, Logic, Name, PoseExpr, Unary
from .cursor import TokenCursor
from .lexer import Token, TokenKind

#: Binary operators -> precedence (higher binds tighter); ``not`` sits between ``and`` and comparisons.
_BINARY = {"or": 1, "xor": 1, "and": 2, "==": 4, "!=": 4, "<": 4, ">": 4, "<=": 4, ">=": 4,
           "+": 5, "-": 5, "*": 6, "/": 6, "%": 6}
_NOT_PREC = 3


class ExpressionParser(TokenCursor):
    """Parses one expression at the cursor (:meth:`expression`)."""

    def expression(self, min_prec: int = 1) -> Expr:
        self.enter()
        if self.tok.is_keyword("not") and min_prec <= _NOT_PREC:
            op = self.advance()
            left: Expr = Unary(line=op.line, col=op.col, op="not", operand=self.expression(_NOT_PREC))
        else:
            left = self.unary()
        while True:
            tok = self.tok
            prec = _BINARY.get(tok.text) if tok.kind in (TokenKind.OP, TokenKind.KEYWORD) else None
            if prec is None or prec < min_prec:
                break
            self.advance()
            right = self.expression(prec + 1)
            node = Logic if tok.text in ("and", "or") else Binary
            left = node(line=tok.line, col=tok.col, op=tok.text, left=left, right=right)
        self.nesting -= 1
        return left

    def unary(self) -> Expr:
        if self.tok.is_op("-", "+"):
            op = self.advance()
            self.enter()
            operand = self.unary()
            self.nesting -= 1
            if isinstance(operand, Const) and type(operand.value) in (int, float):
                value = -operand.value if op.text == "-" else operand.value
                return Const(line=op.line, col=op.col, value=value)
            return Unary(line=op.line, col=op.col, op=op.text, operand=operand)
        return self.postfix()

    def postfix(self) -> Expr:
        node = self.primary()
        while True:
            if self.tok.is_op("["):
                line = self.advance().line
                node = Index(line=line, target=node, index=self.expression())
                self.expect_op("]")
            elif self.tok.is_op("("):
                raise self.error("only a function name can be called")
            else:
                return node

    def primary(self) -> Expr:
        tok = self.advance()
        kind, line = tok.kind, tok.line
        if kind is TokenKind.INT:
            return Const(line=line, value=int(tok.text))
        if kind is TokenKind.FLOAT:
            return Const(line=line, value=float(tok.text))
        if kind is TokenKind.STRING:
            return Const(line=line, value=tok.text)
        if tok.is_keyword("True", "False"):
            return Const(line=line, value=tok.text == "True")
        if kind is TokenKind.NAME:
            if self.tok.is_op("("):
                return self.call(tok)
            if tok.text == "p" and self.tok.is_op("["):
                return self.pose_or_index(tok)
            return Name(line=line, name=tok.text)
        if tok.is_op("("):
            inner = self.expression()
            self.expect_op(")")
            return inner
        if tok.is_op("["):
            return ListExpr(line=line, items=self.sequence("]"))
        raise self.error(f"unexpected {self.describe(tok)} in expression", tok)

    def sequence(self, closer: str) -> list[Expr]:
        items: list[Expr] = []
        while not self.tok.is_op(closer):
            if items:
                self.expect_op(",")
            items.append(self.expression())
        self.advance()
        return items

    def pose_or_index(self, tok: Token) -> Expr:
        self.advance()
        items = self.sequence("]")
        if len(items) == 6:
            return PoseExpr(line=tok.line, items=items)
        if len(items) == 1:
            return Index(line=tok.line, target=Name(line=tok.line, name="p"), index=items[0])
        raise self.error(f"a pose p[...] needs 6 elements, got {len(items)}", tok)

    def call(self, name: Token) -> Expr:
        self.advance()
        args: list[Expr] = []
        kwargs: list[tuple[str, Expr]] = []
        while not self.tok.is_op(")"):
            if args or kwargs:
                self.expect_op(",")
            if self.tok.kind is TokenKind.NAME and self.peek().is_op("="):
                key = self.advance().text
                self.advance()
                if any(k == key for k, _ in kwargs):
                    raise self.error(f"argument '{key}' given twice")
                kwargs.append((key, self.expression()))
            elif kwargs:
                raise self.error("positional argument after a keyword argument")
            else:
                args.append(self.expression())
        self.advance()
        return Call(line=name.line, col=name.col, func=name.text, args=args, kwargs=kwargs)
