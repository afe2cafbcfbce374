"""The system file (``.poly``): a polynomial system as text, and its reader.

One statement per line (README, "Polynomial systems", has the grammar)::

    # the f and g series of the two-body problem, to order 4
    input mu, sigma, eps, t
    parameter half = 1/2          # a parameter with a value (exact); without one, a symbol
    f = 1 - half*mu*t^2 + half*mu*sigma*t^3
    g = t - mu*t^3/6
    output f, g

A line ending in an operator or a comma, or inside parentheses, goes on to the next line. Inputs
and parameters are declared before the expressions that use them; a named expression may be used
before its line. The reader is a small recursive-descent parser over a regular-expression scanner
(no ``eval``), with explicit limits on the file's size (the input limit of :mod:`compiler.files`)
and on nesting (:data:`MAX_DEPTH`); every mistake is an :class:`SourceError` that names the file, the line and
the column. It builds the graph with :class:`compiler.system.SystemBuilder` as it reads.
"""

from __future__ import annotations

import re
from decimal import Decimal, InvalidOperation
from fractions import Fraction
from pathlib import Path
from typing import Iterator

from .errors import InputError
from .graph import CalculatingGraph
from .system import Lin, Outside, SystemBuilder, constant_of, is_constant
from .files import read_bytes

SUFFIX = ".poly"
"""The suffix of a system file."""

MAX_DEPTH = 100
"""How deep parentheses, signs and sin/cos calls may nest (each level is a few frames of the
reader's recursion, well within Python's limit)."""

MAX_DIGITS = 400
"""The most significant digits of a number, and the largest power of ten it may carry."""

NOT_POLYNOMIAL = frozenset({"exp", "log", "ln", "sqrt", "tan", "cot", "sec", "csc", "asin", "acos",
                            "atan", "atan2", "sinh", "cosh", "tanh", "abs", "pow", "min", "max",
                            "floor", "ceil", "sign"})
"""Functions a reader may try, which a polynomial system has not (a clearer message)."""


class SourceError(InputError):
    """A mistake in a system file, at ``line`` and ``column`` (1-based): printed as
    ``FILE:LINE:COLUMN: message``."""

    def __init__(self, message: str, file: str, line: int, column: int):
        super().__init__(message, file=f"{file}:{line}:{column}")
        self.path = file
        self.line = line
        self.column = column


_TOKEN = re.compile(r"""
    (?P<space>[ \t\f\r]+)
  | (?P<comment>\#[^\n]*)
  | (?P<newline>\n)
  | (?P<number>(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?)
  | (?P<name>[A-Za-z][A-Za-z0-9_]*)
  | (?P<op>\*\*|[-+*/^(),=])
""", re.VERBOSE)

_CONTINUES = frozenset({"+", "-", "*", "/", "^", "**", "(", ",", "="})
"""A line ending in one of these goes on to the next."""


class _Token:
    __slots__ = ("kind", "text", "line", "column")

    def __init__(self, kind: str, text: str, line: int, column: int):
        self.kind, self.text, self.line, self.column = kind, text, line, column

    def __repr__(self) -> str:
        return f"{self.kind}:{self.text!r}@{self.line}:{self.column}"

    def shown(self) -> str:
        return "the end of the line" if self.kind in ("newline", "end") else f"'{self.text}'"


def _scan(text: str, file: str) -> Iterator[_Token]:
    """The tokens of ``text``, with the newlines that end a statement (not those inside
    parentheses or after an operator), and a last ``end`` token."""
    pos, line, start, depth = 0, 1, 0, 0
    last = None
    n = len(text)
    match = _TOKEN.match
    while pos < n:
        m = match(text, pos)
        if m is None:
            ch = text[pos]
            shown = repr(ch) if ch.isprintable() else f"U+{ord(ch):04X}"
            raise SourceError(f"unexpected character {shown}", file, line, pos - start + 1)
        kind = m.lastgroup
        column = pos - start + 1
        pos = m.end()
        if kind == "newline":
            line += 1
            start = pos
            if depth == 0 and last is not None and last not in _CONTINUES:
                last = None
                yield _Token("newline", "\n", line - 1, column)
            continue
        if kind in ("space", "comment"):
            continue
        t = m.group()
        if t == "(":
            depth += 1
        elif t == ")":
            depth = max(depth - 1, 0)
        last = t if kind == "op" else kind
        yield _Token(kind, t, line, column)  # type: ignore[arg-type]
    if last is not None:
        yield _Token("newline", "\n", line, pos - start + 1)
    yield _Token("end", "", line, pos - start + 1)


def number(text: str) -> Fraction:
    """A number as written, exactly; refused (ValueError) beyond :data:`MAX_DIGITS`."""
    try:
        d = Decimal(text)
    except InvalidOperation:  # pragma: no cover - the scanner takes only numbers
        raise ValueError(f"'{text}' is not a number") from None
    digits = d.as_tuple().digits
    if len(digits) > MAX_DIGITS or abs(d.adjusted()) > MAX_DIGITS:
        raise ValueError(f"'{text[:40]}' has more than {MAX_DIGITS} digits or a power of ten beyond "
                         f"±{MAX_DIGITS}")
    return Fraction(d)


