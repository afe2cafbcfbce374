"""The code targets and what they write: which form built gives each function cheapest
(:func:`plan`), the files of each target (:func:`emit_files`), and writing them all or none into
a directory (:func:`write_targets`).

Every target's files are written together or not at all (:func:`calcgraph.io.atomic_write_many`).
The files are named after the mechanism (NAME: its name with every character other than a letter
or digit as ``_``), so that two mechanisms may share a NAME (``a-b``, ``a_b``, ``a b``); the first
line of every emitted file says which mechanism it models, and a file is replaced only if it
models the same mechanism (:func:`check_replaceable`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

from calcgraph.backends import FUNCTIONS, CodePrinter, module_name, origin, read_origin
from calcgraph.backends.c import emit_c_plan
from calcgraph.backends.numpy_batch import emit_numpy_plan
from calcgraph.backends.python import emit_python_plan
from calcgraph.backends.text import print_text
from calcgraph.compiler.errors import InputError
from calcgraph.compiler.forms import form_of
from calcgraph.compiler.graph import CalculatingGraph

from .codes import missing, refuse_missing, with_partial_note
from .io import atomic_write_many

Plan = list[tuple[CalculatingGraph, str]]
"""The functions to emit, each with the graph (of one form) it comes from."""


def emit_text(plan: Plan) -> dict[str, str]:
    """The printout (section 2.2.3) of each graph of ``plan`` as ``NAME.txt``, its first line
    naming its mechanism (one section per form when there are several)."""
    graphs = list({id(g): g for g, _ in plan}.values())
    parts = []
    for g in graphs:
        text = with_partial_note(print_text(g), g)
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
    return printer.cost(function).weighted(TRIG_COST)


def reads(printer: CodePrinter, function: str) -> tuple[str, ...]:
    """The arrays of outputs that ``function``, as ``printer``'s graph gives it
    (:meth:`calcgraph.backends.CodePrinter.how`), reads: its own, or H, C and h^G for τ by
    eq. (1), C for the Coriolis matrix from the Christoffel symbols."""
    how = printer.how(function)
    if how == "eq1":
        return ("H", "C", "hG")
    if how == "christoffel":
        return ("C",)
    return FUNCTIONS[function].arrays


def _whole(printer: CodePrinter, function: str) -> bool:
    """Whether the graph gives ``function`` without a quantity ``build --only`` dropped."""
    return printer.how(function) is not None and not missing(printer.graph, reads(printer, function))


def needs_whole(targets: list[str]) -> bool:
    """Whether the targets compute functions (c, python, numpy), which a partial model gives only
    where they need nothing it dropped; the text target prints any model as it is."""
    return any(t != "text" for t in targets)


def plan(graphs: list[CalculatingGraph], functions: list[str] | None = None, where: str = "--functions",
         whole: bool = True) -> Plan:
    """Each function of ``functions`` (default: the natural ones of every graph, in the order of
    :data:`calcgraph.backends.FUNCTIONS`) with the graph that gives it cheapest. A function
    that none of the graphs gives, or (with ``whole``) gives only with a quantity that
    ``build --only`` dropped, is an input error naming it (and what is missing)."""
    printers = [CodePrinter(g) for g in graphs]
    if functions is None:
        wanted = {f for p in printers for f in p.natural()}
        functions = [f for f in FUNCTIONS if f in wanted]
        # of a partial model (build --only), the functions that need nothing it dropped, if any
        if whole:
            functions = [f for f in functions if any(_whole(p, f) for p in printers)] or functions[:1]
    out: Plan = []
    for f in functions:
        if f not in FUNCTIONS:
            raise InputError(f"unknown function '{f}' (known: {', '.join(FUNCTIONS)})", file=where)
        given = [p for p in printers if p.how(f) is not None]
        able = [p for p in given if _whole(p, f)] if whole else given
        if given and not able:
            refuse_missing(given[0].graph, reads(given[0], f), f"'{f}'", where)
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
    steps = plan([model], whole=needs_whole(targets)) if isinstance(model, CalculatingGraph) else model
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
