"""The ``calcgraph`` command line.

Every bad input ends with one clear message on stderr naming the file, element and key, and exit
status 2; no traceback, and no partial output file (files are written to a temporary name and
renamed).
"""

from __future__ import annotations

import argparse
import json
import math
import re
import signal
import sys
import threading
import warnings
from pathlib import Path
from typing import Sequence

import numpy as np

from calcgraph.compiler.errors import CalcgraphError, InputError, InputWarning
from calcgraph.compiler.evaluate import model_arrays
from calcgraph.compiler.numbers import read_float

from . import __version__, compare, convert, draw, identify, query
from .emit import add_parser as add_emit_parser
from .api import build, dof, report, save
from .study import cli as study_cli
from .budget_options import add_budget_options, budget_of
from .io import atomic_write
from .codes import check_whole_arrays, with_partial_note
from .options import (FORM_HELP, MECHANISM_HELP, PIPELINE_HELP, add_input_option, add_mechanism_options,
                      add_quiet_option, max_input_of, one_form, progress_line)
from calcgraph.compiler.instruments import Progress


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # exit 2 with one line, as for every bad input
        self.exit(2, f"calcgraph: error: {message}\n")

    def print_help(self, file=None) -> None:  # noqa: ANN001 - argparse's signature
        """The help, where a write that fails is an error (argparse's own would be silent)."""
        (file or sys.stdout).write(self.format_help())


def _parse_q(text: str, n: int, option: str = "--q") -> np.ndarray:
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != n:
        raise InputError(f"expected {n} comma-separated numbers (one per joint), got {len(parts)}",
                         file=option)
    values = []
    for p in parts:
        try:
            v = read_float(p)
        except ValueError:
            raise InputError(f"'{p}' is not a number", file=option) from None
        if not math.isfinite(v):
            raise InputError(f"'{p}' is not a finite number", file=option)
        values.append(v)
    return np.array(values)


def _save(result, path: str) -> None:
    """The model's database (section 3), written by :func:`calcgraph.api.save`."""
    save(result, path, option="--save")


def _only(args: argparse.Namespace, graph) -> list[str] | None:
    from .codes import parse_codes

    return None if args.only is None else parse_codes(args.only, graph, "--only")


def cmd_build(args: argparse.Namespace) -> int:
    from calcgraph.compiler.forms import form_of

    only = None if args.only is None else [c.strip() for c in args.only.split(",") if c.strip()]
    form = one_form(args.form)
    show = progress_line(args.quiet)
    instruments = [Progress(show, form or "model")] if show is not None else []
    if show is not None:
        show(f"{form or 'model'}: forming")
    try:
        result = build(args.mechanism, args.pipeline, form=form, verify=args.verify, budget=budget_of(args),
                       symbolic=args.symbolic, only=only, base=args.base, instruments=instruments,
                       constraints=args.constraints)
    finally:
        if show is not None:
            show("")
    if args.save:
        _save(result, args.save)
    if form_of(result.graph) == "regressor":
        from calcgraph.compiler.forms.regressor import zero_columns

        zero = zero_columns(result.graph)
        result.report.note(f"identically zero columns of Y ({len(zero)}): {', '.join(zero) or 'none'} "
                           "(calcgraph base-params MECH: those that cancel too)")
    print(report(result, "json" if args.report == "json" else "text"))
    return 0


def parameter_values(pairs: Sequence[str], files: Sequence[str], graph) -> dict[str, float]:
    """The values of the model's symbols from ``--params FILE.toml`` (``name = number`` lines; the
    files first, in order) and ``--param NAME=VALUE`` (last, so that they override)."""
    from calcgraph.compiler.evaluate import free_parameters
    from calcgraph.compiler.tomlfile import read_toml
    from calcgraph.compiler.mechanism import IDENTIFIER

    given: dict[str, tuple[float, str]] = {}  # name -> (value, where it was given: a file or --param)
    for file in files:
        data = read_toml(file, "a parameter file", option="--params")
        for name, value in data.items():
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise InputError(f"expected a number, got {type(value).__name__}", file=file, key=name)
            try:
                given[name] = (float(value), file)
            except OverflowError:  # an integer of hundreds of digits
                raise InputError(f"{str(value)[:12]}... ({len(str(value))} digits) is too large for a "
                                 "floating-point number", file=file, key=name) from None
    for pair in pairs:
        name, sep, text = pair.partition("=")
        name = name.strip()
        if not sep or not IDENTIFIER.match(name):
            raise InputError(f"expected NAME=VALUE, got {pair!r}", file="--param")
        try:
            given[name] = (read_float(text), "--param")
        except ValueError:
            raise InputError(f"'{text.strip()}' is not a number", file="--param", key=name) from None
    known = set(free_parameters(graph, graph)) | set(graph.meta.get("theta", ()))
    for name, (value, where) in given.items():
        if name not in known:
            names = ", ".join(sorted(known)) or "none: the model is numeric"
            raise InputError(f"'{name}' is not a parameter of the model without a value (they are: "
                             f"{names})", file=where, key=name)
        if not math.isfinite(value):
            raise InputError(f"{value} is not a finite number", file=where, key=name)
    return {name: value for name, (value, _) in given.items()}


