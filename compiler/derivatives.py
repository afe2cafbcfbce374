"""Derivatives of a calculating graph, as formulas of the same graph (reverse mode).

This is the first of the *transformations* that :mod:`compiler.forms` announces: a function from a
form's graph to a graph of its derivatives, exact (the coefficients stay rationals) and built from
the formulas alone, so that every pass applies to the result.

:func:`gradient` differentiates outputs o with respect to variables x (parameters, inputs) by
accumulating adjoints from each output back to the variables, one sweep per output:

    ō = 1,   v̄ = Σ_u ū · ∂u/∂v   over the users u of v that the sweep reaches,

where u = Σ_a K_a Π X^E (eq. (13)) gives ∂u/∂v = Σ_{a ∋ v} K_a E v^(E-1) Π_{X≠v} X^E, and a sine or
cosine of an angle gives ∂sin q/∂q = cos q, ∂cos q/∂q = −sin q, and a reciprocal r = 1/x gives
∂r/∂x = −r². A sweep only visits the variables
that both depend on some x and are needed by its output, so a variable that no x reaches costs
nothing: it enters the adjoints' formulas as a factor. Each adjoint is a new formula variable
``adj<k>_<code>`` (k the sweep's number), unless it is 0, a constant, or ± one variable, which it
is then without a formula of its own (the first adjoints of a sweep are usually the output's own
factors).

For a quantity linear in the x (τ in the standard inertial parameters), every factor of an adjoint
is free of the x, and ∂o/∂x is a function of the rest alone: :mod:`compiler.forms.regressor`.
Reverse mode costs one sweep per output over the part of the graph between the x and that output;
for τ = Y θ of an n-joint tree this is the projection of each joint's axis into the frames of its
subtree, O(n²) as the regressor is, where forward mode would carry each of the 10n columns of θ
through the backward recursion.
"""

from __future__ import annotations

from fractions import Fraction
from typing import Callable, Iterable, Sequence

from .errors import GraphError
from .graph import Addend, CalculatingGraph, Func, VarType

Adjoint = tuple[Fraction, str | None]
"""An adjoint as coefficient · variable (the variable None for a constant)."""


def _collect(addends: Iterable[Addend]) -> list[Addend]:
    """Addends with equal factors summed, and those that cancel left out."""
    merged: dict[tuple, Fraction] = {}
    for a in addends:
        merged[a.factors] = merged.get(a.factors, Fraction(0)) + a.coef
    return [Addend(c, f) for f, c in merged.items() if c != 0]


class _Sweep:
    """The adjoints of one output's sweep."""

    def __init__(self, graph: CalculatingGraph, prefix: str):
        self.g = graph
        self.prefix = prefix
        self.squares: dict[str, str] = {}

    def materialize(self, code: str, addends: list[Addend]) -> Adjoint | None:
        """The adjoint whose formula is ``addends``: None for 0, a constant or ± one variable as
        it is, otherwise a new formula variable named after ``code``."""
        terms = _collect(addends)
        if not terms:
            return None
        if len(terms) == 1:
            a = terms[0]
            if not a.factors:
                return (a.coef, None)
            if len(a.factors) == 1 and a.factors[0][1] == 1:
                return (a.coef, a.factors[0][0])
        name = f"{self.prefix}_{code}"
        if name in self.g:
            raise GraphError(f"cannot name the adjoint of '{code}': '{name}' exists")
        self.g.add_formula(name, terms)
        return (Fraction(1), name)

    def named(self, code: str, addends: list[Addend]) -> Adjoint | None:
        """The adjoint as the formula variable ``code`` (empty for 0)."""
        self.g.add_formula(code, _collect(addends))
        return (Fraction(1), code) if self.g[code].formula else None

    def product(self, coef: Fraction, factors: Iterable[tuple[str, int]]) -> Addend:
        """coef · Π factors as one addend; a factor of exponent above 2 becomes its square
        (a new variable ``sq_<code>``, shared) times the rest."""
        counts: dict[str, int] = {}
        for f, e in factors:
            counts[f] = counts.get(f, 0) + e
        out: dict[str, int] = {}
        for f, e in counts.items():
            while e > 2:
                sq = self.squares.get(f)
                if sq is None:
                    sq = f"{self.prefix}sq_{f}"
                    if sq not in self.g:
                        self.g.add_formula(sq, [Addend(1, [(f, 2)])])
                    self.squares[f] = sq
                out[sq] = out.get(sq, 0) + 1
                e -= 2
            out[f] = out.get(f, 0) + e
        if any(e > 2 for e in out.values()):
            return self.product(coef, out.items())
        return Addend(coef, tuple(out.items()))


