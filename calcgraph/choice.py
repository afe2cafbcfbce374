"""Every function from the form and pipeline that make it cheapest, measured: what ``calcgraph emit``
does without ``--form`` (issue 27).

The candidates are built in two rounds, within one generation budget:

1. the recursive forms, each under its default pipeline (seconds): ``closed-links`` (H, C, h^G in
   link frames), ``tau``, ``inertia``, ``gravity``, ``fd``, ``fd-crba``, ``minv`` and ``coriolis``,
   and, for loops and contacts, ``fd-constrained``: those that model the mechanism (a floating base
   has no closed form; a closed chain no ``closed-links``, and its forward dynamics is
   ``fd-constrained``);
   and, for each derivative function asked for by ``--functions`` (open trees only), the
   derivative forms that give it: ``tau-derivatives``; ``fd-implicit-derivatives``,
   ``fd-crba-derivatives`` and ``fd-derivatives`` for ``fd_derivatives``; ``gravity-``,
   ``inertia-`` and ``coriolis-derivatives``; with ``--functions``, the forms whose outputs are
   the arrays of a function asked for are built first, the others while the budget lasts;
2. unless ``quick``, while the budget lasts: the closed form under the ``auto`` pipeline (its
   passes stop within what is left and keep the cheapest model seen), then closed-links under
   ``scale``.

Each function then comes from the candidate that gives it cheapest (weighted as
:func:`calcgraph.targets.weighted` weighs: a sine or cosine as four operations, a division as
four). A candidate that the budget stopped before it had a model, or that failed, is left out and
said so. The choice (every candidate's cost for every function) goes into the header of the
emitted code.
"""

from __future__ import annotations

import time
from typing import Callable, Sequence

import attrs

from calcgraph.backends import FUNCTIONS, CodePrinter
from calcgraph.compiler.budget import Budget, BudgetExceeded
from calcgraph.compiler.errors import CalcgraphError
from calcgraph.compiler.forms import FORMS
from calcgraph.compiler.graph import CalculatingGraph
from calcgraph.compiler.instruments import Progress as ProgressLine
from calcgraph.compiler.mechanism import Mechanism

from .api import build, default_pipeline, load_source
from .targets import Plan, weighted

DEFAULT_FUNCTIONS = ("model", "tau", "inertia", "gravity", "coriolis", "closure", "fd", "fd_constrained", "minv")
"""The functions emitted by default: derivatives, the regressor and the rest only when asked."""

QUICK = ("closed-links", "tau", "inertia", "gravity", "fd", "fd-crba", "minv", "fd-constrained", "coriolis")
"""Round 1: the recursive forms, each under its default pipeline; coriolis, the dearest to reduce
(tens of seconds for a floating quadruped), last, so that it spends what the others leave."""

DERIVATIVES = {"tau_derivatives": ("tau-derivatives",),
               "fd_derivatives": ("fd-implicit-derivatives", "fd-crba-derivatives", "fd-derivatives"),
               "gravity_derivatives": ("gravity-derivatives",), "inertia_derivatives": ("inertia-derivatives",),
               "coriolis_derivatives": ("coriolis-derivatives",)}
"""The derivative forms that are candidates for each derivative function, when it is asked for
(cheapest to form first: the articulated-body route of an arm takes longest, the budget may stop it)."""

SEARCH = (("closed", "auto"), ("closed-links", "scale"))
"""Round 2: (form, pipeline), in order, while the budget lasts."""

OPEN_ONLY = ("closed-links", "fd", "fd-crba", "minv")
"""The forms of open chains and trees only (a closed chain's forward dynamics is fd-constrained)."""

DEFAULT_SECONDS = 60.0
"""The generation budget of the whole choice, ``--budget``'s default."""


@attrs.frozen
class Candidate:
    """One form built under one pipeline: its graph (None if it was not built) and why not."""

    form: str
    pipeline: str
    graph: CalculatingGraph | None
    seconds: float
    reason: str = ""

    @property
    def label(self) -> str:
        return f"{self.form} ({self.pipeline})"


Progress = Callable[[str], None]


def applies(form: str, mech: Mechanism) -> bool:
    """Whether the form models ``mech`` (a floating base, a closed chain)."""
    f = FORMS.get(form)
    if f is None or (mech.floating and not f.floating):
        return False
    if form == "fd-constrained":
        return bool(mech.loops)
    if f.base is not None and mech.loops:  # a transformation: its derivatives are of open trees
        return False
    return not (mech.loops and form in OPEN_ONLY)


