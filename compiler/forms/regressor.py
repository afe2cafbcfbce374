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
inertias do not enter Y; :func:`compiler.standard.standard_parameters` gives their θ, so that Y θ = τ.

``meta["standard"]`` names the columns; ``meta["arrays"]`` declares the arrays Y and Yb
(:func:`compiler.evaluate.declared_arrays`), Yb being the columns of the base parameters that
:func:`compiler.identification.grouping_rules` keeps, so that Yb θ_b = τ (``meta["base"]`` holds
those columns and the base parameters' names). The code targets fill them in ``NAME_regressor``
and ``NAME_base_regressor``.
"""

from __future__ import annotations


import attrs

from ..derivatives import gradient
from ..errors import GraphError, InputError
from ..graph import CalculatingGraph, VarType
from ..identification import grouping_rules
from ..mechanism import Mechanism, Symbol, is_symbolic, mass_code
from ..standard import INERTIA_ENTRIES, check_identifiable, regressor_size, standard_names
from .registry import register
from .links import LinkFrames
from .tau import Rnea

def _standard_frames(mech: Mechanism) -> LinkFrames:
    """The link frames of ``mech`` with θ as symbols: m_i by the mechanism's own mass code, the
    others as new parameters in place of the formulas of h_i and I_O,i (left unused); a floating
    base's body is link 0."""
    base = mech.base if mech.base is None else attrs.evolve(mech.base, mass=Symbol(mass_code(0)))
    symbolic = attrs.evolve(mech, joints=tuple(attrs.evolve(jt, mass=Symbol(mass_code(i)))
                                               for i, jt in enumerate(mech.joints, start=1)), base=base)
    lf = LinkFrames(symbolic, velocity=True, acceleration=True)
    names = standard_names(mech.n, mech.floating)
    for code in names:
        if code in lf.g and not code.startswith("m_"):
            raise InputError(f"the symbol '{code}' has the name of a standard parameter; choose "
                             "another name", file=mech.source or mech.name)

    def block(j: int) -> tuple[list[str], list[list[str]]]:
        codes = names[10 * j:10 * j + 10]
        for code in codes[1:]:
            lf.g.add_parameter(code, None)
        IO = [[""] * 3 for _ in range(3)]
        for (k, l), code in zip(INERTIA_ENTRIES, codes[4:]):
            IO[k][l] = IO[l][k] = code
        return codes[1:4], IO

    first = 0
    if lf.base is not None:
        lf.base.h, lf.base.IO = block(0)
        first = 1
    for i0 in range(mech.n):
        lf.h[i0], lf.IO[i0] = block(first + i0)
    return lf


def output_code(i: int, j: int) -> str:
    """The code of Y's entry (i, j), 0-based."""
    return f"Y_{i + 1}_{j + 1}"


@register("regressor", "the joint torque regressor Y(q, q̇, q̈) of τ = Y θ, θ the standard inertial "
          "parameters (m, m·c, I_O of each link, Pinocchio's order)", gives=("Y",), floating=True)
def form_regressor(mech: Mechanism) -> CalculatingGraph:
    """The starting graph of Y (outputs ``Y_i_j``, row-major, n × 10n)."""
    check_identifiable(mech)
    lf = _standard_frames(mech)
    rnea = Rnea(lf)
    rnea.forward()
    rnea.body()
    rnea.backward()
    graph = lf.run_outputs(rnea.projections("tau"))
    theta = standard_names(mech.n, mech.floating)
    gradient(graph, list(graph.outputs), theta, names=output_code)
    n, p = mech.nv, len(theta)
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
        base = grouping_rules(mech)
        columns = list(base.columns)
        graph.meta["base"] = {"columns": columns, "names": base.names()}
        arrays["Yb"] = {"shape": [n, len(columns)], "entries": [output_code(i, j) for i in range(n) for j in columns]}
    graph.meta["arrays"] = arrays
    return graph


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
