"""The ``emit`` subcommand: the model as code, ``calcgraph emit MECH --target c -o DIR``.

``--form`` builds one or more model forms (default: closed) and ``--functions`` picks the functions
(``model``, ``tau``, ``inertia``, ``gravity``, ``coriolis``, ``closure``; default: those the forms
give, :meth:`~calcgraph.backends._code.CodePrinter.natural`); each function comes from the form
built here that gives it cheapest (:func:`plan`), and the files say which form and at what cost.

Every target's files are written together or not at all (:func:`calcgraph.io.atomic_write_many`).
The files are named after the mechanism (NAME: its name with every character other than a letter
or digit as ``_``), so that two mechanisms may share a NAME (``a-b``, ``a_b``, ``a b``); the first
line of every emitted file says which mechanism it models, and emit replaces a file only if it
models the same mechanism (:func:`check_replaceable`).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Callable

from calcgraph.backends._code import FUNCTIONS, CodePrinter, module_name, origin, read_origin
from calcgraph.backends.c import emit_c_plan
from calcgraph.backends.numpy_batch import emit_numpy_plan
from calcgraph.backends.python import emit_python_plan
from calcgraph.backends.text import print_text
from calcgraph.compiler.errors import InputError
from calcgraph.compiler.forms import FORMS, form_of, get_form
from calcgraph.compiler.graph import CalculatingGraph, Func

from .api import build, is_model_file, is_system
from .budget_options import add_budget_options, budget_of
from .io import atomic_write_many

Plan = list[tuple[CalculatingGraph, str]]
"""The functions to emit, each with the graph (of one form) it comes from."""


def emit_text(plan: Plan) -> dict[str, str]:
    """The printout (section 2.2.3) of each graph of ``plan`` as ``NAME.txt``, its first line
    naming its mechanism (one section per form when there are several)."""
    graphs = list({id(g): g for g, _ in plan}.values())
    parts = []
    for g in graphs:
        text = print_text(g)
        if len(graphs) > 1:
            functions = ", ".join(f for h, f in plan if h is g)
            text = f"# the form {form_of(g)} ({functions})\n" + text
        parts.append(text)
    first, rest = "".join(parts).split("\n", 1)
    return {f"{module_name(graphs[0])}.txt": f"{first}; {origin(graphs[0])}\n{rest}"}


TARGETS: dict[str, Callable[[Plan], dict[str, str]]] = {
    "c": emit_c_plan, "python": emit_python_plan, "numpy": emit_numpy_plan, "text": emit_text}
"""Each target and the files it writes: C ``NAME.h`` + ``NAME.c``, Python ``NAME.py``, NumPy
``NAME_batch.py``, text ``NAME.txt``."""

TRIG_COST = 4
"""A sine or cosine weighs this many operations when the cheapest form of a function is chosen (as
``substitute`` and ``trig`` weigh them)."""


def weighted(printer: CodePrinter, function: str) -> int:
    c = printer.cost(function)
    return c.mult + c.add + TRIG_COST * (c.sin + c.cos)


def plan(graphs: list[CalculatingGraph], functions: list[str] | None = None, where: str = "--functions") -> Plan:
    """Each function of ``functions`` (default: the natural ones of every graph, in the order of
    :data:`~calcgraph.backends._code.FUNCTIONS`) with the graph that gives it cheapest. A function
    that none of the graphs gives is an input error naming it."""
    printers = [CodePrinter(g) for g in graphs]
    if functions is None:
        wanted = {f for p in printers for f in p.natural()}
        functions = [f for f in FUNCTIONS if f in wanted]
    out: Plan = []
    for f in functions:
        if f not in FUNCTIONS:
            raise InputError(f"unknown function '{f}' (known: {', '.join(FUNCTIONS)})", file=where)
        able = [p for p in printers if p.how(f) is not None]
        if not able:
            arrays = " and ".join(FUNCTIONS[f].arrays)
            built = ", ".join(form_of(g) for g in graphs)
            why = "; the mechanism has no closed chain" if f == "closure" else ""
            raise InputError(f"'{f}' needs {arrays}, which no form built here gives (built: {built}{why})",
                             file=where)
        best = min(able, key=lambda p: weighted(p, f))
        out.append((best.graph, f))
    symbolic = {id(g) for g, _ in out if CodePrinter(g).block is not None}
    if len(symbolic) > 1:
        raise InputError("the code of a symbolic model comes from one form (its constants k, computed by "
                         "NAME_params): give one form, or functions that one form gives", file="--form")
    if symbolic:
        g = next(g for g, _ in out if id(g) in symbolic)
        out.insert(0, (g, "params"))
    return out


def emit_files(model: CalculatingGraph | Plan, targets: list[str]) -> dict[str, str]:
    """File name → text for every target in ``targets``, of one graph's default functions or of a
    :func:`plan`."""
    steps = plan([model]) if isinstance(model, CalculatingGraph) else model
    files: dict[str, str] = {}
    for t in dict.fromkeys(targets):
        files.update(TARGETS[t](steps))
    return files


def check_replaceable(files: dict[Path, str]) -> None:
    """Refuse (an InputError naming the file) to replace an existing file that does not model the
    same mechanism as the one that would replace it: one of another mechanism whose name maps to
    the same NAME, or a file that calcgraph did not emit."""
    for path, text in files.items():
        if path.is_symlink() or not path.is_file():
            continue  # nothing there, or what no writer replaces (calcgraph.io)
        try:
            with open(path, "rb") as f:
                first = f.read(4096).decode("utf-8", "replace")
        except OSError as exc:
            raise InputError(f"cannot read the existing file: {exc.strerror}", file=str(path)) from None
        old, new = read_origin(first), read_origin(text)
        if old is None:
            raise InputError("exists and was not emitted by calcgraph: not replaced", file=str(path))
        if old != new:
            raise InputError(f"holds the model of mechanism '{old}', whose name maps to the same NAME as "
                             f"'{new}': not replaced; emit into another directory", file=str(path))


def write_targets(graph: CalculatingGraph | Plan, targets: list[str], directory: str | Path) -> list[Path]:
    """Write the files of ``targets`` (of one graph, or of a :func:`plan`) into the existing
    ``directory``, all or none (a file of another mechanism there is not replaced:
    :func:`check_replaceable`); returns their paths."""
    out = Path(directory)
    if not out.exists():
        raise InputError("the output directory does not exist", file=str(out))
    if not out.is_dir():
        raise InputError("is not a directory", file=str(out))
    files = {out / name: text for name, text in emit_files(graph, targets).items()}
    check_replaceable(files)
    atomic_write_many(files)
    return list(files)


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
    from .api import resolve_pipeline

    return resolve_pipeline(values[0]).form


def build_forms(mechanism, forms: list[str], pipelines: dict[str, str | None], args) -> list[CalculatingGraph]:
    """The graph of each form, each reduced by its pipeline."""
    graphs = []
    for form in forms:
        stored = is_model_file(mechanism) or is_system(mechanism)
        result = build(mechanism, pipelines[form], form=None if stored and args.form is None else form,
                       budget=budget_of(args), symbolic=getattr(args, "symbolic", None))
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
    graphs = build_forms(args.mechanism, forms, pipelines, args)
    for path in write_targets(plan(graphs, functions), args.target, out):
        print(path)
    return 0


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``emit`` on the CLI's subparsers."""
    p = subparsers.add_parser("emit", help="write the model as C, Python, NumPy or text code")
    p.add_argument("mechanism", help="mechanism file (.toml or .urdf), a model database (.db), or a polynomial system (.poly)")
    p.add_argument("--pipeline", action="append", metavar="[FORM=]P",
                   help="a named pipeline (paper, best, large, recursive, ...), a pipeline TOML file, or a "
                   "one-line spec, for every form, or FORM=P for one form; repeat for several (default: "
                   "zero-one for closed, recursive for the other forms)")
    p.add_argument("--form", help="the forms to build, a comma list of closed, closed-links, tau, inertia, "
                   "gravity, coriolis (default: closed); each function comes from the one that gives it cheapest")
    p.add_argument("--functions", help=f"the functions to emit, a comma list of {', '.join(FUNCTIONS)} "
                   "(default: those the forms give)")
    p.add_argument("--target", action="append", required=True, choices=sorted(TARGETS),
                   help="c (NAME.h, NAME.c), python (NAME.py), numpy (NAME_batch.py) or text "
                   "(NAME.txt); repeat for several")
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="an existing directory")
    add_budget_options(p)
    p.set_defaults(func=cmd_emit)
    return p
