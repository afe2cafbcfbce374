"""The forms ``fd`` and ``fd-crba``: forward dynamics q̈(q, q̇, τ), the accelerations that the joint
forces τ produce (inputs ``q_i``, ``qd_i``, ``tau_i``; outputs ``qdd_i``, the mirror of the form
``tau``), by two methods whose reduced graphs each win somewhere (README, "Forward dynamics"):

* ``fd``: the articulated-body algorithm in link frames (:mod:`.articulated`), O(n), one division
  per joint;
* ``fd-crba``: H q̈ = τ − h with H from the composite rigid bodies of :mod:`.inertia`, h = c + h^G
  the recursive Newton-Euler algorithm of :mod:`.tau` at q̈ = 0, and the tree-sparse factorisation
  H = Lᵀ D L of :mod:`.joint_space` (Featherstone's LTDL), one division per joint.

Both model a floating base (Pinocchio's free-flyer: q̈ and τ of length nv, the base's six first):
``fd`` as the root articulated body, whose 6×6 articulated inertia a dense LDLᵀ solves (six
divisions), ``fd-crba`` with H's base block and rows from :mod:`.inertia` and the base's six
entries of v as a chain at the root of the LTDL's tree (a dense 6×6 block, six divisions).

Both refuse, at generation time, a mechanism whose pivots D_i (the articulated inertia of link i's
subtree about its joint's axis; LTDL's pivots are the same numbers) are 0 at every state: an input
error that names the link (:func:`~.joint_space.check_pivots`). At run time the code divides by
D_i as it is: a pivot that is 0 at some state gives infinite or NaN accelerations.
"""

from __future__ import annotations

from ..graph import CalculatingGraph
from ..mechanism import Mechanism
from .articulated import articulated_graph
from .inertia import carried_columns, composites
from .joint_space import TreeLTDL, check_pivots, joint_at, open_tree, torque_inputs
from .links import LinkFrames
from .registry import register
from .tau import Rnea

PIVOT = "the articulated inertia about the joint's axis"


@register("fd", "forward dynamics q̈(q, q̇, τ) by the articulated-body algorithm in link frames",
          gives=("qdd",), floating=True)
def form_fd(mech: Mechanism) -> CalculatingGraph:
    """The starting graph of q̈_i by the articulated-body algorithm (outputs ``qdd_i``)."""
    open_tree(mech, "fd")
    graph, pivots = articulated_graph(mech)
    check_pivots(graph, mech, pivots, PIVOT)
    return graph


def inertia_entries(lf: LinkFrames) -> dict[tuple[int, int], str]:
    """H's entries of the entries of v on one branch as formulas ``H_i_k`` (i ≤ k, 0-based
    positions in v) from the composite rigid bodies of :mod:`.inertia`, a floating base's block and
    rows included; the entries of two branches are 0 and not formed."""
    _, entries = carried_columns(lf, *composites(lf))
    return {(min(i, k), max(i, k)): lf.formula(f"H_{min(i, k) + 1}_{max(i, k) + 1}", t)
            for (i, k), t in sorted(entries.items())}


def free_forces(lf: LinkFrames, tau: list[str]) -> tuple[Rnea, list[str]]:
    """The forces that accelerate the mechanism, b = τ − h (``b_i``, over ``tau``'s entries), h = c +
    h^G by Newton-Euler at q̈ = 0, and that recursion (its link motions at q̈ = 0, with gravity)."""
    rnea = Rnea(lf, acceleration=False)
    rnea.forward()
    rnea.body()
    rnea.backward()
    h = rnea.projections("h")
    return rnea, [lf.formula(f"b_{i + 1}", [(1, [t]), (-1, [h[i]])]) for i, t in enumerate(tau)]


@register("fd-crba", "forward dynamics q̈(q, q̇, τ) from H (composite rigid bodies), c + h^G "
          "(Newton-Euler) and H's tree-sparse LTDL factorisation", gives=("qdd",), floating=True)
def form_fd_crba(mech: Mechanism) -> CalculatingGraph:
    """The starting graph of q̈ = H⁻¹ (τ − c − h^G) by LTDL (outputs ``qdd_i``)."""
    open_tree(mech, "fd-crba")
    lf = LinkFrames(mech, velocity=True)
    _, b = free_forces(lf, torque_inputs(lf))
    ltdl = TreeLTDL(lf, inertia_entries(lf))
    graph = lf.run_outputs(ltdl.solve(b, "qdd"))
    check_pivots(graph, mech, joint_pivots(lf, ltdl), PIVOT)
    return graph


def joint_pivots(lf: LinkFrames, ltdl: TreeLTDL) -> dict[str, int]:
    """The reciprocals of ``ltdl``'s pivots (over the entries of v), each with its joint (BASE for a
    floating base's six)."""
    return {code: joint_at(lf, k) for code, k in ltdl.pivots().items()}
