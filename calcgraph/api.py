"""The library entry points the CLI uses: load a mechanism, form it, run a pipeline."""

from __future__ import annotations

import os
import sqlite3
import time
from pathlib import Path
from typing import TYPE_CHECKING, Sequence

import attrs

from calcgraph.compiler.budget import Budget, Meter, watched
from calcgraph.compiler.errors import InputError
from calcgraph.compiler.forms import DEFAULT_FORM, form_model, form_of, get_form
from calcgraph.compiler.graph import CalculatingGraph
from calcgraph.compiler.instruments import Invariants, StageReport, Verify
from calcgraph.compiler.mechanism import Mechanism, make_symbolic, with_base
from calcgraph.compiler.loading import load_mechanism
from calcgraph.compiler.pipeline import (PassManager, Pipeline, parse_pipeline, pipeline_from_toml,
                                         pipeline_text_from_toml)
from calcgraph.compiler.system_file import is_system_file, load_system

from .bundled import find

if TYPE_CHECKING:
    from calcgraph.compiler.store import History

DEFAULT_PIPELINE = "zero-one"
RECURSIVE_PIPELINE = "recursive"
"""The default pipeline of the forms other than closed (``calcgraph/pipelines/recursive.toml``)."""
FLOATING_PIPELINE = "floating"
"""The default pipeline of the recursive forms but tau on a floating base (``floating.toml``)."""
DERIVATIVES_PIPELINE = "derivatives"
"""The default pipeline of the derivative forms, transformations of a form's graph (``derivatives.toml``)."""


def default_pipeline(form: str | None, floating: bool = False) -> str:
    """The pipeline a mechanism gets when none is given: zero-one for the closed form, the
    ``recursive`` pipeline for the recursive forms, and on a floating base ``floating`` for those
    but tau; ``derivatives`` for the derivative forms (see the pipelines' files for what was
    measured)."""
    form = form or DEFAULT_FORM
    if form == DEFAULT_FORM:
        return DEFAULT_PIPELINE
    if get_form(form).base is not None:
        return DERIVATIVES_PIPELINE
    return FLOATING_PIPELINE if floating and form != "tau" else RECURSIVE_PIPELINE


def named_pipelines() -> dict[str, str]:
    """The named pipelines shipped with calcgraph (package data ``calcgraph/pipelines/*.toml``):
    name → the file's text."""
    from importlib import resources

    found: dict[str, str] = {}
    for entry in sorted(resources.files("calcgraph.pipelines").iterdir(), key=lambda e: e.name):
        if entry.name.endswith(".toml") and entry.is_file():
            found[entry.name[:-5]] = entry.read_text(encoding="utf-8")
    return found


def looks_like_file(text: str) -> bool:
    """Whether a pipeline given as text names a file (a path with a directory part or a
    ``.toml`` suffix) rather than a named pipeline or a one-line spec."""
    return text.endswith(".toml") or "/" in text or (os.sep != "/" and os.sep in text)


def resolve_pipeline(text: str | None) -> Pipeline:
    """A pipeline from its name (``paper``, ``best``, ``large``, ...: looked up first), from a TOML
    file (a path with a directory part or a ``.toml`` suffix), or from a one-line spec."""
    if text is None:
        return parse_pipeline(DEFAULT_PIPELINE)
    named = named_pipelines()
    if text in named:
        return pipeline_text_from_toml(named[text], f"pipeline '{text}'")
    if looks_like_file(text):
        return pipeline_from_toml(Path(text))
    return parse_pipeline(text, where="--pipeline")


load_pipeline = resolve_pipeline


@attrs.frozen
class BuildResult:
    """A formed and reduced model: what :func:`build` and :func:`open` return."""

    mechanism: Mechanism | None
    """None for a model read from its database (a ``.db`` file)."""
    graph: CalculatingGraph
    pipeline: Pipeline
    """Every pass that made the model, from forming on (a stored model's, then the ones run on it)."""
    report: StageReport
    """The report of every stage (a stored model's first, up to the stage "loaded")."""

    @property
    def name(self) -> str:
        return self.mechanism.name if self.mechanism is not None else model_name(self.graph)

    @property
    def form(self) -> str:
        """The model form (closed, tau, ...: :mod:`calcgraph.compiler.forms`)."""
        return form_of(self.graph)