def _build(source: Mechanism, form: str, pipeline: str | None, budget: Budget | None,
           progress: Progress | None) -> Candidate:
    t0 = time.perf_counter()
    label = f"{form} ({pipeline or default_pipeline(form, source.floating)})"
    instruments = []
    if progress is not None:
        progress(f"{label}: forming")
        instruments.append(ProgressLine(progress, label))
    try:
        result = build(source, pipeline, form=form, budget=budget, instruments=instruments)
    except BudgetExceeded as exc:
        return Candidate(form, pipeline or "default", None, time.perf_counter() - t0, f"stopped ({exc})")
    except CalcgraphError as exc:
        return Candidate(form, pipeline or "default", None, time.perf_counter() - t0, str(exc))
    return Candidate(form, pipeline or default_pipeline(form, source.floating), result.graph,
                     time.perf_counter() - t0)


def candidates(mechanism, *, seconds: float = DEFAULT_SECONDS, quick: bool = False,
               memory: int | None = None, symbolic: str | None = None, base: str | None = None,
               constraints: str | None = None, progress: Progress | None = None,
               functions: Sequence[str] = ()) -> list[Candidate]:
    """The candidates of both rounds for the mechanism (a path or a :class:`Mechanism`; a URDF's
    loops and contacts from ``constraints``; the derivative forms of the derivative ``functions``),
    within ``seconds`` in all (and ``memory`` per build)."""
    source = load_source(mechanism, symbolic, base, constraints)
    if not isinstance(source, Mechanism):
        raise CalcgraphError("the choice of forms needs a mechanism, not a stored model (it is formed "
                             "already): give --form")
    start = time.perf_counter()
    left = lambda: seconds - (time.perf_counter() - start)  # noqa: E731
    out = []
    derived = [form for f in functions for form in DERIVATIVES.get(f, ())]
    arrays = {a for f in functions for a in FUNCTIONS[f].arrays}
    forms = list(dict.fromkeys([*QUICK, *derived]))
    for form in sorted(forms, key=lambda f: not set(FORMS[f].gives) & arrays):  # the asked-for first
        if applies(form, source):
            if left() <= 0:
                out.append(Candidate(form, "default", None, 0.0, "the budget was spent before it"))
                continue
            out.append(_build(source, form, None, Budget(max(left(), 1.0), memory), progress))
    for form, pipeline in () if quick else SEARCH:
        if not applies(form, source):
            continue
        if left() <= 1.0:
            out.append(Candidate(form, pipeline, None, 0.0, "the budget was spent before it"))
            continue
        out.append(_build(source, form, pipeline, Budget(left(), memory), progress))
    return out


def choose(cands: Sequence[Candidate], functions: Sequence[str] | None = None
           ) -> tuple[Plan, dict[str, list[tuple[str, str]]]]:
    """Each function (default: :data:`DEFAULT_FUNCTIONS` that some candidate gives) with the graph
    that gives it cheapest, and for each function every candidate's cost, cheapest first: (label,
    cost text)."""
    built = [(c, CodePrinter(c.graph)) for c in cands if c.graph is not None]
    wanted = list(functions) if functions is not None else [
        f for f in DEFAULT_FUNCTIONS if any(p.how(f) is not None for _, p in built)]
    plan: Plan = []
    costs: dict[str, list[tuple[str, str]]] = {}
    for f in wanted:
        able = [(c, p) for c, p in built if p.how(f) is not None]
        if not able:
            continue
        ranked = sorted(able, key=lambda cp: weighted(cp[1], f))
        plan.append((ranked[0][0].graph, f))  # type: ignore[arg-type]
        costs[f] = [(c.label, str(p.cost(f))) for c, p in ranked]
    return plan, costs


def describe(plan: Plan, cands: Sequence[Candidate], costs: dict[str, list[tuple[str, str]]]) -> None:
    """Record on each winning graph (``meta["choice"]``) the line that the emitted header prints
    for each of its functions: which candidate won, and what every candidate cost."""
    label = {id(c.graph): c.label for c in cands if c.graph is not None}
    for graph, f in plan:
        if f not in costs:
            continue
        others = "; ".join(f"{lab} {cost}" for lab, cost in costs[f][1:])
        note = f"chosen: {label[id(graph)]}" + (f"; the others: {others}" if others else "")
        graph.meta.setdefault("choice", {})[f] = note  # type: ignore[union-attr]
    skipped = [f"{c.label}: {c.reason}" for c in cands if c.graph is None]
    if skipped and plan:
        plan[0][0].meta["choice_skipped"] = skipped
