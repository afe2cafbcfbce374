"""The ``emit`` subcommand: the model as code, ``calcgraph emit MECH --target c -o DIR``.

``--form`` builds one or more model forms (default: closed) and ``--functions`` picks the functions
(``model``, ``tau``, ``inertia``, ``gravity``, ``coriolis``, ``closure``, ``fd``, ``minv``, ...;
default: those the forms give, :meth:`calcgraph.backends.CodePrinter.natural`); each function comes from the form built
here that gives it cheapest (:func:`calcgraph.targets.plan`), and the files say which form and at
what cost. What is written, and how, is :mod:`calcgraph.targets`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from calcgraph.backends import FUNCTIONS
from calcgraph.compiler.budget import Budget
from calcgraph.compiler.errors import InputError
from calcgraph.compiler.forms import FORMS, get_form
from calcgraph.compiler.graph import CalculatingGraph, Func

from .api import build, is_model_file, is_system, resolve_pipeline
from .budget_options import add_budget_options, budget_of
from .options import MECHANISM_HELP, add_quiet_option, progress_line
from .choice import DEFAULT_SECONDS
from .targets import (LAYOUTS, TARGETS, Plan, check_replaceable, emit_files, emit_text, needs_whole,  # noqa: F401
                      plan, write_targets)

def forms_of(text: str | None) -> list[str]:
    """The forms of ``--form`` (a comma list; default: closed), each known."""
    names = [t.strip() for t in (text or "closed").split(",")]
    if not all(names):
        raise InputError(f"an empty form name in '{text}'", file="--form")
    return list(dict.fromkeys(get_form(name).name for name in names))


def pipelines_of(values: list[str] | None, forms: list[str]) -> dict[str, str | None]:
    """The pipeline of each form from ``--pipeline``, given as ``P`` (every form) or ``FORM=P``
    (that form); a form without one gets its default (None)."""
    out: dict[str, str | None] = {f: None for f in forms}
    for value in values or []:
        head, sep, spec = value.partition("=")
        if sep and head in FORMS:
            if head not in forms:
                raise InputError(f"a pipeline for the form '{head}', which --form does not build", file="--pipeline")
            out[head] = spec
        else:
            out = {f: value for f in forms}
    return out


def without_reaction(graph: CalculatingGraph) -> CalculatingGraph:
    """τ of a closed chain with the closing reaction Σ = 0 (``NAME_tau`` takes no Σ; B Σ is
    ``NAME_closure``'s), folded by ``zero-one``; any other graph as it is."""
    sigma = graph.inputs(Func.REACTION)
    if not sigma:
        return graph
    from calcgraph.passes.zero_one import ZeroOne

    graph = graph.copy()
    for code in sigma:
        graph.fix_input(code, 0)
    ZeroOne().run(graph)
    return graph


def pipeline_form(values: list[str] | None) -> str | None:
    """The form that the one pipeline of ``--pipeline`` (given for every form) says it is made
    for, if it says one: what ``emit`` builds when ``--form`` is not given."""
    if not values or len(values) != 1 or values[0].partition("=")[0] in FORMS:
        return None
    return resolve_pipeline(values[0]).form


def build_forms(mechanism, forms: list[str], pipelines: dict[str, str | None], *, form_given: bool = True,
                budget: Budget | None = None, symbolic: str | None = None,
                base: str | None = None, constraints: str | None = None) -> list[CalculatingGraph]:
    """The graph of each form, each reduced by its pipeline (a stored model without ``form_given``
    is built in the form it has); ``constraints``: a URDF's constraints file."""
    graphs = []
    for form in forms:
        stored = is_model_file(mechanism) or is_system(mechanism)
        result = build(mechanism, pipelines[form], form=None if stored and not form_given else form,
                       budget=budget, symbolic=symbolic, base=base, constraints=constraints)
        graphs.append(without_reaction(result.graph))
    return graphs


def chosen_plan(mechanism, functions: list[str] | None, *, seconds: float, quick: bool, budget: Budget,
                symbolic: str | None, base: str | None, constraints: str | None = None, progress=None) -> Plan:
    """The plan of ``emit`` without ``--form``: every function from its cheapest form and pipeline,
    measured within ``seconds`` (:mod:`calcgraph.choice`), the choice recorded for the header."""
    from . import choice

    if symbolic:
        raise InputError("the code of a symbolic model comes from one form (its constants k): give --form",
                         file="--symbolic")
    cands = choice.candidates(mechanism, seconds=seconds, quick=quick, memory=budget.memory, base=base,
                              constraints=constraints, progress=progress, functions=functions or ())
    steps, costs = choice.choose(cands, functions)
    missing = [f for f in functions or () if f not in costs]
    if missing:
        built = ", ".join(c.label for c in cands if c.graph is not None) or "none"
        raise InputError(f"'{missing[0]}' is given by no form that models this mechanism (built: {built})",
                         file="--functions")
    if not steps:
        why = "; ".join(f"{c.label}: {c.reason}" for c in cands)
        raise InputError(f"no form gave a function within the budget ({why})", file=str(mechanism))
    choice.describe(steps, cands, costs)
    return steps


def cmd_emit(args: argparse.Namespace) -> int:
    from calcgraph.compiler.budget import parse_duration

    out = Path(args.output)
    if not out.exists():
        raise InputError("the output directory does not exist", file=str(out))
    if not out.is_dir():
        raise InputError("is not a directory", file=str(out))
    functions = None
    if args.functions is not None:
        functions = [f.strip() for f in args.functions.split(",")]
        unknown = [f for f in functions if f not in FUNCTIONS]
        if unknown or not functions:
            raise InputError(f"unknown function '{unknown[0] if unknown else ''}' (known: {', '.join(FUNCTIONS)})",
                             file="--functions")
    by_hand = (args.form is not None or args.pipeline is not None or is_model_file(args.mechanism)
               or is_system(args.mechanism))
    if by_hand and args.quick:
        raise InputError("--quick chooses the forms by itself; it takes no --form or --pipeline (nor a "
                         "stored model, which has its form)", file="--quick")
    if by_hand and args.budget is not None:
        raise InputError("--budget is the time of the choice of forms; with --form or --pipeline give "
                         "--budget-seconds", file="--budget")
    progress = progress_line(args.quiet)
    try:
        if by_hand:
            forms = forms_of(args.form if args.form is not None else pipeline_form(args.pipeline))
            pipelines = pipelines_of(args.pipeline, forms)
            graphs = build_forms(args.mechanism, forms, pipelines, form_given=args.form is not None,
                                 budget=budget_of(args), symbolic=args.symbolic, base=args.base,
                                 constraints=args.constraints)
            where = "--functions" if functions is not None else str(args.mechanism)
            steps = plan(graphs, functions, where, needs_whole(args.target))
        else:
            seconds = parse_duration(args.budget, "--budget") if args.budget is not None else DEFAULT_SECONDS
            steps = chosen_plan(args.mechanism, functions, seconds=seconds, quick=args.quick,
                                budget=budget_of(args), symbolic=args.symbolic, base=args.base,
                                constraints=args.constraints, progress=progress)
    finally:
        if progress is not None:
            progress("")
    for path in write_targets(steps, args.target, out, layout=args.layout):
        print(path)
    return 0


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``emit`` on the CLI's subparsers."""
    p = subparsers.add_parser("emit", help="write the model as C, Python, NumPy or text code")
    p.add_argument("mechanism", help=MECHANISM_HELP)
    p.add_argument("--pipeline", action="append", metavar="[FORM=]P",
                   help="a named pipeline (paper, best, large, recursive, ...), a pipeline TOML file, or a "
                   "one-line spec, for every form, or FORM=P for one form; repeat for several (default: "
                   "zero-one for closed, recursive for the other forms)")
    p.add_argument("--form", help="the forms to build, a comma list of closed, closed-links, tau, inertia, "
                   "gravity, coriolis, regressor, fd, fd-crba, minv; each function comes from the one that "
                   "gives it cheapest (default, without --form and --pipeline: every form that models the "
                   "mechanism under its default pipeline, then the closed form under auto and closed-links "
                   "under scale while --budget lasts, each function from the cheapest)")
    p.add_argument("--quick", action="store_true",
                   help="without --form: the recursive forms under their default pipelines only (seconds)")
    p.add_argument("--budget", metavar="DURATION",
                   help=f"without --form: the time the choice of forms may take, such as 60s or 2m "
                        f"(default {DEFAULT_SECONDS:g}s); each candidate stops within what is left")
    p.add_argument("--layout", choices=LAYOUTS, default="dense",
                   help="how the arrays are written: dense (every entry, row-major; the default), packed "
                        "(one of each symmetric pair: H's upper triangle, C^i_kl for k <= l) or sparse "
                        "(only the entries that vary; NAME.h lists the others)")
    add_quiet_option(p)
    p.add_argument("--functions", help=f"the functions to emit, a comma list of {', '.join(FUNCTIONS)} "
                   "(default: those the forms give)")
    p.add_argument("--target", action="append", required=True, choices=sorted(TARGETS),
                   help="c (NAME.h, NAME.c), python (NAME.py), numpy (NAME_batch.py) or text "
                   "(NAME.txt); repeat for several")
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="an existing directory")
    add_budget_options(p)
    p.set_defaults(func=cmd_emit)
    return p
