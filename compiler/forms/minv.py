"""The form ``minv``: H⁻¹(q), the inverse of the joint-space inertia matrix (outputs ``Minv_i_k``,
i ≤ k), from H by composite rigid bodies (:mod:`.inertia`) and its tree-sparse factorisation
H = Lᵀ D L (:class:`~.joint_space.TreeLTDL`): H⁻¹ = L⁻¹ D⁻¹ L⁻ᵀ, whose entry (i, k) sums over the
joints that are ancestors of both i and k (or i or k themselves), so that H⁻¹ is dense even for a
tree. One division per joint; a pivot that is 0 at every state (a massless chain end) is an input
error that names the link, as for ``fd``. A floating base's six entries of v are a chain at the
root of the tree (H's dense base block, six divisions), so that H⁻¹ (nv × nv) is dense.
"""

from __future__ import annotations

from ..graph import CalculatingGraph
from ..mechanism import Mechanism
from .fd import PIVOT, inertia_entries, joint_pivots
from .joint_space import TreeLTDL, check_pivots, open_tree
from .links import LinkFrames
from .registry import register


@register("minv", "H⁻¹(q) from H (composite rigid bodies) and its tree-sparse LTDL factorisation",
          gives=("Minv",), floating=True)
def form_minv(mech: Mechanism) -> CalculatingGraph:
    """The starting graph of H⁻¹ (outputs ``Minv_i_k``, i ≤ k)."""
    open_tree(mech, "minv")
    lf = LinkFrames(mech)
    ltdl = TreeLTDL(lf, inertia_entries(lf))
    inverse = ltdl.inverse("Minv")
    nv = mech.nv
    graph = lf.run_outputs([inverse[i, k] for i in range(nv) for k in range(i, nv)])
    check_pivots(graph, mech, joint_pivots(lf, ltdl), PIVOT)
    return graph
