"""The command line's budget options, shared by every command that runs a pipeline."""

from __future__ import annotations

import argparse
import re

from calcgraph.compiler.budget import DEFAULT, Budget, format_memory, parse_memory, parse_seconds
from calcgraph.compiler.errors import InputError


def budget_of(args: argparse.Namespace) -> Budget:
    """The limits given by ``--budget-seconds``, ``--budget-memory`` and ``--budget-terms``."""
    seconds = getattr(args, "budget_seconds", None)
    memory = getattr(args, "budget_memory", None)
    terms = getattr(args, "budget_terms", None)
    if terms is not None:
        if not re.fullmatch(r"\s*[0-9]+\s*", terms) or not 1 <= int(terms) <= MAX_TERMS:
            raise InputError(f"expected a positive integer of at most {MAX_TERMS:.0e}, got {terms[:40]!r}",
                             file="--budget-terms")
        terms = int(terms)
    return Budget(None if seconds is None else parse_seconds(seconds, "--budget-seconds"),
                  None if memory is None else parse_memory(memory), terms)


MAX_TERMS = 10**15
"""The largest term budget (far more than any machine holds)."""


def add_budget_options(p: argparse.ArgumentParser) -> None:
    """The budget options of every command that runs a pipeline."""
    p.add_argument("--budget-seconds", metavar="S",
                   help=f"wall-clock seconds the passes may take (default: the pipeline's, else "
                        f"{DEFAULT.seconds:g})")
    p.add_argument("--budget-memory", metavar="SIZE",
                   help=f"resident memory the run may use, e.g. 2GB (default: the pipeline's, else "
                        f"{format_memory(DEFAULT.memory or 0)})")
    p.add_argument("--budget-terms", metavar="N",
                   help=f"terms one pass may hold in one working structure (default: the pipeline's, "
                        f"else {DEFAULT.terms})")
