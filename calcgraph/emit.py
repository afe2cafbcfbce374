"""The ``emit`` subcommand: the model as code, ``calcgraph emit MECH --target c -o DIR``.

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

from calcgraph.backends._code import module_name, origin, read_origin
from calcgraph.backends.c import emit_c
from calcgraph.backends.numpy_batch import emit_numpy
from calcgraph.backends.python import emit_python
from calcgraph.backends.text import print_text
from calcgraph.compiler.errors import InputError
from calcgraph.compiler.graph import CalculatingGraph

from .api import build
from .budget_options import add_budget_options, budget_of
from .io import atomic_write_many


def emit_text(graph: CalculatingGraph) -> dict[str, str]:
    """The printout (section 2.2.3) as ``NAME.txt``, its first line naming its mechanism."""
    first, rest = print_text(graph).split("\n", 1)
    return {f"{module_name(graph)}.txt": f"{first}; {origin(graph)}\n{rest}"}


TARGETS: dict[str, Callable[[CalculatingGraph], dict[str, str]]] = {
    "c": emit_c, "python": emit_python, "numpy": emit_numpy, "text": emit_text}
"""Each target and the files it writes: C ``NAME.h`` + ``NAME.c``, Python ``NAME.py``, NumPy
``NAME_batch.py``, text ``NAME.txt``."""


def emit_files(graph: CalculatingGraph, targets: list[str]) -> dict[str, str]:
    """File name → text for every target in ``targets``."""
    files: dict[str, str] = {}
    for t in dict.fromkeys(targets):
        files.update(TARGETS[t](graph))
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


def write_targets(graph: CalculatingGraph, targets: list[str], directory: str | Path) -> list[Path]:
    """Write the files of ``targets`` into the existing ``directory``, all or none (a file of
    another mechanism there is not replaced: :func:`check_replaceable`); returns their paths."""
    out = Path(directory)
    if not out.exists():
        raise InputError("the output directory does not exist", file=str(out))
    if not out.is_dir():
        raise InputError("is not a directory", file=str(out))
    files = {out / name: text for name, text in emit_files(graph, targets).items()}
    check_replaceable(files)
    atomic_write_many(files)
    return list(files)


def cmd_emit(args: argparse.Namespace) -> int:
    out = Path(args.output)
    if not out.exists():
        raise InputError("the output directory does not exist", file=str(out))
    if not out.is_dir():
        raise InputError("is not a directory", file=str(out))
    result = build(args.mechanism, args.pipeline, form=args.form, budget=budget_of(args),
                   symbolic=getattr(args, "symbolic", None))
    for path in write_targets(result.graph, args.target, out):
        print(path)
    return 0


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``emit`` on the CLI's subparsers."""
    p = subparsers.add_parser("emit", help="write the model as C, Python, NumPy or text code")
    p.add_argument("mechanism", help="mechanism file (.toml or .urdf), or a model database (.db)")
    p.add_argument("--pipeline", help="a named pipeline (paper, best, large, ...), a pipeline TOML file, "
                   "or a one-line spec (default: zero-one)")
    p.add_argument("--form", help="the model form (default closed: NAME_model, NAME_inertia, NAME_tau); "
                   "regressor gives NAME_regressor and NAME_base_regressor")
    p.add_argument("--target", action="append", required=True, choices=sorted(TARGETS),
                   help="c (NAME.h, NAME.c), python (NAME.py), numpy (NAME_batch.py) or text "
                   "(NAME.txt); repeat for several")
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="an existing directory")
    add_budget_options(p)
    p.set_defaults(func=cmd_emit)
    return p
