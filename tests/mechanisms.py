"""Random mechanisms with exact parameters, for cross-checks against Pinocchio."""

from __future__ import annotations

import random
from fractions import Fraction as F

from calcgraph.compiler.mechanism import Mechanism, mechanism_from_dict
from calcgraph.compiler.numbers import matmul, rotation_from_quaternion, transpose


def rational(rng: random.Random, lo: float, hi: float, den: int = 1000) -> F:
    return F(rng.randint(int(lo * den), int(hi * den)), den)


def unit_vector(rng: random.Random) -> list[F]:
    """An exactly unit rational vector (inverse stereographic projection of a rational point)."""
    a, b = rational(rng, -2, 2, 20), rational(rng, -2, 2, 20)
    d = 1 + a * a + b * b
    v = [2 * a / d, 2 * b / d, (1 - a * a - b * b) / d]
    rng.shuffle(v)
    return v


def full_inertia(rng: random.Random) -> list[list[F]]:
    """R·diag(J)·Rᵀ with an exact rational rotation R and physical principal moments J."""
    a, b = rational(rng, 0.01, 0.3), rational(rng, 0.01, 0.3)
    c = rational(rng, abs(float(a - b)) + 0.001, float(a + b))
    R = rotation_from_quaternion(*(rational(rng, -1, 1, 10) + (F(1, 7) if i == 0 else 0) for i in range(4)))
    D = ((a, 0, 0), (0, b, 0), (0, 0, c))
    I = matmul(matmul(R, D), transpose(R))
    return [list(row) for row in I]


def vector(rng: random.Random, scale: float = 0.5) -> list[F]:
    return [rational(rng, -scale, scale) for _ in range(3)]


def random_mechanism(seed: int, n: int, *, tree: bool = False, prismatic: float = 0.0,
                     rotated: bool = False) -> Mechanism:
    """A serial chain (or, with ``tree``, a random tree) of ``n`` joints with random unit axes,
    vectors, masses and full inertia tensors. ``prismatic`` is the chance of a prismatic joint."""
    rng = random.Random(seed)
    joints = []
    for i in range(n):
        parent = "base" if i == 0 else (f"j{rng.randrange(i)}" if tree and rng.random() < 0.5 else f"j{i - 1}")
        if tree and i > 0 and rng.random() < 0.15:
            parent = "base"
        t = {
            "name": f"j{i}",
            "type": "prismatic" if rng.random() < prismatic else "revolute",
            "parent": parent,
            "axis": unit_vector(rng),
            "from_parent": vector(rng),
            "to_joint": vector(rng),
            "mass": rational(rng, 0.2, 6),
            "inertia": full_inertia(rng),
        }
        if rotated:
            t["rpy"] = [rational(rng, -3, 3) for _ in range(3)]
        joints.append(t)
    return mechanism_from_dict({"name": f"random-{seed}-{n}", "gravity": [F(0), F(0), F("-9.81")],
                                "joint": joints}, f"<random {seed}>")
