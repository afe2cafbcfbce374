"""Models built once per test session: README's figures, the pinned counts and the Pinocchio
checks read the same build of a (mechanism, pipeline, form), so that checking a figure twice costs
one build. The results are shared: a test reads them and never changes them."""

from __future__ import annotations

import functools
import sys
from pathlib import Path

from calcgraph.api import BuildResult, build
from calcgraph.compiler.loading import load_mechanism

ROOT = Path(__file__).resolve().parent.parent


def example_robot_data() -> Path | None:
    """example-robot-data's robots folder, where the package installs it (cmeel's prefix)."""
    for base in [sys.prefix, *sys.path]:
        p = Path(base) / "cmeel.prefix" / "share" / "example-robot-data" / "robots"
        if p.is_dir():
            return p
    return None


def mechanism_path(name: str) -> Path | None:
    """A mechanism by its path in the repository, or ``erd:RELATIVE`` for a file of
    example-robot-data (None where that is not installed)."""
    if name.startswith("erd:"):
        base = example_robot_data()
        return None if base is None or not (base / name[4:]).is_file() else base / name[4:]
    return ROOT / name


@functools.cache
def mechanism(name: str, variant: str | None = None):
    """The mechanism ``name`` (see :func:`mechanism_path`); ``variant="generic"`` is the paper
    robot's with random inertias, as ``benches/bench_symbolic.py --generic`` builds it."""
    mech = load_mechanism(mechanism_path(name))
    if variant == "generic":
        sys.path.insert(0, str(ROOT / "benches"))
        from bench_symbolic import generic_numbers

        mech = generic_numbers(mech)
    return mech


@functools.cache
def built(name: str, pipeline: str | None = None, form: str | None = None,
          symbolic: str | None = None, variant: str | None = None) -> BuildResult:
    """``calcgraph build NAME --pipeline PIPELINE --form FORM [--symbolic]`` (cached)."""
    return build(mechanism(name, variant), pipeline, form=form, symbolic=symbolic)
