"""The command line's budget options, shared by every command that runs a pipeline."""

from __future__ import annotations

import argparse
import math

from calcgraph.compiler.budget import DEFAULT, Budget, format_memory, parse_memory
from calcgraph.compiler.errors import InputError


def budget_of(args: argparse.Namespace) -> Budget:
    """The limits given by ``--budget-seconds``, ``--budget-memory`` and ``--budget-terms``."""
    seconds = getattr(args, "budget_seconds", None)
    if seconds is not None and not (math.isfinite(seconds) and seconds > 0):
        raise InputError(f"expected a positive number of seconds, got {seconds!r}", file="--budget-seconds")
    memory = getattr(args, "budget_memory", None)
    terms = getattr(args, "budget_terms", None)
    if terms is not None and terms < 1:
        raise InputError(f"expected a positive integer, got {terms!r}", file="--budget-terms")
    return Budget(seconds, None if memory is None else parse_memory(memory), terms)


def add_budget_options(p: argparse.ArgumentParser) -> None:
    """The budget options of every command that runs a pipeline."""
    p.add_argument("--budget-seconds", type=float, metavar="S",
                   help=f"wall-clock seconds the passes may take (default: the pipeline's, else "
                        f"{DEFAULT.seconds:g})")
    p.add_argument("--budget-memory", metavar="SIZE",
                   help=f"resident memory the run may use, e.g. 2GB (default: the pipeline's, else "
                        f"{format_memory(DEFAULT.memory or 0)})")
    p.add_argument("--budget-terms", type=int, metavar="N",
                   help=f"terms one pass may hold in one working structure (default: the pipeline's, "
                        f"else {DEFAULT.terms})")
