"""Options that several commands share: what they mean and how their values are read (the
command line stops here: what a library function takes is a typed value, never ``args``)."""

from __future__ import annotations

import argparse

from calcgraph.compiler.budget import parse_memory
from calcgraph.compiler.errors import InputError
from calcgraph.compiler.files import DEFAULT_MAX_INPUT, format_size
from calcgraph.compiler.mechanism import BASES, SYMBOLIC_CHOICES

FORM_HELP = ("the model form: closed (H, C, h^G; the default), closed-links (the same in link frames), "
             "tau, inertia, gravity, coriolis, regressor, fd or fd-crba (forward dynamics q'') or minv (H^-1) "
             "(see calcgraph.compiler.forms)")
PIPELINE_HELP = ("a named pipeline (paper, best, large, ...), a pipeline TOML file, or a one-line spec")
MECHANISM_HELP = ("mechanism file (.toml or .urdf), a model database (.db), a polynomial system (.poly), or "
                  "the name of a bundled example (paper_6dof, ur5, ...: calcgraph examples)")


def one_form(text: str | None) -> str | None:
    """The value of ``--form`` where a command takes one form: a known form's name, or None."""
    from calcgraph.compiler.forms import get_form

    if text is None:
        return None
    if "," in text:
        raise InputError(f"this command takes one form, not '{text}'", file="--form")
    return get_form(text).name


def add_mechanism_options(p: argparse.ArgumentParser) -> None:
    """``--strict``, ``--symbolic``, ``--base`` and ``--constraints``: every command that reads a
    mechanism takes them."""
    p.add_argument("--strict", action="store_true",
                   help="refuse doubtful input (an inertia that no rigid body has) with exit status 2 "
                        "instead of a warning")
    p.add_argument("--symbolic", nargs="?", const="inertial", choices=SYMBOLIC_CHOICES,
                   help="symbolic modelling: every non-zero mass and inertia entry a parameter without a "
                        "value, named m_3, J_3_xx, ...; --symbolic=all also every non-zero length "
                        "(r_3_x: to_joint, p_3_x: from_parent) and gravity (g_z)")
    p.add_argument("--base", choices=BASES,
                   help="the mechanism's base: fixed (a URDF's root link bolted to the world; the default) "
                        "or floating (the root link is Pinocchio's free-flyer: q = [position, quaternion "
                        "x, y, z, w, joints], v = [linear, angular velocity in the base frame, joints]); "
                        "overrides a mechanism file's base key")
    p.add_argument("--constraints", metavar="FILE.toml",
                   help="the loops and contacts of a URDF, which cannot describe a closed chain: a TOML "
                        "file of [[loop]] and [[contact]] tables naming the URDF's links, points and axes "
                        "in their frames")


def add_input_option(p: argparse.ArgumentParser) -> None:
    """``--max-input``: every command that reads a file takes it (:mod:`calcgraph.compiler.files`)."""
    p.add_argument("--max-input", metavar="SIZE",
                   help="the largest input file to read (mechanism, URDF, pipeline, parameter, study or "
                        f"database file), such as 200MB (default {format_size(DEFAULT_MAX_INPUT)})")


def max_input_of(args: argparse.Namespace) -> int | None:
    """The value of ``--max-input`` in bytes, or None where it is not given."""
    value = getattr(args, "max_input", None)
    return None if value is None else parse_memory(value, "--max-input")


def progress_line(quiet: bool):
    """A function that shows one line on stderr, rewritten in place, when stderr is a terminal
    (and not ``quiet``); None otherwise, so that nothing extra is written to a file or a pipe."""
    import sys

    if quiet or not sys.stderr.isatty():
        return None

    def show(text: str) -> None:
        sys.stderr.write("\r\033[K" + text[:200])
        sys.stderr.flush()

    return show


def add_quiet_option(p: argparse.ArgumentParser) -> None:
    """``--quiet``: no progress line on a terminal (:func:`progress_line`)."""
    p.add_argument("--quiet", action="store_true", help="no progress line on a terminal")
