"""``calcgraph study run|show|plot|report``."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from calcgraph.options import add_input_option


def cmd_run(args: argparse.Namespace) -> int:
    from .executors import make_executor
    from .run import check_output, run_study
    from .spec import load_study

    from calcgraph.rows import check_workers, parse_seconds

    check_workers(args.jobs)
    timeout = parse_seconds(args.connect_timeout, "--connect-timeout")
    study = load_study(args.study)  # every check before anything is created or changed
    check_output(Path(args.output), study)
    executor = make_executor(args.executor, args.jobs, timeout)
    try:
        counts = run_study(study, args.output, executor, retry_errors=args.retry_errors)
    finally:
        executor.close()
    return 0 if counts["failed"] == 0 or not args.fail_on_error else 1


def cmd_show(args: argparse.Namespace) -> int:
    from .db import open_results
    from .show import format_summary, summary

    with open_results(args.directory) as db:
        s = summary(db)
        if args.all:
            s["all"] = db.rows()
    if args.json:
        print(json.dumps(s, indent=2))
    else:
        print(format_summary(s, all_errors=args.errors))
        if args.all:
            from .show import table

            print("\nevery row")
            print("\n".join(table(["id", "mechanism", "form", "status", "cost", "seconds", "pipeline"],
                                   [[r["id"], r["mechanism"], r["form"], r["status"], r["cost"],
                                     "" if r["seconds"] is None else f"{r['seconds']:.2f}", r["pipeline"]]
                                    for r in s["all"]], {4, 5})))
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    from .db import open_results
    from .plot import write_plots

    out = Path(args.output or args.directory)
    with open_results(args.directory) as db:
        files = write_plots(db, out, rows=_ids(args.rows))
    for f in files:
        print(f)
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from .db import open_results
    from .report import write_report

    with open_results(args.directory) as db:
        write_report(db, Path(args.output), rows=_ids(args.rows))
    print(args.output)
    return 0


def _ids(text: str | None) -> list[str] | None:
    return [t.strip() for t in text.split(",") if t.strip()] if text else None


def add_parser(sub: Any) -> None:
    """Register ``study`` and its subcommands on the CLI's subparsers."""
    s = sub.add_parser("study", help="run a study of mechanisms x pipelines x forms, and show its results")
    ss = s.add_subparsers(dest="study_command", required=True, parser_class=type(s))

    r = ss.add_parser("run", help="run the rows of a study file that its results database lacks")
    r.add_argument("study", help="the study file (TOML), or the name of a bundled study (orderings)")
    r.add_argument("-o", "--output", required=True, metavar="DIR",
                   help="the study's directory; the rows go into DIR/results.db")
    r.add_argument("--executor", default="local", metavar="local|dask|dask://HOST:PORT",
                   help="local processes (default), a Dask LocalCluster, or an existing Dask scheduler")
    r.add_argument("--jobs", type=int, default=0,
                   help="rows at a time (local) or LocalCluster workers (default: one per core)")
    r.add_argument("--connect-timeout", default=10.0, metavar="SECONDS",
                   help="how long to try to reach a dask:// scheduler (default 10)")
    r.add_argument("--retry-errors", action="store_true", help="run the error rows again")
    r.add_argument("--fail-on-error", action="store_true", help="exit 1 if any row is an error row")
    r.add_argument("--strict", action="store_true",
                   help="refuse doubtful input (an inertia that no rigid body has) in any mechanism of "
                        "the study with exit status 2 instead of a warning")
    add_input_option(r)
    r.set_defaults(func=cmd_run)

    sh = ss.add_parser("show", help="the best row per mechanism and form, and the Pareto front")
    sh.add_argument("directory", metavar="DIR", help="the study's directory (the -o of study run), which holds results.db")
    sh.add_argument("--json", action="store_true", help="print the summary (and with --all every row) as JSON")
    sh.add_argument("--errors", action="store_true", help="list every error row, not the first 10")
    sh.add_argument("--all", action="store_true", help="list every row too")
    add_input_option(sh)
    sh.set_defaults(func=cmd_show)

    p = ss.add_parser("plot", help="stage counts, cost against time, and the heat map, as PNG and SVG")
    p.add_argument("directory", metavar="DIR", help="the study's directory (the -o of study run), which holds results.db")
    p.add_argument("-o", "--output", metavar="OUTDIR", help="the directory to write them into, made if it "
                   "does not exist (default: DIR)")
    p.add_argument("--rows", metavar="ID,...", help="rows for the stage chart (default: the best row "
                   "per mechanism and form)")
    add_input_option(p)
    p.set_defaults(func=cmd_plot)

    rp = ss.add_parser("report", help="one self-contained HTML page with the tables and pictures")
    rp.add_argument("directory", metavar="DIR", help="the study's directory (the -o of study run), which holds results.db")
    rp.add_argument("-o", "--output", required=True, metavar="REPORT.html", help="the HTML file to write")
    rp.add_argument("--rows", metavar="ID,...", help="rows for the stage chart")
    add_input_option(rp)
    rp.set_defaults(func=cmd_report)