class _Reader:
    """The recursive-descent reader: one method per rule of the grammar."""

    def __init__(self, text: str, file: str, name: str):
        self.file = file
        self.tokens = _scan(text, file)
        self.tok = next(self.tokens)
        self.b = SystemBuilder(name)
        self.outputs: list[tuple[str, _Token]] = []

    # ---------------------------------------------------------------- tokens
    def error(self, message: str, at: _Token | None = None) -> SourceError:
        t = at or self.tok
        return SourceError(message, self.file, t.line, t.column)

    def advance(self) -> _Token:
        t = self.tok
        self.tok = next(self.tokens)
        return t

    def expect(self, text: str, what: str | None = None) -> _Token:
        if self.tok.text != text or self.tok.kind not in ("op",):
            raise self.error(f"expected {what or repr(text)}, found {self.tok.shown()}")
        return self.advance()

    def name_token(self, what: str) -> _Token:
        if self.tok.kind != "name":
            raise self.error(f"expected {what}, found {self.tok.shown()}")
        return self.advance()

    def end_of_statement(self) -> None:
        if self.tok.kind != "newline":
            what = "an operator (+, -, *, /, ^) or " if self.tok.kind in ("name", "number") or \
                self.tok.text == "(" else ""
            raise self.error(f"expected {what}the end of the line, found {self.tok.shown()}")
        self.advance()

    def outside(self, exc: Outside, at: _Token) -> SourceError:
        where = exc.where if isinstance(exc.where, _Token) else at
        return self.error(exc.message, where)

    # ---------------------------------------------------------------- statements
    def read(self) -> CalculatingGraph:
        while self.tok.kind != "end":
            self.statement()
        try:
            return self.b.finish([(n, t) for n, t in self.outputs])
        except Outside as exc:
            raise self.outside(exc, self.tok) from None

    def statement(self) -> None:
        t = self.tok
        if t.kind == "newline":
            self.advance()
            return
        if t.kind != "name":
            raise self.error(f"expected a statement (input, parameter, output or NAME = ...), found "
                             f"{t.shown()}")
        word = t.text
        if word in ("input", "parameter", "output"):
            self.advance()
            while True:
                self.declaration(word)
                if self.tok.text != ",":
                    break
                self.advance()
            self.end_of_statement()
            return
        self.advance()
        if self.tok.text != "=":
            raise self.error(f"expected '=' after '{word}' (a statement is input, parameter, output or "
                             f"NAME = expression), found {self.tok.shown()}")
        self.advance()
        try:
            self.b.begin(word)
        except Outside as exc:
            raise self.error(exc.message, t) from None
        lin = self.sum(0)
        self.end_of_statement()
        self.b.define(word, lin, t)

    def declaration(self, word: str) -> None:
        t = self.name_token("a name")
        if word == "output":
            self.outputs.append((t.text, t))
            return
        try:
            if word == "input":
                self.b.add_input(t.text)
                return
            value = None
            if self.tok.text == "=":
                at = self.advance()
                lin = self.sum(0)
                if not is_constant(lin):
                    raise self.error("the value of a parameter is a number", at)
                value = constant_of(lin)
            self.b.add_parameter(t.text, value)
        except Outside as exc:
            raise self.outside(exc, t) from None

    # ---------------------------------------------------------------- expressions
    def sum(self, depth: int) -> Lin:
        """sum = term { ("+" | "-") term }"""
        acc = dict(self.term(depth))
        while self.tok.kind == "op" and self.tok.text in ("+", "-"):
            sign = 1 if self.advance().text == "+" else -1
            self.b.add_into(acc, self.term(depth), sign)
        return acc

    def term(self, depth: int) -> Lin:
        """term = factor { ("*" | "/") factor }"""
        factors = [self.factor(depth)]
        while self.tok.kind == "op" and self.tok.text in ("*", "/"):
            op = self.advance()
            at = self.tok
            right = self.factor(depth)
            try:
                factors.append(right if op.text == "*" else self.b.reciprocal(right))
            except Outside as exc:
                raise self.outside(exc, at) from None
        if len(factors) == 1:
            return factors[0]
        try:
            return self.b.product(factors)
        except Outside as exc:
            raise self.outside(exc, at) from None

    def factor(self, depth: int) -> Lin:
        """factor = ("+" | "-") factor | power"""
        if self.tok.kind == "op" and self.tok.text in ("+", "-"):
            t = self.advance()
            self.deeper(depth, t)
            inner = self.factor(depth + 1)
            return inner if t.text == "+" else self.b.scale(inner, Fraction(-1))
        return self.power(depth)

    def power(self, depth: int) -> Lin:
        """power = primary [ ("^" | "**") exponent ]"""
        base = self.primary(depth)
        if self.tok.kind == "op" and self.tok.text in ("^", "**"):
            op = self.advance()
            k = self.exponent(depth, op)
            try:
                base = self.b.power(base, k)
            except Outside as exc:
                raise self.outside(exc, op) from None
            if self.tok.kind == "op" and self.tok.text in ("^", "**"):
                raise self.error("a power of a power: write it with parentheses, (x^2)^3, or as one "
                                 "power, x^6")
        return base

    def exponent(self, depth: int, op: _Token) -> int:
        """exponent = ["+" | "-"] (number | "(" sum ")"): a whole number from 0 to MAX_EXPONENT."""
        at = self.tok
        sign = 1
        if self.tok.kind == "op" and self.tok.text in ("+", "-"):
            sign = 1 if self.advance().text == "+" else -1
        if self.tok.kind == "name":
            raise self.error(f"the power must be a whole number, not '{self.tok.text}'")
        if self.tok.kind != "number" and self.tok.text != "(":
            raise self.error(f"expected a whole number after '{op.text}', found {self.tok.shown()}")
        lin = self.primary(depth)
        if not is_constant(lin):
            raise self.error("the power must be a whole number, not an expression of variables", at)
        k = sign * constant_of(lin)
        if k.denominator != 1:
            raise self.error(f"a non-integer power ({k}): a system has whole powers only", at)
        if k < 0:
            raise self.error("a negative power (a division: a system is polynomial)", at)
        return int(k)

    def primary(self, depth: int) -> Lin:
        """primary = number | name | ("sin" | "cos") "(" sum ")" | "(" sum ")" """
        t = self.tok
        if t.kind == "number":
            self.advance()
            try:
                return self.b.const(number(t.text))
            except ValueError as exc:
                raise self.error(str(exc), t) from None
        if t.kind == "op" and t.text == "(":
            self.advance()
            self.deeper(depth, t)
            inner = self.sum(depth + 1)
            self.expect(")", "')'")
            return inner
        if t.kind == "name":
            self.advance()
            if self.tok.text == "(" and self.tok.kind == "op":
                return self.call(t, depth)
            if t.text in ("sin", "cos"):
                raise self.error(f"{t.text} takes its angle in parentheses: {t.text}(x)", self.tok)
            try:
                return self.b.name(t.text, t)
            except Outside as exc:
                raise self.outside(exc, t) from None
        raise self.error(f"expected a number, a name or '(', found {t.shown()}")

    def call(self, t: _Token, depth: int) -> Lin:
        if t.text not in ("sin", "cos"):
            if t.text.lower() in NOT_POLYNOMIAL:
                raise self.error(f"'{t.text}' is outside the class of polynomial systems (only sin and "
                                 "cos, of inputs)", t)
            raise self.error(f"unknown function '{t.text}' (a system has sin and cos)", t)
        self.deeper(depth, self.tok)
        self.advance()
        angle = self.sum(depth + 1)
        self.expect(")", "')'")
        try:
            return self.b.trig(t.text, angle)
        except Outside as exc:
            raise self.outside(exc, t) from None

    def deeper(self, depth: int, at: _Token) -> None:
        if depth + 1 > MAX_DEPTH:
            raise self.error(f"nested more than {MAX_DEPTH} deep (parentheses, signs and sin/cos)", at)


