"""Polynomial systems from SymPy: :func:`from_sympy` gives the starting model that a system file
with the same expressions gives (:mod:`calcgraph.compiler.system`), which :func:`calcgraph.build`
reduces and :func:`calcgraph.emit` writes as it does a mechanism's.

``from_sympy(outputs, inputs, parameters=(), name="system")``: ``outputs`` maps names to SymPy
expressions (in order), ``inputs`` are symbols or names, in the order the model's code reads them
(x[0], x[1], ...), and ``parameters`` maps symbols to exact values, or to None for a symbol, or
lists symbols without values. An output's expression may use another output by a symbol of its
name. The class is the system file's (README, "Polynomial systems"): sums, products, whole powers,
exact numbers (integers, rationals, floats as the decimals they print as), and sin and cos of
integer combinations of inputs. Anything else (a division by a variable, exp, sqrt, a non-integer
power, an unknown symbol) is an :class:`InputError` naming the output and the sub-expression."""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path
from typing import Any, Mapping, Sequence

from calcgraph.compiler.errors import InputError
from calcgraph.compiler.graph import CalculatingGraph
from calcgraph.compiler.system import Lin, Outside, SystemBuilder
from calcgraph.compiler.system_file import load_system as _load_system_file
from calcgraph.compiler.system_file import number

SHOWN = 80
"""Characters of a sub-expression shown in an error."""


def load_system(path: str | Path) -> CalculatingGraph:
    """The starting model of a system file (``.poly``, README "Polynomial systems"; or of a
    bundled one by its name, ``quickstart.poly``); an :class:`InputError` names the file, the line
    and the column of a mistake."""
    from .bundled import find

    return _load_system_file(find(path, "system"))


def _shown(expr: Any) -> str:
    text = str(expr)
    return text if len(text) <= SHOWN else text[:SHOWN - 3] + "..."


def _names(items: Any, what: str) -> list[str]:
    out = []
    for s in items:
        name = s if isinstance(s, str) else getattr(s, "name", None)
        if not isinstance(name, str):
            raise InputError(f"expected SymPy symbols or names, got {s!r}", file="from_sympy", key=what)
        out.append(name)
    return out


def from_sympy(outputs: Mapping[str, Any], inputs: Sequence[Any], parameters: Mapping[Any, Any] | Sequence[Any] = (),
               name: str = "system") -> CalculatingGraph:
    """The starting model of the polynomial system ``outputs`` (name → SymPy expression) over
    ``inputs``, as a .poly file gives it (this module's docstring says what it takes)."""
    import sympy

    b = SystemBuilder(name)
    try:
        for n in _names(inputs, "inputs"):
            b.add_input(n)
        items = parameters.items() if isinstance(parameters, Mapping) else ((p, None) for p in parameters)
        for p, value in items:
            (pname,) = _names([p], "parameters")
            b.add_parameter(pname, None if value is None else _exact(sympy.sympify(value)))
    except Outside as exc:
        raise InputError(exc.message, file="from_sympy") from None
    for out, expr in outputs.items():
        try:
            b.begin(str(out))
            b.define(str(out), _convert(b, sympy.sympify(expr)))
        except Outside as exc:
            where = f": {_shown(exc.where)}" if exc.where is not None else ""
            raise InputError(f"{exc.message}{where}", file="from_sympy", element=f"output '{out}'") from None
        except sympy.SympifyError:
            raise InputError(f"not a SymPy expression: {_shown(expr)}", file="from_sympy",
                             element=f"output '{out}'") from None
    try:
        return b.finish([(str(o), None) for o in outputs])
    except Outside as exc:
        where = f": {_shown(exc.where)}" if exc.where is not None else ""
        element = f"output '{exc.owner}'" if exc.owner else None
        raise InputError(f"{exc.message}{where}", file="from_sympy", element=element) from None


def _exact(x: Any) -> Fraction:
    """An exact SymPy number (Integer, Rational, Float as its decimal) as a Fraction."""
    if x.is_Integer or x.is_Rational:
        return Fraction(int(x.p), int(x.q))
    if x.is_Float:
        try:
            return number(str(x))
        except ValueError as exc:
            raise Outside(str(exc), x) from None
    raise Outside("not an exact rational number (pi, E, I, oo and the like are not)", x)


def _convert(b: SystemBuilder, expr: Any) -> Lin:
    """The Lin of a SymPy expression, walked bottom-up without recursion (a Horner form nests
    as deep as its degree); each distinct sub-expression once."""
    import sympy

    memo: dict[Any, Lin] = {}
    stack: list[tuple[Any, bool]] = [(expr, False)]
    while stack:
        node, ready = stack.pop()
        if node in memo and not node.is_Symbol:
            continue
        if node.is_Symbol:
            memo[node] = b.name(node.name, node)
            continue
        if node.is_Number or node.is_NumberSymbol or node in (sympy.I, sympy.zoo, sympy.nan):
            memo[node] = b.const(_exact(node))
            continue
        if not ready:
            stack.append((node, True))
            if node.is_Pow:
                stack.append((node.base, False))
            elif node.is_Add or node.is_Mul or isinstance(node, (sympy.sin, sympy.cos)):
                stack.extend((a, False) for a in node.args)
            else:
                raise Outside(f"{type(node).__name__} is outside the class of polynomial systems "
                              "(sums, products, whole powers, and sin and cos of inputs)", node)
            continue
        try:
            memo[node] = _combine(b, node, memo)
        except Outside as exc:
            raise Outside(exc.message, exc.where if exc.where is not None else node) from None
    return memo[expr]


def _combine(b: SystemBuilder, node: Any, memo: dict[Any, Lin]) -> Lin:
    import sympy

    if node.is_Add:
        acc: Lin = {}
        for a in node.args:
            b.add_into(acc, memo[a])
        return acc
    if node.is_Mul:
        return b.product([memo[a] for a in node.args])
    if node.is_Pow:
        e = node.exp
        if e.is_Integer:
            if e < 0:
                raise Outside("a division by a variable (a negative power: a system is polynomial)")
            return b.power(memo[node.base], int(e))
        if e.is_Rational:
            raise Outside(f"a non-integer power ({e}): a system has whole powers only")
        raise Outside("a power that is not a whole number")
    return b.trig("sin" if isinstance(node, sympy.sin) else "cos", memo[node.args[0]])
