"""What the program targets (C, Python, NumPy) share on top of :mod:`backends.base`.

* :class:`Layout` says where each output of the calculating graph goes: the entries of H, C, h^G
  and, for closed chains, B.
* :class:`CodePrinter` turns the one walk of :func:`backends.base.program` into statements: every
  computed variable becomes one temporary, the sine and cosine of an angle are computed together,
  and the outputs are stored at the end. It also writes the joint forces
  P = H q̈ + q̇ᵀ C q̇ + h^G (eq. (1)) from the output temporaries, using C^i_kl = C^i_lk: each k > l
  pair is taken once with the factor 2 folded into 2·q̇_k·q̇_l.

A target subclass supplies the syntax (class data and a few one-line methods) and the layout of its
functions.
"""

from __future__ import annotations

import itertools
import re
from fractions import Fraction
from typing import ClassVar, Iterable, Mapping, Sequence

import attrs

from calcgraph.compiler.errors import GraphError
from calcgraph.compiler.evaluate import parse_output
from calcgraph.compiler.graph import Addend, CalculatingGraph

from .base import Printer, Step, program

_LOCAL = "~"
"""Prefix of the codes of the printer's own locals (q̇, q̈ and their products); no variable code
of a graph starts with it, and it sorts after letters, so that a product prints as H_1_2*qdd_2."""


def module_name(graph: CalculatingGraph, name: str | None = None) -> str:
    """NAME of the emitted files: the mechanism's name with every non-alphanumeric character
    replaced by ``_`` (prefixed with ``m`` if that would start with a digit or be empty)."""
    raw = name or str(graph.meta.get("mechanism") or graph.name or "model")
    out = re.sub(r"[^A-Za-z0-9]", "_", raw)
    return out if out and not out[0].isdigit() else "m" + out


def display_name(graph: CalculatingGraph) -> str:
    """The mechanism's name as a comment or docstring may show it: one line, printable, and
    without ``*/``, ``\\`` or quotes that would end the comment."""
    raw = str(graph.meta.get("mechanism") or graph.name or "model")
    return re.sub(r"[^ -~]|\*/|[\\\"']", "_", raw)


@attrs.frozen
class Layout:
    """Where the outputs go, 0-based: ``H[(i, k)]``, ``C[(i, k, l)]``, ``hG[i]``, ``B[(i, j)]`` map
    an entry to the output variable that holds it (one of the two symmetric halves is enough)."""

    n: int
    H: Mapping[tuple[int, ...], str]
    C: Mapping[tuple[int, ...], str]
    hG: Mapping[tuple[int, ...], str]
    B: Mapping[tuple[int, ...], str]

    @classmethod
    def of(cls, graph: CalculatingGraph) -> "Layout":
        n = int(graph.meta.get("dof", len(graph.coordinates())))  # type: ignore[arg-type]
        maps: dict[str, dict[tuple[int, ...], str]] = {"H": {}, "C": {}, "hG": {}, "B": {}}
        shape = {"H": (n, n), "C": (n, n, n), "hG": (n,), "B": (n, 6)}
        for code in graph.outputs:
            parsed = parse_output(code)
            if parsed is not None and parsed[0] not in shape:
                continue  # A, At, Bu, Bt, Cq of eq. (8) (compiler.forms.closing): ±copies of B's entries and Q'
            if parsed is None or len(parsed[1]) != len(shape[parsed[0]]):
                raise GraphError(f"output '{code}' is not an entry H_i_k, C_i_k_l, hG_i or B_i_j; "
                                 "only the text target prints other outputs")
            kind, idx = parsed
            if not all(0 <= x < m for x, m in zip(idx, shape[kind])):
                raise GraphError(f"output '{code}' is outside the {'x'.join(map(str, shape[kind]))} "
                                 f"{kind} of a {n}-joint mechanism")
            maps[kind][idx] = code
        return cls(n, maps["H"], maps["C"], maps["hG"], maps["B"])

    def h(self, i: int, k: int) -> str | None:
        return self.H.get((i, k)) or self.H.get((k, i))

    def c(self, i: int, k: int, l: int) -> str | None:
        return self.C.get((i, k, l)) or self.C.get((i, l, k))

    def g(self, i: int) -> str | None:
        return self.hG.get((i,))

    def b(self, i: int, j: int) -> str | None:
        return self.B.get((i, j))


def constant_value(graph: CalculatingGraph, code: str) -> Fraction | None:
    """The value of a variable whose formula (or analytical expression) is a constant, else None."""
    if code in graph.analytic:
        poly = graph.analytic[code]
        return poly.constant() if poly.is_constant() else None  # type: ignore[attr-defined]
    var = graph[code]
    if var.is_basic:
        return None
    if all(not a.factors for a in var.formula):
        return sum((a.coef for a in var.formula), Fraction(0))
    return None


