"""The form ``regressor``: the joint torque regressor Y(q, q̇, q̈), τ = Y θ, with θ the standard
inertial parameters of every link.

τ is linear in each link's ten standard parameters about the origin O_i of its frame (the frame of
:mod:`.links`), in Pinocchio's order (``Inertia.toDynamicParameters``):

    m_i, mx_i, my_i, mz_i (h = m·c), Ixx_i, Ixy_i, Iyy_i, Ixz_i, Iyz_i, Izz_i (I_O),

so column 10(i−1)+k of Y (k = 1..10) belongs to parameter k of link i. The graph is the ``tau``
form's recursion (:class:`.tau.Rnea`) with these 10n parameters as symbols in place of the
formulas h_i and I_O,i of the mechanism's numbers, differentiated in reverse mode
(:func:`compiler.derivatives.gradient`): one sweep per τ_i, which projects joint i's axis into the
frames of its subtree, O(n²) like the regressor itself. Y holds no θ (τ is linear in it; checked),
and its outputs ``Y_i_j`` (i the joint, j the column, 1-based) are reduced by every pass like any
other form's.

Link i's frame is joint i's frame: for a URDF robot, the URDF joint frame, which is the frame of
Pinocchio's joint i, with the masses of links fixed to link i merged into it as
``pinocchio.buildModelFromUrdf`` merges them; for a mechanism file, the frame at joint i parallel
to the parent's at q = 0 (turned by ``rpy``), with the CoM at −r_ii. The mechanism's own masses and
inertias do not enter Y; :func:`standard_parameters` gives their θ, so that Y θ = τ.

``meta["standard"]`` names the columns; ``meta["arrays"]`` declares the arrays Y and Yb
(:func:`compiler.evaluate.declared_arrays`), Yb being the columns of the base parameters that
:func:`compiler.identification.grouping_rules` keeps, so that Yb θ_b = τ (``meta["base"]`` holds
those columns and the base parameters' names). The code targets fill them in ``NAME_regressor``
and ``NAME_base_regressor``.
"""

from __future__ import annotations

from fractions import Fraction

import attrs

from ..derivatives import gradient
from ..errors import GraphError, InputError
from ..graph import CalculatingGraph, VarType
from ..mechanism import Mechanism, Symbol, is_symbolic, mass_code
from . import register
from .links import LinkFrames
from .tau import Rnea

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


def _standard_frames(mech: Mechanism) -> LinkFrames:
    """The link frames of ``mech`` with θ as symbols: m_i by the mechanism's own mass code, the
    others as new parameters in place of the formulas of h_i and I_O,i (left unused)."""
    symbolic = attrs.evolve(mech, joints=tuple(attrs.evolve(jt, mass=Symbol(mass_code(i)))
                                               for i, jt in enumerate(mech.joints, start=1)))
    lf = LinkFrames(symbolic, velocity=True, acceleration=True)
    names = standard_names(mech.n)
    for code in names:
        if code in lf.g and not code.startswith("m_"):
            raise InputError(f"the symbol '{code}' has the name of a standard parameter; choose "
                             "another name", file=mech.source or mech.name)
    for i0 in range(mech.n):
        block = names[10 * i0:10 * i0 + 10]
        for code in block[1:]:
            lf.g.add_parameter(code, None)
        lf.h[i0] = block[1:4]
        IO = [[""] * 3 for _ in range(3)]
        for (k, l), code in zip(INERTIA_ENTRIES, block[4:]):
            IO[k][l] = IO[l][k] = code
        lf.IO[i0] = IO
    return lf


def output_code(i: int, j: int) -> str:
    """The code of Y's entry (i, j), 0-based."""
    return f"Y_{i + 1}_{j + 1}"


@register("regressor", "the joint torque regressor Y(q, q̇, q̈) of τ = Y θ, θ the standard inertial "
          "parameters (m, m·c, I_O of each link, Pinocchio's order)", gives=("Y",))
def form_regressor(mech: Mechanism) -> CalculatingGraph:
    """The starting graph of Y (outputs ``Y_i_j``, row-major, n × 10n)."""
    check_identifiable(mech)
    lf = _standard_frames(mech)
    rnea = Rnea(lf)
    rnea.forward()
    rnea.body()
    rnea.backward()
    graph = lf.run_outputs(rnea.projections("tau"))
    theta = standard_names(mech.n)
    gradient(graph, list(graph.outputs), theta, names=output_code)
    n, p = mech.n, len(theta)
    graph.outputs = [output_code(i, j) for i in range(n) for j in range(p)]
    graph.prune()
    graph.relevel()
    left = sorted(set(theta) & graph.live())
    if left:  # τ is linear in θ, so no adjoint has a factor of θ
        raise GraphError(f"the regressor still depends on {', '.join(left[:4])}: τ is not linear in θ")
    free = [c for c in graph.meta.get("theta", ()) if c in graph and graph[c].type == VarType.PARAMETER]
    graph.meta.update(theta=free, standard=theta)
    arrays = {"Y": {"shape": [n, p], "entries": list(graph.outputs)}}
    if not is_symbolic([jt.axis for jt in mech.joints]) and not free:
        from ..identification import grouping_rules

        base = grouping_rules(mech)
        columns = list(base.columns)
        graph.meta["base"] = {"columns": columns, "names": base.names()}
        arrays["Yb"] = {"shape": [n, len(columns)], "entries": [output_code(i, j) for i in range(n) for j in columns]}
    graph.meta["arrays"] = arrays
    return graph


def regressor_size(graph: CalculatingGraph) -> tuple[int, int]:
    """(n, 10n) of a regressor graph."""
    n, p = graph.meta["arrays"]["Y"]["shape"]  # type: ignore[index]
    return int(n), int(p)


def zero_columns(graph: CalculatingGraph) -> list[str]:
    """The standard parameters whose column of Y is identically 0 in the graph as it stands (every
    entry a formula without addends, or a constant 0)."""
    n, p = regressor_size(graph)
    names = graph.meta["standard"]

    def zero(code: str) -> bool:
        if code in graph.analytic:
            poly = graph.analytic[code]
            return bool(poly.is_constant() and poly.constant() == 0)  # type: ignore[attr-defined]
        var = graph[code]
        return var.type == VarType.FORMULA and not var.formula

    return [names[j] for j in range(p) if all(zero(output_code(i, j)) for i in range(n))]  # type: ignore[index]
