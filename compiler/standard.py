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


def standard_names(n: int) -> list[str]:
    """The names of the 10n standard parameters in the order of Y's columns: m_1, mx_1, ..., Izz_n."""
    return [f"{p}_{i}" for i in range(1, n + 1) for p in STANDARD]


def standard_parameters(mech: Mechanism) -> list[Fraction]:
    """θ of a mechanism, exactly: per link m, h = m·c (c = −r_ii, the CoM in the link frame) and
    I_O = J + m(|c|²·1 − c cᵀ) (Steiner), in the order of :func:`standard_names`."""
    theta: list[Fraction] = []
    for jt in mech.joints:
        if is_symbolic((jt.mass, jt.to_joint, jt.inertia)):
            raise InputError(f"joint '{jt.name}': the standard parameters need numbers, not symbols",
                             file=mech.source or mech.name)
        m = Fraction(jt.mass)
        c = [-Fraction(x) for x in jt.to_joint]
        cc = sum(x * x for x in c)
        IO = [[Fraction(jt.inertia[k][l]) + m * ((cc if k == l else 0) - c[k] * c[l]) for l in range(3)]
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
    if all(not is_symbolic((jt.mass, jt.inertia)) and jt.mass == 0
           and all(x == 0 for row in jt.inertia for x in row) for jt in mech.joints):
        raise InputError("no inertial parameters: every link has zero mass and inertia (a URDF "
                         "without <inertial> elements?); identification needs the links' masses, "
                         "at least rough ones", file=where)


def regressor_size(graph: CalculatingGraph) -> tuple[int, int]:
    """(n, 10n) of a regressor graph."""
    n, p = graph.meta["arrays"]["Y"]["shape"]  # type: ignore[index]
    return int(n), int(p)