def history_of(result: "BuildResult") -> "History":
    """What the store keeps of how ``result`` was made."""
    from calcgraph.compiler.store import History

    return History(str(result.pipeline), tuple(s.as_dict() for s in result.report.stages),
                   tuple(result.report.notes))


def _continued(history: "History", pipeline: Pipeline, report: StageReport) -> Pipeline:
    """``pipeline`` after the one that made a stored model, whose stages and notes go into
    ``report`` first."""
    from calcgraph.compiler.instruments import Stage

    report.stages.extend(Stage.from_dict(s) for s in history.stages)
    report.notes.extend(history.notes)
    if not history.pipeline:
        return pipeline
    try:
        before = parse_pipeline(history.pipeline, where="the stored pipeline")
    except InputError as exc:  # a pass of a package not installed here
        report.note(f"the stored pipeline is not known here ({exc}); it ran: {history.pipeline}")
        return pipeline
    return attrs.evolve(pipeline, items=before.items + pipeline.items)


def is_model_file(path: object) -> bool:
    """A stored model (``.db``, see :mod:`compiler.store`) rather than a mechanism description."""
    return isinstance(path, (str, Path)) and str(path).endswith(".db")


def model_name(graph: CalculatingGraph) -> str:
    return str(graph.meta.get("mechanism") or graph.name or "model")


def load_model(path: str | Path) -> CalculatingGraph:
    """The calculating graph stored in ``path`` by ``calcgraph build --save``, checked."""
    return read_model(path)[0]


def read_model(path: str | Path) -> tuple[CalculatingGraph, "History"]:
    """The calculating graph stored in ``path`` and how it was made (its pipeline, the report
    of every stage), checked: a database of another schema version, damaged (a row deleted,
    added or changed) or not a model database is an InputError naming the file (and the table)."""
    from calcgraph.compiler import store
    from calcgraph.compiler.errors import GraphError

    try:
        graph, history = store.read(path)
        graph.verify()
    except store.SchemaError as exc:
        raise InputError(f"model database of another version: {exc}", file=str(path)) from None
    except store.DamagedError as exc:
        raise InputError(f"a damaged model database: {exc}", file=str(path)) from None
    except store.NotAModel as exc:
        raise InputError(str(exc), file=str(path)) from None
    except (sqlite3.Error, KeyError, ValueError, TypeError, GraphError) as exc:
        raise InputError(f"not a calcgraph model database ({exc})", file=str(path)) from None
    return graph, history


def restrict(graph: CalculatingGraph, codes: Sequence[str]) -> None:
    """Make the quantities ``codes`` the model's only outputs and drop what they do not need; the
    graph's meta records what it keeps and what it dropped (:func:`calcgraph.codes.mark_partial`)."""
    from calcgraph.compiler.graph import VarType

    from .codes import check_codes, mark_partial

    codes = check_codes(graph, dict.fromkeys(codes), "--only")
    if not codes:
        raise InputError("expected one or more variable codes, such as H_4_4", file="--only")
    for c in codes:
        if graph[c].type != VarType.FORMULA:
            raise InputError(f"'{c}' is a basic quantity, not computed by a formula", file="--only")
    mark_partial(graph, list(codes))
    graph.outputs = list(codes)
    graph.prune()


def dof(result: BuildResult) -> int:
    """The length of the model's configuration q: its generalized coordinates (nq, the joints and
    the free-flyer's 7 for a floating base)."""
    if result.mechanism is not None:
        return result.mechanism.nq
    return result.graph.nq


def is_system(source: object) -> bool:
    """A polynomial system: a system file (``.poly``, :mod:`compiler.system_file`) or a starting
    model given as a calculating graph (what :func:`calcgraph.from_sympy` returns), which
    :func:`build` takes as a form's model."""
    return is_system_file(source) or isinstance(source, CalculatingGraph)


