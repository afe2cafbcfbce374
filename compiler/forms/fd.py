"""The forms ``fd`` and ``fd-crba``: forward dynamics q̈(q, q̇, τ), the accelerations that the joint
forces τ produce (inputs ``q_i``, ``qd_i``, ``tau_i``; outputs ``qdd_i``, the mirror of the form
``tau``), by two methods whose reduced graphs each win somewhere (README, "Forward dynamics"):

* ``fd``: the articulated-body algorithm in link frames (:mod:`.articulated`), O(n), one division
  per joint;
* ``fd-crba``: H q̈ = τ − h with H from the composite rigid bodies of :mod:`.inertia`, h = c + h^G
  the recursive Newton-Euler algorithm of :mod:`.tau` at q̈ = 0, and the tree-sparse factorisation
  H = Lᵀ D L of :mod:`.joint_space` (Featherstone's LTDL), one division per joint.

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
from .joint_space import TreeLTDL, check_pivots, open_tree, torque_inputs
from .links import LinkFrames
from .registry import register
from .tau import Rnea

PIVOT = "the articulated inertia about the joint's axis"


@register("fd", "forward dynamics q̈(q, q̇, τ) by the articulated-body algorithm in link frames",
          gives=("qdd",))
def form_fd(mech: Mechanism) -> CalculatingGraph:
    """The starting graph of q̈_i by the articulated-body algorithm (outputs ``qdd_i``)."""
    open_tree(mech, "fd")
    graph, pivots = articulated_graph(mech)
    check_pivots(graph, mech, pivots, PIVOT)
    return graph


def inertia_entries(lf: LinkFrames) -> dict[tuple[int, int], str]:
    """H's entries of the joints on one branch as formulas ``H_i_k`` (i ≤ k, 0-based keys) from the
    composite rigid bodies of :mod:`.inertia`; the entries of two branches are 0 and not formed."""
    _, entries = carried_columns(lf, *composites(lf))
    return {(min(i, k), max(i, k)): lf.formula(f"H_{min(i, k) + 1}_{max(i, k) + 1}", t)
            for (i, k), t in sorted(entries.items())}


@register("fd-crba", "forward dynamics q̈(q, q̇, τ) from H (composite rigid bodies), c + h^G "
          "(Newton-Euler) and H's tree-sparse LTDL factorisation", gives=("qdd",))
def form_fd_crba(mech: Mechanism) -> CalculatingGraph:
    """The starting graph of q̈ = H⁻¹ (τ − c − h^G) by LTDL (outputs ``qdd_i``)."""
    open_tree(mech, "fd-crba")
    lf = LinkFrames(mech, velocity=True)
    tau = torque_inputs(lf)
    rnea = Rnea(lf, acceleration=False)
    rnea.forward()
    rnea.body()
    rnea.backward()
    h = rnea.projections("h")
    b = [lf.formula(f"b_{i0 + 1}", [(1, [tau[i0]]), (-1, [h[i0]])]) for i0 in range(lf.n)]
    ltdl = TreeLTDL(lf, inertia_entries(lf))
    graph = lf.run_outputs(ltdl.solve(b, "qdd"))
    check_pivots(graph, mech, ltdl.pivots(), PIVOT)
    return graph
