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
from .options import MECHANISM_HELP
from .targets import (TARGETS, Plan, check_replaceable, emit_files, emit_text, needs_whole, plan,  # noqa: F401
                      write_targets)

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
                base: str | None = None) -> list[CalculatingGraph]:
    """The graph of each form, each reduced by its pipeline (a stored model without ``form_given``
    is built in the form it has)."""
    graphs = []
    for form in forms:
        stored = is_model_file(mechanism) or is_system(mechanism)
        result = build(mechanism, pipelines[form], form=None if stored and not form_given else form,
                       budget=budget, symbolic=symbolic, base=base)
        graphs.append(without_reaction(result.graph))
    return graphs


def cmd_emit(args: argparse.Namespace) -> int:
    out = Path(args.output)
    if not out.exists():
        raise InputError("the output directory does not exist", file=str(out))
    if not out.is_dir():
        raise InputError("is not a directory", file=str(out))
    forms = forms_of(args.form if args.form is not None else pipeline_form(args.pipeline))
    pipelines = pipelines_of(args.pipeline, forms)
    functions = None
    if args.functions is not None:
        functions = [f.strip() for f in args.functions.split(",")]
        unknown = [f for f in functions if f not in FUNCTIONS]
        if unknown or not functions:
            raise InputError(f"unknown function '{unknown[0] if unknown else ''}' (known: {', '.join(FUNCTIONS)})",
                             file="--functions")
    graphs = build_forms(args.mechanism, forms, pipelines, form_given=args.form is not None,
                         budget=budget_of(args), symbolic=args.symbolic, base=args.base)
    where = "--functions" if functions is not None else str(args.mechanism)
    for path in write_targets(plan(graphs, functions, where, needs_whole(args.target)), args.target, out):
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
                   "gravity, coriolis, regressor, fd, fd-crba, minv (default: closed); each function comes from "
                   "the one that gives it cheapest")
    p.add_argument("--functions", help=f"the functions to emit, a comma list of {', '.join(FUNCTIONS)} "
                   "(default: those the forms give)")
    p.add_argument("--target", action="append", required=True, choices=sorted(TARGETS),
                   help="c (NAME.h, NAME.c), python (NAME.py), numpy (NAME_batch.py) or text "
                   "(NAME.txt); repeat for several")
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="an existing directory")
    add_budget_options(p)
    p.set_defaults(func=cmd_emit)
    return p
