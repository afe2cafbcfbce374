"""Search around the greedy extraction: the pilot method (:func:`pilot_extract`, look-ahead by
greedy roll-outs over the first decisions) and large-neighbourhood search (:func:`polish`: expand
random intermediates back, extract again, keep if not worse)."""

from __future__ import annotations

import random
import time

from calcgraph.compiler import budget

from .cleanup import cleanup, scored_program
from .fast_extract import BIASES, FastExtractor, fast_extract
from .system import System, m_mul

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
    best_score = scored_program(S, wm, wa, split2)[0]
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
        sc = scored_program(T, wm, wa, split2)[0]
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
        cands = FastExtractor(cur, wm=wm, wa=wa, add_bias=add_bias).candidates(width)
        if not cands:
            break
        choice = None
        for key in cands:
            if budget.spent() and choice is not None:
                break
            T = cur.copy()
            fx = FastExtractor(T, wm=wm, wa=wa, add_bias=add_bias)
            fx.force(key)
            fx.run()
            cleanup(T, wm=wm, wa=wa)
            sc = scored_program(T, wm, wa, split2)[0]
            if choice is None or sc < choice[0]:
                choice = (sc, key)
            if best is None or sc < best[0]:
                best = (sc, T)
        FastExtractor(cur, wm=wm, wa=wa, add_bias=add_bias).force(choice[1])
    if best is None:
        T = cur.copy()
        fast_extract(T, wm=wm, wa=wa, add_bias=add_bias)
        cleanup(T, wm=wm, wa=wa)
        return T
    return best[1]
