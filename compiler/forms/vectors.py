"""The vector algebra that the forms share: addends of formulas and 3-vectors of them.

A form writes each formula as a list of *terms* (coefficient, factors), where a factor repeated is
a square (eq. (13): E_j ∈ {1, 2}). A vector is three component codes, None for a component that is
zero by construction; vector expressions are built as three lists of terms, then stored component
by component (:func:`formula`). Every form imports this module; it imports only the graph.
"""

from __future__ import annotations

from fractions import Fraction
from typing import Iterable, Sequence

from ..graph import Addend, CalculatingGraph

Term = tuple[Fraction | int, Sequence[str]]
"""One addend as (coefficient, factors); a factor listed twice is squared."""

Vec = list  # three component codes, None for a component that is zero by construction
Terms = list  # the addends of one formula, as (coefficient, factors)

CROSS = ((1, 2), (2, 0), (0, 1))
"""The index pairs of the cross product: (a × b)_c = a_y b_z − a_z b_y for (y, z) = CROSS[c]."""


def addend(coef: Fraction | int, factors: Iterable[str]) -> Addend:
    """An addend from a list of factors in which a repeated factor becomes a square."""
    counts: dict[str, int] = {}
    for f in factors:
        counts[f] = counts.get(f, 0) + 1
    if any(e > 2 for e in counts.values()):
        raise ValueError(f"a factor occurs more than twice in {list(factors)}")
    return Addend(Fraction(coef), tuple(counts.items()))


def formula(graph: CalculatingGraph, code: str, terms: Iterable[Term]) -> str:
    """Add the formula variable ``code`` = Σ terms to ``graph``; its code."""
    graph.add_formula(code, [addend(c, f) for c, f in terms])
    return code


def cross(a: Sequence[str | None], b: Sequence[str | None], coef: Fraction | int = 1) -> list[Terms]:
    """The terms of coef·(a × b)."""
    out: list[Terms] = []
    for y, z in CROSS:
        t: Terms = []
        if a[y] is not None and b[z] is not None:
            t.append((coef, [a[y], b[z]]))
        if a[z] is not None and b[y] is not None:
            t.append((-coef, [a[z], b[y]]))
        out.append(t)
    return out


def matvec(M: Sequence[Sequence[str | None]], v: Sequence[str | None]) -> list[Terms]:
    """The terms of M·v."""
    return [[(1, [M[k][l], v[l]]) for l in range(3) if M[k][l] is not None and v[l] is not None]
            for k in range(3)]


def dot(a: Sequence[str | None], b: Sequence[str | None], coef: Fraction | int = 1) -> Terms:
    """The terms of coef·(a · b)."""
    return [(coef, [x, y]) for x, y in zip(a, b) if x is not None and y is not None]


def times(factors: Iterable[str], comps: Sequence[Terms]) -> list[Terms]:
    """Each term of ``comps`` multiplied by the variables ``factors``."""
    fs = list(factors)
    return [[(c, [*fs, *f]) for c, f in t] for t in comps]


def plus(*parts: Sequence[Terms]) -> list[Terms]:
    """Componentwise sums of term vectors."""
    return [[t for p in parts for t in p[k]] for k in range(3)]


def terms_of(v: Sequence[str | None], coef: Fraction | int = 1) -> list[Terms]:
    """A vector of codes as terms."""
    return [[(coef, [x])] if x is not None else [] for x in v]
