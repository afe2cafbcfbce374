"""How the recursive forms take a mechanism's numbers: through
:func:`compiler.mechanism.add_parameter`, the one place where a mechanism number becomes a type-1
variable, under its conventional code (``m_2``, ``J_2_xy``, ``r_2_z``, ``p_2_x``, ``g_z``; the axis
``el_i_k`` and the constant rotation ``A0_i_k_l`` are always numbers).

A number becomes a parameter with its exact value (``zero-one`` folds it); a symbol becomes the
parameter named by the symbol, without a value, created once however often it occurs. The code that
the formulas use is the one returned, so a former never assumes that a scalar is a number.
"""

from __future__ import annotations

from typing import Callable, Sequence

from ..graph import CalculatingGraph
from ..mechanism import Scalar, add_parameter


class Parameters:
    """The parameters of one graph, by conventional code."""

    def __init__(self, graph: CalculatingGraph):
        self.graph = graph

    def number(self, code: str, value: Scalar) -> str:
        """The code of the parameter for ``value`` (``code``, or the symbol's name)."""
        return add_parameter(self.graph, code, value)

    def vector(self, code: Callable[[int], str] | str, values: Sequence[Scalar]) -> list[str]:
        """Three parameters: ``code(k)`` for k = 0, 1, 2, or ``code_1..3`` for a prefix."""
        name = code if callable(code) else (lambda k: f"{code}_{k + 1}")
        return [self.number(name(k), v) for k, v in enumerate(values)]

    def matrix(self, code: Callable[[int, int], str] | str, rows: Sequence[Sequence[Scalar]],
               symmetric: bool = False) -> list[list[str]]:
        """Nine parameters, ``code(k, l)`` or ``code_k_l``; a symmetric matrix has one per k ≤ l."""
        name = code if callable(code) else (lambda k, l: f"{code}_{k + 1}_{l + 1}")
        out = [[""] * 3 for _ in range(3)]
        for k in range(3):
            for l in range(3):
                out[k][l] = out[l][k] if symmetric and l < k else self.number(name(k, l), rows[k][l])
        return out
