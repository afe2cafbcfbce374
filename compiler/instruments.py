"""Instruments that run between passes: op counts, wall time, invariants and verification.

The :class:`PassManager` calls ``before_pass(pass, graph)`` and
``after_pass(pass, graph, result, seconds)`` on each instrument (``seconds`` is the pass's own wall
time, measured around ``run`` alone). Passes never measure themselves.
"""

from __future__ import annotations

from typing import Any, Sequence

import attrs
import numpy as np

from .counting import OpCount, count, count_parts
from .errors import GraphError, VerificationError
from .evaluate import NAMES, Evaluator, free_parameters, input_size
from .graph import INPUTS, CalculatingGraph, VarType


@attrs.frozen
class Stage:
    """One row of a report: the model after a pass (or as formed). While a subgraph is selected,
    ``subgraph`` is the cost of computing its starting set alone (Table II's subgraph rows)."""

    name: str
    count: OpCount
    seconds: float
    subgraph: OpCount | None = None
    per_parameter_set: OpCount | None = None
    """For a model with parameters without a value: the cost computed once per parameter set;
    ``count`` is then the cost per configuration (see :func:`compiler.counting.count_parts`)."""

    def as_dict(self) -> dict[str, Any]:
        d = {"name": self.name, **self.count.as_dict(), "seconds": round(self.seconds, 6)}
        if self.subgraph is not None:
            d["subgraph"] = self.subgraph.as_dict()
        if self.per_parameter_set is not None:
            d["per_parameter_set"] = self.per_parameter_set.as_dict()
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "Stage":
        """The stage :meth:`as_dict` gave (counts it does not hold are 0)."""
        def counts(c: dict[str, Any]) -> OpCount:
            return OpCount(**{f.name: int(c.get(f.name, 0)) for f in attrs.fields(OpCount)})

        sub, per = d.get("subgraph"), d.get("per_parameter_set")
        return cls(str(d["name"]), counts(d), float(d.get("seconds", 0.0)),
                   None if sub is None else counts(sub), None if per is None else counts(per))


def stage(name: str, graph: CalculatingGraph, seconds: float) -> Stage:
    """The row of the model as it stands after a pass (or as formed)."""
    if any(v.type == VarType.PARAMETER and v.value is None for v in graph.variables()):
        per_configuration, per_parameter_set = count_parts(graph)
        return Stage(name, per_configuration, seconds, subgraph_count(graph), per_parameter_set)
    return Stage(name, count(graph), seconds, subgraph_count(graph))


def subgraph_count(graph: CalculatingGraph) -> OpCount | None:
    """The cost of the selected starting set and everything it needs, or None."""
    if graph.selection is None:
        return None
    return count(graph, graph.needs(graph.selection.starting_set))


class StageReport:
    """Records the op count and time of the model after every pass (egglog-style staged rows)."""

    def __init__(self, first: str | None = "formed", first_seconds: float = 0.0):
        self.stages: list[Stage] = []
        self.notes: list[str] = []
        self.first = first
        self.first_seconds = first_seconds

    def enter_pipeline(self, graph: CalculatingGraph, pipeline: Any) -> None:
        if self.first:
            self.stages.append(stage(self.first, graph, self.first_seconds))

    def after_pass(self, p: Any, graph: CalculatingGraph, result: Any, seconds: float) -> None:
        self.stages.append(stage(str(p), graph, seconds))
        self.notes.extend(f"stage {len(self.stages) - 1}, {n}" for n in getattr(result, "notes", ()))

    def restored(self, graph: CalculatingGraph, after: str) -> None:
        """The manager went back to the model as it was after ``after`` (a spent budget)."""
        self.stages.append(Stage(f"(budget: back to after {after})", count(graph), 0.0, subgraph_count(graph)))

    def note(self, text: str) -> None:
        """A note of the pass manager (such as the passes a spent budget skipped)."""
        self.notes.append(text)

    @property
    def final(self) -> OpCount:
        return self.stages[-1].count

    @property
    def seconds(self) -> float:
        return sum(s.seconds for s in self.stages)


