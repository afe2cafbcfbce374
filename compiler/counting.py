"""Operation counting, as the paper counts (ERRATA.md, "How the paper counts operations").

* Every binary multiplication counts 1; a factor X² counts 1 (X·X).
* A coefficient other than ±1 costs one multiplication; a pure constant addend costs none.
* A formula of k addends costs k−1 additions (subtractions included, angle sums included).
* Negation, copies and a coefficient of ±1 are free.
* Sines and cosines are counted apart, and so are divisions: a reciprocal 1/x counts one ``div``
  (and a model without one counts and prints as before divisions came).

Only the variables the outputs need in the model as it stands are counted; a variable that holds an
analytical expression is counted by it, term by term.

In symbolic modelling the cost has two parts (:func:`count_parts`): what is computed once per
parameter set (the variables that depend on parameters without a value and on no coordinate) and
what is computed at every configuration (the rest).
"""

from __future__ import annotations

from typing import Iterable

import attrs

from .graph import Addend, CalculatingGraph, Func, VarType


DIV_WEIGHT = 4
"""A division weighs this many operations where costs are weighed against each other (as a sine
or a cosine does: ``substitute``, and ``emit``'s choice of the cheapest form of a function)."""


@attrs.frozen
class OpCount:
    mult: int = 0
    add: int = 0
    sin: int = 0
    cos: int = 0
    div: int = 0

    def __add__(self, other: "OpCount") -> "OpCount":
        return OpCount(self.mult + other.mult, self.add + other.add, self.sin + other.sin, self.cos + other.cos,
                       self.div + other.div)

    @property
    def total(self) -> int:
        return self.mult + self.add

    @property
    def cost(self) -> int:
        """mult + add + sin + cos + div: the one number a table of models is sorted by."""
        return self.mult + self.add + self.sin + self.cos + self.div

    def weighted(self, trig: int, div: int = DIV_WEIGHT) -> int:
        """mult + add, with each sine and cosine weighing ``trig`` and each division ``div``."""
        return self.mult + self.add + trig * (self.sin + self.cos) + div * self.div

    def as_dict(self) -> dict[str, int]:
        """mult, add, sin, cos, and div where there are divisions (a model without any has the
        keys it had before divisions came)."""
        d = attrs.asdict(self)
        if not self.div:
            del d["div"]
        return d

    def __str__(self) -> str:
        text = f"{self.mult} mult / {self.add} add / {self.sin} sin / {self.cos} cos"
        return text + (f" / {self.div} div" if self.div else "")

    @classmethod
    def of(cls, d: "dict[str, int]") -> "OpCount":
        """The count of :meth:`as_dict` (``div`` 0 where it is not there)."""
        return cls(d["mult"], d["add"], d["sin"], d["cos"], d.get("div", 0))


def sum_mults(degrees: int, terms: int, scaled: int) -> int:
    """The paper's multiplications of ``terms`` non-constant addends K·Π X_j^E_j whose degrees
    d = Σ E_j add up to ``degrees``, ``scaled`` of them with K ≠ ±1: Σ (d − 1) + ``scaled``. The one
    counting rule; :func:`term_mults` is it for one addend, :meth:`compiler.poly.Poly.cost` for
    an analytical expression, and the optimiser (``calcgraph.passes.polyopt``) counts by
    :func:`term_mults`."""
    return degrees - terms + scaled


def term_mults(coef: object, degree: int) -> int:
    """The multiplications of one addend K·Π X_j^E_j of degree d = Σ E_j (:func:`sum_mults`): d − 1,
    plus one for K ≠ ±1; none for a constant (d = 0)."""
    if degree == 0:
        return 0
    return sum_mults(degree, 1, 0 if coef == 1 or coef == -1 else 1)


def addend_mults(a: Addend) -> int:
    """Binary multiplications of K·Π X^E: degree − 1, plus one for K ≠ ±1 (none for a constant)."""
    return term_mults(a.coef, a.degree)


def formula_count(addends: Iterable[Addend]) -> tuple[int, int]:
    """(mult, add) of one formula."""
    mult = 0
    n = 0
    for a in addends:
        n += 1
        mult += addend_mults(a)
    return mult, max(n - 1, 0)


def variable_count(graph: CalculatingGraph, code: str) -> OpCount:
    var = graph[code]
    if code in graph.analytic:
        m, a = graph.analytic[code].cost()
        return OpCount(m, a)
    if var.func is Func.SIN:
        return OpCount(sin=1)
    if var.func is Func.COS:
        return OpCount(cos=1)
    if var.func is Func.RECIPROCAL:
        return OpCount(div=1)
    if var.type == VarType.FORMULA:
        m, a = formula_count(var.formula)
        return OpCount(m, a)
    return OpCount()


def count(graph: CalculatingGraph, codes: Iterable[str] | None = None) -> OpCount:
    """The cost of computing every output (or of the variables ``codes``)."""
    total = OpCount()
    for code in graph.live() if codes is None else codes:
        total = total + variable_count(graph, code)
    return total


def parameter_set_variables(graph: CalculatingGraph, codes: Iterable[str] | None = None) -> set[str]:
    """The variables (among ``codes``, default all) computed once per parameter set: the
    parameters without a value, and every variable that depends on one of them and on no
    coordinate (type 2; a reciprocal is of what its divisor is of). Variables of numbers alone are
    not among them: numeric-symbolic modelling folds them (``zero-one``)."""
    state: dict[str, int] = {}  # 0: numbers alone, 1: parameters (and numbers), 2: a coordinate
    for code in graph.in_level_order():
        var = graph[code]
        if var.type == VarType.COORDINATE and not var.is_reciprocal:
            state[code] = 2
        elif var.type == VarType.PARAMETER and var.value is None:
            state[code] = 1
        else:
            state[code] = max((state[d] for d in graph.dependencies(code)), default=0)
    wanted = state if codes is None else codes
    return {c for c in wanted if state[c] == 1}


def count_parts(graph: CalculatingGraph) -> tuple[OpCount, OpCount]:
    """(per configuration, per parameter set): the cost of computing every output, split into
    what depends on the configuration and what is computed once per parameter set (see
    :func:`parameter_set_variables`). For a numeric model the second part is zero."""
    live = graph.live()
    once = parameter_set_variables(graph, live)
    return count(graph, live - once), count(graph, once)
