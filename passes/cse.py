"""``cse``: neglecting the identical expressions (section 2.2.2).

Identical analytical expressions are computed once: every other one is disconnected from its
factors and connected to the one kept, as ``Y = X`` (free), ``Y = −X`` (free, identical up to
sign) or ``Y = κ·X`` (one multiplication, identical up to a constant factor; only where that saves
work). Expressions that are zero or constant become constants. The same is done for identical
formulas of the calculating graph (value numbering), so the pass also works after ``monomials``.

Reciprocals are shared too: 1/x and 1/y of the same divisor, or of divisors that are copies of one
quantity up to sign (or, with ``scale``, up to a constant factor: 1/(κx) = κ⁻¹·(1/x), one
multiplication for a division), are one reciprocal, in formulas and in analytical expressions.
"""

from __future__ import annotations

from fractions import Fraction

import attrs

from calcgraph.compiler.graph import Addend, CalculatingGraph, VarType
from calcgraph.compiler.pipeline import Pass, PassResult
from calcgraph.compiler.poly import Ring

Key = tuple[tuple[tuple[tuple[str, int], ...], Fraction], ...]


def poly_key(poly) -> tuple[Key, Fraction]:
    """A ring-independent canonical form of a polynomial scaled so that its first term has
    coefficient 1, and that scale."""
    names = poly.ring.names
    terms = sorted((tuple((names[i], e) for i, e in enumerate(m) if e), c) for m, c in poly.terms())
    lead = terms[0][1]
    return tuple((m, c / lead) for m, c in terms), lead


def formula_key(addends: tuple[Addend, ...]) -> tuple[Key, Fraction]:
    terms = sorted((a.factors, a.coef) for a in addends)
    lead = terms[0][1]
    return tuple((m, c / lead) for m, c in terms), lead


def _copy_of(addends: tuple[Addend, ...]) -> tuple[int, str] | None:
    """(±1, X) if the formula is ±X, else None."""
    if len(addends) == 1 and addends[0].coef in (1, -1) and len(addends[0].factors) == 1:
        (x, e), = addends[0].factors
        if e == 1:
            return int(addends[0].coef), x
    return None


