"""The variable codes a command names (``--only H_4_4``, ``query needs H_2_3``), checked against
the model; and a partial model, which ``build --only`` made: the quantities it keeps
(``meta["only"]``) and those it dropped (``meta["dropped"]``), so that no command computes or
emits what needs a dropped quantity, or shows a dropped entry as 0."""

from __future__ import annotations

from typing import Iterable

from calcgraph.compiler.errors import InputError
from calcgraph.compiler.evaluate import parse_output
from calcgraph.compiler.graph import CalculatingGraph


def check_codes(graph: CalculatingGraph, codes: Iterable[str], where: str) -> list[str]:
    """The codes, each a variable of the graph (an error names every one that is not, and says
    which of them ``build --only`` dropped)."""
    codes = list(codes)
    unknown = [c for c in codes if c not in graph]
    if unknown:
        gone = [c for c in unknown if c in set(dropped(graph))]
        if gone:
            raise InputError(f"{_listed(gone)} {'was' if len(gone) == 1 else 'were'} dropped from the model: "
                             f"{partial_note(graph)}", file=where)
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


# ------------------------------------------------------------------------------------------------
# partial models


def mark_partial(graph: CalculatingGraph, keep: list[str]) -> None:
    """Record in the graph's meta that its outputs are now ``keep`` alone (``build --only``): the
    outputs it had and no longer has are dropped, with those an earlier ``--only`` dropped."""
    earlier = dropped(graph)
    now = [c for c in graph.outputs if c not in set(keep)]
    graph.meta["only"] = list(keep)
    graph.meta["dropped"] = earlier + [c for c in now if c not in set(earlier)]


def dropped(graph: CalculatingGraph) -> list[str]:
    """The outputs that ``build --only`` dropped from the model (none for a whole model)."""
    return [str(c) for c in graph.meta.get("dropped") or ()]  # type: ignore[union-attr]


def partial_note(graph: CalculatingGraph) -> str | None:
    """What a partial model keeps and dropped, in words (None for a whole model)."""
    gone = dropped(graph)
    if not gone:
        return None
    keep = [str(c) for c in graph.meta.get("only") or graph.outputs]  # type: ignore[union-attr]
    return f"built with --only, it keeps {_listed(keep)} alone ({len(gone)} output{'s' * (len(gone) != 1)} dropped)"


def with_partial_note(text: str, graph: CalculatingGraph) -> str:
    """A printout (its first line a ``#`` comment) with a second comment line saying what a
    partial model keeps, if the model is one."""
    note = partial_note(graph)
    if note is None:
        return text
    first, _, rest = text.partition("\n")
    return f"{first}\n# a partial model: {note}\n{rest}"


def _kind(code: str) -> str | None:
    parsed = parse_output(code)
    return parsed[0] if parsed is not None else None


def _declared(graph: CalculatingGraph) -> dict[str, set[str]]:
    """The entries of each array that the graph's form declares (``meta["arrays"]``)."""
    arrays = dict(graph.meta.get("arrays") or {})  # type: ignore[call-overload]
    return {str(name): {str(c) for c in spec["entries"] if c is not None} for name, spec in arrays.items()}


def missing(graph: CalculatingGraph, arrays: Iterable[str]) -> list[str]:
    """The dropped outputs that the arrays ``arrays`` (H, C, hG, tau, Y, ...) need."""
    arrays = set(arrays)
    declared = _declared(graph)
    entries = set().union(*(declared[a] for a in arrays if a in declared))
    return [c for c in dropped(graph) if _kind(c) in arrays or c in entries]


def shown_arrays(graph: CalculatingGraph) -> list[str]:
    """The arrays the model's outputs fill (what ``eval`` prints of it)."""
    kinds = {_kind(c) for c in graph.outputs} - {None}
    kinds |= {name for name, entries in _declared(graph).items() if entries & set(graph.outputs)}
    return sorted(kinds)  # type: ignore[arg-type]


def refuse_missing(graph: CalculatingGraph, arrays: Iterable[str], what: str, where: str,
                   advice: str = "") -> None:
    """An InputError naming what ``what`` (a function, the arrays) needs that ``build --only``
    dropped, if it needs any."""
    gone = missing(graph, arrays)
    if gone:
        raise InputError(f"{what} needs {_listed(gone)}, dropped from the model: {partial_note(graph)}{advice}",
                         file=where)


def check_whole_arrays(graph: CalculatingGraph, where: str) -> None:
    """Refuse (an InputError naming them) to evaluate arrays of which ``build --only`` dropped an
    entry: they would show it as 0."""
    shown = shown_arrays(graph)
    refuse_missing(graph, shown, f"evaluating {' and '.join(shown)}", where,
                   f"; evaluate what it keeps with --only {','.join(graph.outputs)}")


def _listed(codes: list[str], most: int = 4) -> str:
    """``H_1_1, H_1_2, H_1_3 and 149 more``."""
    if len(codes) <= most:
        return ", ".join(codes[:-1]) + (" and " if len(codes) > 1 else "") + codes[-1]
    return f"{', '.join(codes[:most - 1])} and {len(codes) - most + 1} more"