class Invariants:
    """Calls ``graph.verify()`` after every pass."""

    def after_pass(self, p: Any, graph: CalculatingGraph, result: Any, seconds: float) -> None:
        try:
            graph.verify()
        except GraphError as exc:
            raise GraphError(f"after pass '{p}': {exc}") from None


def random_configurations(graph: CalculatingGraph, samples: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(-np.pi, np.pi, size=(samples, graph.nq))


def random_parameters(graph: CalculatingGraph, seed: int = 0) -> dict[str, float]:
    """Random values in [0.5, 1.5) for the parameters without a value (symbols), by code."""
    rng = np.random.default_rng(seed + 1)
    return {c: float(rng.uniform(0.5, 1.5)) for c in sorted(free_parameters(graph))}


def random_inputs(graph: CalculatingGraph, samples: int, seed: int = 0) -> dict[str, np.ndarray]:
    """Random states for every kind of input the graph has: q uniform in (−π, π) (as
    :func:`random_configurations`), q̇, q̈ and Σ normal with spread 2, keyed as
    :meth:`Evaluator.values` takes them."""
    out = {"q": random_configurations(graph, samples, seed)}
    rng = np.random.default_rng(seed + 1)
    for func in INPUTS[1:]:
        if graph.inputs(func):
            out[NAMES[func]] = rng.normal(0.0, 2.0, size=(samples, input_size(graph, func)))
    return out


def compare_outputs(before: dict[str, np.ndarray], after: dict[str, np.ndarray], rtol: float
                    ) -> tuple[str, float, float] | None:
    """The first output that differs by more than ``rtol`` relative, as (code, before, after)."""
    scale = max((float(np.max(np.abs(v))) for v in before.values()), default=0.0)
    floor = max(scale, 1.0) * 1e-3
    for code, b in before.items():
        a = after.get(code)
        if a is None:
            return code, float(b[0]), float("nan")
        err = np.abs(a - b)
        lim = rtol * np.maximum(np.maximum(np.abs(a), np.abs(b)), floor)
        bad = np.nonzero(~(err <= lim))[0]
        if bad.size:
            t = int(bad[0])
            return code, float(b[t]), float(a[t])
    return None


class Verify:
    """Evaluates every output at random states (:func:`random_inputs`) before and after each pass
    and stops with an error naming the pass if any output moved by more than ``rtol``
    (relative). Parameters without a value get random values (``params`` gives them instead),
    the same for every pass."""

    def __init__(self, samples: int = 16, rtol: float = 1e-9, seed: int = 0,
                 params: dict[str, float] | None = None):
        self.samples = samples
        self.rtol = rtol
        self.seed = seed
        self.params = params
        self._before: dict[str, np.ndarray] | None = None
        self._inputs: dict[str, np.ndarray] | None = None

    def _values(self, graph: CalculatingGraph) -> dict[str, np.ndarray]:
        if self._inputs is None:
            self._inputs = random_inputs(graph, self.samples, self.seed)
        if self.params is None:  # symbolic modelling: random values of the parameters too
            self.params = random_parameters(graph, self.seed)
        return Evaluator(graph, self.params).outputs_at(**self._inputs)

    def before_pass(self, p: Any, graph: CalculatingGraph) -> None:
        if self._before is None:
            self._before = self._values(graph)

    def after_pass(self, p: Any, graph: CalculatingGraph, result: Any, seconds: float) -> None:
        after = self._values(graph)
        bad = compare_outputs(self._before or {}, after, self.rtol)
        if bad:
            code, b, a = bad
            raise VerificationError(f"pass '{p}' changed output {code}: {b!r} before, {a!r} after")
        self._before = after


def default_instruments(verify: bool = False, report: StageReport | None = None) -> Sequence[Any]:
    out: list[Any] = [report or StageReport()]
    if verify:
        out += [Invariants(), Verify()]
    return out
