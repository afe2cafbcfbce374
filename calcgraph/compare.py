"""``calcgraph compare``: run several pipelines (or orderings of one) side by side.

Each pipeline runs in a process of its own under a memory cap and a timeout (:mod:`calcgraph.rows`),
a few at a time; a row that raises, runs out of memory, runs over its time or dies is an error row
with the reason, and every other row is kept. The table is sorted by the final cost,
mult + add + sin + cos (+ div, a column of its own where a row divides), and gives each row's pipeline spec, so that any row can be rerun with
``calcgraph build MECH --pipeline '<spec>'``.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
from typing import Any

from calcgraph.compiler.files import max_input
from calcgraph.compiler.pipeline import MAX_ORDERINGS, orderings

from . import rows as capped
from .api import is_model_file, is_system, load_model, model_name, resolve_pipeline
from .options import MECHANISM_HELP, one_form


def table_row(spec: str, row: dict[str, Any]) -> dict[str, Any]:
    """A row of the table from what the row's process returned."""
    out: dict[str, Any] = {"pipeline": spec}
    if row["status"] == "ok":
        out.update(row["final"])
        out["seconds"] = row["seconds"]
    else:
        out["error"] = row["error"]
        out["error_kind"] = row["error_kind"]
    out["peak_mb"] = round(row.get("peak_memory", 0) / 1e6, 1)
    return out


def rows_sorted(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    def key(r: dict[str, Any]) -> tuple:
        if "error" in r:
            return (1, 0, r["pipeline"])
        return (0, r["mult"] + r["add"] + r["sin"] + r["cos"] + r.get("div", 0), r["pipeline"])

    return sorted(rows, key=key)


def format_table(mechanism: str, rows: list[dict[str, Any]]) -> str:
    div = any(r.get("div") for r in rows)  # a div column only where a row divides
    d_head, d_cost = (f" {'div':>4}", " + div") if div else ("", "")
    lines = [f"{mechanism}: {len(rows)} pipelines, sorted by final cost (mult + add + sin + cos{d_cost})",
             f"{'#':>3} {'mult':>7} {'add':>7} {'sin':>4} {'cos':>4}{d_head} {'seconds':>8}  pipeline"]
    for i, r in enumerate(rows, start=1):
        if "error" in r:
            lines.append(f"{i:>3} {'':>7} {'':>7} {'':>4} {'':>4}{' ' * len(d_head)} {'':>8}  {r['pipeline']}\n"
                         f"{'':>{37 + len(d_head)}}error ({r.get('error_kind', 'raised')}): {r['error']}")
        else:
            d = f" {r.get('div', 0):>4}" if div else ""
            lines.append(f"{i:>3} {r['mult']:>7} {r['add']:>7} {r['sin']:>4} {r['cos']:>4}{d} "
                         f"{r['seconds']:>8.3f}  {r['pipeline']}")
    return "\n".join(lines)


def cmd_compare(args: argparse.Namespace) -> int:
    from calcgraph.compiler.errors import InputError
    from calcgraph.compiler.loading import load_mechanism

    form = one_form(args.form)
    if not 1 <= args.max <= MAX_ORDERINGS:
        raise InputError(f"expected from 1 to {MAX_ORDERINGS} orderings, got {str(args.max)[:20]}", file="--max")
    capped.check_workers(args.jobs)
    if is_model_file(args.mechanism):  # bad input stops here, before any worker starts
        name = model_name(load_model(args.mechanism))
    elif is_system(args.mechanism):
        from .systems import load_system

        name = model_name(load_system(args.mechanism))
    else:
        name = load_mechanism(args.mechanism, args.base, args.constraints).name
    if args.permute:
        if len(args.pipelines) != 1:
            raise InputError("--permute takes exactly one pipeline", file="--pipelines")
        specs = orderings(resolve_pipeline(args.pipelines[0]), args.max)
    else:
        specs = [str(resolve_pipeline(p)) for p in args.pipelines]
    limits = capped.Limits(capped.parse_size(args.memory, "--memory"), capped.parse_seconds(args.timeout))
    workers = max(1, min(args.jobs or os.cpu_count() or 1, len(specs)))
    source = {"path": str(Path(args.mechanism).resolve())}
    if args.base is not None:
        source["base"] = args.base
    if args.constraints is not None:
        source["constraints"] = str(Path(args.constraints).resolve())
    extra = {} if form is None else {"form": form}
    if getattr(args, "symbolic", None):
        extra["symbolic"] = args.symbolic
    # each row's passes stop at a budget below its caps (keeping the cheapest model seen), so that
    # the caps catch only what the budget's polls miss
    extra["budget"] = {"seconds": limits.seconds * 0.8, "memory": int(limits.memory * 0.6)}
    extra["max_input"] = max_input()  # the row reads the mechanism again, within the same limit
    jobs = [(s, {"mechanism": source, "pipeline": s, "verify": args.verify, **extra}, limits) for s in specs]
    rows: list[dict[str, Any]] = []
    capped.run_local(jobs, workers, lambda spec, row: rows.append(table_row(spec, row)))
    rows = rows_sorted(rows)
    if args.json:
        print(json.dumps({"mechanism": name, "rows": rows}, indent=2))
    else:
        print(format_table(name, rows))
    return 0


def add_parser(sub: Any) -> None:
    c = sub.add_parser("compare", help="run several pipelines, or orderings of one, and rank them")
    c.add_argument("mechanism", help=MECHANISM_HELP)
    c.add_argument("--pipelines", nargs="+", required=True, metavar="PIPELINE",
                   help="named pipelines, pipeline files, or one-line specs")
    c.add_argument("--permute", action="store_true",
                   help="run orderings of the one pipeline's top-level passes")
    c.add_argument("--max", type=int, default=24, help="at most this many orderings (default 24)")
    c.add_argument("--jobs", type=int, default=0, help="worker processes (default: one per core)")
    c.add_argument("--verify", action="store_true", help="verify every pass of every pipeline")
    c.add_argument("--form", help="the model form (default: closed)")
    c.add_argument("--memory", default="2GB",
                   help="memory cap of each row's process, such as 2GB or 500MB (default 2GB)")
    c.add_argument("--timeout", default=capped.DEFAULT_SECONDS, metavar="SECONDS",
                   help="time cap of each row's process, in seconds (default 600)")
    c.add_argument("--json", action="store_true", help="print the table's rows as JSON")
    c.set_defaults(func=cmd_compare)
