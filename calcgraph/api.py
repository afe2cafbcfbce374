"""The library entry points the CLI uses: load a mechanism, form it, run a pipeline."""

from __future__ import annotations

import os
import sqlite3
import time
from pathlib import Path
from typing import Sequence

import attrs

from calcgraph.compiler.budget import Budget, Meter, watched
from calcgraph.compiler.errors import InputError
from calcgraph.compiler.forms import DEFAULT_FORM, form_model, form_of, get_form
from calcgraph.compiler.graph import CalculatingGraph
from calcgraph.compiler.instruments import Invariants, StageReport, Verify
from calcgraph.compiler.mechanism import Mechanism, load_mechanism, make_symbolic
from calcgraph.compiler.pipeline import (PassManager, Pipeline, parse_pipeline, pipeline_from_toml,
                                         pipeline_text_from_toml)

DEFAULT_PIPELINE = "zero-one"
RECURSIVE_PIPELINE = "recursive"
"""The default pipeline of the forms other than closed (``calcgraph/pipelines/recursive.toml``)."""


def default_pipeline(form: str | None) -> str:
    """The pipeline a mechanism gets when none is given: zero-one for the closed form, the
    ``recursive`` pipeline for the recursive forms."""
    return DEFAULT_PIPELINE if (form or DEFAULT_FORM) == DEFAULT_FORM else RECURSIVE_PIPELINE


def named_pipelines() -> dict[str, str]:
    """The named pipelines shipped with calcgraph (package data ``calcgraph/pipelines/*.toml``):
    name → the file's text."""
    from importlib import resources

    found: dict[str, str] = {}
    for entry in sorted(resources.files("calcgraph.pipelines").iterdir(), key=lambda e: e.name):
        if entry.name.endswith(".toml") and entry.is_file():
            found[entry.name[:-5]] = entry.read_text(encoding="utf-8")
    return found


def _looks_like_file(text: str) -> bool:
    return text.endswith(".toml") or "/" in text or (os.sep != "/" and os.sep in text)


def resolve_pipeline(text: str | None) -> Pipeline:
    """A pipeline from its name (``paper``, ``best``, ``large``, ...: looked up first), from a TOML
    file (a path with a directory part or a ``.toml`` suffix), or from a one-line spec."""
    if text is None:
        return parse_pipeline(DEFAULT_PIPELINE)
    named = named_pipelines()
    if text in named:
        return pipeline_text_from_toml(named[text], f"pipeline '{text}'")
    if _looks_like_file(text):
        path = Path(text)
        if not path.is_file():
            raise InputError("no such pipeline file", file=text)
        return pipeline_from_toml(path)
    return parse_pipeline(text, where="--pipeline")


load_pipeline = resolve_pipeline


@attrs.frozen
class BuildResult:
    mechanism: Mechanism | None
    """None for a model read from its database (a ``.db`` file)."""
    graph: CalculatingGraph
    pipeline: Pipeline
    report: StageReport

    @property
    def name(self) -> str:
        return self.mechanism.name if self.mechanism is not None else model_name(self.graph)


def is_model_file(path: object) -> bool:
    """A stored model (``.db``, see :mod:`compiler.store`) rather than a mechanism description."""
    return isinstance(path, (str, Path)) and str(path).endswith(".db")


def model_name(graph: CalculatingGraph) -> str:
    return str(graph.meta.get("mechanism") or graph.name or "model")


def load_model(path: str | Path) -> CalculatingGraph:
    """The calculating graph stored in ``path`` by ``calcgraph build --save``, checked."""
    from calcgraph.compiler import store
    from calcgraph.compiler.errors import GraphError

    if not Path(path).is_file():
        raise InputError("no such model database", file=str(path))
    try:
        graph = store.load(path)
        graph.verify()
    except store.SchemaError as exc:
        raise InputError(f"model database of another version: {exc}", file=str(path)) from None
    except (sqlite3.Error, KeyError, ValueError, TypeError, GraphError) as exc:
        raise InputError(f"not a calcgraph model database ({exc})", file=str(path)) from None
    return graph


