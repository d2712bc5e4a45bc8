"""A cursor over the lexer's tokens, for the URScript parser: lookahead, expectations whose errors
name what was found instead, and the guard that keeps nesting at most ``MAX_NESTING`` deep (blocks,
brackets, unary operators), so a pathological text gets a syntax error, never a recursion error.
"""

from __future__ import annotations

from .lexer import Token, TokenKind, URScriptSyntaxError

MAX_NESTING = 100


class TokenCursor:
    """The position in a token list (ending with EOF) and the current nesting depth."""

    def __init__(self, tokens: list[Token]) -> None:
        self.tokens = tokens
        self.pos = 0
        self.nesting = 0

    @property
    def tok(self) -> Token:
        return self.tokens[self.pos]

    def peek(self, offset: int = 1) -> Token:
        return self.tokens[min(self.pos + offset, len(self.tokens) - 1)]

    def advance(self) -> Token:
        tok = self.tokens[self.pos]
        if tok.kind is not TokenKind.EOF:
            self.pos += 1
        return tok

    def error(self, what: str, tok: Token | None = None) -> URScriptSyntaxError:
        tok = tok or self.tok
        return URScriptSyntaxError(what, tok.line, tok.col)

    def enter(self) -> None:
        self.nesting += 1
        if self.nesting > MAX_NESTING:
            raise self.error(f"nested more than {MAX_NESTING} levels deep")

    def describe(self, tok: Token) -> str:
        if tok.kind is TokenKind.EOF:
            return "end of program"
        if tok.kind is TokenKind.NEWLINE:
            return "end of line"
        return repr(tok.text)

    def expect_op(self, op: str) -> Token:
        if not self.tok.is_op(op):
            raise self.error(f"expected '{op}', found {self.describe(self.tok)}")
        return self.advance()

    def expect_keyword(self, word: str, context: str = "") -> Token:
        if not self.tok.is_keyword(word):
            suffix = f" {context}" if context else ""
            raise self.error(f"expected '{word}'{suffix}, found {self.describe(self.tok)}")
        return self.advance()

    def expect_name(self, what: str) -> str:
        if self.tok.kind is not TokenKind.NAME:
            raise self.error(f"expected {what}, found {self.describe(self.tok)}")
        return self.advance().text

    def skip_newlines(self) -> None:
        while self.tok.kind is TokenKind.NEWLINE:
            self.advance()