def load_source(mech: Mechanism | str | Path, symbolic: str | None = None,
                base: str | None = None, constraints: str | Path | None = None) -> Mechanism | Path:
    """What :func:`build` forms: a stored model's path as it is, a system's as it is, or the
    mechanism (read from its file), with ``symbolic`` (``"inertial"`` or ``"all"``,
    :func:`compiler.mechanism.make_symbolic`) its numbers of that kind made symbols, ``base``
    ("fixed" or "floating", :func:`compiler.mechanism.with_base`) its base, and for a URDF the
    loops and contacts of the constraints file ``constraints`` (:func:`compiler.loading.with_constraints`)."""
    if is_system(mech):
        where = ("--symbolic" if symbolic else "--base" if base is not None
                 else "--constraints" if constraints is not None else None)
        if where:
            raise InputError(f"{where} applies to a mechanism file; a polynomial system declares its "
                             "parameters and has no base or closures",
                             file=where if isinstance(mech, CalculatingGraph) else str(mech))
        return mech  # type: ignore[return-value]
    if is_model_file(mech):
        if symbolic:
            raise InputError("--symbolic applies to a mechanism file; a stored model keeps the "
                             "parameters it was formed with", file=str(mech))
        if base is not None:
            raise InputError("--base applies to a mechanism file; a stored model is already formed "
                             "with its base", file=str(mech))
        if constraints is not None:
            raise InputError("--constraints applies to a URDF; a stored model is already formed "
                             "with its loops and contacts", file=str(mech))
        return Path(mech)  # type: ignore[arg-type]
    if isinstance(mech, Mechanism) and constraints is not None:
        raise InputError("a constraints file applies to a URDF file, not to a Mechanism object "
                         "(give the mechanism its loops)", file="--constraints")
    mechanism = with_base(mech, base) if isinstance(mech, Mechanism) else load_mechanism(find(mech), base, constraints)
    return make_symbolic(mechanism, symbolic) if symbolic else mechanism


def build(mech: Mechanism | str | Path, pipeline: Pipeline | str | None = None, *,
          form: str | None = None, verify: bool = False, instruments: Sequence[object] = (),
          budget: Budget | None = None, symbolic: str | None = None,
          only: Sequence[str] | None = None, base: str | None = None,
          constraints: str | Path | None = None) -> BuildResult:
    """Form the model of ``mech`` (a mechanism, its file, a stored ``.db`` model to continue, or a
    polynomial system) by ``form`` (default: closed, :mod:`compiler.forms`) and run ``pipeline``
    on it, recording every stage, within ``budget`` (:mod:`calcgraph.compiler.budget`: reading,
    forming and the passes). ``symbolic``, ``base`` and ``constraints`` as :func:`load_source`
    takes them; ``only`` (variable codes) keeps those outputs alone, the analytical expression of
    a desired quantity (section 2.2.3)."""
    stored = is_model_file(mech)
    system = is_system(mech)
    if (stored or system) and (symbolic or base is not None or constraints is not None):
        load_source(mech, symbolic, base, constraints)  # refused: a stored model keeps its parameters and base
    if form is not None:
        get_form(form)  # an unknown form is refused before anything runs
        if system:
            raise InputError("a polynomial system is its own model: it has no forms", file="--form")
    if pipeline is None and stored:
        pipeline = Pipeline(())  # a stored model is used as it is, unless a pipeline is given
    elif pipeline is None:
        if not system and not isinstance(mech, Mechanism):  # its base decides the default pipeline
            mech = load_source(mech, symbolic, base, constraints)
            symbolic = base = constraints = None  # applied
        pipeline = default_pipeline(form, isinstance(mech, Mechanism) and mech.floating)
    if not isinstance(pipeline, Pipeline):
        pipeline = resolve_pipeline(pipeline)
    if form is None and pipeline.form is not None and not stored and not system:
        form = pipeline.form  # the form the pipeline's file says it is made for (scale: closed-links)
    ins: list[object] = []
    if verify:
        ins += [Invariants(), Verify()]
    ins += list(instruments)
    manager = PassManager(pipeline, ins, budget)
    # the budget covers reading and forming too: the watchdog stops a model too large (exit 2)
    with watched(Meter(manager.budget)) as meter:
        t0 = time.perf_counter()
        if stored:
            meter.where = "reading the model database"
            graph, history = read_model(mech)  # type: ignore[arg-type]
            if form is not None and form != form_of(graph):
                raise InputError(f"the model in {mech} is of the form '{form_of(graph)}', not '{form}'",
                                 file="--form")
            mechanism = None
            report = StageReport("loaded", time.perf_counter() - t0)
            made_by = _continued(history, pipeline, report)
        elif system:
            meter.where = "reading the system"
            graph = mech.copy() if isinstance(mech, CalculatingGraph) else load_system(find(mech, "system"))  # type: ignore[arg-type]
            mechanism = None
            report = StageReport("formed", time.perf_counter() - t0)
            made_by = pipeline
        else:
            meter.where = "reading the mechanism"
            mechanism = load_source(mech, symbolic, base, constraints)  # type: ignore[assignment]
            meter.where = "forming the model"
            t0 = time.perf_counter()
            graph = form_model(mechanism, form or DEFAULT_FORM)  # type: ignore[arg-type]
            report = StageReport("formed", time.perf_counter() - t0)
            made_by = pipeline
        if only is not None:
            restrict(graph, only)
        manager.instruments.insert(0, report)
        manager.run(graph, meter)
    return BuildResult(mechanism, graph, made_by, report)


