"""``hoist``: segregation of configuration-independent parameters (EMDEG, in the paper's survey).

In symbolic modelling the parameters without a value (masses, inertias, lengths as symbols) are
factors of the model's expressions, and every evaluation would multiply them out again. This pass
moves every sub-expression that depends on parameters alone into a constants block, computed once
per parameter set:

* each expression the configuration needs (an analytical expression, or a formula) is written as
  Y = Σ_m c_m(θ)·m(q), grouping its addends by their configuration part m (the factors that depend
  on a coordinate), so that c_m is a polynomial in parameters alone;
* each c_m that costs something becomes a constant K (a new variable whose analytical expression
  is c_m); equal constants, also up to sign, are one K. A c_m that is a number, or one parameter
  with coefficient ±1, stays as it is.

Afterwards an addend costs at each configuration what it costs in the numeric model, where c_m is
a number: K·m(q) against κ·m(q). The constants are variables like any other, so the passes that
follow (``cse``, ``products``, ``monomials``, ``factor``) reduce them too; the report counts their
cost apart, per parameter set (:func:`compiler.counting.count_parts`). On a numeric model the pass
changes nothing.
"""

from __future__ import annotations

from fractions import Fraction

import attrs

from calcgraph.compiler.counting import parameter_set_variables
from calcgraph.compiler.graph import Addend, CalculatingGraph, VarType
from calcgraph.compiler.pipeline import Pass, PassResult
from calcgraph.compiler.poly import Poly, poly_from_factors

PREFIX = "K"

Factors = tuple[tuple[str, int], ...]
Terms = list[tuple[Fraction, Factors]]


def _terms_of(graph: CalculatingGraph, code: str) -> Terms:
    """The expression of ``code`` as (coefficient, sorted factors) terms."""
    if code in graph.analytic:
        poly = graph.analytic[code]
        names = poly.ring.names
        return [(c, tuple((names[i], e) for i, e in enumerate(m) if e))
                for m, c in poly.terms()]
    return [(a.coef, a.factors) for a in graph[code].formula]


def _key(terms: Terms) -> tuple[tuple[tuple[Factors, Fraction], ...], int]:
    """A canonical form of a sum of terms, up to sign, and that sign."""
    items = sorted((f, c) for c, f in terms)
    sign = 1 if items[0][1] > 0 else -1
    return tuple((f, c * sign) for f, c in items), sign


@attrs.frozen
class Hoist(Pass):
    """Move the sub-expressions of parameters alone into constants computed once per parameter
    set (segregation of configuration-independent parameters)."""

    name = "hoist"

    def run(self, graph: CalculatingGraph) -> PassResult:
        live = graph.live()
        once = parameter_set_variables(graph, live)
        if not once:
            return PassResult()
        constants: dict[tuple, str] = {}
        for code in once:  # constants of an earlier run, or any expression of parameters alone
            if graph[code].type == VarType.FORMULA and (code in graph.analytic or graph[code].formula):
                terms = _terms_of(graph, code)
                if terms:
                    constants.setdefault(_key(terms)[0], code)
        created = changed = 0
        for code in graph.in_level_order(live):
            var = graph[code]
            if var.type != VarType.FORMULA or code in once:
                continue
            terms = _terms_of(graph, code)
            new, made = self._segregate(graph, terms, once, constants)
            if new is None:
                continue
            created += made
            changed += 1
            if code in graph.analytic:
                graph.set_analytic(code, poly_from_factors([(c, f) for c, f in new]))
            else:
                graph.set_formula(code, [Addend(c, f) for c, f in new])
        removed = graph.prune() if changed else []
        return PassResult(created=created, changed=changed, removed=len(removed))

    def _segregate(self, graph: CalculatingGraph, terms: Terms, once: set[str],
                   constants: dict[tuple, str]) -> tuple[Terms | None, int]:
        """The terms grouped by configuration part, each group's parameter part a constant; None
        when that saves nothing."""
        groups: dict[Factors, Terms] = {}
        for c, factors in terms:
            conf = tuple(f for f in factors if f[0] not in once)
            param = tuple(f for f in factors if f[0] in once)
            groups.setdefault(conf, []).append((c, param))
        if all(len(g) == 1 and (not g[0][1] or (g[0][0] in (1, -1) and g[0][1] in (((g[0][1][0][0], 1),),)))
               for g in groups.values()):
            return None, 0  # every parameter part is a number or a lone parameter: nothing to hoist
        made = 0
        out: Terms = []
        for conf, group in groups.items():
            merged: dict[Factors, Fraction] = {}
            for c, param in group:
                merged[param] = merged.get(param, Fraction(0)) + c
            part = [(c, p) for p, c in merged.items() if c != 0]
            if not part:
                continue
            if len(part) == 1 and not part[0][1]:  # a number
                out.append((part[0][0], conf))
                continue
            if len(part) == 1 and part[0][0] in (1, -1) and len(part[0][1]) == 1 and part[0][1][0][1] == 1:
                out.append((part[0][0], tuple(sorted(conf + part[0][1]))))  # a lone parameter
                continue
            key, sign = _key(part)
            k = constants.get(key)
            if k is None:
                k = constants[key] = graph.fresh(PREFIX)
                graph.add_formula(k, [])
                graph.set_analytic(k, self._poly(key))
                once.add(k)
                made += 1
            out.append((Fraction(sign), tuple(sorted(conf + ((k, 1),)))))
        return out, made

    @staticmethod
    def _poly(key: tuple[tuple[Factors, Fraction], ...]) -> Poly:
        return poly_from_factors([(c, f) for f, c in key])
