"""The one walk over the calculating graph that every printer shares.

:func:`program` lists the live variables in level order as steps. A printer turns each step into
one line: every computed variable becomes one temporary, and an expression costs exactly what the
graph counts (see :mod:`compiler.counting`): X² is printed as one multiplication, a coefficient of
±1 as a sign, a negative addend as a subtraction, and a reciprocal as one division 1/x.
"""

from __future__ import annotations

from fractions import Fraction
from typing import ClassVar, Iterable, Mapping, Sequence

import attrs

from calcgraph.compiler.graph import Addend, CalculatingGraph, Func, VarType, reachable
from calcgraph.compiler.numbers import format_exact
from calcgraph.compiler.poly import Poly


@attrs.frozen
class Step:
    """One live variable: ``kind`` is "input" (entry ``index`` of the input array ``array``: q, qd,
    qdd, tau or sigma), "value" (a constant or a parameter), "sin"/"cos" (of ``arg``), "recip"
    (1/``arg``) or "formula" (``addends``)."""

    code: str
    kind: str
    addends: tuple[Addend, ...] = ()
    arg: str | None = None
    value: Fraction | None = None
    index: int | None = None
    output: bool = False
    array: str | None = None

    @property
    def reads(self) -> tuple[str, ...]:
        """The codes this step is computed from: its angle (divisor), or the factors of its addends."""
        if self.arg is not None:
            return (self.arg,)
        return tuple(dict.fromkeys(f for a in self.addends for f, _ in a.factors))


def analytic_addends(poly: Poly) -> tuple[Addend, ...]:
    """An analytical expression as addends (exponents may exceed 2 here)."""
    names = poly.ring.names
    return tuple(Addend(c, tuple((names[i], e) for i, e in enumerate(mono) if e))
                 for mono, c in poly.terms())


def needed(graph: CalculatingGraph, outputs: Iterable[str]) -> set[str]:
    """Every variable that the variables ``outputs`` need in the model as it stands
    (:meth:`CalculatingGraph.needs`)."""
    return graph.needs(outputs)


def program(graph: CalculatingGraph, outputs: Iterable[str] | None = None,
            arrays: Mapping[str, tuple[str, int]] | None = None) -> list[Step]:
    """The variables that ``outputs`` (default: all the graph's outputs) need, in level order, as
    printer steps. A variable in ``arrays`` is read from an argument array, ``(array, index)``,
    instead of being computed (the constants k and the parameters θ of a symbolic model's code):
    an input step, and nothing beneath it is needed for it."""
    outputs = set(graph.outputs if outputs is None else outputs)
    arrays = arrays or {}
    live = reachable(outputs, lambda c: () if c in arrays else graph.dependencies(c))
    steps = []
    for code in graph.in_level_order(live):
        var = graph[code]
        out = code in outputs
        if code in arrays:
            steps.append(Step(code, "input", index=arrays[code][1], array=arrays[code][0], output=out))
        elif code in graph.analytic:
            steps.append(Step(code, "formula", analytic_addends(graph.analytic[code]), output=out))
        elif var.is_input:
            steps.append(Step(code, "input", index=var.index, array=var.func.value))
        elif var.func in (Func.SIN, Func.COS):
            steps.append(Step(code, var.func.value, arg=var.arg))
        elif var.is_reciprocal:
            steps.append(Step(code, "recip", arg=var.arg))
        elif var.type in (VarType.CONSTANT, VarType.PARAMETER):
            steps.append(Step(code, "value", value=var.value))
        else:
            steps.append(Step(code, "formula", var.formula, output=out))
    return steps


class Printer:
    """Base printer: turns steps into lines. Targets differ by class data and a few methods."""

    mul: ClassVar[str] = "*"
    one: ClassVar[str] = "1"
    """The numerator of a reciprocal (``1.0`` in the program targets, a double division)."""
    square: ClassVar[str | None] = None  # e.g. "^2"; None prints X*X
    statement_end: ClassVar[str] = ""

    def symbol(self, code: str) -> str:
        return code

    def number(self, x: Fraction) -> str:
        return format_exact(x)

    def reciprocal(self, code: str) -> str:
        """1/x: one division."""
        return f"{self.one} / {self.symbol(code)}"

    def factor(self, code: str, exp: int) -> str:
        s = self.symbol(code)
        if exp == 1:
            return s
        if exp == 2 and self.square:
            return s + self.square
        return self.mul.join([s] * exp)

    def monomial(self, a: Addend) -> str:
        """|K|·Π X^E, the sign left to the caller."""
        parts = [self.factor(c, e) for c, e in a.factors]
        k = abs(a.coef)
        if not parts:
            return self.number(k)
        if k != 1:
            parts.insert(0, self.number(k))
        return self.mul.join(parts)

    def sum(self, addends: Sequence[Addend]) -> str:
        if not addends:
            return self.number(Fraction(0))
        out = []
        for n, a in enumerate(addends):
            term = self.monomial(a)
            if n == 0:
                out.append(("-" if a.coef < 0 else "") + term)
            else:
                out.append((" - " if a.coef < 0 else " + ") + term)
        return "".join(out)

    @staticmethod
    def ordered(addends: Iterable[Addend]) -> list[Addend]:
        """Positive addends first, so that a formula rarely starts with a negation."""
        addends = list(addends)
        return sorted(addends, key=lambda a: a.coef < 0)
