"""The ``emit`` subcommand: the model as code, ``calcgraph emit MECH --target c -o DIR``.

Every target's files are written together or not at all (:func:`calcgraph.io.atomic_write_many`).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Callable

from calcgraph.backends._code import module_name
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
    """The printout (section 2.2.3) as ``NAME.txt``."""
    return {f"{module_name(graph)}.txt": print_text(graph)}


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


def cmd_emit(args: argparse.Namespace) -> int:
    out = Path(args.output)
    if not out.exists():
        raise InputError("the output directory does not exist", file=str(out))
    if not out.is_dir():
        raise InputError("is not a directory", file=str(out))
    result = build(args.mechanism, args.pipeline, budget=budget_of(args),
                   symbolic=getattr(args, "symbolic", None))
    files = emit_files(result.graph, args.target)
    atomic_write_many({out / name: text for name, text in files.items()})
    for name in files:
        print(out / name)
    return 0


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``emit`` on the CLI's subparsers."""
    p = subparsers.add_parser("emit", help="write the model as C, Python, NumPy or text code")
    p.add_argument("mechanism", help="mechanism file (.toml or .urdf), or a model database (.db)")
    p.add_argument("--pipeline", help="a named pipeline (paper, best, large, ...), a pipeline TOML file, "
                   "or a one-line spec (default: zero-one)")
    p.add_argument("--target", action="append", required=True, choices=sorted(TARGETS),
                   help="c (NAME.h, NAME.c), python (NAME.py), numpy (NAME_batch.py) or text "
                   "(NAME.txt); repeat for several")
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="an existing directory")
    add_budget_options(p)
    p.set_defaults(func=cmd_emit)
    return p
