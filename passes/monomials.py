"""``monomials``: monomial extraction (eqs. (14)-(15)), which forms the new calculating graph.

For all pending analytical expressions together, a monomial μ = Π x_j^e_j is extracted where it
saves the most multiplications, Y = μ·Y_1 + Y_2, and the same is repeated on Y_1 and Y_2 while a
monomial still saves something: a multivariate Horner scheme shared across expressions. Products of
a constant and a variable used in several places (such as 0.54·cos q5) are also computed once.
The result replaces the analytical expressions by formulas of the calculating graph.

``algorithm`` chooses how:

* ``fx`` (the default): the FX extraction's monomial and coefficient cubes, two variables (or a
  square, or a constant times a variable) at a time, ranked by exact gains
  (:mod:`calcgraph.passes.polyopt.fast_extract`); ``effort`` runs the greedy several times with
  different rankings and keeps the cheapest graph.
* ``paper``: the paper's literal greedy monomial extraction, eqs. (14)-(15)
  (:func:`calcgraph.passes.polyopt.extract_monomials`), so that the paper's sequence can be
  compared with ours.
 The expressions are treated in groups of at most
``max-terms`` terms, so that work and memory stay bounded.
"""

from __future__ import annotations

from typing import Literal

import attrs

from calcgraph.compiler.graph import CalculatingGraph
from calcgraph.compiler.pipeline import Pass, PassResult

from ._system import extract_in_groups


@attrs.frozen
class Monomials(Pass):
    """Form the calculating graph of the analytical expressions by monomial extraction."""

    name = "monomials"
    algorithm: Literal["fx", "paper"] = "fx"
    effort: Literal["fast", "default", "high", "max"] = "fast"
    max_terms: int = 20_000
    max_expression: int = 1_500

    def run(self, graph: CalculatingGraph) -> PassResult:
        return extract_in_groups(graph, self.name, self.max_terms, self.max_expression,
                                 "monomials" if self.algorithm == "paper" else "monomials-fx",
                                 self.effort)
