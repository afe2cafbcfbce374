"""The polynomial-set optimiser behind ``products``, ``monomials`` and ``factor``.

Straight-line programs ("calculating graphs") for sets of polynomials.

Input: named output polynomials with exact rational coefficients over a few
variables.  Output: an ordered list of assignments

    target = sum_i  coef_i * prod_j factor_ij ** e_ij        (e_ij in {1, 2})

where every factor is an input variable or an earlier target, computing all
outputs with few operations under the paper's cost rules (see :func:`cost`).

Stages (separable passes, all operate on a :class:`System`):

* :func:`dedupe_outputs`   outputs equal up to a constant factor are computed
                           once (a copy/negation is free, a multiple costs 1).
* :func:`divide_products`  the paper's eq. (16): kernel division
                           ``Y = sum_l Y_l1*Y_l2 + Y_rest`` (greedy, shared
                           kernels up to a constant factor).
* :func:`extract_monomials` the paper's eqs. (14)-(15): greedy monomial
                           extraction ``Y = mu*Y1 + Y2`` with ``mu`` chosen to
                           save the most multiplications over all expressions
                           (multivariate Horner shared across outputs).
* :func:`fast_extract`     FX-style greedy extraction with *exact* gains of
                           double-cube divisors ("D": two-term sums,
                           normalised up to a constant so scaled copies are
                           shared, existing 2-term expressions reused as
                           divisors; a single occurrence is a Horner step),
                           two-literal cubes ("L", incl. squares) and
                           coefficient cubes ("K", ``k*x``).  Candidates are
                           ranked by ``wm*dmult + add_bias*wa*dadd``.  This
                           is the best single pass; ``kinds="D"`` alone is a
                           products/Horner pass, ``kinds="LK"`` a monomial
                           (common cube) pass.
* :func:`pilot_extract`    pilot method (look-ahead by greedy roll-outs) on
                           the first decisions of :func:`fast_extract`.
* :func:`polish`           large-neighbourhood search: expand random
                           intermediates back, re-run the greedy, keep if
                           not worse.
* :func:`cleanup`          alias removal and cost-neutral/cost-reducing
                           inlining.
* :func:`split_doubles`    ``2*P`` -> ``P + P`` when additions are cheaper
                           than (or tie with) multiplications.
* :func:`rebalance`        coefficient rebalancing of intermediates by
                           coordinate descent (not in the default pipeline:
                           it found nothing after FX on the test files).

:func:`optimize` runs a pipeline (default ``method="fx"``): a portfolio of
greedy runs with different ranking biases, the pilot method with the best
bias, then polishing; ``effort`` selects a preset (:data:`PRESETS`).
:func:`cost`, :func:`evaluate`, :func:`verify` (random points) and
:func:`verify_exact` (flint expansion) check programs.
"""

from __future__ import annotations

import heapq
import math
import random
import time
from collections import defaultdict
from fractions import Fraction
from typing import Iterable, NamedTuple, Sequence

from calcgraph.compiler import budget

__all__ = [
    "Assignment", "System", "optimize", "cost", "evaluate", "verify",
    "verify_exact", "naive_program", "dedupe_outputs", "divide_products",
    "extract_monomials", "fast_extract", "cleanup", "split_doubles",
    "rebalance", "format_program", "polish", "pilot_extract", "PRESETS",
    "optimize_system", "METHODS",
]

ONE = Fraction(1)
MONE = Fraction(-1)

# --------------------------------------------------------------------------
# Program representation and cost
# --------------------------------------------------------------------------


class Assignment(NamedTuple):
    """``target = sum(coef * prod(name**exp))``; ``exp`` is 1 or 2."""
    target: str
    addends: tuple  # tuple[tuple[Fraction, tuple[tuple[str, int], ...]], ...]


def addend_cost(coef, factors) -> int:
    """Multiplications of one addend (paper's rules)."""
    if not factors:
        return 0
    m = len(factors) - 1 + sum(1 for _, e in factors if e == 2)
    if coef != 1 and coef != -1:
        m += 1
    return m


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


def evaluate(program: Iterable[Assignment], point: dict) -> dict:
    """Evaluate a program at ``point`` (variable name -> number).

    Works with floats, Fractions, complex numbers, ...  Returns a dict with
    the inputs and every target."""
    env = dict(point)
    for a in program:
        s = 0
        for c, f in a.addends:
            t = c
            for name, e in f:
                x = env[name]
                t = t * (x * x if e == 2 else x)
            s = s + t
        env[a.target] = s
    return env


def _poly_value(poly, variables, point):
    """(value, sum of |terms|) of a polynomial dict at a float point."""
    val = 0.0
    mag = 0.0
    xs = [point[v] for v in variables]
    for exps, c in poly.items():
        t = float(c)
        for x, e in zip(xs, exps):
            if e:
                t *= x ** e
        val += t
        mag += abs(t)
    return val, mag


def verify(program, outputs, variables, *, points=5, seed=12345, rtol=1e-12):
    """Check numerically (random points) that ``program`` computes
    ``outputs`` (name -> {exponent tuple: Fraction}).  The error is measured
    relative to the sum of the absolute values of the terms, so cancellation
    does not cause false alarms.  Raises AssertionError on mismatch."""
    rng = random.Random(seed)
    targets = {a.target for a in program}
    missing = set(outputs) - targets
    assert not missing, f"outputs not assigned: {sorted(missing)[:5]}"
    for _ in range(points):
        pt = {v: rng.uniform(-1.5, 1.5) for v in variables}
        env = evaluate(program, pt)
        for name, poly in outputs.items():
            ref, mag = _poly_value(poly, variables, pt)
            got = env[name]
            if abs(got - ref) > rtol * max(mag, 1e-300) + 1e-300:
                raise AssertionError(
                    f"{name}: program {got!r} != polynomial {ref!r}")
    return True


def verify_exact(program, outputs, variables):
    """Exact check: expand the program symbolically with flint and compare
    with the polynomials.  Raises AssertionError on mismatch."""
    import flint
    ctx = flint.fmpq_mpoly_ctx.get(tuple(variables) or ("_dummy",), "lex")
    gens = ctx.gens()
    env = {v: gens[i] for i, v in enumerate(variables)}
    zero = ctx.from_dict({})
    for a in program:
        s = zero
        for c, f in a.addends:
            t = ctx.constant(flint.fmpq(c.numerator, c.denominator))
            for name, e in f:
                t = t * env[name] ** e
            s = s + t
        env[a.target] = s
    for name, poly in outputs.items():
        ref = ctx.from_dict({tuple(k) if variables else (0,):
                             flint.fmpq(c.numerator, c.denominator)
                             for k, c in poly.items()})
        if env[name] != ref:
            raise AssertionError(f"{name}: exact mismatch")
    return True


