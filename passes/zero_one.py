"""``zero-one``: eliminating redundant operations (section 2.2.1).

Walking the graph bottom-up, it folds every variable whose value is known (constants, parameters
with a value, formulas that fold to a constant) into the coefficients of the addends that use it,
which removes multiplications by 0 and 1 and additions of 0. Addends with the same factors are
merged, copies ``Y = ±X`` are passed through to their users, and every variable that no output
needs is dropped. Parameters without a value stay as symbols (symbolic modelling).

A reciprocal 1/x of a known x folds to the number, exactly (x = 0 is a
:class:`~calcgraph.compiler.errors.ZeroDivisor` naming it); one of an unknown x stays.

A copy ``Y = ±X`` of an input (or of a reciprocal) is passed through to Y's users. A copy of a computed quantity X costs
nothing and is kept, so that the names the model is written in (Q, e, r, ...) survive; where Y is
X's only user, Y takes over X's formula instead.
"""

from __future__ import annotations

from fractions import Fraction

import attrs

from calcgraph.compiler.errors import ZeroDivisor
from calcgraph.compiler.graph import Addend, CalculatingGraph, VarType
from calcgraph.compiler.pipeline import Pass, PassResult


def simplify_addends(addends: list[tuple[Fraction, dict[str, int]]]) -> list[Addend]:
    """Merge addends with equal factors and drop the ones whose coefficient is 0.

    Unit addends (K = ±1) whose sum is no unit, as in X + X, stay apart: merging them would trade
    additions for a multiplication by the new coefficient (2·X), and the pass never raises a count.
    """
    groups: dict[tuple[tuple[str, int], ...], list[Fraction]] = {}
    for coef, factors in addends:
        if coef == 0:
            continue
        groups.setdefault(tuple(sorted(factors.items())), []).append(coef)
    out: list[Addend] = []
    for key, coefs in groups.items():
        total = sum(coefs, Fraction(0))
        if total == 0:
            continue
        if key and abs(total) != 1 and all(abs(c) == 1 for c in coefs):
            # the pairs +X - X cancel; the |total| addends left (total is an integer) stay apart
            out += [Addend(1 if total > 0 else -1, key)] * int(abs(total))
        else:
            out.append(Addend(total, key))
    return out


@attrs.frozen
class ZeroOne(Pass):
    """Fold known values, drop multiplications by 0 and 1 and additions of 0, pass copies through,
    and prune what no output needs."""

    name = "zero-one"

    def run(self, graph: CalculatingGraph) -> PassResult:
        known: dict[str, Fraction] = {}
        alias: dict[str, tuple[int, str]] = {}
        outputs = set(graph.outputs)
        changed = 0
        for code in graph.in_level_order():
            var = graph[code]
            if var.type in (VarType.CONSTANT, VarType.PARAMETER):
                if var.value is not None:
                    known[code] = var.value
                continue
            if var.is_reciprocal and var.arg in known:
                if known[var.arg] == 0:
                    raise ZeroDivisor(code, var.arg)  # type: ignore[arg-type]
                known[code] = 1 / known[var.arg]  # type: ignore[index]
                continue
            if var.type != VarType.FORMULA or code in graph.analytic:
                continue
            new: list[tuple[Fraction, dict[str, int]]] = []
            for a in var.formula:
                folded = self._fold(a, known, alias, use_alias=True)
                if folded is None:  # passing a copy through would raise an exponent above 2
                    folded = self._fold(a, known, alias, use_alias=False)
                if folded[0] != 0:
                    new.append(folded)
            addends = simplify_addends(new)
            if all(not a.factors for a in addends):
                value = sum((a.coef for a in addends), Fraction(0))
                known[code] = value
                addends = [Addend(value)] if value != 0 else []
            elif len(addends) == 1 and addends[0].coef in (1, -1) and addends[0].factors[0][1] == 1 \
                    and len(addends[0].factors) == 1:
                sign, x = int(addends[0].coef), addends[0].factors[0][0]
                xv = graph[x]
                if xv.type != VarType.FORMULA:  # a copy of an input: its users take the input
                    alias[code] = (sign, x)
                elif x not in outputs and x not in graph.analytic and graph.users(x) == {code}:
                    # a copy of a quantity used nowhere else takes over its formula (and keeps
                    # its own name, so that starting sets named after it stay valid)
                    addends = [Addend(a.coef * sign, a.factors) for a in xv.formula]
                # else: a free copy ``Y = ±X``, kept so that Y's users keep their factor's name
            if tuple(addends) != var.formula:
                graph.set_formula(code, addends)
                changed += 1
        removed = graph.prune()
        return PassResult(changed=changed, removed=len(removed))

    @staticmethod
    def _fold(a: Addend, known: dict[str, Fraction], alias: dict[str, tuple[int, str]],
              use_alias: bool) -> tuple[Fraction, dict[str, int]] | None:
        coef = a.coef
        factors: dict[str, int] = {}
        for f, e in a.factors:
            if f in known:
                coef *= known[f] ** e
                continue
            if use_alias and f in alias:
                sign, f = alias[f]
                coef *= sign ** e
            factors[f] = factors.get(f, 0) + e
        if any(e > 2 for e in factors.values()):
            return None
        return coef, factors
