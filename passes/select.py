"""``select``: graph choice (section 2.2.2).

The subgraph is the *starting set* of quantities (shell patterns over variable codes, e.g.
``"Q*,e*"``) plus every quantity needed to compute them. The paper's condition must hold: none of
the subgraph's quantities apart from the starting set may be needed by any other quantity of the
rest of the graph. A starting set that breaks it is refused, with a message that names the
offending quantity; with ``close`` those quantities join the starting set instead. The later
passes (``expand`` …) then work on the starting set, and ``substitute`` puts the reduced subgraph
back.

With ``start=auto`` the starting set is chosen by measuring instead of by name: every computed
quantity is expanded, bottom-up, as ``expand`` would, up to ``max-terms`` terms (and the budget),
and the starting set is the *frontier* of what fits: the quantities whose expansion has at most
``max-terms`` terms but that an output is, or that a quantity too big to expand needs. The
condition holds by construction (a quantity that fits and is needed only by quantities that fit is
inside the subgraph of one of them). A pipeline stages it with growing budgets: a small one takes
the rotations and axes of the links (small polynomials in the sines and cosines of a few joints),
a larger one the vectors and the per-link quantities built on them, the largest the outputs.
"""

from __future__ import annotations

import attrs

from calcgraph.compiler import budget
from calcgraph.compiler.errors import PassError
from calcgraph.compiler.graph import CalculatingGraph, Selection, VarType
from calcgraph.compiler.pipeline import Pass, PassResult
from calcgraph.passes.expand import expansion_sizes


def subgraph_of(graph: CalculatingGraph, starting_set: list[str]) -> set[str]:
    """The starting set plus every computed (type-3) quantity needed to compute it."""
    return graph.needs(starting_set, through=lambda c: graph[c].type == VarType.FORMULA)


def violations(graph: CalculatingGraph, starting_set: list[str], members: set[str]
               ) -> list[tuple[str, str | None]]:
    """Inner quantities of the subgraph needed outside it, with one quantity that needs each
    (None for an output of the model)."""
    start = set(starting_set)
    live = graph.live()
    outputs = set(graph.outputs)
    found = []
    for code in sorted(members - start):
        if code in outputs:
            found.append((code, None))
            continue
        outside = sorted(u for u in graph.users(code) if u not in members and u in live)
        if outside:
            found.append((code, outside[0]))
    return found


def measured_frontier(graph: CalculatingGraph, max_terms: int) -> list[str] | None:
    """The quantities whose expansion has at most ``max_terms`` terms and that are outputs or are
    needed by a quantity whose expansion has more; None if the budget was spent while measuring.
    A constant counts as fitting: its expansion is the number (the paper's cos² + sin² = 1)."""
    sizes = expansion_sizes(graph, max_terms)
    if sizes is None:
        return None
    outputs = set(graph.outputs) | set(graph.divisors())  # (a divisor is the end of an expression)
    live = graph.live()
    return sorted(c for c, n in sizes.items() if n is not None and (
        c in outputs or any(u in sizes and sizes[u] is None for u in graph.users(c) if u in live)))


def check_condition(graph: CalculatingGraph, starting_set: list[str], members: set[str]) -> None:
    """Refuse a starting set whose subgraph has an inner quantity needed outside it."""
    for code, user in violations(graph, starting_set, members)[:1]:
        if user is None:
            raise PassError(f"select: '{code}' is inside the subgraph but is an output of the model; "
                            "add it to the starting set")
        raise PassError(f"select: '{code}' is inside the subgraph but '{user}' outside it "
                        f"needs it; add it to the starting set or choose another one")


@attrs.frozen
class Select(Pass):
    """Choose the subgraph of the starting set ``start`` (comma-separated shell patterns). A
    starting set that matches no quantity the model needs chooses the empty subgraph: a no-op,
    with a note."""

    name = "select"
    start: str = "*"
    close: bool = False
    max_terms: int = 300

    def patterns(self) -> list[str]:
        return [p.strip() for p in self.start.split(",") if p.strip()]

    def run(self, graph: CalculatingGraph) -> PassResult:
        patterns = self.patterns()
        if not patterns:
            raise PassError("select: the starting set is empty")
        if patterns == ["auto"]:
            return self._auto(graph)
        if self.max_terms != attrs.fields(Select).max_terms.default:
            raise PassError("select: max-terms is an option of start=auto; a starting set by name "
                            f"('{self.start}') takes no term budget")
        live = graph.live()
        starting = [c for c in graph.match(patterns) if c in live]
        if not starting:  # (zero-one may have folded them all: the Q and e of a planar arm)
            graph.selection = Selection((), frozenset())
            return PassResult(notes=(f"select: no quantity of the model matches '{self.start}': the "
                                     "subgraph is empty, and the passes up to substitute leave the "
                                     "model as it is",))
        members = subgraph_of(graph, starting)
        notes = []
        if self.close:  # add what the condition needs to the starting set
            added = []
            while True:
                extra = [c for c, _ in violations(graph, starting, members)]
                if not extra:
                    break
                added += extra
                starting = sorted(set(starting) | set(extra))
            if added:
                notes.append(f"select: {len(added)} quantities needed outside the subgraph joined "
                             f"the starting set (e.g. {added[0]})")
        return self._selected(graph, starting, members, notes)

    @staticmethod
    def _selected(graph: CalculatingGraph, starting: list[str], members: set[str],
                  notes: list[str]) -> PassResult:
        """Select the subgraph ``members`` of ``starting``, which must meet the condition."""
        check_condition(graph, starting, members)
        graph.selection = Selection(tuple(starting), frozenset(members), before=graph.copy())
        return PassResult(changed=len(starting), notes=tuple(notes))

    def _auto(self, graph: CalculatingGraph) -> PassResult:
        starting = measured_frontier(graph, self.max_terms)
        if not starting:
            graph.selection = Selection((), frozenset())
            if starting is None:
                why = budget.stop_note() or ("select: the term budget was spent while measuring",)
            else:
                why = (f"select: no quantity's expansion fits in {self.max_terms} terms: the "
                       "subgraph is empty",)
            return PassResult(notes=why)
        what = ("quantity whose expansion fits", "is") if len(starting) == 1 else \
            ("quantities whose expansions fit", "are")
        return self._selected(graph, starting, subgraph_of(graph, starting), [
            f"select: {len(starting)} {what[0]} in {self.max_terms} terms (e.g. {starting[0]}) "
            f"{what[1]} the starting set"])
