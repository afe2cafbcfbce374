"""FX-style greedy extraction with exact gains (beyond the paper): double-cube divisors (two-term
sums, up to a constant factor), two-literal cubes (with squares) and coefficient cubes, ranked
together by their exact change of ``wm·mult + wa·add``. What ``factor`` runs, and ``products``
(two-term divisors alone) and ``monomials`` (cubes alone) with ``algorithm=fx``."""

from __future__ import annotations

import heapq
import math
import random
from collections import defaultdict
from fractions import Fraction

from calcgraph.compiler import budget

from .system import ONE, System, int_weights, m_div, m_mul

_D, _L, _K = 0, 1, 2   # candidate kinds (ints: str hashes are randomised)


class FastExtractor:
    """Greedy extraction of

    * ``('D', d1, d2, r)``: double-cube divisor ``d1 + r*d2`` (d1, d2 coprime
      monomials, r rational), matched in any expression as
      ``c*g*d1 + c*r*g*d2`` for any co-factor ``c*g``;
    * ``('L', x, y)``: two-literal cube ``x*y`` (``x == y``: a square);
    * ``('K', a, x)``: coefficient cube ``a*x`` (matches terms ``+-a*x*...``).

    Gains are exact changes of ``wm*mult + wa*add``; candidates live in a
    lazy max-heap and are updated incrementally when terms change."""

    SWEEP_MIN = 10_000
    """Dead pairs below which :meth:`_sweep` does not run."""

    def __init__(self, S: System, *, wm=1, wa=1, add_bias=1, rng=None,
                 kinds="DLK", noise=0.0):
        self.S = S
        self.wm, self.wa = int_weights(wm, wa)
        self.pm, self.pa = int_weights(wm, wa * add_bias)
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
        # expr -> {mono: (coef, when it was added, numerator, denominator, coef is +-1,
        # (|numerator|, denominator))}: a pair of terms records when both were added, and is dead
        # once either was removed (_purge)
        self.tinfo = defaultdict(dict)
        self.gen = 0
        self.npairs = 0  # entries of the double cubes' table, and how many of them are dead: when
        self.ndead = 0   # most are, _sweep drops them all (memory stays within twice the live pairs)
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
        """Remove term m of e. Its pairs stay in the table, dead (:meth:`_purge` drops them when
        their divisor is next looked at): removing them here would cost a pass over e."""
        c = self.exprs[e].pop(m)
        okey = (e, m)
        info = self.tinfo[e]
        del info[m]
        if "D" in self.kinds:
            self.ndead += len(info)  # its pairs with the other terms
        for key in self.tcubes.pop(okey):
            self._unregister(key, okey)
        return c

    def _add_term(self, e, m, c):
        """Add term (m, c) to expression e and register its pairs with every other term of e
        (the pair table is most of the pass's work: its loop is written out) and its cubes."""
        expr = self.exprs[e]
        assert m not in expr
        self.gen += 1
        mygen = self.gen
        info = self.tinfo[e]
        bn, bq = c.numerator, c.denominator
        b_unit = bq == 1 and (bn == 1 or bn == -1)
        bck = (abs(bn), bq)
        if "D" in self.kinds:
            occ = self.occ
            dirty_add = self.dirty.add
            b = m
            lb = len(b)
            self.npairs += len(info)
            for a, (ca, agen, an, aq, au, ack) in info.items():
                # one merge of the sorted monomials a (the older term) and b: g = gcd, a/g, b/g
                la = len(a)
                i = j = 0
                g = []
                da = []
                db = []
                while i < la and j < lb:
                    x = a[i]
                    y = b[j]
                    if x == y:
                        g.append(x)
                        i += 1
                        j += 1
                    elif x < y:
                        da.append(x)
                        i += 1
                    else:
                        db.append(y)
                        j += 1
                if i < la:
                    da.extend(a[i:])
                if j < lb:
                    db.extend(b[j:])
                g = tuple(g)
                da = tuple(da)
                db = tuple(db)
                if db < da:  # the pair as (m1, c1), (m2, c2) with d1 <= d2
                    d1, d2, m1, m2, n1, q1, n2, q2 = db, da, b, a, bn, bq, an, aq
                    u1, u2, l1, l2 = b_unit, au, lb, la
                    c1, ck1 = c, bck
                    g1, g2 = mygen, agen
                else:
                    d1, d2, m1, m2, n1, q1, n2, q2 = da, db, a, b, an, aq, bn, bq
                    u1, u2, l1, l2 = au, b_unit, la, lb
                    c1, ck1 = ca, ack
                    g1, g2 = agen, mygen
                rn, rd = n2 * q1, q2 * n1
                if rd < 0:
                    rn, rd = -rn, -rd
                gg = math.gcd(rn, rd)
                if gg != 1:
                    rn //= gg
                    rd //= gg
                key = (_D, d1, d2, (rn, rd))
                bc = 0
                if l1:
                    bc += l1 - (1 if u1 else 0)
                if l2:
                    bc += l2 - (1 if u2 else 0)
                okey = (e, m1, m2)
                tab = occ[key]
                if okey in tab:  # a dead pair of the same terms: the new one goes last
                    del tab[okey]
                    self.npairs -= 1
                    self.ndead -= 1
                tab[okey] = (c1, g, ck1, bc, g1, g2)
                dirty_add(key)
        info[m] = (c, mygen, bn, bq, b_unit, bck)
        expr[m] = c
        self.tcubes[(e, m)] = self._cubes(e, m, c)

    def _add_expr(self, v):
        expr = self.S.defs[v]
        self.exprs[v] = {}
        for m, c in expr.items():
            self._add_term(v, m, c)
        self.S.defs[v] = self.exprs[v]

    def _purge(self, key):
        """Drop the dead pairs of double cube ``key`` (a term of theirs was removed); returns
        whether there were any. A key left without pairs leaves the table."""
        tab = self.occ.get(key)
        if not tab:
            return False
        tinfo = self.tinfo
        dead = []
        for ok, v in tab.items():
            info = tinfo[ok[0]]
            t1 = info.get(ok[1])
            t2 = info.get(ok[2])
            if t1 is None or t2 is None or t1[1] != v[4] or t2[1] != v[5]:
                dead.append(ok)
        if not dead:
            return False
        for ok in dead:
            del tab[ok]
        self.npairs -= len(dead)
        self.ndead -= len(dead)
        if not tab:
            del self.occ[key]
        return True

    def _sweep(self):
        """Drop every dead pair. A divisor that lost pairs is re-evaluated when it next reaches
        the top of the heap (as one whose pairs were removed one by one would be)."""
        for key in [k for k in self.occ if k[0] == _D]:
            if self._purge(key) and key not in self.dirty:
                if key in self.occ:
                    self.stale.add(key)
                else:
                    self.version[key] += 1
                    self.stale.discard(key)

    # -- gains -------------------------------------------------------------
    def _plan(self, key):
        """Return (dmult, dadd, plan): exact savings of a candidate."""
        kind = key[0]
        tab = self.occ.get(key)
        if kind == _D and tab:
            if len(tab) == 1:  # (the common case: _purge inlined)
                ((e, m1, m2), v), = tab.items()
                info = self.tinfo[e]
                t1 = info.get(m1)
                t2 = info.get(m2)
                if t1 is None or t2 is None or t1[1] != v[4] or t2[1] != v[5]:
                    del self.occ[key]
                    self.npairs -= 1
                    self.ndead -= 1
                    return 0, 0, None
            elif self._purge(key):
                tab = self.occ.get(key)
        if not tab:
            return 0, 0, None
        if kind == _L:
            return sum(tab.values()) - 1, 0, None
        if kind == _K:
            return len(tab) - 1, 0, None
        # double cube
        exprs = self.exprs
        if len(tab) == 1:
            # fast path: a single occurrence (most pairs), no provider
            ((e, mA, mB), (c, g, ck, bc, _, _)), = tab.items()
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
        for (e, mA, mB), (c, g, _, _, _, _) in tab.items():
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
        used = {}
        sel = []
        before = 0
        base_after = 0
        counts = defaultdict(int)
        pe = provider[0] if provider is not None else -1
        for (e, mA, mB), (c, g, ck, bc, _, _) in tab.items():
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
        if self.ndead > self.SWEEP_MIN and 2 * self.ndead > self.npairs:
            self._sweep()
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
            if key[0] == _D and self._purge(key):  # it lost pairs: its gain may be lower
                if key in self.occ:
                    self.dirty.add(key)
                    self._refresh()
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
        version = self.version
        for entry in self.heap:  # double cubes that lost pairs: re-evaluate them too
            key = entry[3]
            if key[0] == _D and entry[4] == version[key] and self._purge(key):
                if key in self.occ:
                    self.dirty.add(key)
                else:
                    version[key] += 1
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
    return FastExtractor(S, wm=wm, wa=wa, add_bias=add_bias, rng=rng, kinds=kinds,
               noise=noise).run()


#: ranking biases tried in turn by the restart portfolio (see fast_extract)
BIASES = (2, 20, 1, 3, 10, 1000, 5)
