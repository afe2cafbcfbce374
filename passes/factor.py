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

With ``max-ratio`` R > 0, inside a selected subgraph, the pass first forms the subgraph by the
fast monomial extraction alone (linear in the size of the expressions; the two-term divisors are
quadratic and most of the work). When that costs more than R times what the subgraph cost when it
was chosen (mult + add of its starting set), the pass keeps it and stops, with a note: so much
growth is not won back, and ``substitute`` will put the model back as it was; the full extraction
would be work thrown away. The ratio is measured (README, "Scale").

With ``split`` N > 0, an expression of more than N terms is first split, Horner-like, by the
variable the most of its terms hold, recursively, until every part has at most N terms
(:mod:`.polyopt.split`): the extraction's work grows with the square of an expression's size, and
the parts are optimised together (for large polynomials such as resultants; README, "Polynomial
systems").
"""

from __future__ import annotations

from typing import Literal

import attrs

from calcgraph.compiler.counting import count
from calcgraph.compiler.graph import CalculatingGraph
from calcgraph.compiler.pipeline import Pass, PassResult

from ._system import extract_in_groups, install_programs, pending, programs_in_groups
from .polyopt import cost


@attrs.frozen
class Factor(Pass):
    """Form the calculating graph of the analytical expressions with interleaved extraction."""

    name = "factor"
    effort: Literal["fast", "default", "high", "max"] = "default"
    seed: int = 0
    max_terms: int = 20_000
    max_expression: int = 1_500
    max_ratio: float = 0.0
    split: int = 0

    def run(self, graph: CalculatingGraph) -> PassResult:
        selection = graph.selection
        if self.max_ratio > 0 and selection is not None and selection.before is not None:
            was = count(selection.before, selection.before.needs(selection.starting_set))
            was_cost = max(was.mult + was.add, 1)
            analytic = set(pending(graph))
            kept = count(graph, [c for c in graph.needs(selection.starting_set) if c not in analytic])
            done, notes = programs_in_groups(graph, self.name, self.max_terms, self.max_expression,
                                             "monomials-fx", "fast")
            trial = kept.mult + kept.add + sum(sum(cost(program)) for program, _ in done)
            if trial > self.max_ratio * was_cost:
                return install_programs(graph, done, notes + [
                    f"factor: the subgraph formed by monomial extraction costs {trial} mult + add, "
                    f"{trial / was_cost:.2f} times the {was_cost} it cost when chosen (more than "
                    f"max-ratio={self.max_ratio:g}); kept that, without the two-term divisors"])
            notes = [f"factor: the subgraph formed by monomial extraction costs {trial / was_cost:.2f} "
                     f"times what it cost when chosen (max-ratio={self.max_ratio:g}): formed in full"]
            result = extract_in_groups(graph, self.name, self.max_terms, self.max_expression, "fx",
                                       self.effort, self.split, seed=self.seed)
            return attrs.evolve(result, notes=tuple(notes) + result.notes)
        return extract_in_groups(graph, self.name, self.max_terms, self.max_expression, "fx",
                                 self.effort, self.split, seed=self.seed)
