"""``expand``: forming derived analytical expressions (section 2.2.2, eqs. (12)-(13)).

Each quantity of the starting set (or, with no subgraph selected, each output and each divisor of
a reciprocal) is written as a fully developed polynomial in basic quantities: the sines, cosines
and coordinates, the reciprocals, and the parameters that are symbols. A reciprocal 1/x is never
expanded across (it is no polynomial of x); its divisor x is an expression of its own. Parameters with a value and constants fold into the coefficients
(numeric-symbolic modelling) unless ``keep-parameters`` is set. The polynomials are stored beside
the formulas (the paper's *anaadd*/*anavar*), in ``graph.analytic``.

With ``stop`` (shell patterns over codes, e.g. ``"a*,w*"``) the expansion stops at those
quantities, which then act as basic quantities of the expressions (a partial expansion: the
reductions that follow work over them, and their own formulas stay).

With ``max-growth`` G > 0, nothing is expanded when the expansions of the starting set would cost
more than G times the formulas they replace (mult + add): a subgraph whose expansion grows that
much is not worth reducing, and the rest of its stage (trig, cse, factor, substitute) then has
nothing to do. It is measured, from the expressions, before any reduction runs.

A quantity whose expansion would exceed ``max-terms`` terms is not expanded. The pass says so and
falls back to a subgraph strategy: with ``fallback`` (patterns, like ``stop``) it expands every
quantity down to those quantities instead; without it, the largest quantities below the ones that
do not fit are expanded, and the formulas above them are kept.
"""

from __future__ import annotations

from fractions import Fraction

import fnmatch

import attrs

from calcgraph.compiler import budget
from calcgraph.compiler.counting import count
from calcgraph.compiler.graph import CalculatingGraph, VarType
from calcgraph.compiler.pipeline import Pass, PassResult
from calcgraph.compiler.poly import Poly, Ring

TOO_BIG = None
STOPPED = False  # the budget is spent (compiler.budget): the expansion stops where it is


def expansion_targets(graph: CalculatingGraph) -> list[str]:
    """The starting set of the selected subgraph, else every output and every divisor of a
    reciprocal (:meth:`~calcgraph.compiler.graph.CalculatingGraph.divisors`)."""
    if graph.selection is not None:
        codes = list(graph.selection.starting_set)
    else:
        codes = list(dict.fromkeys([*graph.outputs, *graph.divisors()]))
    return [c for c in codes if graph[c].type == VarType.FORMULA]


def expansion_sizes(graph: CalculatingGraph, max_terms: int) -> dict[str, int | None] | None:
    """The number of terms of the expansion of every computed quantity the outputs need, as
    ``expand`` would form it (None: more than ``max_terms``; 0: a constant). Measured bottom-up,
    each expansion freed once every quantity that needs it has been measured. None if the budget
    was spent before the measuring ended."""
    measure = Expand(max_terms=max_terms)
    outputs = [c for c in dict.fromkeys([*graph.outputs, *graph.divisors()]) if graph[c].type == VarType.FORMULA]
    closure, basic = measure._closure(graph, outputs)
    sizes: dict[str, int | None] = {}

    def size(code: str, poly: Poly | None) -> None:
        sizes[code] = None if poly is TOO_BIG else 0 if poly.is_constant() else len(poly)

    _, stop = measure._bottom_up(graph, closure, basic, set(), each=size)
    return None if stop else sizes


