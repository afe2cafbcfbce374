"""The paper's literal algorithms: monomial extraction, eqs. (14)-(15) (:func:`extract_monomials`),
and division into products, eq. (16) (:func:`divide_products`). ``monomials{algorithm=paper}`` and
``products{algorithm=paper}`` run them, so that the paper's sequence can be compared with the FX
extraction."""

from __future__ import annotations

from collections import defaultdict

from calcgraph.compiler import budget

from .system import ONE, System, int_weights, m_div, m_divides, m_gcd, m_mul, normalise, term_cost


class _Pool:
    """Hash-consing of expressions up to a constant factor."""

    def __init__(self, S: System):
        self.S = S
        self.table = {}
        for v in S.live():
            if v not in S.frozen and len(S.defs[v]) >= 2:
                key, lead = normalise(S.defs[v])
                self.table.setdefault(key, (v, lead))

    def get(self, expr):
        """-> (var, scale) with expr == scale*var; creates var if needed.
        A new var is scaled so that its most common |coef| becomes 1 when
        that saves multiplications."""
        key, lead = normalise(expr)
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
    wm, wa = int_weights(wm, wa)
    pool = _Pool(S)
    while not budget.spent():  # every step leaves a valid System: stop between two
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
                save = sum(term_cost(expr[m], len(m), wm) for m in terms)
                key, lead = normalise(q)
                hit = pool.table.get(key) or quot_seen.get(key)
                after = term_cost(ONE, len(mu) + 1, wm)
                if hit is None:
                    after += sum(term_cost(c, len(m), wm) for m, c in q.items())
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
            if x < start or budget.spent():  # fewer kernels: fewer candidates, still valid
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
    wm, wa = int_weights(wm, wa)
    pool = _Pool(S)
    kcache = {}
    for _ in range(max_iter):
        if budget.spent():  # every step leaves a valid System: stop between two
            break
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
                key, lead = normalise(k)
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
                before = sum(term_cost(expr[m_mul(mq, mk)], len(mq) + len(mk), wm)
                             for mq in q for mk in k)
                before += wa * (len(q) * len(k) - 1)
                if len(q) == 1:
                    (mq, cq), = q.items()
                    after = term_cost(cq, len(mq) + 1, wm)
                else:
                    after = wm + sum(term_cost(c, len(m), wm) for m, c in q.items())
                    after += wa * (len(q) - 1)
                plan.append((e, q))
                total += before - after
            if not plan:
                continue
            if hit is None:
                total -= sum(term_cost(c, len(m), wm) for m, c in k.items())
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
