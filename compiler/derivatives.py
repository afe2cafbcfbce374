"""Derivatives of a calculating graph, as formulas of the same graph (reverse and forward mode).

This is the first of the *transformations* that :mod:`compiler.forms` announces: a function from a
form's graph to a graph of its derivatives, exact (the coefficients stay rationals) and built from
the formulas alone, so that every pass applies to the result.

One chain rule (:func:`partials`) gives the partial derivative of a variable with respect to each
thing it is computed from: u = Σ_a K_a Π X^E (eq. (13)) gives ∂u/∂v = Σ_{a ∋ v} K_a E v^(E-1)
Π_{X≠v} X^E; a sine or cosine of an angle gives ∂sin q/∂q = cos q, ∂cos q/∂q = −sin q; a reciprocal
r = 1/x gives ∂r/∂x = −r². Both modes are sums of these partials times new variables:

* **reverse** (:func:`gradient`, :func:`jacobian` with ``mode="reverse"``): the adjoints from each
  output back to the variables, one sweep per output, ō = 1, v̄ = Σ_u ū · ∂u/∂v over the users u of
  v that the sweep reaches. Each adjoint is a new formula variable ``adj<k>_<code>`` (k the sweep's
  number), unless it is 0, a constant, or ± one variable, which it is then without a formula of
  its own. With ``local=True`` the derivatives of what depends on one variable x alone (the
  rotation of joint i depends on q_i alone) are *preaccumulated*: their forward derivatives with
  respect to x are formed once (``<prefix>l_<code>``), and so is, for each variable u that has
  such factors, the partial of u with respect to x through them (``<prefix>l<x>_<u>``); every
  sweep then adds ū times that one variable to x̄ instead of carrying adjoints into the
  entries of the rotation. For a rotated vector y = Rᵀ(q_i) w this partial is y × e_i, a
  permutation of y's components with signs once ``zero-one`` has folded the numbers.
* **forward** (:func:`tangent`, ``mode="forward"``): one sweep per *column*, a direction
  Σ_x c_x e_x in the variables (the seed: a unit vector for an input, the free-flyer's 4 × 3
  tangent map for a quaternion), carrying the tangent u̇ = Σ_v ∂u/∂v · v̇ of every variable it
  reaches, ``tan<j>_<code>``.

A sweep visits only the variables that depend on what it differentiates with respect to (and, in
reverse, that its output needs), so a variable no x reaches costs nothing: it enters the new
formulas as a factor. Reverse mode costs one sweep per output, forward mode one per column: which
is cheaper depends on the graph as well as on the counts (the Newton-Euler recursion's τ in q and
q̇: reverse; H's composite bodies: forward), and :mod:`compiler.forms.transformations` says which
each form uses and what was measured.

For a quantity linear in the x (τ in the standard inertial parameters), every factor of an adjoint
is free of the x, and ∂o/∂x is a function of the rest alone: :mod:`compiler.forms.regressor`.
Reverse mode costs one sweep per output over the part of the graph between the x and that output;
for τ = Y θ of an n-joint tree this is the projection of each joint's axis into the frames of its
subtree, O(n²) as the regressor is, where forward mode would carry each of the 10n columns of θ
through the backward recursion.
"""

from __future__ import annotations

from fractions import Fraction
from typing import Callable, Iterable, Mapping, Sequence

from .errors import GraphError
from .graph import Addend, CalculatingGraph, Func, VarType

Adjoint = tuple[Fraction, str | None]
"""An adjoint (or a tangent) as coefficient · variable (the variable None for a constant)."""

Column = Mapping[str, Adjoint]
"""A direction to differentiate along: the seed c_x of each variable x, Σ_x c_x ∂/∂x."""

Names = Callable[[int, int], "str | None"]
"""The code of ∂outputs[i]/∂column j (0-based), or None for a derivative not wanted."""

ONE: Adjoint = (Fraction(1), None)


def _collect(addends: Iterable[Addend]) -> list[Addend]:
    """Addends with equal factors summed, and those that cancel left out."""
    merged: dict[tuple, Fraction] = {}
    for a in addends:
        merged[a.factors] = merged.get(a.factors, Fraction(0)) + a.coef
    return [Addend(c, f) for f, c in merged.items() if c != 0]