def parse_system(text: str, file: str = "<system>", name: str = "system") -> CalculatingGraph:
    """The starting calculating graph of the system ``text`` (``file`` names it in errors,
    ``name`` is the model's name)."""
    reader = _Reader(text.lstrip("\ufeff"), file, name)
    try:
        return reader.read()
    except RecursionError:
        t = reader.tok
        raise SourceError("nested too deeply", file, t.line, t.column) from None


def read_system_text(path: str | Path) -> str:
    """The text of a system file: a regular file within the input limit
    (:func:`compiler.files.read_bytes`, 64 MB unless ``--max-input`` says otherwise), UTF-8 (a bad
    byte is an error at its line and column), its line ends as newlines."""
    data = read_bytes(path, "a system file")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        before = data[:exc.start]
        line = before.count(b"\n") + 1
        column = len(before[before.rfind(b"\n") + 1:].decode("utf-8", "replace")) + 1
        raise SourceError("not UTF-8 text", str(path), line, column) from None
    return text.replace("\r\n", "\n").replace("\r", "\n")


def is_system_file(path: object) -> bool:
    """Whether ``path`` names a system file (by its suffix)."""
    return isinstance(path, (str, Path)) and str(path).lower().endswith(SUFFIX)


def load_system(path: str | Path) -> CalculatingGraph:
    """The starting calculating graph of the system file ``path``, named after the file."""
    return parse_system(read_system_text(path), str(path), Path(path).stem)
