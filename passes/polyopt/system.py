"""The polynomial system and its cost: the optimiser's IR.

A :class:`System` holds definitions ``var = Σ coef·monomial`` over variable ids (a monomial is a
sorted tuple of ids with repetition, x²y → (x, x, y)); :meth:`System.to_program` writes it as a
straight-line program of :class:`Assignment`, whose :func:`cost` is the paper's count
(:func:`calcgraph.compiler.counting.term_mults`). :func:`dedupe_outputs` computes outputs equal up
to a constant factor once.
"""

from __future__ import annotations

import math
from collections import defaultdict
from fractions import Fraction
from typing import Iterable, NamedTuple, Sequence

from calcgraph.compiler.counting import term_mults

ONE = Fraction(1)
MONE = Fraction(-1)


class Assignment(NamedTuple):
    """``target = sum(coef * prod(name**exp))``; ``exp`` is 1 or 2."""
    target: str
    addends: tuple  # tuple[tuple[Fraction, tuple[tuple[str, int], ...]], ...]


def addend_cost(coef, factors) -> int:
    """Multiplications of one addend ``coef·Π name^e`` (the paper's rule, :func:`term_mults`)."""
    return term_mults(coef, sum(e for _, e in factors))


def cost(program: Iterable[Assignment]) -> tuple[int, int]:
    """(multiplications, additions) of a program under the paper's rules.

    * each binary multiplication in an addend counts 1, ``X**2`` counts 1,
      a coefficient other than +-1 counts 1, a pure constant addend costs 0;
    * a formula with k addends costs k-1 additions (negation is free).
    """
    mul = add = 0
    for a in program:
        add += max(len(a.addends) - 1, 0)
        for c, f in a.addends:
            mul += addend_cost(c, f)
    return mul, add


def m_gcd(a, b):
    i = j = 0
    la, lb = len(a), len(b)
    out = []
    while i < la and j < lb:
        x, y = a[i], b[j]
        if x == y:
            out.append(x)
            i += 1
            j += 1
        elif x < y:
            i += 1
        else:
            j += 1
    return tuple(out)


def m_div(a, b):
    """a / b for a sub-multiset b of a (both sorted)."""
    if not b:
        return a
    out = []
    j = 0
    lb = len(b)
    for x in a:
        if j < lb and b[j] == x:
            j += 1
        else:
            out.append(x)
    return tuple(out)


def m_divides(b, a):
    """True if monomial b divides monomial a."""
    if len(b) > len(a):
        return False
    j = 0
    la = len(a)
    for x in b:
        while j < la and a[j] < x:
            j += 1
        if j == la or a[j] != x:
            return False
        j += 1
    return True


def m_mul(a, b):
    if not a:
        return b
    if not b:
        return a
    return tuple(sorted(a + b))


def int_weights(wm, wa):
    """Exact integer weights proportional to (wm, wa) (exact gain ties)."""
    fm = Fraction(wm).limit_denominator(10 ** 6)
    fa = Fraction(wa).limit_denominator(10 ** 6)
    if fm < 0 or fa < 0 or fm + fa == 0:
        raise ValueError("weights must be non-negative, not both zero")
    d = math.lcm(fm.denominator, fa.denominator)
    return int(fm * d), int(fa * d)


def term_cost(coef, deg, wm):
    """Weighted multiplication cost of a term ``coef * monomial(deg)`` (:func:`term_mults`)."""
    return wm * term_mults(coef, deg)


