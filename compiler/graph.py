"""The calculating graph (section 3 of the paper).

The nodes are the paper's *variables*: each has a ``code``, a ``type`` (0 constant, 1 mechanism
parameter, 2 an input, that is a generalised coordinate, velocity, acceleration, torque or reaction, the
sine/cosine of an angle, or the reciprocal of a variable, 3 computed by a formula), a ``value`` and a ``level``. A type-3 variable Y holds its formula, eqs. (12)-(13),

    Y = Σ_i K_i · Π_j X_j^E_j,   E_j ∈ {1, 2},

as a tuple of :class:`Addend` objects (the paper's *expadd*). The networkx graph has one edge from
each factor X_j to Y per addend, keyed by the addend's serial number and carrying the exponent: the
paper's *multiply* connection. A sine or cosine has one edge, keyed ``"arg"``, from its angle, and a
reciprocal 1/x (the one division forward dynamics needs: pivots and articulated inertias) one from
x, its *divisor*. A sine, cosine or reciprocal is a basic quantity of the analytical expressions
above it: ``expand`` stops there, and the divisor's own expression is reduced on its own.

Beside the formulas, a variable may hold a fully developed *analytical expression* in basic
quantities (the paper's *anaadd*/*anavar*), a polynomial of :mod:`compiler.poly`. While it has one,
the analytical expression is what defines the variable in the model as it stands: counting and
evaluation use it, and the formula subgraph below it is no longer needed.

A parameter (type 1) may have no value: it then stays a symbol (symbolic modelling, section 2.2.1).
"""

from __future__ import annotations

import enum
import fnmatch
from fractions import Fraction
from typing import TYPE_CHECKING, Callable, Hashable, Iterable, Iterator, Mapping, Sequence, TypeVar

import attrs
import networkx as nx

from .errors import GraphError

if TYPE_CHECKING:  # compiler.poly imports compiler.counting, which imports this module
    from .poly import Poly

ARG = "arg"
"""The edge key of the connection from an angle to its sine or cosine."""

T = TypeVar("T", bound=Hashable)


def reachable(start: Iterable[T], successors: Callable[[T], Iterable[T]]) -> set[T]:
    """``start`` and everything reached from it through ``successors``, directly or not: the one
    depth-first walk behind :meth:`CalculatingGraph.needs` (and the backends' statement order)."""
    seen: set[T] = set()
    stack = list(start)
    while stack:
        x = stack.pop()
        if x not in seen:
            seen.add(x)
            stack.extend(y for y in successors(x) if y not in seen)
    return seen


class VarType(enum.IntEnum):
    """The paper's variable types."""

    CONSTANT = 0
    PARAMETER = 1
    COORDINATE = 2
    FORMULA = 3


class Func(str, enum.Enum):
    """What a type-2 variable is: an input of the model (a generalised coordinate q_i, a velocity
    q̇_i, an acceleration q̈_i, a joint force τ_i, or a component of the closing reaction Σ of
    eq. (10)), the sine or cosine of an angle, or the reciprocal 1/x of a variable x. The value of
    an input is the name of the array it is read from."""

    COORDINATE = "q"
    VELOCITY = "qd"
    ACCELERATION = "qdd"
    TORQUE = "tau"
    REACTION = "sigma"
    SIN = "sin"
    COS = "cos"
    RECIPROCAL = "recip"

    @property
    def is_input(self) -> bool:
        return self not in UNARY

    @property
    def is_unary(self) -> bool:
        """A function of one variable, its argument (``arg``): sine, cosine or reciprocal."""
        return self in UNARY


UNARY: frozenset[Func] = frozenset({Func.SIN, Func.COS, Func.RECIPROCAL})
"""The kinds of type-2 variable that are functions of one other variable (their ``arg``)."""

INPUTS: tuple[Func, ...] = (Func.COORDINATE, Func.VELOCITY, Func.ACCELERATION, Func.TORQUE, Func.REACTION)
"""The kinds of input, in the order the emitted functions take them."""


