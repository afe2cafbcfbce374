"""The calculating graph as text: a printed IR form that can be read back.

One variable per line, in level order::

    q_1 = coordinate(1)
    qd_1 = velocity(1)          # also acceleration(i) for q̈_i, torque(i) for τ_i, reaction(j) for Σ_j
    m_2 = parameter(5)          # parameter(?) is a parameter without a value (a symbol)
    k = constant(1/3)
    SQ_1 = sin(q_1)
    iD = recip(D)               # the reciprocal 1/D of a variable    X = 2*SQ_1*CQ_1^2 - m_2     # a formula: addends K*X1*X2^2 ...
    Y := SQ_1^3 - 1/3           # an analytical expression (exponents may exceed 2)
    outputs Y, X
    selected X                  # the starting set of a selected subgraph, if any

Golden tests of the passes are written in this form. Numbers are exact: decimals or p/q.
"""

from __future__ import annotations

import re
from fractions import Fraction

from .errors import InputError
from .graph import Addend, CalculatingGraph, Func, VarType

INPUT_WORDS = {Func.COORDINATE: "coordinate", Func.VELOCITY: "velocity",
               Func.ACCELERATION: "acceleration", Func.TORQUE: "torque", Func.REACTION: "reaction"}
"""How the text form writes each kind of input: ``word(index)``, 1-based."""
from .numbers import format_exact
from .poly import poly_from_factors

_TERM = re.compile(r"\s*([+-])?\s*([^+-]+)")
_NUM = re.compile(r"^[0-9]+(\.[0-9]+)?(/[0-9]+)?$")


def _monomial(coef: Fraction, factors: list[tuple[str, int]]) -> str:
    parts = [f"{c}^{e}" if e > 1 else c for c, e in factors]
    k = abs(coef)
    if not parts:
        return format_exact(k)
    if k != 1:
        parts.insert(0, format_exact(k))
    return "*".join(parts)


def format_sum(terms: list[tuple[Fraction, list[tuple[str, int]]]]) -> str:
    """``2*X*Y^2 - Z``: positive addends first."""
    if not terms:
        return "0"
    terms = sorted(terms, key=lambda t: t[0] < 0)
    out = []
    for n, (c, f) in enumerate(terms):
        m = _monomial(c, f)
        out.append(("-" if c < 0 else "") + m if n == 0 else (" - " if c < 0 else " + ") + m)
    return "".join(out)


def dump_graph(graph: CalculatingGraph, live_only: bool = False) -> str:
    """The graph as text, in level order (then by code)."""
    codes = graph.live() | set(graph.inputs()) if live_only else None
    lines = []
    for code in graph.in_level_order(codes):
        var = graph[code]
        if code in graph.analytic:
            poly = graph.analytic[code]
            names = poly.ring.names
            terms = [(c, [(names[i], e) for i, e in enumerate(m) if e]) for m, c in poly.terms()]
            lines.append(f"{code} := {format_sum(terms)}")
        elif var.is_input:
            lines.append(f"{code} = {INPUT_WORDS[var.func]}({var.index + 1})")
        elif var.is_trig or var.is_reciprocal:
            lines.append(f"{code} = {var.func.value}({var.arg})")
        elif var.type == VarType.PARAMETER:
            lines.append(f"{code} = parameter({'?' if var.value is None else format_exact(var.value)})")
        elif var.type == VarType.CONSTANT:
            lines.append(f"{code} = constant({format_exact(var.value)})")
        else:
            lines.append(f"{code} = {format_sum([(a.coef, list(a.factors)) for a in var.formula])}")
    lines.append("outputs " + ", ".join(graph.outputs))
    if graph.selection is not None:
        lines.append("selected " + ", ".join(graph.selection.starting_set))
    return "\n".join(lines) + "\n"


_INPUT_OF = {w: f for f, w in INPUT_WORDS.items()}


def _number(text: str, where: str) -> Fraction:
    text = text.strip()
    if not _NUM.match(text):
        raise InputError(f"'{text}' is not a number", file=where)
    if "/" in text:
        a, b = text.split("/")
        return Fraction(a) / Fraction(b)
    return Fraction(text)


def parse_sum(text: str, where: str = "<graph>") -> list[tuple[Fraction, list[tuple[str, int]]]]:
    text = text.strip()
    if text == "0":
        return []
    terms = []
    pos = 0
    while pos < len(text):
        m = _TERM.match(text, pos)
        if not m or m.end() == pos:
            raise InputError(f"cannot read '{text[pos:]}'", file=where)
        sign = -1 if m.group(1) == "-" else 1
        coef = Fraction(sign)
        factors: dict[str, int] = {}
        for part in m.group(2).strip().split("*"):
            part = part.strip()
            if _NUM.match(part):
                coef *= _number(part, where)
            else:
                name, _, exp = part.partition("^")
                if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name):
                    raise InputError(f"'{part}' is not a factor", file=where)
                factors[name] = factors.get(name, 0) + (int(exp) if exp else 1)
        terms.append((coef, list(factors.items())))
        pos = m.end()
    return terms


def parse_graph(text: str, where: str = "<graph>") -> CalculatingGraph:
    """Read a graph written by :func:`dump_graph` (lines may come in any order that defines each
    variable before it is used)."""
    g = CalculatingGraph()
    selected: list[str] = []
    analytic: list[tuple[str, list[tuple[Fraction, list[tuple[str, int]]]]]] = []
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        if line.startswith("outputs"):
            g.outputs = [c.strip() for c in line[len("outputs"):].split(",") if c.strip()]
            continue
        if line.startswith("selected"):
            selected = [c.strip() for c in line[len("selected"):].split(",") if c.strip()]
            continue
        if ":=" in line:
            code, rhs = (s.strip() for s in line.split(":=", 1))
            g.add_formula(code, [])
            analytic.append((code, parse_sum(rhs, where)))
            continue
        code, rhs = (s.strip() for s in line.split("=", 1))
        m = re.fullmatch(r"(coordinate|velocity|acceleration|torque|reaction|parameter|constant|sin|cos|recip)"
                         r"\((.*)\)", rhs)
        if m:
            kind, arg = m.groups()
            if kind in _INPUT_OF:
                if not arg.strip().isdigit() or int(arg) < 1:
                    raise InputError(f"'{code}': {kind}({arg}) needs an index 1, 2, ...", file=where)
                g.add_input(code, _INPUT_OF[kind], int(arg) - 1)
            elif kind == "parameter":
                g.add_parameter(code, None if arg.strip() == "?" else _number(arg, where))
            elif kind == "constant":
                g.add_constant(code, _number(arg, where))
            elif kind == "recip":
                g.add_reciprocal(arg.strip(), code)
            else:
                g.add_trig(Func(kind), arg.strip(), code)
            continue
        g.add_formula(code, [Addend(c, f) for c, f in parse_sum(rhs, where)])
    for code, terms in analytic:
        g.set_analytic(code, poly_from_factors(terms))
    if selected:
        from .graph import Selection

        members: set[str] = set()
        stack = list(selected)
        while stack:
            c = stack.pop()
            if c not in members and g[c].type == VarType.FORMULA:
                members.add(c)
                stack.extend(g.dependencies(c))
        g.selection = Selection(tuple(selected), frozenset(members))
    n = len(g.coordinates())
    g.meta["dof"] = n
    return g
