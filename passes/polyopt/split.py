"""Horner splitting of large expressions before the extraction (for ``factor{split=N}``).

The FX extraction's table of double cubes holds a pair for every two terms of an expression, so its
work and memory grow with the square of an expression's size: a polynomial of a few thousand terms
(a resultant, an expanded determinant) is out of its reach, and one of a few hundred takes
minutes. Splitting such an expression first, p = x·q + r by the variable x that the most of its
terms hold (the paper's monomial extraction of one variable, taken from the top, as a Horner
scheme), recursively until every part has at most N terms, leaves the extraction many small
expressions; their parts are definitions of the System, so it still finds what they share."""

from __future__ import annotations

from collections import Counter
from fractions import Fraction

from .system import ONE, System, m_mul


def _most_held(expr: dict) -> int:
    """The variable the most terms of ``expr`` hold (the smallest id of equals)."""
    held: Counter = Counter()
    for m in expr:
        held.update(set(m))
    return max(held, key=lambda v: (held[v], -v))


def _split(S: System, expr: dict, limit: int) -> dict:
    """``expr`` as x·q + r with q and r split alike: at most ``limit`` terms of its own (a part
    too large is a definition of its own)."""
    if len(expr) <= limit:
        return expr
    x = _most_held(expr)
    q: dict = {}
    r: dict = {}
    for m, c in expr.items():
        if x in m:
            i = m.index(x)
            q[m[:i] + m[i + 1:]] = c
        else:
            r[m] = c
    q = _split(S, q, limit)
    if len(q) == 1:
        ((mq, cq),) = q.items()
        out = {m_mul(mq, (x,)): cq}
    else:
        out = {m_mul((x,), (S.new_var(q),)): ONE}
    if r:
        r = _split(S, r, limit)
        if len(r) + len(out) > limit:
            r = {(S.new_var(r),): ONE}
        for m, c in r.items():
            out[m] = out.get(m, Fraction(0)) + c
    return {m: c for m, c in out.items() if c}


def split_large(S: System, limit: int) -> int:
    """Split every live definition of more than ``limit`` terms (in place); returns how many
    were split."""
    if limit < 2:
        raise ValueError("a split needs parts of at least 2 terms")
    done = 0
    for v in list(S.live()):
        if v not in S.frozen and len(S.defs[v]) > limit:
            S.defs[v] = _split(S, S.defs[v], limit)
            done += 1
    return done