class _Builder:
    """The new variables of one sweep (or of the preaccumulated partials), named after ``prefix``."""

    def __init__(self, graph: CalculatingGraph, prefix: str):
        self.g = graph
        self.prefix = prefix
        self.squares: dict[str, str] = {}

    def materialize(self, code: str, addends: list[Addend]) -> Adjoint | None:
        """The variable whose formula is ``addends``: None for 0, a constant or ± one variable as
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
            raise GraphError(f"cannot name the derivative of '{code}': '{name}' exists")
        self.g.add_formula(name, terms)
        return (Fraction(1), name)

    def named(self, code: str, addends: list[Addend]) -> Adjoint | None:
        """The variable as the formula variable ``code`` (empty for 0)."""
        self.g.add_formula(code, _collect(addends))
        return (Fraction(1), code) if self.g[code].formula else None

    def product(self, coef: Fraction, factors: Iterable[tuple[str | None, int]]) -> Addend:
        """coef · Π factors as one addend (a None factor is 1); a factor of exponent above 2
        becomes its square (a new variable ``<prefix>sq_<code>``, shared) times the rest."""
        counts: dict[str, int] = {}
        for f, e in factors:
            if f is not None:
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

    def scaled(self, terms: Iterable[tuple[Fraction, list[tuple[str, int]]]], by: Adjoint) -> list[Addend]:
        """The addends of Σ terms · ``by``."""
        coef, var = by
        return [self.product(c * coef, [*f, (var, 1)]) for c, f in terms]


def _partner(graph: CalculatingGraph, angle: str, func: Func) -> str:
    """The sine (or cosine) of ``angle``, added to the graph if it is not there."""
    for u in graph.users(angle):
        var = graph[u]
        if var.func is func and var.arg == angle:
            return u
    code = f"{'S' if func is Func.SIN else 'C'}D_{angle}"
    graph.add_trig(func, angle, code)
    return code


Partial = tuple[Fraction, list[tuple[str, int]]]
"""One term of a partial derivative: coefficient and factors."""


def partials(graph: CalculatingGraph, code: str, wanted: Callable[[str], bool]) -> dict[str, list[Partial]]:
    """The chain rule of one variable: ∂code/∂v, as terms, for each thing ``v`` that ``code`` is
    computed from and that ``wanted`` accepts (see the module's docstring)."""
    var = graph[code]
    out: dict[str, list[Partial]] = {}
    if var.is_trig:  # ∂ sin x/∂x = cos x, ∂ cos x/∂x = −sin x
        if wanted(var.arg):  # type: ignore[arg-type]
            other = _partner(graph, var.arg, Func.COS if var.func is Func.SIN else Func.SIN)  # type: ignore[arg-type]
            out[var.arg] = [(Fraction(1 if var.func is Func.SIN else -1), [(other, 1)])]  # type: ignore[index]
    elif var.is_reciprocal:  # ∂(1/x)/∂x = −(1/x)²
        if wanted(var.arg):  # type: ignore[arg-type]
            out[var.arg] = [(Fraction(-1), [(code, 2)])]  # type: ignore[index]
    elif var.type == VarType.FORMULA:
        for a in var.formula:
            for f, e in a.factors:
                if wanted(f):
                    rest = [(g, x) for g, x in a.factors if g != f] + ([(f, 1)] if e == 2 else [])
                    out.setdefault(f, []).append((a.coef * e, rest))
    return out


def _check(graph: CalculatingGraph, variables: Iterable[str]) -> None:
    for x in variables:
        if x not in graph:
            raise GraphError(f"cannot differentiate with respect to '{x}': no such variable")
    if graph.analytic:
        raise GraphError("derivatives are taken of formulas; this graph holds analytical expressions")


def _supports(graph: CalculatingGraph, wrt: Sequence[str]) -> dict[str, int]:
    """For each variable that depends on some x of ``wrt``: the bit mask of those x."""
    bit = {x: 1 << j for j, x in enumerate(wrt)}
    mask: dict[str, int] = {}
    for code in graph.in_level_order():
        m = bit.get(code, 0)
        for d in graph.dependencies(code):
            m |= mask.get(d, 0)
        if m:
            mask[code] = m
    return mask


def gradient(graph: CalculatingGraph, outputs: Sequence[str], wrt: Sequence[str],
             names: Names | None = None, prefix: str = "adj",
             local: bool = False) -> dict[tuple[str, str], Adjoint | None]:
    """∂o/∂x for every output o in ``outputs`` and every variable x in ``wrt``, added to ``graph``
    by reverse mode (see the module's docstring; ``local`` preaccumulates what depends on one x
    alone). Returns (o, x) → coefficient · variable, or None where the derivative is 0. With
    ``names``, ∂o/∂x is the formula variable ``names(i, j)`` (o = outputs[i], x = wrt[j], 0-based;
    an empty formula for 0; not formed where ``names`` gives None), ready to be an output. The
    graph's outputs are not changed. Analytical expressions are not differentiated: differentiate
    the graph of formulas (a formed graph, or one before ``expand``)."""
    wrt = list(dict.fromkeys(wrt))
    _check(graph, wrt)
    mask = _supports(graph, wrt)
    column = {x: j for j, x in enumerate(wrt)}
    pure: dict[str, str] = {}  # a variable that depends on one x alone (not an output) -> x
    local_partials: dict[str, dict[str, Adjoint]] = {}
    if local:
        pure = _pure(graph, mask, wrt, set(outputs))
        local_partials = _preaccumulated(graph, pure, f"{prefix}l")
    level = {c: graph.level(c) for c in mask}
    result: dict[tuple[str, str], Adjoint | None] = {}
    for k, out in enumerate(outputs, start=1):
        sweep = _Builder(graph, f"{prefix}{k}")
        needed = graph.live([out]) & mask.keys() if out in mask else set()
        pending: dict[str, list[Addend]] = {c: [] for c in needed if c not in pure or c in column}
        adjoint: dict[str, Adjoint | None] = {}
        for code in sorted(pending, key=lambda c: (-level[c], c)):
            if code == out:
                adj: Adjoint | None = ONE
            elif code in column:
                want = names(k - 1, column[code]) if names is not None else None
                terms = pending.pop(code)
                adj = sweep.named(want, terms) if want is not None else sweep.materialize(code, terms)
            else:
                adj = sweep.materialize(code, pending.pop(code))
            adjoint[code] = adj
            if adj is None or code in column:
                continue
            for x, by in local_partials.get(code, {}).items():
                pending[x].append(sweep.product(adj[0] * by[0], [(adj[1], 1), (by[1], 1)]))
            for f, terms in partials(graph, code, lambda f: f in pending and f not in pure).items():
                pending[f] += sweep.scaled(terms, adj)
        for j, x in enumerate(wrt):
            if x not in adjoint and names is not None and names(k - 1, j) is not None:
                adjoint[x] = sweep.named(names(k - 1, j), [])  # type: ignore[arg-type]
            result[out, x] = adjoint.get(x)
    graph.relevel()
    return result


def _pure(graph: CalculatingGraph, mask: Mapping[str, int], wrt: Sequence[str], outputs: set[str]) -> dict[str, str]:
    """The variables that depend on one x alone through variables that do too (x → that x): not an
    output, and none of the things they are computed from that depend on an x is an output or
    depends on two. (An output is not preaccumulated; a variable after it is not either, or its
    forward derivative would miss the path through the output.)"""
    pure: dict[str, str] = {}
    for code in graph.in_level_order(mask.keys()):
        m = mask[code]
        if m & (m - 1) or code in outputs:
            continue
        if all(d in pure for d in graph.dependencies(code) if d in mask):
            pure[code] = wrt[m.bit_length() - 1]
    return pure


def _preaccumulated(graph: CalculatingGraph, pure: Mapping[str, str], prefix: str) -> dict[str, dict[str, Adjoint]]:
    """For ``gradient(local=True)``: the forward derivative of each variable of ``pure`` with
    respect to the one x it depends on, then, for each other variable u with such factors, the
    partial ∂u/∂x through them (x → that partial), each a variable of its own."""
    build = _Builder(graph, prefix)
    tangent: dict[str, Adjoint] = {}
    for code in graph.in_level_order(pure):
        x = pure[code]
        if code == x:
            tangent[code] = ONE
            continue
        terms = [a for f, t in partials(graph, code, lambda f: f in tangent).items() for a in build.scaled(t, tangent[f])]
        found = build.materialize(code, terms)
        if found is not None:
            tangent[code] = found
    out: dict[str, dict[str, Adjoint]] = {}
    users = {u for c in tangent for u in graph.users(c) if u not in pure}
    for u in sorted(users):
        per: dict[str, list[Addend]] = {}
        for f, t in partials(graph, u, lambda f: f in tangent).items():
            per.setdefault(pure[f], []).extend(build.scaled(t, tangent[f]))
        found_for = {}
        for x, terms in per.items():
            found = build.materialize(f"{x}_{u}", terms)
            if found is not None:
                found_for[x] = found
        if found_for:
            out[u] = found_for
    return out


def tangent(graph: CalculatingGraph, outputs: Sequence[str], columns: Sequence[Column], names: Names,
            prefix: str = "tan") -> None:
    """Forward mode: ∂outputs[i]/∂columns[j] as the formula variable ``names(i, j)`` (an empty
    formula for 0; not formed where ``names`` gives None), one sweep per column (see the module's
    docstring). The graph's outputs are not changed."""
    seeds = list(dict.fromkeys(x for c in columns for x in c))
    _check(graph, seeds)
    for c in columns:
        for coef, var in c.values():
            if var is not None and var not in graph:
                raise GraphError(f"the seed '{var}' of a column is not in the graph")
    mask = _supports(graph, seeds)
    bit = {x: 1 << j for j, x in enumerate(seeds)}
    live = graph.live(outputs)
    order = [c for c in graph.in_level_order(mask.keys() & live)]
    row = {o: i for i, o in enumerate(outputs)}
    for j, col in enumerate(columns, start=1):
        sweep = _Builder(graph, f"{prefix}{j}")
        m = 0
        for x in col:
            m |= bit[x]
        tan: dict[str, Adjoint] = {x: by for x, by in col.items() if by[0] != 0}
        done: set[str] = set()
        for code in order:
            if not mask[code] & m or code in col:
                continue
            terms = [a for f, t in partials(graph, code, lambda f: f in tan).items() for a in sweep.scaled(t, tan[f])]
            want = names(row[code], j - 1) if code in row else None
            if want is not None:
                found = sweep.named(want, terms)
                done.add(code)
            else:
                found = sweep.materialize(code, terms)
            if found is not None:
                tan[code] = found
        for i, o in enumerate(outputs):
            want = names(i, j - 1)
            if o not in done and want is not None:
                if o in col:  # an output that is a seed itself
                    sweep.named(want, [sweep.product(col[o][0], [(col[o][1], 1)])])
                else:
                    sweep.named(want, [])
    graph.relevel()


def jacobian(graph: CalculatingGraph, outputs: Sequence[str], columns: Sequence[Column], names: Names,
             mode: str = "reverse", prefix: str = "") -> None:
    """∂outputs[i]/∂columns[j] as the formula variable ``names(i, j)``, by ``mode`` ("reverse":
    :func:`gradient` with preaccumulation, the columns then combined from the adjoints of their
    seeds; "forward": :func:`tangent`). The graph's outputs are not changed."""
    if mode == "forward":
        tangent(graph, outputs, columns, names, prefix=f"{prefix}tan")
        return
    if mode != "reverse":
        raise ValueError(f"unknown mode {mode!r}")
    seeds = list(dict.fromkeys(x for c in columns for x in c))
    simple = {j: next(iter(c)) for j, c in enumerate(columns) if len(c) == 1 and next(iter(c.values())) == ONE}
    seed_of = {x: j for j, x in simple.items()}

    def seed_names(i: int, s: int) -> str | None:  # a unit column's derivative is its seed's adjoint
        j = seed_of.get(seeds[s])
        return names(i, j) if j is not None and columns[j].keys() == {seeds[s]} else None

    result = gradient(graph, outputs, seeds, seed_names, prefix=f"{prefix}adj", local=True)
    build = _Builder(graph, f"{prefix}col")
    for i, o in enumerate(outputs):
        for j, col in enumerate(columns):
            want = names(i, j)
            if want is None or j in simple:
                continue
            terms = []
            for x, (c, v) in col.items():
                adj = result[o, x]
                if adj is not None:
                    terms.append(build.product(c * adj[0], [(v, 1), (adj[1], 1)]))
            build.named(want, terms)
    graph.relevel()