def cmd_eval(args: argparse.Namespace) -> int:
    from calcgraph.compiler.evaluate import NAMES, Evaluator, check_configuration, input_size, reactions
    from calcgraph.compiler.forms import form_of

    form = one_form(args.form)
    given = {"qd": args.qd, "qdd": args.qdd, "tau": args.tau, "sigma": args.sigma}
    result = build(args.mechanism, args.pipeline, form=form, budget=budget_of(args), symbolic=args.symbolic,
                   base=args.base, constraints=args.constraints)
    if args.only is None:  # a partial model (build --only): its arrays, whole, or nothing
        check_whole_arrays(result.graph, str(args.mechanism))
    if args.pinocchio_q:
        from calcgraph.compiler.configuration import from_pinocchio, pinocchio_nq

        if result.mechanism is None:
            raise InputError("Pinocchio's q needs the mechanism file (which joints are continuous); "
                             "a stored model takes calcgraph's q", file="--pinocchio-q")
        q = from_pinocchio(result.mechanism, _parse_q(args.q, pinocchio_nq(result.mechanism)), "--q")
    else:
        q = _parse_q(args.q, dof(result))
    check_configuration(result.graph, q)
    params = parameter_values(args.param, args.params, result.graph)
    evaluator = Evaluator(result.graph, params, _only(args, result.graph))
    inputs = {}
    for func in evaluator.kinds:
        name = NAMES[func]
        if name == "q":
            continue
        if given[name] is None:
            raise InputError(f"the form '{form_of(result.graph)}' needs {name} "
                             f"({input_size(result.graph, func)} comma-separated numbers)", file=f"--{name}")
        inputs[name] = _parse_q(given[name], input_size(result.graph, func), f"--{name}")
    for name, text in given.items():  # an input the model does not need must still be well formed
        if text is not None and name not in inputs:
            _parse_q(text, reactions(result.graph) if name == "sigma" else result.graph.nv, f"--{name}")
    from calcgraph.compiler.forms.constrained import check_solvable

    check_solvable(result.graph, q, inputs, params)  # redundant closures at this state: exit 2
    if args.only is not None:  # bottom-up navigation: the needed variables alone (section 2.2.3)
        values = {c: float(v[0]) for c, v in evaluator.outputs_at(q, **inputs).items()}
        doc = {"values": values, "evaluated": len(evaluator.order), "variables": len(result.graph.live())}
        if args.json:
            print(json.dumps(doc))
        else:
            for c, v in values.items():
                print(f"{c} = {v!r}")
            print(f"evaluated {doc['evaluated']} of the model's {doc['variables']} variables")
        return 0
    arrays = model_arrays(result.graph, q, evaluator=evaluator, **inputs)
    doc = {k: v[0].tolist() for k, v in arrays.items()}
    if args.json:
        print(json.dumps(doc))
    else:
        np.set_printoptions(precision=6, suppress=True, linewidth=120)
        for k, v in arrays.items():
            print(f"{k} =\n{v[0]}")
    return 0


def cmd_print(args: argparse.Namespace) -> int:
    from calcgraph.backends.text import print_text

    result = build(args.mechanism, args.pipeline, form=one_form(args.form), budget=budget_of(args),
                   symbolic=args.symbolic, base=args.base, constraints=args.constraints)
    text = with_partial_note(print_text(result.graph), result.graph)
    if args.output and args.output != "-":
        atomic_write(Path(args.output), text)
    else:
        sys.stdout.write(text)
    return 0