@attrs.frozen
class Expand(Pass):
    """Expand the starting set (or the outputs) into analytical expressions in basic quantities."""

    name = "expand"
    raises_cost = True
    max_terms: int = 100_000
    keep_parameters: bool = False
    stop: str = ""
    fallback: str = ""
    max_growth: float = 0.0

    def stops(self) -> list[str]:
        return [p.strip() for p in self.stop.split(",") if p.strip()]

    def is_basic(self, graph: CalculatingGraph, code: str, targets: set[str]) -> bool:
        """Whether the expansion stops at ``code``."""
        var = graph[code]
        if var.type == VarType.COORDINATE:
            return True
        if var.type == VarType.FORMULA and self.stop and code not in targets:
            return any(fnmatch.fnmatchcase(code, p) for p in self.stops())
        if var.type == VarType.PARAMETER:
            return var.value is None or self.keep_parameters
        return False

    def run(self, graph: CalculatingGraph) -> PassResult:
        targets = [c for c in expansion_targets(graph) if c not in graph.analytic]
        if not targets:
            return PassResult()
        closure, basic = self._closure(graph, targets)
        target_set = set(targets)
        keep: set[str] = set()  # factors of quantities too big to expand: the fallback frontier
        memo, stop = self._bottom_up(graph, closure, basic, target_set, keep=keep)
        expanded = {c for c in targets if memo.get(c, TOO_BIG) is not TOO_BIG}
        if stop:  # keep the quantities expanded so far; the others keep their formulas
            return self._install(graph, memo, expanded, stop)
        if self.max_growth > 0 and expanded:
            old = count(graph, [c for c in closure if c not in graph.analytic])
            new = sum(sum(memo[c].cost()) for c in expanded)  # type: ignore[union-attr]
            if new > self.max_growth * max(old.mult + old.add, 1):
                return PassResult(notes=(
                    f"expand: the expansions would cost {new} mult + add, more than {self.max_growth:g} "
                    f"times the {old.mult + old.add} of their formulas; nothing expanded",))
        fallback = target_set - expanded
        notes = []
        if fallback and self.fallback:
            memo.clear()
            partial = attrs.evolve(self, stop=self.fallback, fallback="")
            result = partial.run(graph)
            return attrs.evolve(result, notes=(
                f"expand: {len(fallback)} quantities exceed {self.max_terms} terms (e.g. "
                f"{sorted(fallback)[0]}); expanded down to {self.fallback} instead",) + result.notes)
        if fallback:
            frontier = {f for f in keep if graph[f].type == VarType.FORMULA and not memo[f].is_constant()}
            expanded |= frontier
            notes.append(f"expand: {len(fallback)} quantities exceed {self.max_terms} terms "
                         f"(e.g. {sorted(fallback)[0]}); falling back to a subgraph strategy: "
                         f"{len(frontier)} sub-quantities beneath them are expanded instead")
        return self._install(graph, memo, expanded, tuple(notes))

    def _bottom_up(self, graph: CalculatingGraph, closure: list[str], basic: set[str], pinned: set[str],
                   keep: set[str] | None = None, each=None) -> tuple[dict[str, Poly | None], tuple[str, ...]]:
        """Expand the quantities of ``closure`` in level order into a memo, over the basic
        quantities ``basic``. An expansion is freed once every quantity of the closure that needs
        it is done, unless it is ``pinned`` or in ``keep``; with ``keep``, the expanded factors of
        a quantity too big to expand join it (the fallback frontier). ``each(code, poly)`` sees
        every result as it is formed. Returns the memo and, if the budget (time, memory or terms)
        ran out, its note: the memo then holds what was expanded so far."""
        ring = Ring.get(tuple(sorted(basic)))
        order = graph.in_level_order(closure)
        factors = {c: ({f for a in graph[c].formula for f, _ in a.factors} if c not in graph.analytic else set())
                   for c in order}
        users_left = dict.fromkeys(order, 0)
        for c in order:
            for f in factors[c]:
                if f in users_left:
                    users_left[f] += 1
        memo: dict[str, Poly | None] = {}
        held = 0  # terms held in memo (the term budget)
        for code in order:
            poly = STOPPED if budget.spent() else self._expand_one(graph, code, ring, memo)
            if poly is STOPPED:
                return memo, budget.stop_note()
            memo[code] = poly
            if each is not None:
                each(code, poly)
            if poly is TOO_BIG:
                if keep is not None:
                    keep.update(f for f in factors[code] if f in memo and memo[f] is not TOO_BIG)
            else:
                held += len(poly)
            for f in factors[code]:  # free what nothing else will need
                if f in users_left:
                    users_left[f] -= 1
                    if users_left[f] == 0 and f not in pinned and (keep is None or f not in keep):
                        gone = memo.pop(f, None)
                        held -= len(gone) if gone else 0
            if not budget.fits(held):  # the expansion that passed the budget is not kept
                memo.pop(code, None)
                return memo, (budget.terms_note(held, "the expansions"),)
        return memo, ()

    @staticmethod
    def _install(graph: CalculatingGraph, memo: dict[str, Poly | None], expanded: set[str],
                 notes: tuple[str, ...]) -> PassResult:
        created = 0
        for code in sorted(expanded):
            if code not in graph.analytic:
                graph.set_analytic(code, memo[code])
                created += 1
        return PassResult(created=created, notes=notes)

    def _closure(self, graph: CalculatingGraph, targets: list[str]) -> tuple[list[str], set[str]]:
        """The computed quantities the targets need (stopping at analytical expressions) and the
        basic quantities beneath them."""
        closure: list[str] = []
        seen: set[str] = set()
        basic: set[str] = set()
        stack = list(targets)
        target_set = set(targets)
        while stack:
            code = stack.pop()
            if code in seen:
                continue
            seen.add(code)
            if code in graph.analytic:
                basic.update(graph.analytic[code].variables())
                closure.append(code)
            elif self.is_basic(graph, code, target_set):
                basic.add(code)
            elif graph[code].type == VarType.FORMULA:
                closure.append(code)
                stack.extend(f for a in graph[code].formula for f, _ in a.factors if f not in seen)
        return closure, basic

    def _expand_one(self, graph: CalculatingGraph, code: str, ring: Ring,
                    memo: dict[str, Poly | None]) -> Poly | None | bool:
        if code in graph.analytic:
            return graph.analytic[code].convert(ring)
        total = ring.zero()
        for a in graph[code].formula:
            if budget.spent():
                return STOPPED
            coef = Fraction(a.coef)
            term: Poly | None = None
            for f, e in a.factors:
                if f in ring:
                    p = ring.gen(f) ** e
                elif f in memo:
                    p = memo[f]
                    if p is TOO_BIG:
                        return TOO_BIG
                    if p.is_constant():
                        coef *= p.constant() ** e
                        continue
                    if e == 2:
                        if len(p) ** 2 > 50 * self.max_terms:
                            return TOO_BIG
                        p = p * p
                else:
                    value = graph[f].value
                    coef *= Fraction(value) ** e  # a constant or a parameter with a value
                    continue
                if term is not None and len(term) * len(p) > 50 * self.max_terms:
                    return TOO_BIG
                term = p if term is None else term * p
                if len(term) > self.max_terms:
                    return TOO_BIG
            if coef == 0:
                continue
            total = total + (ring.const(coef) if term is None else term * coef)
            if len(total) > self.max_terms:
                return TOO_BIG
        return total