def restrict(graph: CalculatingGraph, codes: Sequence[str]) -> None:
    """Make the quantities ``codes`` the model's only outputs and drop what they do not need."""
    from calcgraph.compiler.graph import VarType

    from .query import check_codes

    codes = check_codes(graph, dict.fromkeys(codes), "--only")
    if not codes:
        raise InputError("expected one or more variable codes, such as H_4_4", file="--only")
    for c in codes:
        if graph[c].type != VarType.FORMULA:
            raise InputError(f"'{c}' is a basic quantity, not computed by a formula", file="--only")
    graph.outputs = list(codes)
    graph.prune()


def dof(result: BuildResult) -> int:
    """The number of generalized coordinates of the model."""
    if result.mechanism is not None:
        return result.mechanism.n
    return int(result.graph.meta.get("dof", len(result.graph.coordinates())))  # type: ignore[arg-type]


def load_source(mech: Mechanism | str | Path, symbolic: str | None = None) -> Mechanism | Path:
    """What :func:`build` forms: a stored model's path as it is, or the mechanism (read from its
    file), with ``symbolic`` (``"inertial"`` or ``"all"``, :func:`compiler.mechanism.make_symbolic`)
    its numbers of that kind made symbols."""
    if is_model_file(mech):
        if symbolic:
            raise InputError("--symbolic applies to a mechanism file; a stored model keeps the "
                             "parameters it was formed with", file=str(mech))
        return Path(mech)  # type: ignore[arg-type]
    mechanism = mech if isinstance(mech, Mechanism) else load_mechanism(mech)
    return make_symbolic(mechanism, symbolic) if symbolic else mechanism


def build(mech: Mechanism | str | Path, pipeline: Pipeline | str | None = None, *,
          form: str | None = None, verify: bool = False, instruments: Sequence[object] = (),
          budget: Budget | None = None, symbolic: str | None = None,
          only: Sequence[str] | None = None) -> BuildResult:
    """Form the model of ``mech`` by ``form`` (default: closed; see :mod:`compiler.forms`) and run
    ``pipeline`` on it, recording every stage. ``mech`` may also be a stored model (a ``.db``
    file): then the pipeline continues from it, and ``form``, if given, must be the stored one.
    ``budget`` overrides the limits it sets of the pipeline's budget (see
    :mod:`calcgraph.compiler.budget`); the budget covers forming and the passes. ``symbolic``
    makes the mechanism's numbers of that kind symbols (see :func:`load_source`). With ``only``
    (variable codes), those quantities are the model's outputs, and the rest is dropped before
    the pipeline runs: the analytical expression of a desired quantity (section 2.2.3)."""
    mech = load_source(mech, symbolic)
    if form is not None:
        get_form(form)  # an unknown form is refused before anything runs
    if pipeline is None and is_model_file(mech):
        pipeline = Pipeline(())  # a stored model is used as it is, unless a pipeline is given
    elif pipeline is None:
        pipeline = default_pipeline(form)
    if not isinstance(pipeline, Pipeline):
        pipeline = resolve_pipeline(pipeline)
    ins: list[object] = []
    if verify:
        ins += [Invariants(), Verify()]
    ins += list(instruments)
    manager = PassManager(pipeline, ins, budget)
    # the budget covers forming too: the watchdog stops a model too large to form (exit 2)
    with watched(Meter(manager.budget)) as meter:
        t0 = time.perf_counter()
        if is_model_file(mech):
            graph = load_model(mech)  # type: ignore[arg-type]
            if form is not None and form != form_of(graph):
                raise InputError(f"the model in {mech} is of the form '{form_of(graph)}', not '{form}'",
                                 file="--form")
            mechanism = None
            report = StageReport("loaded", time.perf_counter() - t0)
        else:
            mechanism = mech if isinstance(mech, Mechanism) else load_mechanism(mech)
            t0 = time.perf_counter()
            graph = form_model(mechanism, form or DEFAULT_FORM)
            report = StageReport("formed", time.perf_counter() - t0)
        if only is not None:
            restrict(graph, only)
        manager.instruments.insert(0, report)
        manager.run(graph, meter)
    return BuildResult(mechanism, graph, pipeline, report)
