"""Exact numbers and small exact linear algebra.

Mechanism numbers are decimals in the input. They are read as :class:`fractions.Fraction` so that
model forming, zero elimination and identities such as s² + c² = 1 are exact. Floating point is used
only to evaluate or to emit code.
"""

from __future__ import annotations

import math
import re
from decimal import Decimal
from fractions import Fraction
from typing import Sequence

Vec3 = tuple[Fraction, Fraction, Fraction]
Mat3 = tuple[Vec3, Vec3, Vec3]

ZERO = Fraction(0)
ONE = Fraction(1)
IDENTITY: Mat3 = ((ONE, ZERO, ZERO), (ZERO, ONE, ZERO), (ZERO, ZERO, ONE))


MAX_MAGNITUDE = 10**15
"""The largest magnitude of an input number: far beyond any mechanism's (SI units), and small
enough that squares and products of them stay finite in double precision."""


_DECIMAL = re.compile(r"[+-]?([0-9]+\.?[0-9]*|\.[0-9]+)([eE][+-]?[0-9]+)?")
"""A number written as text: digits, an optional point and exponent."""


class TooLarge(ValueError):
    """A number beyond ±:data:`MAX_MAGNITUDE`."""


def exact(value: object) -> Fraction:
    """Convert a number read from input (int, Decimal, exact decimal string) into a Fraction.

    Floats are converted through their shortest repr, so ``0.1`` becomes 1/10, which is what the
    user wrote. Booleans are not numbers here; nor is anything beyond ±MAX_MAGNITUDE.
    """
    if isinstance(value, bool):
        raise TypeError("a boolean is not a number")
    if isinstance(value, Fraction):
        return value
    if isinstance(value, int):
        return _bounded(Fraction(value), value)
    if isinstance(value, Decimal):
        if not value.is_finite():
            raise ValueError(f"{value} is not a finite number")
        if value.adjusted() > 20:  # no Fraction of a huge exponent: it is out of range anyway
            raise TooLarge(f"{value} is too large (the limit is ±{MAX_MAGNITUDE:.0e})")
        return _bounded(Fraction(value), value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"{value} is not a finite number")
        return exact(Decimal(repr(value)))
    if isinstance(value, str):
        # a decimal as mechanism files write it: not Decimal's '1_0' (10), 'Infinity' or other digits than 0-9
        if not _DECIMAL.fullmatch(value.strip()):
            raise ValueError(f"'{value}' is not a number")
        return exact(Decimal(value.strip()))
    raise TypeError(f"{type(value).__name__} is not a number")


def read_float(text: str) -> float:
    """A number written on the command line (``--q 0.1,-2e-3``) as a float: a decimal as
    :func:`exact` reads one, or ``inf`` / ``nan`` (which callers refuse by name); a ValueError
    for anything else, such as Python's ``1_0``."""
    t = text.strip()
    if _DECIMAL.fullmatch(t) or t.lower().lstrip("+-") in ("inf", "infinity", "nan"):
        return float(t)
    raise ValueError(f"'{t}' is not a number")


def _bounded(x: Fraction, value: object) -> Fraction:
    if abs(x) > MAX_MAGNITUDE:
        raise TooLarge(f"{value} is too large (the limit is ±{MAX_MAGNITUDE:.0e})")
    return x


def format_exact(x: Fraction) -> str:
    """Print a rational as a plain decimal when it terminates, else as ``p/q``."""
    x = Fraction(x)
    if x.denominator == 1:
        return str(x.numerator)
    d = x.denominator
    twos = fives = 0
    while d % 2 == 0:
        d //= 2
        twos += 1
    while d % 5 == 0:
        d //= 5
        fives += 1
    if d != 1:
        return f"{x.numerator}/{x.denominator}"
    digits = max(twos, fives)
    scaled = x * 10**digits
    assert scaled.denominator == 1
    sign = "-" if scaled < 0 else ""
    s = str(abs(scaled.numerator)).rjust(digits + 1, "0")
    return f"{sign}{s[:-digits]}.{s[-digits:]}"


def matmul(a: Sequence[Sequence[Fraction]], b: Sequence[Sequence[Fraction]]) -> Mat3:
    return tuple(tuple(sum((a[i][k] * b[k][j] for k in range(3)), ZERO) for j in range(3))
                 for i in range(3))  # type: ignore[return-value]


def matvec(a: Sequence[Sequence[Fraction]], v: Sequence[Fraction]) -> Vec3:
    return tuple(sum((a[i][k] * v[k] for k in range(3)), ZERO) for i in range(3))  # type: ignore


def transpose(a: Sequence[Sequence[Fraction]]) -> Mat3:
    return tuple(tuple(a[j][i] for j in range(3)) for i in range(3))  # type: ignore[return-value]


def rotation_from_rpy(rpy: Sequence[float | Fraction], snap: float = 1e-10) -> Mat3:
    """The rotation R = Rz(yaw)·Ry(pitch)·Rx(roll) (URDF's convention) as an exact matrix.

    Where the rotation is within ``snap`` of a signed permutation matrix (quarter turns, as URDF
    files write them with a truncated π/2), the exact permutation is returned, so that zero
    elimination sees exact zeros and ones. Otherwise the matrix is built from a rational
    approximation of its quaternion, which makes it exactly orthogonal and within about 1e-15 of
    the floating-point rotation.
    """
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    m = [[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
         [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
         [-sp, cp * sr, cp * cr]]
    rounded = [[float(round(v)) for v in row] for row in m]
    if all(abs(m[i][j] - rounded[i][j]) <= snap for i in range(3) for j in range(3)):
        return tuple(tuple(Fraction(int(v)) for v in row) for row in rounded)  # type: ignore
    # quaternion (w, x, y, z) from rpy, then a rational approximation of it
    w = math.cos(r / 2) * math.cos(p / 2) * math.cos(y / 2) + math.sin(r / 2) * math.sin(p / 2) * math.sin(y / 2)
    x = math.sin(r / 2) * math.cos(p / 2) * math.cos(y / 2) - math.cos(r / 2) * math.sin(p / 2) * math.sin(y / 2)
    yq = math.cos(r / 2) * math.sin(p / 2) * math.cos(y / 2) + math.sin(r / 2) * math.cos(p / 2) * math.sin(y / 2)
    z = math.cos(r / 2) * math.cos(p / 2) * math.sin(y / 2) - math.sin(r / 2) * math.sin(p / 2) * math.cos(y / 2)
    return rotation_from_quaternion(*(Fraction(v).limit_denominator(10**9) for v in (w, x, yq, z)))


def rotation_from_quaternion(w: Fraction, x: Fraction, y: Fraction, z: Fraction) -> Mat3:
    """The exactly orthogonal rotation of a (not necessarily unit) rational quaternion."""
    n = w * w + x * x + y * y + z * z
    if n == 0:
        raise ValueError("zero quaternion")
    return ((1 - 2 * (y * y + z * z) / n, 2 * (x * y - z * w) / n, 2 * (x * z + y * w) / n),
            (2 * (x * y + z * w) / n, 1 - 2 * (x * x + z * z) / n, 2 * (y * z - x * w) / n),
            (2 * (x * z - y * w) / n, 2 * (y * z + x * w) / n, 1 - 2 * (x * x + y * y) / n))