def trig_pairs(steps: Sequence[Step]) -> dict[str, tuple[str | None, str | None]]:
    """For each angle: the codes of its sine and cosine among ``steps`` (one of them may be None)."""
    pairs: dict[str, list[str | None]] = {}
    for st in steps:
        if st.kind in ("sin", "cos"):
            pair = pairs.setdefault(st.arg, [None, None])  # type: ignore[arg-type]
            slot = 0 if st.kind == "sin" else 1
            if pair[slot] is None:
                pair[slot] = st.code
    return {a: (p[0], p[1]) for a, p in pairs.items()}


class CodePrinter(Printer):
    """A program target. Subclasses give the syntax as class data and one-line methods:

    * ``reserved``: words a temporary must not be called (keywords, the functions' arguments and
      the names the emitted code itself uses);
    * :meth:`assign` (one temporary), :meth:`coordinate` (read q_i), :meth:`trig` (a sine and/or a
      cosine of one angle), :meth:`store` (one output entry).
    """

    reserved: ClassVar[frozenset[str]] = frozenset()
    identifier: ClassVar[re.Pattern[str]] = re.compile(r"[A-Za-z][A-Za-z0-9_]*")

    def __init__(self, graph: CalculatingGraph, name: str | None = None):
        self.graph = graph
        self.name = module_name(graph, name)
        self.layout = Layout.of(graph)
        self.n = self.layout.n
        self.names: dict[str, str] = {}
        taken = set(self.reserved) | self.function_names()
        locals_ = ([f"{_LOCAL}qd_{k + 1}" for k in range(self.n)]
                   + [f"{_LOCAL}qdd_{k + 1}" for k in range(self.n)]
                   + [f"{_LOCAL}w_{k + 1}_{l + 1}" for k in range(self.n) for l in range(k + 1)])
        codes = sorted(graph)
        # names that are already good identifiers keep them; the rest are renamed after them
        for code in codes:
            if self.identifier.fullmatch(code) and code not in taken:
                self.names[code] = code
                taken.add(code)
        for code in codes + locals_:
            if code in self.names:
                continue
            base = re.sub(r"[^A-Za-z0-9_]", "_", code.lstrip(_LOCAL))
            if not base or not base[0].isalpha():
                base = "v" + base
            ident = base
            while ident in taken:
                ident += "_"
            self.names[code] = ident
            taken.add(ident)

    # ---------------------------------------------------------------- target syntax (override)
    def function_names(self) -> set[str]:
        """The names of the emitted functions (reserved too)."""
        return set()

    def assign(self, ident: str, expr: str) -> str:
        raise NotImplementedError

    def coordinate(self, array: str, index: int) -> str:
        raise NotImplementedError

    def trig(self, arg: str, sin: str | None, cos: str | None) -> list[str]:
        raise NotImplementedError

    def release(self, idents: list[str]) -> list[str]:
        """Statements that free temporaries no later statement reads (none by default)."""
        return []

    # ---------------------------------------------------------------- shared
    def symbol(self, code: str) -> str:
        return self.names[code]

    def number(self, x: Fraction) -> str:
        return repr(float(x))

    def body(self, outputs: Iterable[str]) -> list[str]:
        """One statement per variable that ``outputs`` need, in level order (section 2.2.3)."""
        keep = set(outputs)
        steps = program(self.graph, keep)
        pairs = trig_pairs(steps)
        last: dict[str, int] = {}
        for t, st in enumerate(steps):
            for code in ([st.arg] if st.arg else [f for a in st.addends for f, _ in a.factors]):
                last[code] = t
        dead: dict[int, list[str]] = {}  # step -> the temporaries read for the last time there
        for code, t in last.items():
            if code not in keep:
                dead.setdefault(t, []).append(code)
        done: set[str] = set()
        lines: list[str] = []
        for t, st in enumerate(steps):
            if t - 1 in dead:
                lines += self.release(sorted(self.symbol(c) for c in dead[t - 1]))
            ident = self.symbol(st.code)
            if st.kind == "input":
                lines.append(self.assign(ident, self.coordinate(st.array, st.index)))  # type: ignore[arg-type]
            elif st.kind == "value":
                if st.value is None:
                    raise GraphError(f"parameter '{st.code}' has no value: code can only be emitted "
                                     "for a numeric model")
                lines.append(self.assign(ident, self.number(st.value)))
            elif st.kind in ("sin", "cos"):
                if st.code in done:
                    continue
                pair = pairs[st.arg]  # type: ignore[index]
                if st.code not in pair:  # a second sine (or cosine) of one angle: counted, so computed
                    pair = (st.code, None) if st.kind == "sin" else (None, st.code)
                done.update(c for c in pair if c is not None)
                lines.extend(self.trig(self.symbol(st.arg),  # type: ignore[arg-type]
                                       *(None if c is None else self.symbol(c) for c in pair)))
            else:
                lines.append(self.assign(ident, self.sum(self.ordered(st.addends))))
        return lines

    # ---------------------------------------------------------------- the output arrays
    ARRAYS: ClassVar[dict[str, tuple[str, ...]]] = {
        "model": ("H", "C", "hG"), "inertia": ("H",), "closure": ("B",)}
    """The arrays each function fills (``tau`` is eq. (1) over the temporaries)."""

    def functions(self) -> list[str]:
        """The functions to emit: B Σ only for a closed chain."""
        return ["model", "inertia", "tau"] + (["closure"] if self.layout.B else [])

    def shape(self, array: str) -> tuple[int, ...]:
        n = self.n
        return {"H": (n, n), "C": (n, n, n), "hG": (n,), "B": (n, 6)}[array]

    def entries(self, array: str) -> list[tuple[int, str | None]]:
        """(row-major flat index, output code or None for 0) of every entry of ``array``."""
        L = self.layout
        get = {"H": L.h, "C": L.c, "hG": L.g, "B": L.b}[array]
        idx = itertools.product(*(range(m) for m in self.shape(array)))
        return [(flat, get(*ix)) for flat, ix in enumerate(idx)]

    def outputs_of(self, arrays: Iterable[str]) -> list[str]:
        """The output codes that fill ``arrays``, each once, in order."""
        return list(dict.fromkeys(c for a in arrays for _, c in self.entries(a) if c is not None))

    def entry(self, code: str | None) -> str:
        """What an array entry is set to: its output temporary, or 0."""
        return self.number(Fraction(0)) if code is None else self.symbol(code)

    def entry_value(self, code: str | None) -> Fraction | None:
        """The constant value of an entry, if it has one (0 for an entry no output holds)."""
        return Fraction(0) if code is None else constant_value(self.graph, code)

    # ---------------------------------------------------------------- P = H q̈ + q̇ᵀ C q̇ + h^G
    def _term(self, code: str | None, factors: list[tuple[str, int]]) -> Addend | None:
        value = self.entry_value(code)
        if value is not None:
            return Addend(value, factors) if value else None
        return Addend(1, [(code, 1), *factors])  # type: ignore[list-item]

    def force_terms(self, i: int) -> list[Addend]:
        """The addends of P_i (eq. (1)) over the output temporaries; zero entries are left out and
        constant ones folded into the coefficient. ``~qdd_k`` is q̈_k; ``~w_k_l`` is q̇_k² for
        k = l and 2·q̇_k·q̇_l for k > l."""
        L, n = self.layout, self.n
        terms = [self._term(L.g(i), [])]
        terms += [self._term(L.h(i, k), [(f"{_LOCAL}qdd_{k + 1}", 1)]) for k in range(n)]
        terms += [self._term(L.c(i, k, l), [(f"{_LOCAL}w_{k + 1}_{l + 1}", 1)])
                  for k in range(n) for l in range(k + 1)]
        return [t for t in terms if t is not None]

    def force_locals(self, terms: Iterable[Addend]) -> list[tuple[str, str]]:
        """(local code, expression) of the q̇, q̈ and q̇_k·q̇_l locals that ``terms`` use, in order."""
        used = {f for a in terms for f, _ in a.factors if f.startswith(_LOCAL)}
        qd = {f"{_LOCAL}qd_{k}" for w in used if w.startswith(f"{_LOCAL}w_") for k in w.split("_")[1:]}
        out: list[tuple[str, str]] = []
        for k in range(1, self.n + 1):
            if f"{_LOCAL}qd_{k}" in qd:
                out.append((f"{_LOCAL}qd_{k}", self.coordinate("qd", k - 1)))
        for k in range(1, self.n + 1):
            if f"{_LOCAL}qdd_{k}" in used:
                out.append((f"{_LOCAL}qdd_{k}", self.coordinate("qdd", k - 1)))
        for k in range(1, self.n + 1):
            for l in range(1, k + 1):
                w = f"{_LOCAL}w_{k}_{l}"
                if w in used:
                    a = (Addend(1, [(f"{_LOCAL}qd_{k}", 2)]) if k == l
                         else Addend(2, [(f"{_LOCAL}qd_{k}", 1), (f"{_LOCAL}qd_{l}", 1)]))
                    out.append((w, self.monomial(a)))
        return out

    def forces(self) -> tuple[list[str], list[str]]:
        """The statements of P (eq. (1)): the temporaries the non-constant entries need, the
        locals, and the n expressions of P."""
        terms = [self.force_terms(i) for i in range(self.n)]
        flat = [a for t in terms for a in t]
        used = [f for a in flat for f, _ in a.factors if not f.startswith(_LOCAL)]
        local = [self.assign(self.symbol(c), e) for c, e in self.force_locals(flat)]
        return self.body(dict.fromkeys(used)) + local, [self.sum(self.ordered(t)) for t in terms]
