"""``products``: dividing expressions into products (eq. (16)).

Every pending analytical expression Y is written as Y = Σ_l Y_l1·Y_l2 + Y_(M+1), where each Y_l2
has at least two addends and is chosen to reduce the count most; a factor Y_l2 found in several
expressions (also up to a constant factor) is computed once. The factors become new variables
that hold analytical expressions of their own, and Y's analytical expression is written over them;
``monomials`` then forms the calculating graph of all of them.

``algorithm`` chooses how the divisors are found:

* ``fx`` (the default, beyond the paper): the FX extraction of two-term divisors with exact gains
  (:mod:`calcgraph.passes.polyopt.fast_extract`): at each step the divisor (a kernel with its
  co-kernel) whose extraction lowers mult + add most, over all expressions, is extracted; kernels
  of more addends grow from two-term ones.
* ``paper``: the paper's literal kernel division (:func:`calcgraph.passes.polyopt.divide_products`),
  so that the paper's sequence can be compared with ours.

The expressions are divided in groups of at most ``max-terms`` terms; one of more than
``max-expression`` terms is left whole (the pass says so).
"""

from __future__ import annotations

from typing import Literal

import attrs

from calcgraph.compiler import budget
from calcgraph.compiler.graph import CalculatingGraph
from calcgraph.compiler.pipeline import Pass, PassResult

from . import polyopt
from ._system import batches, gather, install_analytic


@attrs.frozen
class Products(Pass):
    """Divide the analytical expressions into products of sums (eq. (16))."""

    name = "products"
    algorithm: Literal["fx", "paper"] = "fx"
    max_terms: int = 20_000
    max_expression: int = 1_500

    def run(self, graph: CalculatingGraph) -> PassResult:
        created = changed = 0
        notes = []
        for codes, big in batches(graph, self.max_terms, self.max_expression):
            if budget.spent():  # the expressions left stay as they are
                notes.extend(budget.stop_note())
                break
            if big:  # two-term divisors are quadratic in an expression's size
                notes.append(f"products: {codes[0]} has more than {self.max_expression} terms, or "
                             "more pairs of terms than the term budget; left whole")
                continue
            S, codes = gather(graph, codes)
            before = S.cost()
            if self.algorithm == "paper":  # the paper merges outputs equal up to sign only
                polyopt.dedupe_outputs(S, up_to_scale=False)
                polyopt.divide_products(S)
            else:
                polyopt.dedupe_outputs(S, up_to_scale=True)
                polyopt.fast_extract(S, kinds="D", add_bias=2)
            polyopt.cleanup(S)
            stopped = budget.spent()
            if stopped:
                notes.extend(budget.stop_note())
            if sum(S.cost()) >= sum(before):
                if stopped:
                    break
                continue
            created += install_analytic(graph, S, codes)
            changed += len(codes)
            if stopped:
                break
        removed = graph.prune() if changed else []
        return PassResult(changed=changed, created=created, removed=len(removed), notes=tuple(notes))
