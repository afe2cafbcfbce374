"""Navigating the model (section 3): what a quantity needs, what uses a variable, the levels.

The database of the model is indexed by variable, level and connection so that a model can be
navigated: the variables one desired quantity needs (bottom-up navigation computes those alone,
section 2.2.3), the outputs that depend on a variable, how the variables are spread over the
levels. ``calcgraph query MODEL needs|uses|levels`` prints these, on a stored model (``.db``) or on
a mechanism formed and reduced by a pipeline; ``--json`` gives them to scripts.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

from calcgraph.compiler.counting import count
from calcgraph.compiler.errors import InputError
from calcgraph.compiler.graph import CalculatingGraph, VarType

from .codes import check_codes, dropped, parse_codes, partial_note  # noqa: F401

KINDS = ("constant", "parameter", "coordinate", "formula")


def needs(graph: CalculatingGraph, code: str) -> dict[str, Any]:
    """The variables ``code`` needs in the model as it stands, level by level, and the cost of
    computing it alone."""
    need = graph.live([code])
    by_level: dict[int, list[str]] = {}
    for c in graph.in_level_order(need):
        by_level.setdefault(graph.level(c), []).append(c)
    basic = sorted(c for c in need if graph[c].type != VarType.FORMULA)
    return {"code": code, "level": graph.level(code), "variables": len(need),
            "basic": basic, "cost": count(graph, need).as_dict(),
            "levels": [{"level": lev, "variables": codes} for lev, codes in sorted(by_level.items())]}


def _users(graph: CalculatingGraph) -> dict[str, set[str]]:
    """The inverse of ``dependencies`` over what the outputs need."""
    users: dict[str, set[str]] = {}
    for c in graph.live():
        for d in graph.dependencies(c):
            users.setdefault(d, set()).add(c)
    return users


def uses(graph: CalculatingGraph, code: str) -> dict[str, Any]:
    """The outputs whose value depends on ``code``, and how many variables lie in between."""
    users = _users(graph)
    seen: set[str] = set()
    stack = [code]
    while stack:
        c = stack.pop()
        for u in users.get(c, ()):
            if u not in seen:
                seen.add(u)
                stack.append(u)
    outputs = [o for o in graph.outputs if o in seen or o == code]
    return {"code": code, "outputs": outputs, "variables": len(seen)}


def levels(graph: CalculatingGraph) -> dict[str, Any]:
    """How many of the variables the outputs need lie on each level, by type."""
    rows: dict[int, dict[str, int]] = {}
    for c in graph.live():
        var = graph[c]
        row = rows.setdefault(graph.level(c), {k: 0 for k in KINDS})
        row[KINDS[int(var.type)]] += 1
    return {"levels": [{"level": lev, "variables": sum(r.values()), **r} for lev, r in sorted(rows.items())],
            "variables": sum(sum(r.values()) for r in rows.values()),
            "outputs": len(graph.outputs)}


def format_text(action: str, doc: dict[str, Any]) -> str:
    if action == "needs":
        c = doc["cost"]
        lines = [f"{doc['code']} (level {doc['level']}) needs {doc['variables']} variables; computed "
                 f"alone it costs {c['mult']} mult, {c['add']} add, {c['sin']} sin, {c['cos']} cos"
                 + (f", {c['div']} div" if c.get("div") else "")]
        for row in doc["levels"]:
            lines.append(f"level {row['level']:>3}: {' '.join(row['variables'])}")
        return "\n".join(lines)
    if action == "uses":
        outs = doc["outputs"]
        return (f"{len(outs)} output{'s' if len(outs) != 1 else ''} depend on {doc['code']} "
                f"({doc['variables']} variables use it):" + ("\n" + " ".join(outs) if outs else ""))
    head = f"{'level':>5} {'variables':>9} " + " ".join(f"{k:>10}" for k in KINDS)
    lines = [head]
    for row in doc["levels"]:
        lines.append(f"{row['level']:>5} {row['variables']:>9} " + " ".join(f"{row[k]:>10}" for k in KINDS))
    lines.append(f"{'total':>5} {doc['variables']:>9}   ({doc['outputs']} outputs)")
    return "\n".join(lines)


def cmd_query(args: argparse.Namespace) -> int:
    from .api import build

    if args.action in ("needs", "uses") and not args.code:
        raise InputError(f"'query {args.action}' takes a variable code, such as H_2_3", file="query")
    if args.action == "levels" and args.code:
        raise InputError("'query levels' takes no variable code", file="query")
    graph = build(args.mechanism, args.pipeline, symbolic=args.symbolic, base=args.base,
                  constraints=args.constraints).graph
    if args.action == "levels":
        doc = levels(graph)
    else:
        (code,) = check_codes(graph, [args.code], "query")
        doc = needs(graph, code) if args.action == "needs" else uses(graph, code)
    note = partial_note(graph)
    if note is not None:  # what uses and levels count is the partial model's
        doc["partial"] = {"keeps": list(graph.meta.get("only") or graph.outputs), "dropped": len(dropped(graph))}
    text = format_text(args.action, doc) + (f"\n(a partial model: {note})" if note else "")
    print(json.dumps(doc, indent=2) if args.json else text)
    return 0


def add_parser(sub: Any) -> None:
    q = sub.add_parser("query", help="navigate the model: what a quantity needs, what uses a "
                       "variable, the levels")
    q.add_argument("mechanism", help="a model database (.db), or a mechanism file (.toml, .urdf, or a "
                   "bundled example's name) or a polynomial system (.poly) formed and reduced by --pipeline")
    q.add_argument("action", choices=("needs", "uses", "levels"),
                   help="needs CODE: the variables it needs, level by level, and its cost; uses "
                   "CODE: the outputs that depend on it; levels: a histogram of the levels")
    q.add_argument("code", nargs="?", help="a variable code, such as H_2_3 or S_2")
    q.add_argument("--pipeline", help="for a mechanism file: the pipeline to reduce it with "
                   "(default: zero-one)")
    q.add_argument("--json", action="store_true", help="print the answer as JSON")
    q.set_defaults(func=cmd_query)