class System:
    """A set of definitions ``var = sum coef*monomial`` over variable ids.

    Ids ``0..n_inputs-1`` are the inputs; every other id is a target with a
    definition in :attr:`defs`.  :attr:`outputs` lists output target ids.
    :attr:`frozen` holds ids whose definitions are atomic products created
    by cube extraction (they are not optimised further)."""

    def __init__(self, variables: Sequence[str]):
        self.names: list[str] = list(variables)
        self.n_inputs = len(self.names)
        self.defs: dict[int, dict] = {}
        self.outputs: list[int] = []
        self.frozen: set[int] = set()
        self._used_names = set(self.names)
        self._tmp = 0

    # -- construction -----------------------------------------------------
    @classmethod
    def from_outputs(cls, outputs, variables):
        S = cls(variables)
        for name, poly in outputs.items():
            expr = {}
            for exps, c in poly.items():
                if c:
                    m = []
                    for i, e in enumerate(exps):
                        m.extend([i] * e)
                    expr[tuple(m)] = Fraction(c)
            S.outputs.append(S.new_var(expr, name))
        return S

    def copy(self):
        S = System.__new__(System)
        S.names = list(self.names)
        S.n_inputs = self.n_inputs
        S.defs = {k: dict(v) for k, v in self.defs.items()}
        S.outputs = list(self.outputs)
        S.frozen = set(self.frozen)
        S._used_names = set(self._used_names)
        S._tmp = self._tmp
        return S

    def new_var(self, expr, name=None, frozen=False):
        if name is None:
            while True:
                name = f"_t{self._tmp}"
                self._tmp += 1
                if name not in self._used_names:
                    break
        elif name in self._used_names:
            raise ValueError(f"duplicate name {name!r}")
        self._used_names.add(name)
        vid = len(self.names)
        self.names.append(name)
        self.defs[vid] = expr
        if frozen:
            self.frozen.add(vid)
        return vid

    # -- cost --------------------------------------------------------------
    def live(self):
        """Target ids reachable from the outputs, in a topological order."""
        order = []
        state = {}
        for root in self.outputs:
            if root in state:
                continue
            stack = [(root, iter(self._deps(root)))]
            state[root] = 1
            while stack:
                v, it = stack[-1]
                for u in it:
                    if u >= self.n_inputs:
                        s = state.get(u)
                        if s is None:
                            state[u] = 1
                            stack.append((u, iter(self._deps(u))))
                            break
                        if s == 1:
                            raise ValueError("cyclic definitions")
                else:
                    stack.pop()
                    state[v] = 2
                    order.append(v)
        return order

    def _deps(self, v):
        seen = set()
        for m in self.defs[v]:
            for u in m:
                if u not in seen:
                    seen.add(u)
                    yield u

    def cost(self):
        mul = add = 0
        for v in self.live():
            e = self.defs[v]
            add += max(len(e) - 1, 0)
            for m, c in e.items():
                mul += term_cost(c, len(m), 1)
        return mul, add

    def uses(self):
        """var id -> number of occurrences (as factors) in live defs."""
        cnt = defaultdict(int)
        for v in self.live():
            for m in self.defs[v]:
                for u in m:
                    cnt[u] += 1
        return cnt

    # -- conversion --------------------------------------------------------
    def to_program(self) -> list[Assignment]:
        prog = []
        names = self.names
        for v in self.live():
            addends = []
            for m, c in sorted(self.defs[v].items(),
                               key=lambda kv: (len(kv[0]), kv[0])):
                f = []
                i = 0
                while i < len(m):
                    j = i
                    while j < len(m) and m[j] == m[i]:
                        j += 1
                    e = j - i
                    f.extend([(names[m[i]], 2)] * (e // 2))
                    if e % 2:
                        f.append((names[m[i]], 1))
                    i = j
                addends.append((c, tuple(f)))
            prog.append(Assignment(names[v], tuple(addends)))
        return prog


def normalise(expr):
    """(canonical key, scale) with expr == scale * canonical."""
    if not expr:
        return (), ONE
    items = sorted(expr.items())
    lead = items[0][1]
    return tuple((m, c / lead) for m, c in items), lead


def dedupe_outputs(S: System, *, up_to_scale=True) -> System:
    """Outputs equal up to a constant factor (or only up to sign if
    ``up_to_scale`` is False) are computed once; the others become copies,
    negations or multiples.  Zero/constant outputs are left alone."""
    groups = defaultdict(list)
    for v in S.outputs:
        e = S.defs[v]
        if all(len(m) == 0 for m in e):
            continue  # zero or constant
        key, lead = normalise(e)
        if not up_to_scale:
            key = (key, abs(lead))
        groups[key].append((v, lead))
    for members in groups.values():
        if len(members) < 2:
            continue
        # representative: the scale shared (up to sign) by most members,
        # ties -> the scale giving the cheapest expression
        cnt = defaultdict(int)
        for _, lead in members:
            cnt[abs(lead)] += 1

        def rep_cost(sc):
            e = S.defs[members[0][0]]
            f = sc / members[0][1]
            return sum(term_cost(c * f, len(m), 1) for m, c in e.items())
        best = max(cnt, key=lambda sc: (cnt[sc], -rep_cost(sc)))
        rep = next(v for v, lead in members if abs(lead) == best)
        rlead = next(lead for v, lead in members if v == rep)
        for v, lead in members:
            if v != rep:
                S.defs[v] = {(rep,): lead / rlead}
    return S