def _factors(value: Iterable[tuple[str, int]]) -> tuple[tuple[str, int], ...]:
    return tuple(sorted((str(c), int(e)) for c, e in value))


def _fraction(x: object) -> Fraction:
    return x if type(x) is Fraction else Fraction(x)  # type: ignore[arg-type,return-value]


@attrs.frozen
class Addend:
    """One addend K·Π X_j^E_j of a formula (eq. (13)): a coefficient and (code, exponent) factors.

    The factors are kept sorted by code, so that equal addends compare equal.
    """

    coef: Fraction = attrs.field(converter=_fraction)
    factors: tuple[tuple[str, int], ...] = attrs.field(default=(), converter=_factors)

    @property
    def degree(self) -> int:
        return sum(e for _, e in self.factors)


@attrs.frozen
class Variable:
    """A node of the calculating graph.

    ``func``/``arg``/``index`` describe type-2 variables: an input (``func`` = q, qd, qdd, tau or
    sigma, ``index`` its joint, or its component of Σ, 0-based), the sine/cosine of the angle
    variable ``arg``, or the reciprocal of the variable ``arg``. Only coordinates are angles: a
    sine or cosine is never taken of another input.
    """

    code: str
    type: VarType
    value: Fraction | None = None
    level: int = 0
    formula: tuple[Addend, ...] = ()
    func: Func | None = None
    arg: str | None = None
    index: int | None = None

    @property
    def is_basic(self) -> bool:
        """Types 0-2 are inputs of the model, not computed by a formula."""
        return self.type != VarType.FORMULA

    @property
    def is_trig(self) -> bool:
        return self.func in (Func.SIN, Func.COS)

    @property
    def is_reciprocal(self) -> bool:
        return self.func is Func.RECIPROCAL

    @property
    def is_input(self) -> bool:
        """An input of the model (q, q̇, q̈, τ or Σ), read from its array."""
        return self.func is not None and self.func.is_input


@attrs.frozen
class Selection:
    """A chosen subgraph (the paper's *graph choice*): its starting set and all its quantities,
    and the graph as it was when the subgraph was chosen (``substitute`` may return to it)."""

    starting_set: tuple[str, ...]
    members: frozenset[str]
    before: "CalculatingGraph | None" = attrs.field(default=None, eq=False, repr=False)