# ------------------------------------------------------------------------------------------------
# the public API (re-exported by the package: calcgraph.load, calcgraph.build, ...)

Model = BuildResult | CalculatingGraph
"""What the functions below take as a model: what :func:`build` or :func:`open` returned, or a
calculating graph itself."""


def _graph(model: Model) -> CalculatingGraph:
    if isinstance(model, BuildResult):
        return model.graph
    if isinstance(model, CalculatingGraph):
        return model
    raise TypeError(f"expected what calcgraph.build or calcgraph.open returned, not {type(model).__name__}")


def load(path: str | Path, symbolic: str | None = None, base: str | None = None,
         constraints: str | Path | None = None) -> Mechanism | CalculatingGraph:
    """The mechanism of a TOML or URDF file, checked (an InputError names the file, element and
    key), or a .poly file's system; ``symbolic`` (``"inertial"`` or ``"all"``) makes numbers of that
    kind symbols, ``base`` ("fixed" or "floating", Pinocchio's free-flyer) overrides the file's, and
    ``constraints`` gives a URDF its ``[[loop]]`` and ``[[contact]]`` tables. A name such as
    ``"paper_6dof"``, where no such file is, is the bundled example (:mod:`calcgraph.bundled`)."""
    if is_system_file(path):
        load_source(path, symbolic, base, constraints)  # refused: a system declares its parameters, has no base
        return load_system(find(path, "system"))
    mechanism = load_mechanism(find(path), base, constraints)
    return make_symbolic(mechanism, symbolic) if symbolic else mechanism


def from_pinocchio_q(mech: Mechanism, q):
    """calcgraph's q from Pinocchio's configuration of the same mechanism (a continuous joint's
    (cos θ, sin θ) as its angle θ; rows of an N×nq array each): :mod:`compiler.configuration`."""
    from calcgraph.compiler.configuration import from_pinocchio

    return from_pinocchio(mech, q)


def to_pinocchio_q(mech: Mechanism, q):
    """Pinocchio's configuration from calcgraph's q (the inverse of :func:`from_pinocchio_q`)."""
    from calcgraph.compiler.configuration import to_pinocchio

    return to_pinocchio(mech, q)


def open(path: str | Path) -> BuildResult:  # noqa: A001 - calcgraph.open, as the CLI takes a .db
    """The model stored by :func:`save` (or ``calcgraph build --save``) in the database ``path``,
    checked, as :func:`build` returns it: its form, the pipeline that made it, and the report of
    every stage that made it, then the stage "loaded"."""
    if not is_model_file(path):
        raise InputError("a stored model is a .db file", file=str(path))
    return build(path)


def evaluate(model: Model, q, params: dict[str, float] | None = None, **inputs) -> dict[str, "object"]:
    """The model's outputs as numpy arrays at the configuration ``q`` (n values) or at each row
    of ``q`` (N×n): ``{"H": (n, n), "C": (n, n, n), "hG": (n,)}`` for one configuration of the closed
    form (with a leading N for N rows; C[i, k, l] = C^(i+1)_(k+1)(l+1)), other forms' outputs by
    their names (:func:`calcgraph.compiler.evaluate.model_arrays`); ``qd``, ``qdd``, ``tau``, ``sigma`` as
    keywords where the form needs them, ``params`` the values of a symbolic model's parameters."""
    import numpy as np

    from calcgraph.compiler.evaluate import model_arrays

    from .codes import check_whole_arrays

    graph = _graph(model)
    n = graph.nq
    Q = np.asarray(q, dtype=float)
    if Q.ndim not in (1, 2) or Q.shape[-1] != n:
        raise InputError(f"q has the shape {Q.shape}; the model has {n} coordinates: give n values or "
                         f"an N×{n} array", file="q")
    check_whole_arrays(graph, "model")
    arrays = model_arrays(graph, np.atleast_2d(Q), params, **inputs)
    return arrays if Q.ndim == 2 else {k: v[0] for k, v in arrays.items()}


