"""The polynomial kernel: exact multivariate polynomials over Q in named basic quantities.

Analytical expressions (eqs. (12)-(13) with basic quantities as factors) live here. Expansion is
the hot spot of the reduction, so the kernel is python-flint's ``fmpq_mpoly``; the rest of calcgraph
only sees :class:`Ring` and :class:`Poly`, so the kernel can be replaced behind this interface.
"""

from __future__ import annotations

import functools
from fractions import Fraction
from typing import Iterable, Iterator, Mapping, Sequence

import flint
import numpy as np

from .counting import sum_mults

Monomial = tuple[int, ...]
_ONE = flint.fmpq(1)
_MINUS_ONE = flint.fmpq(-1)


def _fmpq(x: Fraction | int) -> flint.fmpq:
    x = Fraction(x)
    return flint.fmpq(x.numerator, x.denominator)


def _fraction(c: object) -> Fraction:
    return Fraction(int(c.p), int(c.q))  # type: ignore[attr-defined]


class Ring:
    """The polynomials over Q in the variables ``names`` (codes of basic quantities)."""

    __slots__ = ("names", "_ctx", "_index", "__weakref__")

    def __init__(self, names: Sequence[str]):
        names = tuple(names)
        if len(set(names)) != len(names):
            raise ValueError("a ring's variable names must be unique")
        self.names = names
        self._index = {n: i for i, n in enumerate(names)}
        self._ctx = flint.fmpq_mpoly_ctx.get(names if names else ("_",), "degrevlex")

    @staticmethod
    @functools.lru_cache(maxsize=256)
    def get(names: tuple[str, ...]) -> "Ring":
        return Ring(names)

    @property
    def nvars(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        return self._index[name]

    def __contains__(self, name: object) -> bool:
        return name in self._index

    def gen(self, name: str) -> "Poly":
        return Poly(self._ctx.gen(self._index[name]), self)

    def const(self, value: Fraction | int) -> "Poly":
        return Poly(self._ctx.constant(_fmpq(value)), self)

    def zero(self) -> "Poly":
        return self.const(0)

    def from_terms(self, terms: Mapping[Monomial, Fraction] | Iterable[tuple[Monomial, Fraction]]) -> "Poly":
        items = terms.items() if isinstance(terms, Mapping) else terms
        width = max(1, len(self.names))
        d: dict[tuple[int, ...], flint.fmpq] = {}
        for mono, coef in items:
            if coef == 0:
                continue
            mono = tuple(mono) if self.names else (0,)
            if len(mono) != width:
                raise ValueError("monomial of the wrong length")
            d[mono] = d.get(mono, 0) + _fmpq(coef)
        return Poly(self._ctx.from_dict(d), self)

    def monomial(self, factors: Mapping[str, int], coef: Fraction | int = 1) -> "Poly":
        mono = [0] * max(1, len(self.names))
        for name, e in factors.items():
            mono[self._index[name]] += e
        return self.from_terms({tuple(mono): Fraction(coef)})

    def __repr__(self) -> str:
        return f"Ring({', '.join(self.names)})"


class Poly:
    """An exact polynomial of a :class:`Ring`. Immutable; supports +, -, * and ** by an int."""

    __slots__ = ("_p", "ring")

    def __init__(self, p: flint.fmpq_mpoly, ring: Ring):
        self._p = p
        self.ring = ring

    # arithmetic ---------------------------------------------------------------------------------
    def _other(self, other: object) -> flint.fmpq_mpoly | flint.fmpq:
        if isinstance(other, Poly):
            if other.ring is not self.ring:
                raise ValueError("polynomials of different rings")
            return other._p
        if isinstance(other, (int, Fraction)):
            return _fmpq(other)
        return NotImplemented  # type: ignore[return-value]

    def __add__(self, other: object) -> "Poly":
        o = self._other(other)
        return NotImplemented if o is NotImplemented else Poly(self._p + o, self.ring)

    __radd__ = __add__

    def __sub__(self, other: object) -> "Poly":
        o = self._other(other)
        return NotImplemented if o is NotImplemented else Poly(self._p - o, self.ring)

    def __rsub__(self, other: object) -> "Poly":
        o = self._other(other)
        return NotImplemented if o is NotImplemented else Poly(o - self._p, self.ring)

    def __mul__(self, other: object) -> "Poly":
        o = self._other(other)
        return NotImplemented if o is NotImplemented else Poly(self._p * o, self.ring)

    __rmul__ = __mul__

    def __neg__(self) -> "Poly":
        return Poly(-self._p, self.ring)

    def __pow__(self, k: int) -> "Poly":
        return Poly(self._p ** k, self.ring)

    def __eq__(self, other: object) -> bool:
        if isinstance(other, Poly):
            return self.ring is other.ring and self._p == other._p
        if isinstance(other, (int, Fraction)):
            return self._p == _fmpq(other)
        return NotImplemented

    def __hash__(self) -> int:
        return hash((self.ring.names, tuple(self.terms())))

    # inspection ---------------------------------------------------------------------------------
    def terms(self) -> Iterator[tuple[Monomial, Fraction]]:
        """(exponent vector, coefficient) pairs; the vector has one entry per ring variable."""
        width = self.ring.nvars
        for mono, c in self._p.terms():
            yield tuple(int(e) for e in mono)[:width], _fraction(c)

    def to_dict(self) -> dict[Monomial, Fraction]:
        return dict(self.terms())

    def __len__(self) -> int:
        return len(self._p)

    def is_zero(self) -> bool:
        return self._p.is_zero()

    def is_constant(self) -> bool:
        return self._p.is_constant()

    def constant(self) -> Fraction:
        """The constant term."""
        zero = (0,) * max(1, self.ring.nvars)
        for mono, c in self._p.terms():
            if tuple(int(e) for e in mono) == zero:
                return _fraction(c)
        return Fraction(0)

    def variables(self) -> list[str]:
        """The names of the variables that occur."""
        if not self.ring.names or self._p.is_zero():
            return []
        degs = self._p.degrees()
        return [n for n, d in zip(self.ring.names, degs) if d > 0]

    def degree(self, name: str) -> int:
        return int(self._p.degrees()[self.ring.index(name)])

    def total_degree(self) -> int:
        return int(self._p.total_degree())

    # transformation -----------------------------------------------------------------------------
    def convert(self, ring: Ring) -> "Poly":
        """The same polynomial in another ring; every variable that occurs must exist there."""
        if ring is self.ring:
            return self
        missing = [n for n in self.variables() if n not in ring]
        if missing:
            raise ValueError(f"variable '{missing[0]}' is not in the target ring")
        if not self.ring.names:
            return ring.const(self.constant())
        return Poly(self._p.project_to_context(ring._ctx), ring)

    def compose(self, images: Mapping[str, "Poly"], ring: Ring) -> "Poly":
        """Substitute a polynomial of ``ring`` for each variable (variables not in ``images`` must
        exist in ``ring`` and map to themselves)."""
        if not self.ring.names:
            return ring.const(self.constant())
        gens = []
        for n in self.ring.names:
            gens.append(images[n]._p if n in images else (ring.gen(n)._p if n in ring else ring.zero()._p))
        return Poly(self._p.compose(*gens, ctx=ring._ctx), ring)

    def derivative(self, name: str) -> "Poly":
        return Poly(self._p.derivative(self.ring.index(name)), self.ring)

    def factor(self) -> tuple[Fraction, list[tuple["Poly", int]]]:
        c, facs = self._p.factor()
        return _fraction(c), [(Poly(f, self.ring), int(e)) for f, e in facs]

    # cost and evaluation ------------------------------------------------------------------------
    def cost(self) -> tuple[int, int]:
        """(multiplications, additions) of computing the expanded form term by term, by the one
        counting rule (:func:`compiler.counting.sum_mults`: a term of degree d costs d-1
        multiplications plus one for a coefficient other than ±1); k terms cost k-1 additions.
        The degrees are summed at C level, from the lengths of repeated derivatives."""

        p = self._p
        n = len(p)
        if n == 0:
            return 0, 0
        # Σ over terms of each exponent, from the lengths of repeated derivatives (C-level work)
        exps = 0
        for i, d in enumerate(p.degrees() if self.ring.names else ()):
            q = p
            for _ in range(int(d)):
                q = q.derivative(i)
                exps += len(q)
        const = p.constant_term() if hasattr(p, "constant_term") else self._constant_raw()
        coefs = p.coeffs()
        unit = coefs.count(_ONE) + coefs.count(_MINUS_ONE)
        nonconst = n - (1 if const != 0 else 0)
        scaled = n - unit - (1 if const != 0 and const != 1 and const != -1 else 0)
        return sum_mults(exps, nonconst, scaled), n - 1

    def _constant_raw(self) -> flint.fmpq:
        return self._p(*([0] * self.ring.nvars)) if self.ring.names else self._p.coeffs()[0] if len(self._p) else 0

    def evaluate(self, values: Mapping[str, np.ndarray | float]) -> np.ndarray | float:
        """Evaluate in floating point at ``values`` (arrays broadcast together)."""
        terms = list(self.terms())
        if not terms:
            return 0.0 * _first(values, self.variables())
        names = self.variables()
        idx = [self.ring.index(n) for n in names]
        total: np.ndarray | float = 0.0
        powers: dict[tuple[int, int], np.ndarray | float] = {}
        for mono, c in terms:
            t: np.ndarray | float = float(c)
            for n, i in zip(names, idx):
                e = mono[i]
                if e:
                    key = (i, e)
                    if key not in powers:
                        powers[key] = np.asarray(values[n], dtype=float) ** e
                    t = t * powers[key]
            total = total + t
        return total

    def __repr__(self) -> str:
        return f"Poly({self})"

    def __str__(self) -> str:
        return str(self._p) if self.ring.names else str(self.constant())


def _first(values: Mapping[str, object], names: Sequence[str]) -> float | np.ndarray:
    for v in values.values():
        return np.zeros_like(np.asarray(v, dtype=float))
    return 0.0


def poly_from_factors(terms: Iterable[tuple[Fraction, Iterable[tuple[str, int]]]]) -> Poly:
    """A polynomial from (coefficient, [(name, exponent), ...]) addends, in the ring of the names
    that occur (sorted)."""
    terms = [(Fraction(c), dict(f)) for c, f in terms]
    names = tuple(sorted({n for _, f in terms for n in f}))
    ring = Ring.get(names)
    return ring.from_terms([(tuple(f.get(n, 0) for n in names) or (0,), c) for c, f in terms])


@functools.lru_cache(maxsize=512)
def _lex_divisors(names: tuple[str, ...], pairs: tuple[tuple[str, str], ...]):
    elim = [x for x, _ in pairs]
    order = tuple(elim + [n for n in names if n not in elim])
    lex = flint.fmpq_mpoly_ctx.get(order, "lex")
    gens = {n: lex.gen(i) for i, n in enumerate(order)}
    return lex, [gens[x] ** 2 + gens[y] ** 2 - 1 for x, y in pairs]


def reduce_squares(polys: Sequence[Poly], pairs: Sequence[tuple[str, str]]) -> list[Poly]:
    """Reduce modulo x² + y² − 1 for every pair (x, y), eliminating x²: afterwards no term has x
    to a power above 1. The pairs must not share variables; the result is the unique normal form
    (the leading terms x² are coprime, so the identities form a Gröbner basis). The polynomials
    may belong to different rings; each pair whose x occurs in a ring needs y in it too."""
    out = []
    for p in polys:
        ring = p.ring
        degrees = p._p.degrees() if ring.names else ()
        use = tuple((x, y) for x, y in pairs if x in ring and degrees[ring.index(x)] >= 2)
        if not use:
            out.append(p)
            continue
        for x, y in use:
            if y not in ring:
                raise ValueError(f"reduce_squares needs '{y}' in the ring")
        lex, divisors = _lex_divisors(ring.names, use)
        f = p._p.project_to_context(lex)
        for d in divisors:
            f = divmod(f, d)[1]
        out.append(Poly(f.project_to_context(ring._ctx), ring))
    return out