# --------------------------------------------------------------------------
# Monomials: sorted tuples of variable ids with repetition (x^2*y -> (x,x,y))
# --------------------------------------------------------------------------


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


def _int_weights(wm, wa):
    """Exact integer weights proportional to (wm, wa) (exact gain ties)."""
    fm = Fraction(wm).limit_denominator(10 ** 6)
    fa = Fraction(wa).limit_denominator(10 ** 6)
    if fm < 0 or fa < 0 or fm + fa == 0:
        raise ValueError("weights must be non-negative, not both zero")
    d = math.lcm(fm.denominator, fa.denominator)
    return int(fm * d), int(fa * d)


def _tc(coef, deg, wm):
    """Weighted multiplication cost of a term ``coef * monomial(deg)``."""
    if deg == 0:
        return 0
    return wm * (deg - 1 + (0 if coef == 1 or coef == -1 else 1))


# --------------------------------------------------------------------------
# System: expressions over a growing set of variables
# --------------------------------------------------------------------------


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
                mul += _tc(c, len(m), 1)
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


# --------------------------------------------------------------------------
# Baseline and dedupe
# --------------------------------------------------------------------------


def _normalise(expr):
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
        key, lead = _normalise(e)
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
            return sum(_tc(c * f, len(m), 1) for m, c in e.items())
        best = max(cnt, key=lambda sc: (cnt[sc], -rep_cost(sc)))
        rep = next(v for v, lead in members if abs(lead) == best)
        rlead = next(lead for v, lead in members if v == rep)
        for v, lead in members:
            if v != rep:
                S.defs[v] = {(rep,): lead / rlead}
    return S


def naive_program(outputs, variables, *, dedupe=True):
    """Expanded sum of terms (outputs equal up to sign computed once)."""
    S = System.from_outputs(outputs, variables)
    if dedupe:
        dedupe_outputs(S, up_to_scale=False)
    return S.to_program()


# --------------------------------------------------------------------------
# FX-style extraction with exact gains
# --------------------------------------------------------------------------


_D, _L, _K = 0, 1, 2   # candidate kinds (ints: str hashes are randomised)