def cmd_passes(args: argparse.Namespace) -> int:
    import attrs

    from calcgraph.compiler.pipeline import registered_passes

    for name, cls in registered_passes().items():
        doc = " ".join((cls.__doc__ or "").strip().split("\n\n")[0].split())
        print(f"{name}: {doc}")
        for f in attrs.fields(cls):
            kind = getattr(f.type, "__name__", None) or str(f.type).replace("typing.", "")
            print(f"    {f.name.replace('_', '-')} ({kind}, default {f.default!r})")
    return 0


def make_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="calcgraph", description="Closed-form dynamic models of robotic mechanisms, "
                "formed as calculating graphs and reduced by composable passes.")
    p.add_argument("--version", action="version", version=f"calcgraph {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    b = sub.add_parser("build", help="form the model, run a pipeline, print the count of each stage")
    b.add_argument("mechanism", help=MECHANISM_HELP)
    b.add_argument("--pipeline", help=PIPELINE_HELP + " (default: zero-one)")
    b.add_argument("--form", help=FORM_HELP)
    b.add_argument("--report", choices=("text", "json"), default="text",
                   help="the stage table as text (default), or the same stages as JSON")
    b.add_argument("--verify", action="store_true",
                   help="check every output at random configurations before and after each pass")
    b.add_argument("--save", metavar="FILE.db",
                   help="store the final model in SQLite, in the paper's EMOC schema (compiler.store)")
    b.add_argument("--only", metavar="CODES",
                   help="form and reduce only these quantities (comma-separated codes, such as "
                   "H_4_4): the analytical expression of a desired quantity")
    add_budget_options(b)
    add_quiet_option(b)
    b.set_defaults(func=cmd_build)

    e = sub.add_parser("eval", help="evaluate the model (H, C and h^G, or a form's outputs) at one state")
    e.add_argument("mechanism", help=MECHANISM_HELP)
    e.add_argument("--q", required=True, help="joint coordinates Q1,...,Qn (rad or m); for a floating "
                   "base first its position and unit quaternion x, y, z, w")
    e.add_argument("--pinocchio-q", action="store_true",
                   help="--q is Pinocchio's configuration: a continuous joint as cos θ, sin θ")
    e.add_argument("--qd", help="joint velocities, for the forms tau and coriolis")
    e.add_argument("--qdd", help="joint accelerations, for the form tau")
    e.add_argument("--tau", help="joint forces, for the forward dynamics forms fd, fd-crba and fd-constrained")
    e.add_argument("--sigma", help="the reactions of the loops and contacts (each loop's R*, then M*, "
                   "in file order, loops first: as many numbers as B has columns), for tau")
    e.add_argument("--form", help=FORM_HELP)
    e.add_argument("--pipeline", help=PIPELINE_HELP)
    e.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="the value of a parameter without one (symbolic modelling); repeatable")
    e.add_argument("--params", action="append", default=[], metavar="FILE.toml",
                   help="values of parameters, one 'NAME = VALUE' per line (--param overrides)")
    e.add_argument("--only", metavar="CODES",
                   help="evaluate only these quantities (comma-separated codes, such as "
                   "H_2_3,hG_2), by bottom-up navigation, and say how many variables it took")
    e.add_argument("--json", action="store_true", help="print the arrays (or the --only values) as JSON")
    add_budget_options(e)
    e.set_defaults(func=cmd_eval)

    pr = sub.add_parser("print", help="print the model, one expression per line in level order")
    pr.add_argument("mechanism", help=MECHANISM_HELP)
    pr.add_argument("--pipeline", help=PIPELINE_HELP)
    pr.add_argument("--form", help=FORM_HELP)
    pr.add_argument("-o", "--output", help="write to this file instead of stdout (- is stdout)")
    add_budget_options(pr)
    pr.set_defaults(func=cmd_print)
    ps = sub.add_parser("passes", help="list the passes and their options")
    ps.set_defaults(func=cmd_passes)
    ex = sub.add_parser("examples", help="list the bundled examples (a command takes their names, such as "
                        "paper_6dof, where no such file is here) and where they are")
    ex.set_defaults(func=cmd_examples)
    convert.add_parser(sub)
    add_emit_parser(sub)
    compare.add_parser(sub)
    query.add_parser(sub)
    study_cli.add_parser(sub)
    draw.add_parser(sub)
    identify.add_parser(sub)
    for name in ("build", "eval", "print", "emit", "compare", "convert", "query", "base-params", "graph"):
        add_mechanism_options(sub.choices[name])
        add_input_option(sub.choices[name])
    return p


