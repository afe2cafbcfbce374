"""The constants block of a symbolic model's code: θ, the parameter vector, and k, the constants.

A model with parameters without a value (symbolic modelling) is emitted in two parts:

* ``params(θ) → k`` computes, once per parameter set, every variable that depends on parameters
  alone (:func:`compiler.counting.parameter_set_variables`: the ``hoist`` pass's constants and
  whatever else depends on no coordinate) that the rest of the model reads;
* every other function (``model``, ``tau``, ...) takes ``k`` besides its usual inputs and reads
  those variables from it instead of computing them.

θ is in the order of ``meta["theta"]`` (the mechanism's symbols as the file gives them, see
:meth:`compiler.mechanism.Mechanism.symbols`), so its length and order do not depend on the
pipeline; a symbol that no output needs is read by nothing. k is in level order.
"""

from __future__ import annotations

import attrs

from calcgraph.compiler.counting import parameter_set_variables
from calcgraph.compiler.graph import CalculatingGraph, VarType


@attrs.frozen
class ConstantsBlock:
    """θ (the names of the parameters, in order) and k (the codes of the constants, in order)."""

    theta: tuple[str, ...]
    k: tuple[str, ...]

    def theta_index(self) -> dict[str, int]:
        return {c: i for i, c in enumerate(self.theta)}

    def k_index(self) -> dict[str, int]:
        return {c: j for j, c in enumerate(self.k)}


def free_parameters(graph: CalculatingGraph) -> list[str]:
    """Every parameter without a value in the graph, by code."""
    return sorted(v.code for v in graph.variables() if v.type == VarType.PARAMETER and v.value is None)


def constants_block(graph: CalculatingGraph) -> ConstantsBlock | None:
    """The constants block of ``graph``, or None for a numeric model (whose code keeps its
    signatures)."""
    free = free_parameters(graph)
    declared = [str(c) for c in graph.meta.get("theta", ())]  # type: ignore[union-attr]
    if not free and not declared:
        return None
    theta = tuple(dict.fromkeys(declared + free))
    live = graph.live()
    once = parameter_set_variables(graph, live)
    boundary = {o for o in graph.outputs if o in once}
    for code in live - once:
        boundary.update(d for d in graph.dependencies(code) if d in once)
    return ConstantsBlock(theta, tuple(graph.in_level_order(boundary)))
