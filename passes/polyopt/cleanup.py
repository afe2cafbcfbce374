"""After extraction: alias removal and cost-neutral inlining (:func:`cleanup`), and ``2·P → P + P``
where additions are not dearer (:func:`split_doubles`)."""

from __future__ import annotations

from collections import defaultdict
from fractions import Fraction

from .system import Assignment, ONE, System, cost, m_mul, term_cost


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
                before = term_cost(cv, len(mv), wm) + term_cost(cw, len(mw), wm)
                if term_cost(nc, len(rest), wm) <= before:
                    del ew[mw]
                    ew[rest] = nc
                    done = True
            elif mw == (v,) and (cw == 1 or cw == -1):
                if any(m in ew for m in ev):
                    continue
                before = sum(term_cost(c, len(m), wm) for m, c in ev.items())
                after = sum(term_cost(c * cw, len(m), wm) for m, c in ev.items())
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


def scored_program(S: System, wm, wa, split2):
    """((weighted cost, mult), program) of ``S``'s program, after :func:`split_doubles` when
    ``split2``: how the search and the driver compare candidate systems."""
    prog = S.to_program()
    if split2:
        prog = split_doubles(prog, wm=wm, wa=wa)
    m, a = cost(prog)
    return (wm * m + wa * a, m), prog