def _warn(message, category, filename, lineno, file=None, line=None) -> None:
    """A warning about the input (:class:`InputWarning`) as one line on stderr."""
    if issubclass(category, InputWarning):
        print(f"calcgraph: warning: {message}", file=sys.stderr)
    else:
        sys.stderr.write(warnings.formatwarning(message, category, filename, lineno, line))


VECTOR_OPTIONS = ("--q", "--qd", "--qdd", "--tau", "--sigma")
"""Options whose value is a list of numbers, which may start with a minus sign."""
_NEGATIVE = re.compile(r"-(\d|\.\d|inf|nan)", re.I)


def join_negative_values(argv: Sequence[str]) -> list[str]:
    """``--q -0.1,0,...`` as ``--q=-0.1,0,...``: argparse takes a value that starts with ``-``
    (and is not one plain negative number) for an option, and refuses ``--q`` without its value."""
    out: list[str] = []
    args = list(argv)
    i = 0
    while i < len(args):
        if args[i] in VECTOR_OPTIONS and i + 1 < len(args) and _NEGATIVE.match(args[i + 1]):
            out.append(f"{args[i]}={args[i + 1]}")
            i += 2
            continue
        if args[i] == "--":
            out += args[i:]
            break
        out.append(args[i])
        i += 1
    return out


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the command is: it ends as Ctrl-C does (the files being written are
    removed on the way), with exit status 143."""


def _terminated(signum, frame) -> None:
    raise Terminated


def main(argv: Sequence[str] | None = None) -> int:
    parser = make_parser()
    try:
        args = parser.parse_args(join_negative_values(sys.argv[1:] if argv is None else argv))
    except SystemExit as exc:  # --help, --version or a usage error: what it printed must be out too
        if _flush_stdout():
            raise SystemExit(1) from None
        raise exc
    except OSError as exc:  # the help could not be written
        raise SystemExit(_output_failed(exc)) from None
    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _terminated) if main_thread else None
    try:
        return _run(args)
    finally:
        if main_thread and previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _run(args: argparse.Namespace) -> int:
    from calcgraph.compiler.files import input_limit

    try:
        with warnings.catch_warnings(), input_limit(max_input_of(args)):
            warnings.simplefilter("error" if getattr(args, "strict", False) else "always", InputWarning)
            warnings.showwarning = _warn
            _bundled(args)
            status = int(args.func(args) or 0)
        return _flush_stdout() or status
    except CalcgraphError as exc:
        print(f"calcgraph: error: {exc}", file=sys.stderr)
        return 2
    except Terminated:
        return 143
    except KeyboardInterrupt:
        return 130
    except OSError as exc:
        if exc.filename is not None and not isinstance(exc, BrokenPipeError):  # a file named on the command line
            print(f"calcgraph: error: {str(exc.filename)[:200]}: {exc.strerror or exc}", file=sys.stderr)
            return 2
        return _output_failed(exc)  # stdout: a full disk, a closed pipe


def _bundled(args: argparse.Namespace) -> None:
    """A mechanism or study named like a bundled example (``paper_6dof``), where no such file is
    here, is that example (:mod:`calcgraph.bundled`)."""
    from .bundled import find

    if getattr(args, "mechanism", None) is not None:
        args.mechanism = str(find(args.mechanism))
    if getattr(args, "study", None) is not None and getattr(args, "study_command", None) == "run":
        args.study = str(find(args.study, "study"))


def cmd_examples(args: argparse.Namespace) -> int:
    from .bundled import examples

    rows = examples()
    width = max(len(n) for n in rows)
    for name, (kind, path) in rows.items():
        print(f"{name:<{width}}  {kind:<9}  {path}")
    return 0


def _flush_stdout() -> int:
    """Flush stdout: 0, or 1 after saying why it could not be written."""
    try:
        sys.stdout.flush()
    except OSError as exc:
        return _output_failed(exc)
    return 0


def _output_failed(exc: OSError) -> int:
    """One line for output that could not be written, exit status 1; stdout goes to /dev/null
    from here, so that nothing fails again as the interpreter exits."""
    import os

    if isinstance(exc, BrokenPipeError):
        why = "the reader closed the pipe; the output is cut short"
    else:
        why = f"cannot write: {exc.strerror or exc}; the output is incomplete"
    print(f"calcgraph: error: {exc.filename or 'stdout'}: {why}", file=sys.stderr)
    try:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    except (OSError, ValueError):  # stdout is not a file (a test's capture): nothing to silence
        pass
    return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
