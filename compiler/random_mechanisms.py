"""Random mechanisms with exact rational parameters: serial chains and trees of revolute and
prismatic joints with random unit axes, vectors, masses and full inertia tensors. The tests
cross-check forming against Pinocchio on them, and a study (``calcgraph study``) names them as
``random = {kind = "chain", n = 6, seed = 1}``."""

from __future__ import annotations

import random
from fractions import Fraction as F
from typing import Any, Mapping

from .errors import InputError
from .mechanism import Mechanism, mechanism_from_dict
from .numbers import matmul, rotation_from_quaternion, transpose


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
                     rotated: bool = False, name: str | None = None) -> Mechanism:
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
    return mechanism_from_dict({"name": name or f"random-{seed}-{n}", "gravity": [F(0), F(0), F("-9.81")],
                                "joint": joints}, f"<random {seed}>")


RANDOM_KEYS = {"kind": str, "n": int, "seed": int, "prismatic": float, "rotated": bool}
MAX_RANDOM_JOINTS = 64


def random_mechanism_from_spec(spec: Mapping[str, Any], file: str = "random") -> Mechanism:
    """The mechanism of a table ``{kind = "chain"|"tree", n, seed, prismatic = 0.0, rotated = false}``
    (a study's ``random`` key), named ``random-KIND-nN-sSEED``."""
    spec = check_random_spec(spec, file)
    kind, n, seed = spec["kind"], spec["n"], spec["seed"]
    return random_mechanism(seed, n, tree=kind == "tree", prismatic=float(spec.get("prismatic", 0.0)),
                            rotated=bool(spec.get("rotated", False)), name=f"random-{kind}-n{n}-s{seed}")


def check_random_spec(spec: Any, file: str = "random") -> dict[str, Any]:
    """``spec`` checked: known keys of the right types, ``kind`` chain or tree, 1 ≤ n ≤ 64,
    0 ≤ prismatic ≤ 1."""
    if not isinstance(spec, Mapping):
        raise InputError("expected a table {kind, n, seed}", file=file, key="random")
    for key, value in spec.items():
        want = RANDOM_KEYS.get(key)
        if want is None:
            raise InputError(f"unknown key (known: {', '.join(RANDOM_KEYS)})", file=file, key=f"random.{key}")
        ok = (isinstance(value, (int, float)) and not isinstance(value, bool)) if want is float else \
            (isinstance(value, want) and not (want is int and isinstance(value, bool)))
        if not ok:
            raise InputError(f"expected {want.__name__}, got {value!r}", file=file, key=f"random.{key}")
    for key in ("kind", "n", "seed"):
        if key not in spec:
            raise InputError("missing key", file=file, key=f"random.{key}")
    if spec["kind"] not in ("chain", "tree"):
        raise InputError(f"expected \"chain\" or \"tree\", got {spec['kind']!r}", file=file, key="random.kind")
    if not 1 <= spec["n"] <= MAX_RANDOM_JOINTS:
        raise InputError(f"expected 1 to {MAX_RANDOM_JOINTS} joints, got {spec['n']}", file=file, key="random.n")
    if not 0 <= spec.get("prismatic", 0) <= 1:
        raise InputError("expected a chance between 0 and 1", file=file, key="random.prismatic")
    return dict(spec)
