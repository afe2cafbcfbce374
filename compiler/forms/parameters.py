"""The one place where a mechanism's numbers enter a calculating graph (the recursive forms).

Every scalar of the mechanism (an axis component, a length, a mass, an inertia) becomes a type-1
variable, a *parameter*, through :meth:`Parameters.number`, which returns the code the graph
actually uses for it:

* a number (Fraction, int, Decimal) becomes a parameter that carries its exact value
  (numeric-symbolic modelling: ``zero-one`` folds it);
* a symbol, a value that names itself (a ``str``, or an object with a ``name`` that is not a
  number), becomes a parameter without a value, named by the symbol: a symbol used twice is one
  parameter (symbolic modelling, section 2.2.1).

The formers never read a mechanism scalar any other way, so a mechanism whose scalars are symbols
forms without a change to them.
"""

from __future__ import annotations

import numbers
import re
from decimal import Decimal
from fractions import Fraction
from typing import Sequence

from ..errors import GraphError
from ..graph import CalculatingGraph, VarType
from ..numbers import exact

_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def symbol_name(value: object) -> str | None:
    """The name of the symbol ``value`` stands for, or None if it is a number."""
    if isinstance(value, (Fraction, Decimal, numbers.Number)):
        return None
    name = value if isinstance(value, str) else getattr(value, "name", None)
    if not isinstance(name, str) or not _IDENTIFIER.fullmatch(name):
        raise GraphError(f"a mechanism scalar is neither a number nor a named symbol: {value!r}")
    return name


class Parameters:
    """Creates the parameters of one graph (see the module's docstring)."""

    def __init__(self, graph: CalculatingGraph):
        self.graph = graph

    def number(self, code: str, value: object) -> str:
        """The code of the parameter for ``value``: ``code`` itself for a number, the symbol's
        name for a symbol (created on its first use)."""
        name = symbol_name(value)
        if name is None:
            self.graph.add_parameter(code, exact(value))
            return code
        if name in self.graph:
            if self.graph[name].type != VarType.PARAMETER:
                raise GraphError(f"the symbol '{name}' collides with a quantity of the model")
            return name
        self.graph.add_parameter(name, None)
        return name

    def vector(self, prefix: str, values: Sequence[object]) -> list[str]:
        """``prefix_1``, ``prefix_2``, ``prefix_3`` (or the symbols)."""
        return [self.number(f"{prefix}_{k + 1}", v) for k, v in enumerate(values)]

    def matrix(self, prefix: str, rows: Sequence[Sequence[object]], symmetric: bool = False) -> list[list[str]]:
        """``prefix_k_l``; a symmetric matrix has one parameter per pair k ≤ l."""
        out = [[""] * 3 for _ in range(3)]
        for k in range(3):
            for l in range(3):
                if symmetric and l < k:
                    out[k][l] = out[l][k]
                else:
                    out[k][l] = self.number(f"{prefix}_{k + 1}_{l + 1}", rows[k][l])
        return out
