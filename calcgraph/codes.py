"""The variable codes a command names (``--only H_4_4``, ``query needs H_2_3``), checked against
the model."""

from __future__ import annotations

from typing import Iterable

from calcgraph.compiler.errors import InputError
from calcgraph.compiler.graph import CalculatingGraph


def check_codes(graph: CalculatingGraph, codes: Iterable[str], where: str) -> list[str]:
    """The codes, each a variable of the graph (an error names every one that is not)."""
    codes = list(codes)
    unknown = [c for c in codes if c not in graph]
    if unknown:
        sample = ", ".join(graph.outputs[:3])
        raise InputError(f"no variable {', '.join(repr(c) for c in unknown)} in the model "
                         f"(its outputs are named like {sample})", file=where)
    return codes


def parse_codes(text: str, graph: CalculatingGraph, where: str) -> list[str]:
    """Comma-separated variable codes, checked against the graph."""
    codes = [c.strip() for c in text.split(",") if c.strip()]
    if not codes:
        raise InputError("expected one or more variable codes, such as H_1_1,hG_2", file=where)
    return check_codes(graph, dict.fromkeys(codes), where)
