"""``calcgraph compare``: run several pipelines (or orderings of one) side by side.

Each pipeline runs in its own process (the machines have a few cores); the table is sorted by the
final cost, mult + add + sin + cos, and gives each row's pipeline spec, so that any row can be
rerun with ``calcgraph build MECH --pipeline '<spec>'``.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import itertools
import json
import math
import os
import random
from typing import Any

from calcgraph.compiler.budget import DEFAULT, Budget
from calcgraph.compiler.errors import CalcgraphError
from calcgraph.compiler.pipeline import Pipeline

from .budget_options import add_budget_options, budget_of
from .api import build, is_model_file, load_model, model_name, resolve_pipeline


def _run_one(mechanism: str, spec: str, verify: bool, budget: Budget | None = None) -> dict[str, Any]:
    try:
        result = build(mechanism, spec, verify=verify, budget=budget)
    except CalcgraphError as exc:
        return {"pipeline": spec, "error": str(exc)}
    c = result.report.final
    return {"pipeline": spec, "mult": c.mult, "add": c.add, "sin": c.sin, "cos": c.cos,
            "seconds": round(result.report.seconds, 6)}


def orderings(pipeline: Pipeline, limit: int, seed: int = 0) -> list[str]:
    """Orderings of the pipeline's top-level passes and groups: all of them when there are at
    most ``limit``, else the given order plus a seeded random sample."""
    items = list(pipeline.items)
    n = len(items)
    if math.factorial(n) <= limit:
        perms = list(itertools.permutations(range(n)))
    else:
        rng = random.Random(seed)
        seen = {tuple(range(n))}
        perms = [tuple(range(n))]
        while len(perms) < limit:
            p = tuple(rng.sample(range(n), n))
            if p not in seen:
                seen.add(p)
                perms.append(p)
    return [",".join(str(items[i]) for i in p) for p in perms]


def rows_sorted(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    def key(r: dict[str, Any]) -> tuple:
        if "error" in r:
            return (1, 0, r["pipeline"])
        return (0, r["mult"] + r["add"] + r["sin"] + r["cos"], r["pipeline"])

    return sorted(rows, key=key)


def format_table(mechanism: str, rows: list[dict[str, Any]]) -> str:
    lines = [f"{mechanism}: {len(rows)} pipelines, sorted by final cost (mult + add + sin + cos)",
             f"{'#':>3} {'mult':>7} {'add':>7} {'sin':>4} {'cos':>4} {'seconds':>8}  pipeline"]
    for i, r in enumerate(rows, start=1):
        if "error" in r:
            lines.append(f"{i:>3} {'':>7} {'':>7} {'':>4} {'':>4} {'':>8}  {r['pipeline']}\n"
                         f"{'':>37}error: {r['error']}")
        else:
            lines.append(f"{i:>3} {r['mult']:>7} {r['add']:>7} {r['sin']:>4} {r['cos']:>4} "
                         f"{r['seconds']:>8.3f}  {r['pipeline']}")
    return "\n".join(lines)


def cmd_compare(args: argparse.Namespace) -> int:
    from calcgraph.compiler.errors import InputError
    from calcgraph.compiler.mechanism import load_mechanism

    if is_model_file(args.mechanism):  # bad input stops here, before any worker starts
        name = model_name(load_model(args.mechanism))
    else:
        name = load_mechanism(args.mechanism).name
    if args.permute:
        if len(args.pipelines) != 1:
            raise InputError("--permute takes exactly one pipeline", file="--pipelines")
        specs = orderings(resolve_pipeline(args.pipelines[0]), args.max)
    else:
        specs = [str(resolve_pipeline(p)) for p in args.pipelines]
    workers = max(1, min(args.jobs or os.cpu_count() or 1, len(specs)))
    # every row runs within its pipeline's budget, the options' limits overriding it; the rows
    # running at once share the default memory ceiling
    budget = Budget(memory=(DEFAULT.memory or 0) // workers).merged(budget_of(args))
    if workers == 1:
        rows = [_run_one(args.mechanism, s, args.verify, budget) for s in specs]
    else:
        with cf.ProcessPoolExecutor(max_workers=workers) as pool:
            rows = list(pool.map(_run_one, [args.mechanism] * len(specs), specs, [args.verify] * len(specs),
                                 [budget] * len(specs)))
    rows = rows_sorted(rows)
    if args.json:
        print(json.dumps({"mechanism": name, "rows": rows}, indent=2))
    else:
        print(format_table(name, rows))
    return 0


def add_parser(sub: Any) -> None:
    c = sub.add_parser("compare", help="run several pipelines, or orderings of one, and rank them")
    c.add_argument("mechanism", help="mechanism file (.toml or .urdf), or a model database (.db)")
    c.add_argument("--pipelines", nargs="+", required=True, metavar="PIPELINE",
                   help="named pipelines, pipeline files, or one-line specs")
    c.add_argument("--permute", action="store_true",
                   help="run orderings of the one pipeline's top-level passes")
    c.add_argument("--max", type=int, default=24, help="at most this many orderings (default 24)")
    c.add_argument("--jobs", type=int, default=0, help="worker processes (default: one per core)")
    c.add_argument("--verify", action="store_true", help="verify every pass of every pipeline")
    c.add_argument("--json", action="store_true")
    add_budget_options(c)
    c.set_defaults(func=cmd_compare)