class CalculatingGraph:
    """The calculating graph: variables, their formulas, outputs, and analytical expressions.

    The networkx ``MultiDiGraph`` is kept inside; use the methods here to change the graph so that
    the multiply connections always match the formulas. Every mutating method leaves the graph
    consistent except for the levels, which are recomputed on demand.
    """

    def __init__(self, name: str = "") -> None:
        self.name = name
        self._g = nx.MultiDiGraph()
        self.outputs: list[str] = []
        self.analytic: dict[str, Poly] = {}
        self.selection: Selection | None = None
        self.meta: dict[str, object] = {}
        self._levels_ok = False
        self._serial = 0

    # ------------------------------------------------------------------ access
    def __contains__(self, code: object) -> bool:
        return code in self._g

    def __getitem__(self, code: str) -> Variable:
        try:
            return self._g.nodes[code]["var"]
        except KeyError:
            raise KeyError(f"no variable '{code}' in the calculating graph") from None

    def __len__(self) -> int:
        return self._g.number_of_nodes()

    def __iter__(self) -> Iterator[str]:
        return iter(self._g.nodes)

    def variables(self) -> Iterator[Variable]:
        for _, data in self._g.nodes(data="var"):
            yield data

    @property
    def nx(self) -> nx.MultiDiGraph:
        """The networkx graph itself, read-only by convention."""
        return self._g

    def users(self, code: str) -> set[str]:
        """The variables whose formula has ``code`` as a factor (or as the angle of a sine/cosine,
        or as the divisor of a reciprocal)."""
        return set(self._g.successors(code))

    def multiply_edges(self, code: str) -> list[tuple[str, str, object, int | None]]:
        """The in-edges of ``code``: (factor, code, serial number or "arg", exponent)."""
        return [(u, v, k, d.get("exponent")) for u, v, k, d in self._g.in_edges(code, keys=True, data=True)]

    def fresh(self, prefix: str) -> str:
        """A new unused code ``prefix_N``."""
        while True:
            self._serial += 1
            code = f"{prefix}_{self._serial}"
            if code not in self._g:
                return code

    @property
    def nq(self) -> int:
        """The length of the configuration q (``meta["nq"]``; a graph without it has one coordinate
        per degree of freedom)."""
        return int(self.meta.get("nq", self.meta.get("dof", len(self.coordinates()))))  # type: ignore[call-overload]

    @property
    def nv(self) -> int:
        """The length of the velocity v, the acceleration and τ (``meta["nv"]``, or as :attr:`nq`):
        nq − 1 for a floating base, whose orientation is a unit quaternion."""
        return int(self.meta.get("nv", self.meta.get("dof", len(self.coordinates()))))  # type: ignore[call-overload]

    def coordinates(self) -> list[str]:
        """The generalised coordinates in joint order."""
        return self.inputs(Func.COORDINATE)

    def inputs(self, func: Func | None = None) -> list[str]:
        """The inputs of kind ``func`` in index order (every input, kind by kind, without it)."""
        kinds = INPUTS if func is None else (Func(func),)
        found = [v for v in self.variables() if v.func in kinds]
        return [v.code for v in sorted(found, key=lambda v: (kinds.index(v.func), v.index))]

    def input_kinds(self, codes: Iterable[str] | None = None) -> list[Func]:
        """The kinds of input among ``codes`` (default: the variables the outputs need), in the
        order of :data:`INPUTS`."""
        present = {self[c].func for c in (self.live() if codes is None else codes) if self[c].is_input}
        return [f for f in INPUTS if f in present]

    def divisors(self, codes: Iterable[str] | None = None) -> list[str]:
        """The computed quantities (type 3) whose reciprocals the outputs (or the variables
        ``codes``) need, sorted: beside the outputs, the ends of the expressions of the model."""
        live = self.live(codes)
        return sorted({v.arg for v in map(self.__getitem__, live) if v.is_reciprocal  # type: ignore[misc]
                       and self[v.arg].type == VarType.FORMULA})

    def dependencies(self, code: str) -> set[str]:
        """What ``code`` is computed from in the model as it stands: the basic quantities of its
        analytical expression if it has one, else its formula's factors (or its angle, or its
        divisor)."""
        if code in self.analytic:
            return set(self.analytic[code].variables())
        return set(self._g.predecessors(code))

    # ------------------------------------------------------------------ building
    def _add(self, var: Variable) -> Variable:
        if var.code in self._g:
            raise GraphError(f"variable '{var.code}' already exists")
        self._g.add_node(var.code, var=var)
        self._levels_ok = False
        return var

    def add_constant(self, code: str, value: Fraction) -> Variable:
        return self._add(Variable(code, VarType.CONSTANT, Fraction(value)))

    def add_parameter(self, code: str, value: Fraction | None) -> Variable:
        """A mechanism parameter. ``value`` None keeps it as a symbol."""
        return self._add(Variable(code, VarType.PARAMETER, None if value is None else Fraction(value)))

    def add_coordinate(self, code: str, index: int) -> Variable:
        return self.add_input(code, Func.COORDINATE, index)

    def add_input(self, code: str, func: Func | str, index: int) -> Variable:
        """An input of the model (type 2): q_i, q̇_i, q̈_i (``index`` the joint) or Σ_j."""
        func = Func(func)
        if not func.is_input:
            raise GraphError(f"'{func.value}' is not a kind of input; add_trig makes sines and cosines")
        return self._add(Variable(code, VarType.COORDINATE, func=func, index=int(index)))

    def add_trig(self, func: Func | str, arg: str, code: str) -> Variable:
        """The sine or cosine of the angle variable ``arg``."""
        func = Func(func)
        if func not in (Func.SIN, Func.COS):
            raise GraphError("add_trig takes 'sin' or 'cos'")
        if arg not in self._g:
            raise GraphError(f"the angle '{arg}' of '{code}' does not exist")
        if self[arg].is_input and self[arg].func is not Func.COORDINATE:
            raise GraphError(f"'{code}': only coordinates are angles, '{arg}' is a {self[arg].func.name.lower()}")
        var = self._add(Variable(code, VarType.COORDINATE, func=func, arg=arg))
        self._g.add_edge(arg, code, key=ARG)
        return var

    def add_reciprocal(self, arg: str, code: str) -> Variable:
        """The reciprocal 1/``arg`` of a variable (a division: counted apart, as ``div``)."""
        if arg not in self._g:
            raise GraphError(f"the divisor '{arg}' of '{code}' does not exist")
        var = self._add(Variable(code, VarType.COORDINATE, func=Func.RECIPROCAL, arg=arg))
        self._g.add_edge(arg, code, key=ARG)
        return var

    def add_formula(self, code: str, addends: Sequence[Addend]) -> Variable:
        """A type-3 variable computed by the formula ``addends`` (eq. (12))."""
        addends = tuple(addends)
        g = self._g
        for a in addends:
            for factor, _ in a.factors:
                if factor not in g:
                    raise GraphError(f"formula of '{code}' uses unknown variable '{factor}'")
        var = self._add(Variable(code, VarType.FORMULA, formula=addends))
        g.add_edges_from((factor, code, ser, {"exponent": exp})
                         for ser, a in enumerate(addends, start=1) for factor, exp in a.factors)
        return var

    def set_formula(self, code: str, addends: Sequence[Addend]) -> None:
        """Replace the formula of a type-3 variable and its multiply connections."""
        var = self[code]
        if var.type != VarType.FORMULA:
            raise GraphError(f"'{code}' is of type {int(var.type)}, not a formula")
        addends = tuple(addends)
        g = self._g
        for u, _, k in list(g.in_edges(code, keys=True)):
            g.remove_edge(u, code, key=k)
        for ser, a in enumerate(addends, start=1):
            for factor, exp in a.factors:
                if factor not in g:
                    raise GraphError(f"formula of '{code}' uses unknown variable '{factor}'")
                g.add_edge(factor, code, key=ser, exponent=exp)
        g.nodes[code]["var"] = attrs.evolve(var, formula=addends)
        self._levels_ok = False

    def set_value(self, code: str, value: Fraction | None) -> None:
        var = self[code]
        self._g.nodes[code]["var"] = attrs.evolve(var, value=value)

    def fix_input(self, code: str, value: Fraction) -> None:
        """Make the input ``code`` the constant ``value`` (a model specialised to that input, e.g.
        τ of a closed chain with Σ = 0; ``zero-one`` then folds it)."""
        var = self[code]
        if not var.is_input:
            raise GraphError(f"'{code}' is not an input of the model")
        if any(self[u].is_trig for u in self.users(code)):
            raise GraphError(f"'{code}' is an angle; fix the sine and cosine instead")
        self._g.nodes[code]["var"] = Variable(code, VarType.CONSTANT, Fraction(value), var.level)
        self._levels_ok = False

    def remove(self, code: str) -> None:
        """Remove a variable that nothing uses any more."""
        users = self.users(code)
        if users:
            raise GraphError(f"cannot remove '{code}': used by {sorted(users)[:5]}")
        if code in self.outputs:
            raise GraphError(f"cannot remove the output '{code}'")
        self._g.remove_node(code)
        self.analytic.pop(code, None)
        self._levels_ok = False

    def set_analytic(self, code: str, poly: Poly) -> None:
        self.analytic[code] = poly
        self._levels_ok = False

    def drop_analytic(self, code: str) -> None:
        self.analytic.pop(code, None)
        self._levels_ok = False

    # ------------------------------------------------------------------ traversal
    def needs(self, codes: Iterable[str], through: Callable[[str], bool] | None = None) -> set[str]:
        """``codes`` and every variable they are computed from in the model as it stands, directly
        or not; with ``through``, only the variables it accepts are followed (and included)."""
        if through is None:
            return reachable(codes, self.dependencies)
        return reachable(codes, lambda c: (d for d in self.dependencies(c) if through(d)))

    def live(self, codes: Iterable[str] | None = None) -> set[str]:
        """Every variable the outputs (or the variables ``codes``) need in the model as it stands,
        themselves included."""
        return self.needs(self.outputs if codes is None else codes)

    def prune(self) -> list[str]:
        """Drop every variable that no output needs (keeping all inputs). A variable defined by
        an analytical expression loses its old formula when that formula's factors go. Returns the
        removed codes."""
        keep = self.live()
        removed = [c for c in self._g.nodes if c not in keep and not self[c].is_input]
        gone = set(removed)
        for code in self.analytic:  # a formula superseded by an analytical expression loses
            if code in keep and any(f in gone for f in self._g.predecessors(code)):  # its factors
                self.set_formula(code, ())
        self._g.remove_nodes_from(removed)
        for c in removed:
            self.analytic.pop(c, None)
        if removed:
            self._levels_ok = False
            if self.selection is not None:  # quantities of the starting set the model no longer
                self.selection = attrs.evolve(  # needs leave it with the rest
                    self.selection, starting_set=tuple(c for c in self.selection.starting_set if c not in gone),
                    members=frozenset(self.selection.members - gone))
        return removed

    def relevel(self) -> None:
        """Recompute every level: 0 for a variable computed from nothing, else one more than the
        highest level among what it is computed from (formula factors, angle, or the basic
        quantities of its analytical expression)."""
        levels: dict[str, int] = {}
        deps = {c: self.dependencies(c) for c in self._g.nodes}
        for c in self._topological(deps):
            d = deps[c]
            levels[c] = 1 + max(levels[u] for u in d) if d else 0
        g = self._g
        for c, lev in levels.items():
            var = g.nodes[c]["var"]
            if var.level != lev:
                g.nodes[c]["var"] = attrs.evolve(var, level=lev)
        self._levels_ok = True

    @staticmethod
    def _topological(deps: Mapping[str, set[str]]) -> list[str]:
        indeg = {c: len(d) for c, d in deps.items()}
        users: dict[str, list[str]] = {c: [] for c in deps}
        for c, d in deps.items():
            for u in d:
                if u not in users:
                    raise GraphError(f"'{c}' depends on unknown variable '{u}'")
                users[u].append(c)
        ready = [c for c, k in indeg.items() if k == 0]
        order = []
        while ready:
            c = ready.pop()
            order.append(c)
            for w in users[c]:
                indeg[w] -= 1
                if indeg[w] == 0:
                    ready.append(w)
        if len(order) != len(deps):
            cyclic = sorted(c for c, k in indeg.items() if k > 0)
            raise GraphError(f"the calculating graph has a cycle through {cyclic[:5]}")
        return order

    def level(self, code: str) -> int:
        if not self._levels_ok:
            self.relevel()
        return self[code].level

    def in_level_order(self, codes: Iterable[str] | None = None) -> list[str]:
        """Codes sorted by level (then by code), so that each comes after what it needs."""
        if not self._levels_ok:
            self.relevel()
        codes = list(self._g.nodes) if codes is None else list(codes)
        return sorted(codes, key=lambda c: (self[c].level, c))

    def match(self, patterns: Sequence[str], types: Iterable[VarType] = (VarType.FORMULA,)) -> list[str]:
        """Codes of the given types that match any of the shell-style ``patterns``."""
        types = set(types)
        return sorted(c for c in self._g.nodes if self[c].type in types
                      and any(fnmatch.fnmatchcase(c, p) for p in patterns))

    # ------------------------------------------------------------------ whole-graph operations
    def copy(self) -> "CalculatingGraph":
        other = CalculatingGraph(self.name)
        other._g = self._g.copy()
        other.outputs = list(self.outputs)
        other.analytic = dict(self.analytic)
        other.selection = self.selection
        other.meta = dict(self.meta)
        other._levels_ok = self._levels_ok
        other._serial = self._serial
        return other

    def restore(self, other: "CalculatingGraph") -> None:
        """Become a copy of ``other`` (in place)."""
        o = other.copy()
        self.name, self._g, self.outputs, self.analytic = o.name, o._g, o.outputs, o.analytic
        self.selection, self.meta, self._levels_ok, self._serial = o.selection, o.meta, o._levels_ok, o._serial

    def verify(self) -> None:
        """Check the invariants: formulas and multiply connections agree, every exponent is 1 or 2,
        the graph is acyclic, the levels are consistent and every output can be computed."""
        g = self._g
        for code, var in g.nodes(data="var"):
            if var is None or var.code != code:
                raise GraphError(f"node '{code}' has no matching variable")
            if var.type == VarType.CONSTANT and var.value is None:
                raise GraphError(f"constant '{code}' has no value")
            if var.type != VarType.FORMULA and var.formula:
                raise GraphError(f"'{code}' of type {int(var.type)} has a formula")
            if var.type == VarType.COORDINATE:
                if var.func is None:
                    raise GraphError(f"type-2 variable '{code}' is neither an input, a sine/cosine nor a reciprocal")
                if var.is_input and var.index is None:
                    raise GraphError(f"input '{code}' has no index")
                if var.is_trig and (var.arg is None or var.arg not in g):
                    raise GraphError(f"'{code}' is the {var.func.value} of a missing angle '{var.arg}'")
                if var.is_reciprocal and (var.arg is None or var.arg not in g):
                    raise GraphError(f"'{code}' is the reciprocal of a missing variable '{var.arg}'")
            expected = set()
            for ser, a in enumerate(var.formula, start=1):
                if a.coef == 0:
                    raise GraphError(f"addend {ser} of '{code}' has coefficient 0")
                seen = set()
                for factor, exp in a.factors:
                    if exp not in (1, 2):
                        raise GraphError(f"addend {ser} of '{code}' has factor '{factor}' with exponent {exp}")
                    if factor in seen:
                        raise GraphError(f"addend {ser} of '{code}' repeats factor '{factor}'")
                    seen.add(factor)
                    expected.add((factor, ser, exp))
            if var.func is not None and var.func.is_unary:
                expected.add((var.arg, ARG, None))
            actual = {(u, k, d.get("exponent")) for u, _, k, d in g.in_edges(code, keys=True, data=True)}
            if actual != expected:
                raise GraphError(f"the multiply connections of '{code}' do not match its formula")
        slots: dict[tuple[Func, int], str] = {}
        for var in self.variables():
            if var.is_input:
                other = slots.setdefault((var.func, var.index), var.code)
                if other != var.code:
                    raise GraphError(f"inputs '{other}' and '{var.code}' are both {var.func.value}[{var.index}]")
        if not nx.is_directed_acyclic_graph(g):
            raise GraphError("the calculating graph has a cycle")
        for code, poly in self.analytic.items():
            if code not in g:
                raise GraphError(f"analytical expression of missing variable '{code}'")
            for u in poly.variables():
                if u not in g:
                    raise GraphError(f"analytical expression of '{code}' uses missing variable '{u}'")
        deps = {c: self.dependencies(c) for c in g.nodes}
        order = self._topological(deps)
        levels: dict[str, int] = {}
        for c in order:
            levels[c] = 1 + max(levels[u] for u in deps[c]) if deps[c] else 0
        if self._levels_ok:
            bad = [c for c in order if self[c].level != levels[c]]
            if bad:
                raise GraphError(f"inconsistent level of '{bad[0]}': {self[bad[0]].level}, "
                                 f"expected {levels[bad[0]]}")
        if len(set(self.outputs)) != len(self.outputs):
            raise GraphError("an output is listed twice")
        for out in self.outputs:
            if out not in g:
                raise GraphError(f"output '{out}' is not in the graph")
            if self[out].type != VarType.FORMULA:
                raise GraphError(f"output '{out}' is not computed by a formula")
        if self.selection is not None:
            missing = [c for c in self.selection.starting_set if c not in g]
            if missing:
                raise GraphError(f"the selected starting set lost '{missing[0]}'")
