"""The ``base-params`` subcommand: the base parameters of a mechanism, by the grouping rules and
numerically, checked against each other (:mod:`calcgraph.compiler.identification`).

    calcgraph base-params MECH [--method rules|numeric] [--samples N] [--seed S] [--json]
"""

from __future__ import annotations

import argparse
import json

from calcgraph.compiler.errors import InputError
from calcgraph.compiler.forms import form_model
from calcgraph.compiler.forms.regressor import zero_columns
from calcgraph.compiler.graph import CalculatingGraph
from calcgraph.compiler.identification import (BaseParameters, combinations_on, grouping_rules,
                                               numerical_base)
from calcgraph.compiler.mechanism import Mechanism, is_symbolic
from calcgraph.compiler.loading import load_mechanism
from calcgraph.compiler.numbers import format_exact
from calcgraph.compiler.standard import check_identifiable, regressor_size, standard_parameters

from .api import is_model_file


def regressor_graph(mech: Mechanism) -> CalculatingGraph:
    """The regressor of ``mech`` after ``zero-one``: the graph the numerical method samples."""
    from calcgraph.passes.zero_one import ZeroOne

    graph = form_model(mech, "regressor")
    ZeroOne().run(graph)
    return graph


def analyse(mech: Mechanism, samples: int = 24, seed: int = 0, method: str = "rules") -> dict:
    """Both methods on ``mech`` and their comparison, as the JSON document of ``base-params``."""
    check_identifiable(mech)
    graph = regressor_graph(mech)
    rules = grouping_rules(mech)
    numeric = numerical_base(graph, samples, seed)
    try:
        checked = combinations_on(numeric.samples, rules.columns, rules.standard, "check")
        agree = checked.same_as(rules)
    except ValueError:
        agree = False
    W = numeric.samples
    sampled_zero = [rules.standard[j] for j in range(W.ncols()) if all(W[i, j] == 0 for i in range(W.nrows()))]
    shown: BaseParameters = rules if method == "rules" else numeric.base
    values = None
    if not any(is_symbolic((jt.mass, jt.to_joint, jt.inertia)) for jt in mech.joints):
        values = shown.values(standard_parameters(mech))
    names = shown.names()
    base = []
    for k, (col, row) in enumerate(zip(shown.columns, shown.combinations)):
        entry = {"name": names[k], "parameter": shown.standard[col], "column": col,
                 "combination": {shown.standard[j]: format_exact(c) for j, c in sorted(row.items())},
                 "expression": shown.describe(k).split(" = ", 1)[1]}
        if values is not None:
            entry["value"] = float(values[k])
        base.append(entry)
    n, p = regressor_size(graph)
    return {"mechanism": mech.name, "method": shown.method, "standard_count": p, "count": shown.count,
            "standard": list(shown.standard), "zero_columns": rules.zero_columns(),
            "computed_zero_columns": zero_columns(graph), "base": base,
            "rules": {"count": rules.count, "notes": list(rules.notes)},
            "numerical": {"rank": numeric.rank, "qr_rank": numeric.qr_rank, "states": numeric.states,
                          "rows": n * numeric.states, "count": numeric.base.count},
            "agree": agree and rules.count == numeric.rank and sampled_zero == rules.zero_columns()}


def format_report(doc: dict) -> str:
    """The text form of ``base-params``."""
    lines = [f"{doc['mechanism']}: {doc['standard_count']} standard parameters, {doc['count']} base "
             f"parameters ({doc['method']}; coefficients exact, or to 12 digits where the exact rational "
             "is long: --json has them all exact)"]
    num = doc["numerical"]
    check = ("the same count, the same zero columns, and the rules' columns give the rules' "
             "combinations exactly" if doc["agree"] else "THE METHODS DISAGREE")
    lines.append(f"  grouping rules: {doc['rules']['count']}; numerically: rank {num['rank']} of Y stacked "
                 f"at {num['states']} random rational states ({num['rows']} × {doc['standard_count']}, "
                 f"exact), QR with column pivoting {num['qr_rank']}: {check}")
    zero = doc["zero_columns"]
    lines.append(f"  identically zero columns of Y ({len(zero)}): {', '.join(zero) if zero else 'none'}")
    left = [c for c in zero if c not in doc["computed_zero_columns"]]
    if left:
        lines.append(f"  (of these, the model after zero-one still computes {', '.join(left)}, whose terms cancel)")
    width = max(len(b["name"]) for b in doc["base"]) if doc["base"] else 0
    for b in doc["base"]:
        value = f"    [{b['value']:.6g}]" if "value" in b else ""
        lines.append(f"{b['name']:<{width}} = {b['expression']}{value}")
    return "\n".join(lines)


def cmd_base_params(args: argparse.Namespace) -> int:
    if is_model_file(args.mechanism):
        raise InputError("base-params takes a mechanism file (.toml or .urdf); a stored model "
                         "has no inertial parameters to group", file=str(args.mechanism))
    doc = analyse(load_mechanism(args.mechanism, args.base, args.constraints), args.samples, args.seed, args.method)
    print(json.dumps(doc, indent=2) if args.json else format_report(doc))
    return 0


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``base-params`` on the CLI's subparsers."""
    p = subparsers.add_parser("base-params", help="the base inertial parameters, by the grouping "
                              "rules and numerically, as combinations of the standard ones")
    p.add_argument("mechanism", help="mechanism file (.toml or .urdf), or the name of a bundled example")
    p.add_argument("--method", choices=("rules", "numeric"), default="rules",
                   help="whose columns and combinations to print (both are always computed and "
                   "compared): the grouping rules (default) or QR with column pivoting")
    p.add_argument("--samples", type=int, default=24, metavar="N",
                   help="random states the numerical method stacks Y at (default 24)")
    p.add_argument("--seed", type=int, default=0, help="seed of the random states")
    p.add_argument("--json", action="store_true", help="print the base parameters as JSON")
    p.set_defaults(func=cmd_base_params)
    return p
