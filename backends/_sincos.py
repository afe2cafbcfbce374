"""The numbers of the targets' own sine and cosine: a table at multiples of 2π/table and short
Taylor polynomials for the remainder (the C target's ``cg_sincos``, the NumPy target's ``_sincos``).

x = k·2π/table + r with k = round(x·table/2π) and |r| ≤ π/table; 2π/table is split into ``hi``
(short enough that k·hi is exact for every |x| < LIMIT) and ``lo``, so that r is exact to about
1e-16. Then sin r = r + r·z·(S3 + z·(S5 + …)) and cos r − 1 = z·(C2 + z·(C4 + …)) with z = r², and
sin x, cos x follow from the angle-sum formulas with the table's sin and cos of k·2π/table. Every
constant is correctly rounded (computed with 70 digits); the polynomials keep every term whose
bound on |r| ≤ π/table exceeds 1e-17, a twentieth of an ulp of 1.
"""

from __future__ import annotations

import functools
import math
from decimal import Decimal, localcontext
from fractions import Fraction

import attrs

LIMIT = 1.0e5
"""Beyond |x| < LIMIT (and for NaN or infinity) the targets call the library's sin and cos."""

_PI = Decimal("3.14159265358979323846264338327950288419716939937510582097494459230781640628620899")


def _sin_cos(x: Decimal) -> tuple[Decimal, Decimal]:
    """sin and cos of a Decimal by their series (|x| ≤ 2π, at the context's precision)."""
    s, c, term, k = Decimal(0), Decimal(0), Decimal(1), 0
    while True:
        if k % 2 == 0:
            c += term if k % 4 == 0 else -term
        else:
            s += term if k % 4 == 1 else -term
        k += 1
        term = term * x / k
        if abs(term) < Decimal(10) ** -60:
            return s, c


def taylor_terms(table: int) -> tuple[list[int], list[int]]:
    """The powers kept in sin r (odd, from 3) and cos r − 1 (even, from 2) for |r| ≤ π/table."""
    r = math.pi / table
    sin = [j for j in range(3, 30, 2) if r ** j / math.factorial(j) > 1e-17]
    cos = [j for j in range(2, 30, 2) if r ** j / math.factorial(j) > 1e-17]
    return sin, cos


@attrs.frozen
class SinCosConstants:
    table: int
    rows: tuple[tuple[float, float], ...]
    """(sin, cos) of k·2π/table, k = 0..table−1 (exactly 0 where they vanish)."""
    hi: float
    lo: float
    inv: float
    """table/2π."""
    sin_coefs: tuple[float, ...]
    """The coefficients of r³, r⁵, … in sin r."""
    cos_coefs: tuple[float, ...]
    """The coefficients of r², r⁴, … in cos r − 1."""


@functools.cache
def sincos_constants(table: int) -> SinCosConstants:
    """The constants for a table of ``table`` entries (a power of 2)."""
    assert table > 0 and table & (table - 1) == 0, table
    with localcontext() as ctx:
        ctx.prec = 70
        step = 2 * _PI / table
        rows = []
        for k in range(table):
            s, c = _sin_cos(step * k)
            s, c = (0 if abs(v) < Decimal(10) ** -50 else v for v in (s, c))  # the series' residue at k*pi/2
            rows.append((float(s), float(c)))
        kbits = math.ceil(math.log2(LIMIT * table / (2 * math.pi) + 1))  # |k| < 2^kbits for |x| < LIMIT
        m, e = math.frexp(float(step))
        hi = math.ldexp(math.floor(m * 2 ** (53 - kbits)) / 2 ** (53 - kbits), e)  # k*hi exact
        lo = float(step - Decimal(hi))
        inv = float(table / (2 * _PI))
    sin_terms, cos_terms = taylor_terms(table)
    coef = lambda j: float(Fraction((-1) ** (j // 2), math.factorial(j)))  # noqa: E731
    return SinCosConstants(table, tuple(rows), hi, lo, inv, tuple(map(coef, sin_terms)),
                           tuple(map(coef, cos_terms)))