def _partner(graph: CalculatingGraph, angle: str, func: Func) -> str:
    """The sine (or cosine) of ``angle``, added to the graph if it is not there."""
    for u in graph.users(angle):
        var = graph[u]
        if var.func is func and var.arg == angle:
            return u
    code = f"{'S' if func is Func.SIN else 'C'}D_{angle}"
    graph.add_trig(func, angle, code)
    return code


def gradient(graph: CalculatingGraph, outputs: Sequence[str], wrt: Sequence[str],
             names: Callable[[int, int], str] | None = None,
             prefix: str = "adj") -> dict[tuple[str, str], Adjoint | None]:
    """∂o/∂x for every output o in ``outputs`` and every variable x in ``wrt``, added to ``graph``
    as adjoint variables (see the module's docstring). Returns (o, x) → coefficient · variable,
    or None where the derivative is 0. With ``names``, ∂o/∂x is always the formula variable
    ``names(i, j)`` (o = outputs[i], x = wrt[j], 0-based; an empty formula for 0), ready to be an
    output. The graph's outputs are not changed. Analytical expressions are not differentiated:
    differentiate the graph of formulas (a formed graph, or one before ``expand``)."""
    wrt = list(dict.fromkeys(wrt))
    for x in wrt:
        if x not in graph:
            raise GraphError(f"cannot differentiate with respect to '{x}': no such variable")
    if graph.analytic:
        raise GraphError("gradient differentiates formulas; this graph holds analytical expressions")
    # the variables that depend on some x
    reached: set[str] = set(wrt)
    order = graph.in_level_order()
    for code in order:
        if code not in reached and any(u in reached for u in graph.dependencies(code)):
            reached.add(code)
    result: dict[tuple[str, str], Adjoint | None] = {}
    level = {c: graph.level(c) for c in reached}
    column = {x: j for j, x in enumerate(wrt)}
    for k, out in enumerate(outputs, start=1):
        sweep = _Sweep(graph, f"{prefix}{k}")
        needed = graph.live([out]) & reached if out in reached else set()
        pending: dict[str, list[Addend]] = {c: [] for c in needed}
        adjoint: dict[str, Adjoint | None] = {}
        for code in sorted(needed, key=lambda c: (-level[c], c)):
            if code == out:
                adj: Adjoint | None = (Fraction(1), None)
            elif names is not None and code in column:
                adj = sweep.named(names(k - 1, column[code]), pending.pop(code))
            else:
                adj = sweep.materialize(code, pending.pop(code))
            adjoint[code] = adj
            if adj is None:
                continue
            coef, bar = adj
            seed = [(bar, 1)] if bar is not None else []
            var = graph[code]
            if var.is_trig:  # ∂ sin x/∂x = cos x, ∂ cos x/∂x = −sin x
                angle = var.arg
                if angle in pending:
                    other = _partner(graph, angle, Func.COS if var.func is Func.SIN else Func.SIN)
                    sign = 1 if var.func is Func.SIN else -1
                    pending[angle].append(sweep.product(sign * coef, [(other, 1), *seed]))
                continue
            if var.is_reciprocal:  # ∂(1/x)/∂x = −(1/x)²
                if var.arg in pending:
                    pending[var.arg].append(sweep.product(-coef, [(code, 2), *seed]))
                continue
            if var.type != VarType.FORMULA:
                continue
            for a in var.formula:
                for f, e in a.factors:
                    if f not in pending:
                        continue
                    rest = [(g, x) for g, x in a.factors if g != f] + ([(f, 1)] if e == 2 else [])
                    pending[f].append(sweep.product(a.coef * e * coef, [*rest, *seed]))
        for j, x in enumerate(wrt):
            if x not in adjoint and names is not None:
                adjoint[x] = sweep.named(names(k - 1, j), [])
            result[out, x] = adjoint.get(x)
    graph.relevel()
    return result
