"""``factor``: product division and monomial extraction interleaved (beyond the paper).

``products`` then ``monomials`` commits to every two-term divisor before it looks at a single
monomial. This pass ranks both kinds of candidate together by their exact gain in mult + add —
two-term divisors matched up to a constant factor, two-variable monomials and squares, constants
times a variable — and extracts the best one at each step, then searches around the greedy result:
several rankings, a short look-ahead over the first choices, and a local search that re-expands
and re-extracts random parts (``effort``). It forms the calculating graph directly.

Work and memory stay bounded: the expressions are optimised in groups of at most ``max-terms``
terms, and an expression of more than ``max-expression`` terms alone and by monomial extraction
only (the pass says so).
"""

from __future__ import annotations

from typing import Literal

import attrs

from calcgraph.compiler.graph import CalculatingGraph
from calcgraph.compiler.pipeline import Pass, PassResult

from ._system import extract_in_groups


@attrs.frozen
class Factor(Pass):
    """Form the calculating graph of the analytical expressions with interleaved extraction."""

    name = "factor"
    effort: Literal["fast", "default", "high", "max"] = "default"
    seed: int = 0
    max_terms: int = 20_000
    max_expression: int = 1_500

    def run(self, graph: CalculatingGraph) -> PassResult:
        return extract_in_groups(graph, self.name, self.max_terms, self.max_expression, "fx",
                                 self.effort, seed=self.seed)