def emit(model: Model, targets: str | Sequence[str] = "c", directory: str | Path | None = None
         ) -> dict[str, str] | list[Path]:
    """The model as code: ``targets`` among c (NAME.h, NAME.c), python (NAME.py), numpy
    (NAME_batch.py) and text. Without ``directory``, file name → text; with it, the files written
    into that existing directory, all or none, as ``calcgraph emit`` writes them (a file there
    of another mechanism, or not written by calcgraph, is not replaced), and their paths."""
    from .targets import TARGETS, emit_files, write_targets

    names = [targets] if isinstance(targets, str) else list(targets)
    unknown = [t for t in names if t not in TARGETS]
    if unknown:
        raise InputError(f"unknown target '{unknown[0]}' (known: {', '.join(sorted(TARGETS))})", file="targets")
    graph = _graph(model)
    return emit_files(graph, names) if directory is None else write_targets(graph, names, directory)


def save(model: Model, path: str | Path, option: str | None = None) -> Path:
    """Store the model in the SQLite database ``path`` (the paper's EMOC schema,
    :mod:`calcgraph.compiler.store`), with how it was made (the pipeline and the report of every
    stage, for what :func:`build` or :func:`open` returned), written to a temporary file and
    renamed: an existing regular file is replaced, anything else (a link, a device, a directory)
    is refused. ``option`` names the command-line option that gave ``path`` in errors."""
    from calcgraph.compiler import store

    from .io import check_target

    target = Path(path)
    if not target.parent.is_dir():
        raise InputError(f"the directory {target.parent} does not exist", file=str(target), option=option)
    check_target(target, option)
    try:
        store.save(_graph(model), target, history_of(model) if isinstance(model, BuildResult) else None)
    except (OSError, sqlite3.Error) as exc:
        raise InputError(f"cannot write the database: {getattr(exc, 'strerror', None) or exc}",
                         file=str(target), option=option) from None
    return target


def report(result: BuildResult, format: str = "text") -> str:
    """What ``calcgraph build`` prints of ``result``: the stage table in the style of Table II
    (each pass's mult, add, sin, cos, div where the model divides, and seconds, and the notes), or with ``format="json"`` the
    same stages as JSON."""
    import json

    if format == "json":
        doc = {"mechanism": result.name, "form": form_of(result.graph), "pipeline": str(result.pipeline),
               "stages": [s.as_dict() for s in result.report.stages]}
        return json.dumps(doc, indent=2)
    if format != "text":
        raise InputError(f"unknown report format '{format}' (text or json)", file="format")
    stages = result.report.stages
    width = max(len("stage"), *(len(s.name) for s in stages))
    sub = any(s.subgraph is not None for s in stages)
    split = any(s.per_parameter_set is not None for s in stages)
    div = any(s.count.div for s in stages)  # a div column only where the model divides
    d_head = f" {'div':>4}" if div else ""
    head = f"{'stage':<{width}}  {'mult':>7} {'add':>7} {'sin':>4} {'cos':>4}{d_head} {'seconds':>8}"
    if split:
        head += f"   {'per θ mult':>10} {'add':>6}"
    if sub:
        head += f"   {'subgraph mult':>13} {'add':>6}"
    lines = [f"{result.name}: pipeline {str(result.pipeline) or '(none)'}"]
    if split:
        lines.append("(symbolic: mult, add, sin, cos per configuration; 'per θ' once per parameter set)")
    lines.append(head)
    for s in stages:
        c = s.count
        d = f" {c.div:>4}" if div else ""
        line = f"{s.name:<{width}}  {c.mult:>7} {c.add:>7} {c.sin:>4} {c.cos:>4}{d} {s.seconds:>8.3f}"
        if split:
            k = s.per_parameter_set
            line += f"   {k.mult:>10} {k.add:>6}" if k is not None else f"   {'':>10} {'':>6}"
        if s.subgraph is not None:
            line += f"   {s.subgraph.mult:>13} {s.subgraph.add:>6}"
        lines.append(line.rstrip())
    lines.append(f"{'total':<{width}}  {'':>7} {'':>7} {'':>4} {'':>4}{' ' * len(d_head)} {result.report.seconds:>8.3f}")
    lines += [f"note: {n}" for n in result.report.notes]
    return "\n".join(lines)