@attrs.frozen
class Cse(Pass):
    """Compute identical expressions once (up to sign, and up to a constant factor with
    ``scale``)."""

    name = "cse"
    scale: bool = True

    def _order(self, graph: CalculatingGraph, codes) -> list[str]:
        """Outputs first, in output order, then the rest by code: the first of a kind is kept."""
        rank = {c: i for i, c in enumerate(graph.outputs)}
        return sorted(codes, key=lambda c: (rank.get(c, len(rank)), c))

    def run(self, graph: CalculatingGraph) -> PassResult:
        changed = self._analytic(graph) + self._formulas(graph)
        removed = graph.prune() if changed else []
        return PassResult(changed=changed, removed=len(removed))

    def _analytic(self, graph: CalculatingGraph) -> int:
        kept: dict[Key, tuple[str, Fraction]] = {}
        changed = 0
        for code in self._order(graph, list(graph.analytic)):
            poly = graph.analytic[code]
            if poly.is_constant():
                value = poly.constant()
                graph.set_formula(code, [Addend(value)] if value != 0 else [])
                graph.drop_analytic(code)
                changed += 1
                continue
            key, lead = poly_key(poly)
            if key in kept:
                rep, rep_lead = kept[key]
                ratio = lead / rep_lead
                if ratio in (1, -1) or (self.scale and sum(poly.cost()) > 1):
                    if graph[rep].formula:  # rep is defined by its analytical expression: its old
                        graph.set_formula(rep, ())  # formula could lead back to code (a cycle)
                    graph.set_formula(code, [Addend(ratio, [(rep, 1)])])
                    graph.drop_analytic(code)
                    changed += 1
                    continue
            if not self.scale:
                key = key + (("lead", lead),)  # type: ignore[operator]
            kept.setdefault(key, (code, lead))
        return changed

    def _formulas(self, graph: CalculatingGraph) -> int:
        """Value numbering: a formula identical to an earlier one (up to sign) becomes a copy of
        it, and every use of a copy uses what it copies instead, so that no copy of a copy is left
        and a second run changes nothing. Outputs and the starting set keep their names (as copies
        where they are); the uses of a quantity of the starting set stay, as the rest of the graph
        refers to it by code."""
        rep: dict[str, tuple[int, str]] = {}  # a copy -> (sign, the quantity it copies: no copy)
        kept: dict[Key, tuple[str, Fraction]] = {}
        changed = 0
        start = set(graph.selection.starting_set) if graph.selection else set()
        keep = set(graph.outputs) | start
        reciprocals: dict[str, tuple[str, Fraction]] = {}  # base x -> (1/(c·x), c)
        shared: dict[str, tuple[Fraction, str]] = {}
        for code in graph.in_level_order(graph.live()):
            var = graph[code]
            if var.is_reciprocal:
                c, base = self._divisor(graph, var.arg, rep)  # type: ignore[arg-type]
                first = reciprocals.setdefault(base, (code, c))
                ratio = first[1] / c  # 1/(c·x) = (c0/c)·1/(c0·x)
                if first[0] != code and (ratio in (1, -1) or self.scale):
                    rep[code] = shared[code] = (ratio, first[0])  # type: ignore[assignment]
                    changed += 1
                continue
            if var.type != VarType.FORMULA or code in graph.analytic:
                continue
            addends = var.formula
            if rep and any(f in rep for a in addends for f, _ in a.factors):
                addends = tuple(self._rename(a, rep) for a in addends)
                if addends != var.formula:
                    graph.set_formula(code, addends)
                    changed += 1
            if not addends or (len(addends) == 1 and not addends[0].factors):
                continue
            copy = _copy_of(addends)
            if copy is None:
                key, lead = formula_key(addends)
                other, other_lead = kept.get(key, (None, lead))
                if other is None or lead / other_lead not in (1, -1):
                    kept.setdefault(key, (code, lead))
                    continue
                copy = (int(lead / other_lead), other)
                if code in keep:
                    graph.set_formula(code, [Addend(copy[0], [(other, 1)])])
                    changed += 1
            if code not in start:
                rep[code] = copy
        if shared:
            changed += self._share_in_expressions(graph, shared)
        return changed

    @staticmethod
    def _divisor(graph: CalculatingGraph, x: str, rep: dict) -> tuple[Fraction, str]:
        """The divisor ``x`` as c·base, through copies and formulas κ·X."""
        c = Fraction(1)
        while True:
            if x in rep:
                s, x = rep[x]
                c *= s
                continue
            var = graph[x]
            f = var.formula
            if (var.type == VarType.FORMULA and x not in graph.analytic and len(f) == 1
                    and len(f[0].factors) == 1 and f[0].factors[0][1] == 1):
                c *= f[0].coef
                x = f[0].factors[0][0]
                continue
            return c, x

    @staticmethod
    def _share_in_expressions(graph: CalculatingGraph, shared: dict[str, tuple[Fraction, str]]) -> int:
        """Write the analytical expressions that hold a shared reciprocal over the one kept."""
        changed = 0
        for code, poly in list(graph.analytic.items()):
            used = [r for r in poly.variables() if r in shared]
            if not used:
                continue
            names = (set(poly.ring.names) - set(used)) | {shared[r][1] for r in used}
            ring = Ring.get(tuple(sorted(names)))
            graph.set_analytic(code, poly.compose({r: ring.gen(shared[r][1]) * shared[r][0] for r in used}, ring))
            changed += 1
        return changed

    @staticmethod
    def _rename(a: Addend, rep: dict[str, tuple[int, str]]) -> Addend:
        coef = a.coef
        factors: dict[str, int] = {}
        for f, e in a.factors:
            if f in rep:
                sign, f2 = rep[f]
                if factors.get(f2, 0) + e <= 2 and f2 not in dict(a.factors):
                    coef *= sign ** e
                    f = f2
            factors[f] = factors.get(f, 0) + e
        if any(e > 2 for e in factors.values()):
            return a
        return Addend(coef, tuple(factors.items()))
