"""``substitute``: put the reduced subgraph back into the complete graph (section 2.2.2).

The quantities of the starting set now have new formulas (or analytical expressions); the rest of
the graph already refers to them by code, so substituting means forgetting the selection and
dropping the old subgraph, which no output needs any more.

If the reduced subgraph made the model dearer (mult + add + ``trig-cost``·(sin + cos) +
:data:`~calcgraph.compiler.counting.DIV_WEIGHT`·div) than it was when the subgraph was chosen, the pass says so and puts the model back as it was then.
"""

from __future__ import annotations

import attrs

from calcgraph.compiler.counting import OpCount, count
from calcgraph.compiler.graph import CalculatingGraph
from calcgraph.compiler.pipeline import Pass, PassResult


def weighted(c: OpCount, trig_cost: int) -> int:
    return c.weighted(trig_cost)


@attrs.frozen
class Substitute(Pass):
    """End the subgraph stage: clear the selection and drop what no output needs."""

    name = "substitute"
    trig_cost: int = 4

    def run(self, graph: CalculatingGraph) -> PassResult:
        selection = graph.selection
        if selection is None:
            return PassResult(removed=len(graph.prune()))
        graph.selection = None
        removed = graph.prune()
        before = selection.before
        if before is not None:
            old, new = count(before), count(graph)
            if weighted(new, self.trig_cost) > weighted(old, self.trig_cost):
                graph.restore(before)
                graph.selection = None
                return PassResult(changed=1, notes=(
                    f"substitute: the reduced subgraph of {', '.join(selection.starting_set[:3])}... "
                    f"made the model dearer ({new} against {old}); kept the model as it was",))
        return PassResult(changed=1, removed=len(removed))