class _FX:
    """Greedy extraction of

    * ``('D', d1, d2, r)``: double-cube divisor ``d1 + r*d2`` (d1, d2 coprime
      monomials, r rational), matched in any expression as
      ``c*g*d1 + c*r*g*d2`` for any co-factor ``c*g``;
    * ``('L', x, y)``: two-literal cube ``x*y`` (``x == y``: a square);
    * ``('K', a, x)``: coefficient cube ``a*x`` (matches terms ``+-a*x*...``).

    Gains are exact changes of ``wm*mult + wa*add``; candidates live in a
    lazy max-heap and are updated incrementally when terms change."""

    def __init__(self, S: System, *, wm=1, wa=1, add_bias=1, rng=None,
                 kinds="DLK", noise=0.0):
        self.S = S
        self.wm, self.wa = _int_weights(wm, wa)
        self.pm, self.pa = _int_weights(wm, wa * add_bias)
        self.rng = rng
        self.noise = noise
        self.kinds = kinds
        self.outputs = set(S.outputs)
        live = set(S.live())
        self.exprs = {v: S.defs[v] for v in live if v not in S.frozen}
        self.occ = defaultdict(dict)
        self.version = defaultdict(int)
        self.dirty = set()   # keys that gained occurrences: re-evaluate now
        self.lazy = set()    # keys that lost occurrences: re-evaluate lazily
        self.stale = set()
        self.heap = []
        self.count = 0
        self.tpairs = {}   # (expr, mono) -> {other mono: (key, occ key)}
        self.tcubes = {}   # (expr, mono) -> cube keys
        for e, expr in self.exprs.items():
            items = list(expr.items())
            expr.clear()
            for m, c in items:
                if budget.spent():  # stop: every expression keeps its terms; nothing is extracted
                    expr.clear()
                    expr.update(items)
                    self.heap.clear()
                    return
                self._add_term(e, m, c)

    # -- table maintenance -------------------------------------------------
    def _pair(self, e, m1, c1, m2, c2):
        """Register the pair of terms (m1, c1), (m2, c2) of expression e;
        returns (key, occurrence key)."""
        g = m_gcd(m1, m2)
        if g:
            d1 = m_div(m1, g)
            d2 = m_div(m2, g)
        else:
            d1, d2 = m1, m2
        if d2 < d1:
            d1, d2, m1, m2, c1, c2 = d2, d1, m2, m1, c2, c1
        n1, q1 = c1.numerator, c1.denominator
        rn, rd = c2.numerator * q1, c2.denominator * n1
        if rd < 0:
            rn, rd = -rn, -rd
        gg = math.gcd(rn, rd)
        if gg != 1:
            rn //= gg
            rd //= gg
        key = (_D, d1, d2, (rn, rd))
        l1 = len(m1)
        l2 = len(m2)
        bc = 0
        if l1:
            bc += l1 - (1 if c1 == 1 or c1 == -1 else 0)
        if l2:
            bc += l2 - (1 if c2 == 1 or c2 == -1 else 0)
        okey = (e, m1, m2)
        self.occ[key][okey] = (c1, g, (abs(n1), q1), bc)
        self.dirty.add(key)
        return key, okey

    def _unregister(self, key, okey):
        tab = self.occ[key]
        del tab[okey]
        if not tab:
            del self.occ[key]
        self.lazy.add(key)

    def _cubes(self, e, m, c):
        """Register the cubes of term (m, c) of e; returns their keys."""
        n = len(m)
        if n == 0:
            return ()
        keys = []
        if "L" in self.kinds and n >= 2:
            # distinct variables with exponents
            vs = []
            i = 0
            while i < n:
                j = i
                while j < n and m[j] == m[i]:
                    j += 1
                vs.append((m[i], j - i))
                i = j
            for a in range(len(vs)):
                xa, ea = vs[a]
                if ea >= 2:
                    keys.append(((_L, xa, xa), ea // 2))
                for b in range(a + 1, len(vs)):
                    xb, eb = vs[b]
                    keys.append(((_L, xa, xb), min(ea, eb)))
        if "K" in self.kinds and c != 1 and c != -1:
            ac = (abs(c.numerator), c.denominator)
            prev = None
            for x in m:
                if x != prev:
                    keys.append(((_K, ac, x), 1))
                    prev = x
        occ = self.occ
        okey = (e, m)
        out = []
        for key, k in keys:
            occ[key][okey] = k
            out.append(key)
        self.dirty.update(out)
        return out

    def _remove_term(self, e, m):
        expr = self.exprs[e]
        c = expr.pop(m)
        tp = self.tpairs
        for m2, (key, okey) in tp.pop((e, m)).items():
            self._unregister(key, okey)
            del tp[(e, m2)][m]
        okey = (e, m)
        for key in self.tcubes.pop(okey):
            self._unregister(key, okey)
        return c

    def _add_term(self, e, m, c):
        expr = self.exprs[e]
        assert m not in expr
        mine = {}
        if "D" in self.kinds:
            tp = self.tpairs
            for m2, c2 in expr.items():
                rec = self._pair(e, m2, c2, m, c)
                mine[m2] = rec
                tp[(e, m2)][m] = rec
        self.tpairs[(e, m)] = mine
        expr[m] = c
        self.tcubes[(e, m)] = self._cubes(e, m, c)

    def _add_expr(self, v):
        expr = self.S.defs[v]
        self.exprs[v] = {}
        for m, c in expr.items():
            self._add_term(v, m, c)
        self.S.defs[v] = self.exprs[v]

    # -- gains -------------------------------------------------------------
    def _plan(self, key):
        """Return (dmult, dadd, plan): exact savings of a candidate."""
        tab = self.occ.get(key)
        if not tab:
            return 0, 0, None
        kind = key[0]
        if kind == _L:
            return sum(tab.values()) - 1, 0, None
        if kind == _K:
            return len(tab) - 1, 0, None
        # double cube
        exprs = self.exprs
        if len(tab) == 1:
            # fast path: a single occurrence (most pairs), no provider
            ((e, mA, mB), (c, g, ck, bc)), = tab.items()
            _, d1, d2, rk = key
            l1, l2 = len(d1), len(d2)
            inv = (abs(rk[1]), abs(rk[0]))
            best = None
            for sk in (ck, (1, 1), inv):
                cv = 0
                if l1:
                    cv += l1 - (1 if sk == (1, 1) else 0)
                if l2:
                    cv += l2 - (1 if sk == inv else 0)
                tot = cv + len(g) + (0 if sk == ck else 1)
                if best is None or tot < best[0] or (
                        tot == best[0] and sk < best[1]):
                    best = (tot, sk)
            sk = best[1]
            return (bc - best[0], 0,
                    ([(e, mA, mB, c, g)], Fraction(sk[0], sk[1]), None))
        provider = None
        for (e, mA, mB), (c, g, _, _) in tab.items():
            if not g and len(exprs[e]) == 2:
                provider = (e, c)
                if e not in self.outputs:
                    break
        res = self._plan_dc(key, tab, None)
        if provider is not None:
            alt = self._plan_dc(key, tab, provider)
            if res is None or (alt is not None and
                               self._prio(alt[0], alt[1]) >=
                               self._prio(res[0], res[1])):
                res = alt
        if res is None:
            return 0, 0, None
        return res

    def _prio(self, dm, da):
        return self.pm * dm + self.pa * da

    def _plan_dc(self, key, tab, provider):
        """Plan for a double cube: select non-overlapping occurrences and the
        best normalisation ``v = s*d1 + s*r*d2`` (or reuse ``provider``, an
        existing 2-term expression equal to ``c*(d1 + r*d2)``)."""
        _, d1, d2, rk = key
        exprs = self.exprs
        used = {}
        sel = []
        before = 0
        base_after = 0
        counts = defaultdict(int)
        pe = provider[0] if provider is not None else -1
        for (e, mA, mB), (c, g, ck, bc) in tab.items():
            if e == pe:
                continue
            u = used.get(e)
            if u is None:
                used[e] = {mA, mB}
            elif mA in u or mB in u:
                continue
            else:
                u.add(mA)
                u.add(mB)
            before += bc
            base_after += len(g)
            counts[ck] += 1
            sel.append((e, mA, mB, c, g))
        n = len(sel)
        if n == 0:
            return None
        if provider is not None:
            c = provider[1]
            after = base_after + n - counts.get(
                (abs(c.numerator), c.denominator), 0)
            return before - after, n, (sel, c, provider[0])
        l1, l2 = len(d1), len(d2)
        inv = (abs(rk[1]), abs(rk[0]))
        best = None
        cands = set(counts)
        cands.add((1, 1))
        cands.add(inv)
        for sk in cands:
            cv = 0
            if l1:
                cv += l1 - (1 if sk == (1, 1) else 0)
            if l2:
                cv += l2 - (1 if sk == inv else 0)
            tot = cv + base_after + n - counts.get(sk, 0)
            if best is None or tot < best[0] or (tot == best[0] and sk < best[1]):
                best = (tot, sk)
        sk = best[1]
        return before - best[0], n - 1, (sel, Fraction(sk[0], sk[1]), None)

    def _refresh(self):
        rng = self.rng
        om, oa = self.wm, self.wa
        lazy = self.lazy
        for key in lazy:
            # only lost occurrences: the stored gain is an upper bound,
            # re-evaluate when it reaches the top of the heap
            if key in self.dirty:
                continue
            if key in self.occ:
                self.stale.add(key)
            else:
                self.version[key] += 1
                self.stale.discard(key)
        lazy.clear()
        for key in self.dirty:
            self.version[key] += 1
            self.stale.discard(key)
            if key not in self.occ:
                continue
            dm, da, _ = self._plan(key)
            if om * dm + oa * da > 0:
                g = self.pm * dm + self.pa * da
                tb = rng.random() if rng is not None else 0.0
                if self.noise and rng is not None:
                    g += self.noise * rng.random()
                self.count += 1
                heapq.heappush(self.heap,
                               (-g, tb, self.count, key, self.version[key]))
        self.dirty.clear()

    def _pop(self):
        heap = self.heap
        stale = self.stale
        while heap:
            _, _, _, key, ver = heapq.heappop(heap)
            if ver != self.version[key]:
                continue
            if key in stale:
                stale.discard(key)
                self.dirty.add(key)
                self._refresh()
                continue
            return key
        return None

    # -- application ---------------------------------------------------------
    def _apply(self, key):
        S = self.S
        kind = key[0]
        if kind == _L:
            _, x, y = key
            v = S.new_var({(x, y): ONE}, frozen=True)
            for (e, m), k in list(self.occ[key].items()):
                c = self._remove_term(e, m)
                rest = m_div(m, (x,) * k + (y,) * k if x != y else (x,) * (2 * k))
                self._add_term(e, m_mul(rest, (v,) * k), c)
            return
        if kind == _K:
            _, ak, x = key
            a = Fraction(ak[0], ak[1])
            v = S.new_var({(x,): a}, frozen=True)
            for (e, m) in list(self.occ[key]):
                c = self._remove_term(e, m)
                rest = m_div(m, (x,))
                self._add_term(e, m_mul(rest, (v,)), c / a)
            return
        _, d1, d2, rk = key
        r = Fraction(rk[0], rk[1])
        dm, da, plan = self._plan(key)
        if plan is None or self.wm * dm + self.wa * da <= 0:
            return
        sel, s, provider = plan
        if provider is None:
            v = S.new_var({d1: s, d2: s * r})
        else:
            v = provider
        for e, mA, mB, c, gm in sel:
            self._remove_term(e, mA)
            self._remove_term(e, mB)
            nm = m_mul(gm, (v,))
            expr = self.exprs[e]
            nc = c / s
            if nm in expr:  # can only happen with a provider
                oc = self._remove_term(e, nm)
                nc = nc + oc
            if nc:
                self._add_term(e, nm, nc)
        if provider is None:
            self._add_expr(v)

    def candidates(self, k):
        """The ``k`` best candidates (exact gains), best first."""
        self._refresh()
        self.dirty.update(self.stale)
        self.stale.clear()
        self._refresh()
        out = []
        seen = set()
        for entry in sorted(self.heap):
            key = entry[3]
            if entry[4] != self.version[key] or key in seen:
                continue
            seen.add(key)
            out.append(key)
            if len(out) >= k:
                break
        return out

    def force(self, key):
        """Apply candidate ``key`` now."""
        self._refresh()
        self._apply(key)

    def run(self):
        while not budget.spent():  # every step leaves a valid System: stop between two
            self._refresh()
            key = self._pop()
            if key is None:
                break
            self._apply(key)
        return self.S


def fast_extract(S: System, *, wm=1, wa=1, add_bias=1, seed=None,
                 kinds="DLK", noise=0.0) -> System:
    """FX-style greedy extraction (in place). ``seed=None``: deterministic
    first-come tie-breaking; otherwise random tie-breaking with that seed.
    ``kinds`` selects candidate types: D (double cubes), L (literal cubes),
    K (coefficient cubes).

    Candidates are accepted only if they lower ``wm*mult + wa*add``, but
    they are *ranked* by ``wm*dmult + add_bias*wa*dadd``: ``add_bias > 1``
    prefers sharing sums (every shared occurrence of a divisor saves an
    addition) over Horner-like single-expression factoring, which often
    ends with fewer multiplications too."""
    rng = random.Random(seed) if seed is not None else None
    return _FX(S, wm=wm, wa=wa, add_bias=add_bias, rng=rng, kinds=kinds,
               noise=noise).run()


# --------------------------------------------------------------------------
# Cleanup
# --------------------------------------------------------------------------


def _apply_subst(S: System, subst):
    """Replace variables by ``coef*var`` (var None: a constant) everywhere;
    ``subst``: v -> (coef, var or None), chains allowed."""
    if not subst:
        return

    def resolve(v):
        c, u = subst[v]
        while u is not None and u in subst:
            c2, u2 = subst[u]
            c, u = c * c2, u2
        return c, u
    res = {v: resolve(v) for v in subst}
    for w, e in list(S.defs.items()):
        if not any(x in res for m in e for x in m):
            continue
        ne = {}
        for m, c in e.items():
            if any(x in res for x in m):
                rest = []
                for x in m:
                    r = res.get(x)
                    if r is None:
                        rest.append(x)
                    else:
                        c = c * r[0]
                        if r[1] is not None:
                            rest.append(r[1])
                m = tuple(sorted(rest))
            ne[m] = ne.get(m, 0) + c
        S.defs[w] = {m: c for m, c in ne.items() if c}


def cleanup(S: System, *, wm=1, wa=1) -> System:
    """Cost-neutral / cost-reducing simplifications (in place), in linear
    passes repeated until nothing changes:

    * aliases ``v = +-u`` and constants are substituted (an output that is
      an alias of a private intermediate takes over its definition);
    * single-use intermediates defined by a single product are inlined when
      that is not more expensive;
    * single-use sums that appear as a bare ``+-v`` addend are inlined when
      that is not more expensive."""
    outs = set(S.outputs)
    ni = S.n_inputs
    for _ in range(100):
        changed = False
        live = S.live()
        subst = {}
        taken = set()
        for v in live:
            if v not in outs:
                continue
            e = S.defs[v]
            if len(e) != 1:
                continue
            (m, c), = e.items()
            if (len(m) == 1 and (c == 1 or c == -1) and m[0] >= ni
                    and m[0] not in outs and m[0] not in taken):
                u = m[0]
                taken.add(u)
                S.defs[v] = {mm: cc * c for mm, cc in S.defs[u].items()}
                S.frozen.discard(v)
                if u in S.frozen:
                    S.frozen.add(v)
                    S.frozen.discard(u)
                del S.defs[u]
                subst[u] = (c, v)
        for v in live:
            if v in outs or v in subst:
                continue
            e = S.defs[v]
            if not e:
                subst[v] = (Fraction(0), None)
            elif len(e) == 1:
                (m, c), = e.items()
                if not m:
                    subst[v] = (c, None)
                elif len(m) == 1 and (c == 1 or c == -1):
                    subst[v] = (c, m[0])
                else:
                    continue
            else:
                continue
            del S.defs[v]
            S.frozen.discard(v)
        if subst:
            _apply_subst(S, subst)
            changed = True
            live = S.live()
        # single-use inlining, one sweep in topological order
        users = defaultdict(list)
        uses = defaultdict(int)
        for w in live:
            for m in S.defs[w]:
                for x in m:
                    uses[x] += 1
                for x in set(m):
                    users[x].append(w)
        for v in live:
            if v in outs or uses.get(v, 0) != 1:
                continue
            w = users[v][0]
            ew = S.defs[w]
            ev = S.defs[v]
            (mw, cw), = [(m, c) for m, c in ew.items() if v in m]
            done = False
            if len(ev) == 1:
                (mv, cv), = ev.items()
                rest = m_mul(tuple(x for x in mw if x != v), mv)
                nc = cw * cv
                if rest in ew:
                    continue
                before = _tc(cv, len(mv), wm) + _tc(cw, len(mw), wm)
                if _tc(nc, len(rest), wm) <= before:
                    del ew[mw]
                    ew[rest] = nc
                    done = True
            elif mw == (v,) and (cw == 1 or cw == -1):
                if any(m in ew for m in ev):
                    continue
                before = sum(_tc(c, len(m), wm) for m, c in ev.items())
                after = sum(_tc(c * cw, len(m), wm) for m, c in ev.items())
                if after <= before:
                    del ew[mw]
                    for m, c in ev.items():
                        ew[m] = c * cw
                    done = True
            if done:
                for m in ev:
                    for x in set(m):
                        users[x] = [w if y == v else y for y in users[x]]
                del S.defs[v]
                S.frozen.discard(v)
                changed = True
        if not changed:
            break
    return S


def split_doubles(program, *, wm=1, wa=1):
    """Rewrite addends ``+-2*P`` as ``+-P +-P`` when an addition is cheaper
    than a multiplication, or ties (ties -> fewer multiplications).  If the
    product P has more than one factor (or a square) it first becomes a
    temporary ``_dN = P`` (same multiplications, minus the coefficient)."""
    if wa > wm:
        return list(program)
    names = set()
    for a in program:
        names.add(a.target)
        for _, f in a.addends:
            names.update(n for n, _ in f)
    counter = 0
    out = []
    for a in program:
        adds = []
        for c, f in a.addends:
            if (c == 2 or c == -2) and f:
                h = c / 2
                if len(f) == 1 and f[0][1] == 1:
                    adds += [(h, f), (h, f)]
                    continue
                while f"_d{counter}" in names:
                    counter += 1
                t = f"_d{counter}"
                names.add(t)
                out.append(Assignment(t, ((ONE, f),)))
                adds += [(h, ((t, 1),)), (h, ((t, 1),))]
            else:
                adds.append((c, f))
        out.append(Assignment(a.target, tuple(adds)))
    return out


def format_program(program) -> str:
    """Human-readable listing with per-line (mult, add) costs."""
    lines = []
    for a in program:
        m, ad = cost([a])
        terms = []
        for c, f in a.addends:
            fs = "*".join(n if e == 1 else f"{n}^2" for n, e in f)
            if not f:
                terms.append(str(c))
            elif c == 1:
                terms.append(fs)
            elif c == -1:
                terms.append("-" + fs)
            else:
                terms.append(f"{c}*{fs}")
        lines.append(f"{a.target} = {' + '.join(terms) or '0'}    # {m}M {ad}A")
    return "\n".join(lines)


# --------------------------------------------------------------------------
# Paper passes: monomial extraction (eqs. 14-15) and product division (16)
# --------------------------------------------------------------------------


class _Pool:
    """Hash-consing of expressions up to a constant factor."""

    def __init__(self, S: System):
        self.S = S
        self.table = {}
        for v in S.live():
            if v not in S.frozen and len(S.defs[v]) >= 2:
                key, lead = _normalise(S.defs[v])
                self.table.setdefault(key, (v, lead))

    def get(self, expr):
        """-> (var, scale) with expr == scale*var; creates var if needed.
        A new var is scaled so that its most common |coef| becomes 1 when
        that saves multiplications."""
        key, lead = _normalise(expr)
        hit = self.table.get(key)
        if hit is not None:
            v, vlead = hit
            return v, lead / vlead
        cnt = defaultdict(int)
        for m, c in expr.items():
            if m:
                cnt[abs(c)] += 1
        s = ONE
        if cnt:
            cand = max(cnt, key=lambda a: (cnt[a], -a))
            if cnt[cand] > cnt.get(ONE, 0) + 1:
                s = cand
        v = self.S.new_var({m: c / s for m, c in expr.items()})
        self.table[key] = (v, lead / s)
        return v, s


def extract_monomials(S: System, *, wm=1, wa=1, max_degree=1) -> System:
    """Paper eqs. (14)-(15): greedy monomial extraction (in place).

    Repeatedly choose the monomial ``mu`` (a variable, or up to
    ``max_degree`` variables) whose extraction ``Y = mu*Y1 + Y2`` saves the
    most multiplications summed over all expressions, apply it to every
    expression where it saves, and hash-cons the quotients ``Y1`` (up to a
    constant factor) so equal quotients are shared: a multivariate Horner
    scheme shared across outputs."""
    wm, wa = _int_weights(wm, wa)
    pool = _Pool(S)
    while True:
        live = [v for v in S.live() if v not in S.frozen]
        # candidate monomials -> list of (expr, terms)
        cands = defaultdict(lambda: defaultdict(list))
        for e in live:
            expr = S.defs[e]
            if len(expr) < 2:
                continue
            for m in expr:
                seen = set(m)
                for x in seen:
                    cands[(x,)][e].append(m)
                if max_degree >= 2:
                    sm = sorted(seen)
                    for i, x in enumerate(sm):
                        if m.count(x) >= 2:
                            cands[(x, x)][e].append(m)
                        for y in sm[i + 1:]:
                            cands[(x, y)][e].append(m)
        best = None
        quot_seen = {}
        for mu, per in cands.items():
            total = 0
            plan = []
            for e, terms in per.items():
                if len(terms) < 2:
                    continue
                expr = S.defs[e]
                q = {m_div(m, mu): expr[m] for m in terms}
                if len(q) == len(expr) and e not in S.outputs:
                    # whole expression: Y = mu*Y1 only helps via sharing
                    pass
                save = sum(_tc(expr[m], len(m), wm) for m in terms)
                key, lead = _normalise(q)
                hit = pool.table.get(key) or quot_seen.get(key)
                after = _tc(ONE, len(mu) + 1, wm)
                if hit is None:
                    after += sum(_tc(c, len(m), wm) for m, c in q.items())
                    after += wa * (len(q) - 1)
                save += wa * (len(terms) - 1) - after
                if save > 0:
                    total += save
                    plan.append(e)
            if plan and (best is None or total > best[0]):
                best = (total, mu, plan)
        if best is None:
            break
        _, mu, plan = best
        for e in plan:
            expr = S.defs[e]
            terms = [m for m in expr if m_divides(mu, m)]
            q = {m_div(m, mu): expr.pop(m) for m in terms}
            v, sc = pool.get(q)
            nm = m_mul(mu, (v,))
            expr[nm] = expr.get(nm, 0) + sc
            if not expr[nm]:
                del expr[nm]
    return S


def _kernels(expr):
    """Kernels of an expression: list of (cokernel monomial, kernel dict).
    A kernel is a cube-free (no common monomial factor) quotient with >= 2
    terms.  Standard recursive enumeration (Brayton-McMullen)."""
    out = []
    seen = set()

    def cube_free(f):
        g = None
        for m in f:
            g = m if g is None else m_gcd(g, m)
            if not g:
                return f, ()
        return {m_div(m, g): c for m, c in f.items()}, g

    def rec(f, co, start):
        vars_ = sorted({x for m in f for x in m})
        for x in vars_:
            if x < start:
                continue
            terms = [m for m in f if x in m]
            if len(terms) < 2:
                continue
            g = terms[0]
            for m in terms[1:]:
                g = m_gcd(g, m)
            if any(y < x for y in g):
                continue
            k = {m_div(m, g): f[m] for m in terms}
            kco = m_mul(co, g)
            sig = (kco, tuple(sorted(k)))
            if sig in seen:
                continue
            seen.add(sig)
            out.append((kco, k))
            rec(k, kco, x + 1)

    f, g = cube_free(expr)
    if len(f) >= 2:
        out.append((g, f))
        seen.add((g, tuple(sorted(f))))
        rec(f, g, 0)
    return out


def _divide(expr, kernel):
    """Algebraic division by a kernel (with coefficients): the largest Q
    with Q*kernel a subset (same coefficients, no monomial collisions) of
    expr.  Returns Q as a dict (possibly empty)."""
    ks = list(kernel.items())
    m0, c0 = ks[0]
    q = {}
    for m, c in expr.items():
        if m_divides(m0, m):
            q[m_div(m, m0)] = c / c0
    for mk, ck in ks[1:]:
        if not q:
            return {}
        nq = {}
        for mq, cq in q.items():
            t = m_mul(mq, mk)
            if expr.get(t) == cq * ck:
                nq[mq] = cq
        q = nq
    if q:
        prods = {m_mul(mq, mk) for mq in q for mk, _ in ks}
        if len(prods) != len(q) * len(ks):
            return {}
    return q


def divide_products(S: System, *, wm=1, wa=1, max_iter=10000) -> System:
    """Paper eq. (16): product division (in place).

    Repeatedly pick the kernel K (a cube-free sum with >= 2 addends, shared
    up to a constant factor) whose division ``Y = Q*K + R`` saves the most
    over all expressions, and apply it everywhere it saves.  ``K`` and (if
    it has >= 2 terms) ``Q`` become new expressions that are divided further
    in later rounds."""
    wm, wa = _int_weights(wm, wa)
    pool = _Pool(S)
    kcache = {}
    for _ in range(max_iter):
        live = [v for v in S.live() if v not in S.frozen]
        index = defaultdict(set)   # kernel key -> expressions
        kdef = {}
        for e in live:
            expr = S.defs[e]
            if len(expr) < 2:
                continue
            sig = tuple(expr.items())
            ks = kcache.get(sig)
            if ks is None:
                ks = kcache[sig] = _kernels(expr)
            for co, k in ks:
                key, lead = _normalise(k)
                index[key].add(e)
                if key not in kdef:
                    kdef[key] = {m: c / lead for m, c in k.items()}
        best = None
        for key, exprs in index.items():
            k = kdef[key]
            hit = pool.table.get(key)
            total = 0
            plan = []
            for e in sorted(exprs):
                if hit is not None and hit[0] == e:
                    continue
                expr = S.defs[e]
                q = _divide(expr, k)
                if not q:
                    continue
                if len(q) == 1 and len(expr) == len(k) and not next(iter(q)):
                    continue  # expr is a multiple of the kernel itself
                before = sum(_tc(expr[m_mul(mq, mk)], len(mq) + len(mk), wm)
                             for mq in q for mk in k)
                before += wa * (len(q) * len(k) - 1)
                if len(q) == 1:
                    (mq, cq), = q.items()
                    after = _tc(cq, len(mq) + 1, wm)
                else:
                    after = wm + sum(_tc(c, len(m), wm) for m, c in q.items())
                    after += wa * (len(q) - 1)
                plan.append((e, q))
                total += before - after
            if not plan:
                continue
            if hit is None:
                total -= sum(_tc(c, len(m), wm) for m, c in k.items())
                total -= wa * (len(k) - 1)
            if total > 0 and (best is None or total > best[0]):
                best = (total, key, plan)
        if best is None:
            break
        _, key, plan = best
        kv, ks = pool.get(kdef[key])
        for e, q in plan:
            expr = S.defs[e]
            for mq in q:
                for mk in kdef[key]:
                    del expr[m_mul(mq, mk)]
            if len(q) == 1:
                (mq, cq), = q.items()
                nm, nc = m_mul(mq, (kv,)), cq * ks
            else:
                qv, qs = pool.get(q)
                nm, nc = tuple(sorted((qv, kv))), qs * ks
            expr[nm] = expr.get(nm, 0) + nc
            if not expr[nm]:
                del expr[nm]
    return S


# --------------------------------------------------------------------------
# Pipelines
# --------------------------------------------------------------------------


def _expand(S: System, v, max_terms=200):
    """Substitute the definition of intermediate ``v`` into its users,
    expanding products (undoes extractions).  Returns False (and changes
    nothing) if some user would exceed ``max_terms`` terms."""
    dv = S.defs[v]
    new = {}
    for w, e in S.defs.items():
        if w == v or not any(v in m for m in e):
            continue
        ne = {}
        for m, c in e.items():
            k = m.count(v)
            if not k:
                ne[m] = ne.get(m, 0) + c
                continue
            poly = {tuple(x for x in m if x != v): c}
            for _ in range(k):
                nxt = {}
                for a, ca in poly.items():
                    for b, cb in dv.items():
                        t = m_mul(a, b)
                        nxt[t] = nxt.get(t, 0) + ca * cb
                poly = nxt
            for t, ct in poly.items():
                ne[t] = ne.get(t, 0) + ct
        if len(ne) > max_terms:
            return False
        new[w] = {m: c for m, c in ne.items() if c}
    S.defs.update(new)
    del S.defs[v]
    S.frozen.discard(v)
    return True


def _score(S, wm, wa, split2):
    prog = S.to_program()
    if split2:
        prog = split_doubles(prog, wm=wm, wa=wa)
    m, a = cost(prog)
    return (wm * m + wa * a, m), prog


def polish(S: System, *, iters=20, seed=0, wm=1, wa=1, split2=True,
           frac=0.5, time_budget=None) -> System:
    """Large-neighbourhood search (ruin and recreate) around an optimised
    System: expand a random subset (up to ``frac``) of the intermediates
    back into their users, re-run :func:`fast_extract` (random bias and
    tie-breaking) and :func:`cleanup`, keep the result if it is not worse.
    Returns the best System (possibly ``S`` itself)."""
    rng = random.Random(seed)
    t0 = time.perf_counter()
    best = S
    best_score = _score(S, wm, wa, split2)[0]
    outs = set(S.outputs)
    for _ in range(iters):
        if budget.spent() or (time_budget is not None and time.perf_counter() - t0 > time_budget):
            break
        T = best.copy()
        inter = [v for v in T.live() if v not in outs]
        if not inter:
            break
        k = max(1, int(len(inter) * frac * rng.random()))
        for v in rng.sample(inter, k):
            _expand(T, v)
        fast_extract(T, wm=wm, wa=wa, add_bias=rng.choice(BIASES),
                     seed=rng.randrange(1 << 30))
        cleanup(T, wm=wm, wa=wa)
        sc = _score(T, wm, wa, split2)[0]
        if sc <= best_score:
            best, best_score = T, sc
    return best


def pilot_extract(S: System, *, width=3, steps=3, wm=1, wa=1, add_bias=1,
                  split2=True, deadline=None) -> System:
    """Pilot method (look-ahead greedy) around :func:`fast_extract`.

    For each of the first ``steps`` decisions, each of the ``width`` best
    candidates is tried and completed by the plain greedy (a roll-out); the
    candidate whose roll-out is cheapest is committed.  Returns the
    cheapest complete System seen (``S`` is not modified).  Cost: about
    ``steps*width`` greedy runs.  Early decisions matter: on paper6 this
    finds programs several operations cheaper than any plain greedy run.
    ``deadline``: a ``time.perf_counter()`` value after which no further
    step is started."""
    cur = S.copy()
    best = None
    for _ in range(steps):
        if budget.spent() or (deadline is not None and best is not None
                              and time.perf_counter() > deadline):
            break
        cands = _FX(cur, wm=wm, wa=wa, add_bias=add_bias).candidates(width)
        if not cands:
            break
        choice = None
        for key in cands:
            if budget.spent() and choice is not None:
                break
            T = cur.copy()
            fx = _FX(T, wm=wm, wa=wa, add_bias=add_bias)
            fx.force(key)
            fx.run()
            cleanup(T, wm=wm, wa=wa)
            sc = _score(T, wm, wa, split2)[0]
            if choice is None or sc < choice[0]:
                choice = (sc, key)
            if best is None or sc < best[0]:
                best = (sc, T)
        _FX(cur, wm=wm, wa=wa, add_bias=add_bias).force(choice[1])
    if best is None:
        T = cur.copy()
        fast_extract(T, wm=wm, wa=wa, add_bias=add_bias)
        cleanup(T, wm=wm, wa=wa)
        return T
    return best[1]


def _prepare_system(S, method):
    """A copy of ``S`` with outputs deduplicated as the method expects."""
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}")
    S = S.copy()
    # the paper (and the naive baseline) merge outputs equal up to sign only
    dedupe_outputs(S, up_to_scale=method not in
                   ("naive", "monomials", "products", "paper"))
    return S


def _run_method(base, method, *, seed=None, wm=1, wa=1, add_bias=1):
    """One run of a named pipeline on a copy of ``base`` -> System."""
    S = base.copy()
    if method == "naive":
        return S
    if method == "monomials":
        extract_monomials(S, wm=wm, wa=wa)
    elif method == "products":
        divide_products(S, wm=wm, wa=wa)
    elif method == "paper":
        divide_products(S, wm=wm, wa=wa)
        extract_monomials(S, wm=wm, wa=wa)
    elif method == "fx":
        fast_extract(S, wm=wm, wa=wa, add_bias=add_bias, seed=seed)
    elif method == "fx-staged":
        fast_extract(S, wm=wm, wa=wa, add_bias=add_bias, seed=seed,
                     kinds="D")
        fast_extract(S, wm=wm, wa=wa, add_bias=add_bias, seed=seed,
                     kinds="LK")
    elif method == "products+fx":
        divide_products(S, wm=wm, wa=wa)
        fast_extract(S, wm=wm, wa=wa, add_bias=add_bias, seed=seed)
    elif method == "monomials-fx":  # monomial and coefficient cubes only
        fast_extract(S, wm=wm, wa=wa, add_bias=add_bias, seed=seed, kinds="LK")
    cleanup(S, wm=wm, wa=wa)
    return S


METHODS = ("naive", "monomials", "products", "paper", "fx", "fx-staged",
           "products+fx", "monomials-fx")
RANDOMISED = ("fx", "fx-staged", "products+fx", "monomials-fx")
#: ranking biases tried in turn by the restart portfolio (see fast_extract)
BIASES = (2, 20, 1, 3, 10, 1000, 5)


#: effort presets: portfolio runs, pilot (width, steps), number of best
#: biases the pilot is run with, polish iterations
PRESETS = {
    "fast": dict(runs=1, pilot=None, pilot_biases=0, polish_iters=0),
    "default": dict(runs=4, pilot=(3, 2), pilot_biases=1, polish_iters=4),
    "high": dict(runs=7, pilot=(5, 10), pilot_biases=2, polish_iters=50),
    "max": dict(runs=7, pilot=(5, 40), pilot_biases=4, polish_iters=200),
}


def optimize(outputs, variables, *, check=False, **options):
    """:func:`optimize_system` on named polynomials ``outputs``: name -> {exponent tuple aligned
    with ``variables``: coef}. Returns a list of :class:`Assignment`."""
    S = System.from_outputs(outputs, variables)
    prog, _ = optimize_system(S, **options)
    if check:
        verify(prog, outputs, variables)
    return prog


def optimize_system(S: System, *, seed=0, effort="default", method="fx",
                    runs=None, pilot=..., pilot_biases=None, polish_iters=None,
                    wm=1, wa=1, split2=True, time_budget=None):
    """Build a cheap straight-line program for the outputs of ``S`` (which is not changed).

    ``method``: one of :data:`METHODS` (default ``"fx"``, the best).
    ``effort``: a key of :data:`PRESETS` ("fast", "default", "high",
    "max") or an int (= ``runs`` with the default preset otherwise);
    ``runs``/``pilot``/``pilot_biases``/``polish_iters`` override it.

    For the randomised methods the search is:

    1. a portfolio of ``runs`` greedy runs: the first ``len(BIASES)`` are
       deterministic with ranking bias ``BIASES[i]`` (see
       :func:`fast_extract`), later ones use random tie-breaking seeded
       from ``seed``;
    2. (``"fx"`` only) the pilot method :func:`pilot_extract` with
       ``pilot = (width, steps)``, once for each of the ``pilot_biases``
       best biases of step 1;
    3. (``"fx"`` only) ``polish_iters`` iterations of :func:`polish` on the
       best program so far.

    ``time_budget`` (seconds) skips remaining stages/iterations once spent
    (results then depend on machine speed; without it the result is
    deterministic for a given ``seed``).  Objective: ``wm*mult + wa*add``,
    ties -> fewer multiplications.  ``split2``: rewrite ``2*P`` as
    ``P + P`` when additions are not dearer.  Returns the program (a list of
    :class:`Assignment`) and the optimised System."""
    t0 = time.perf_counter()
    if isinstance(effort, int):
        cfg = dict(PRESETS["default"], runs=effort)
    else:
        cfg = dict(PRESETS[effort])
    if runs is not None:
        cfg["runs"] = runs
    if pilot is not ...:
        cfg["pilot"] = pilot
    if pilot_biases is not None:
        cfg["pilot_biases"] = pilot_biases
    if polish_iters is not None:
        cfg["polish_iters"] = polish_iters

    def out_of_time():
        return budget.spent() or (time_budget is not None
                                  and time.perf_counter() - t0 > time_budget)

    randomised = method in RANDOMISED
    n_runs = max(cfg["runs"], 1) if randomised else 1
    best = None
    by_bias = {}
    base = _prepare_system(S, method)
    for i in range(n_runs):
        bias = BIASES[i % len(BIASES)]
        rs = None if i < len(BIASES) else seed * 1000003 + i
        S = _run_method(base, method, seed=rs, wm=wm, wa=wa, add_bias=bias)
        sc, prog = _score(S, wm, wa, split2)
        if bias not in by_bias or sc < by_bias[bias]:
            by_bias[bias] = sc
        if best is None or sc < best[0]:
            best = (sc, prog, S)
        if out_of_time():
            break
    pl = cfg["pilot"]
    if method == "fx" and pl and pl[0] > 0 and pl[1] > 0:
        order = sorted(by_bias, key=lambda b: by_bias[b])
        for bias in order[:max(cfg["pilot_biases"], 0)]:
            if out_of_time():
                break
            S = pilot_extract(base, width=pl[0], steps=pl[1], wm=wm, wa=wa,
                              add_bias=bias, split2=split2,
                              deadline=None if time_budget is None
                              else t0 + time_budget)
            sc, prog = _score(S, wm, wa, split2)
            if sc < best[0]:
                best = (sc, prog, S)
    if method == "fx" and cfg["polish_iters"] > 0 and not out_of_time():
        rest = None
        if time_budget is not None:
            rest = max(time_budget - (time.perf_counter() - t0), 0.0)
        S = polish(best[2], iters=cfg["polish_iters"], seed=seed, wm=wm,
                   wa=wa, split2=split2, time_budget=rest)
        sc, prog = _score(S, wm, wa, split2)
        if sc <= best[0]:
            best = (sc, prog, S)
    return best[1], best[2]


def rebalance(S: System, *, max_rounds=20) -> System:
    """Coefficient rebalancing (in place): rescale intermediates
    ``v -> v/lam`` (its definition's coefficients divide by ``lam``, every
    use ``c*v^k*...`` becomes ``c*lam^k*v^k*...``) choosing ``lam`` per
    variable, by coordinate descent, to minimise the number of coefficients
    other than +-1 (each costs one multiplication).  Outputs and inputs keep
    their values; the program's value is unchanged."""
    outs = set(S.outputs)
    for _ in range(max_rounds):
        live = S.live()
        users = defaultdict(set)
        for w in live:
            for m in S.defs[w]:
                for x in m:
                    users[x].add(w)
        improved = False
        for v in live:
            if v in outs:
                continue
            dv = S.defs[v]
            defc = [abs(c) for m, c in dv.items() if m]
            uses = []   # (abs coef, k)
            for w in users[v]:
                for m, c in S.defs[w].items():
                    k = m.count(v)
                    if k:
                        uses.append((abs(c), k))
            if not uses:
                continue

            def total(lam):
                t = sum(1 for a in defc if a != lam)
                for a, k in uses:
                    if a * lam ** k != 1:
                        t += 1
                return t
            cur = total(ONE)
            cands = set(defc)
            for a, k in uses:
                if k == 1:
                    cands.add(1 / a)
            best = (cur, ONE)
            for lam in sorted(cands):
                t = total(lam)
                if t < best[0]:
                    best = (t, lam)
            if best[0] < cur:
                lam = best[1]
                S.defs[v] = {m: c / lam for m, c in dv.items()}
                for w in users[v]:
                    dw = S.defs[w]
                    for m in list(dw):
                        k = m.count(v)
                        if k:
                            dw[m] = dw[m] * lam ** k
                improved = True
        if not improved:
            break
    return S
