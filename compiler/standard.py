"""The standard inertial parameters θ of a mechanism's links, in Pinocchio's order, and the size
of a regressor graph: what the form ``regressor`` (:mod:`compiler.forms.regressor`) and
identification (:mod:`compiler.identification`) share."""

from __future__ import annotations

from fractions import Fraction

from .errors import InputError
from .graph import CalculatingGraph
from .mechanism import Mechanism, is_symbolic

STANDARD = ("m", "mx", "my", "mz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")
"""One link's standard parameters, in Pinocchio's order (``Inertia.toDynamicParameters``)."""

INERTIA_ENTRIES = ((0, 0), (0, 1), (1, 1), (0, 2), (1, 2), (2, 2))
"""The (k, l) of I_O behind Ixx, Ixy, Iyy, Ixz, Iyz, Izz."""


def standard_names(n: int, floating: bool = False) -> list[str]:
    """The names of the standard parameters in the order of Y's columns: m_1, mx_1, ..., Izz_n,
    after a floating base's own ten (m_0, ..., Izz_0): 10n, or 10(n + 1)."""
    return [f"{p}_{i}" for i in range(0 if floating else 1, n + 1) for p in STANDARD]


def bodies(mech: Mechanism) -> list[tuple[str, object, object, object]]:
    """(name, mass, to_joint, inertia) of every body with standard parameters: a floating base's
    (link 0, ``to_joint`` its r_0) first, then each joint's link."""
    out: list[tuple[str, object, object, object]] = []
    if mech.base is not None:
        out.append(("the floating base", mech.base.mass, mech.base.to_origin, mech.base.inertia))
    return out + [(f"joint '{jt.name}'", jt.mass, jt.to_joint, jt.inertia) for jt in mech.joints]


def standard_parameters(mech: Mechanism) -> list[Fraction]:
    """θ of a mechanism, exactly: per link m, h = m·c (c = −r_ii, the CoM in the link frame) and
    I_O = J + m(|c|²·1 − c cᵀ) (Steiner), in the order of :func:`standard_names`."""
    theta: list[Fraction] = []
    for name, mass, to_joint, inertia in bodies(mech):
        if is_symbolic((mass, to_joint, inertia)):
            raise InputError(f"{name}: the standard parameters need numbers, not symbols",
                             file=mech.source or mech.name)
        m = Fraction(mass)  # type: ignore[arg-type]
        c = [-Fraction(x) for x in to_joint]  # type: ignore[attr-defined]
        cc = sum(x * x for x in c)
        IO = [[Fraction(inertia[k][l]) + m * ((cc if k == l else 0) - c[k] * c[l]) for l in range(3)]  # type: ignore[index]
              for k in range(3)]
        theta += [m, *(m * x for x in c), *(IO[k][l] for k, l in INERTIA_ENTRIES)]
    return theta


def check_identifiable(mech: Mechanism) -> None:
    """A mechanism that identification can take: an open chain or tree whose links carry inertial
    parameters (not every mass and inertia 0, as in a URDF without ``<inertial>``)."""
    where = mech.source or mech.name
    if mech.loops:
        raise InputError("the regressor and the base parameters are those of an open chain or a "
                         "tree; this mechanism closes a chain ([[loop]]): remove the loop to take "
                         "its equivalent open chain", file=where, key="loop")
    if all(not is_symbolic((mass, inertia)) and mass == 0 and all(x == 0 for row in inertia for x in row)  # type: ignore[attr-defined]
           for _, mass, _, inertia in bodies(mech)):
        raise InputError("no inertial parameters: every link has zero mass and inertia (a URDF "
                         "without <inertial> elements?); identification needs the links' masses, "
                         "at least rough ones", file=where)


def regressor_size(graph: CalculatingGraph) -> tuple[int, int]:
    """(n, 10n) of a regressor graph."""
    n, p = graph.meta["arrays"]["Y"]["shape"]  # type: ignore[index]
    return int(n), int(p)
