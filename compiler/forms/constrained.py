"""The form ``fd-constrained``: the forward dynamics of a mechanism with loops and contacts, q̈ and
the reactions Σ together (inputs ``q``, ``qd``, ``tau``; outputs ``qdd_i``, i = 1..nv, and
``sigma_j``, j = 1..r), fixed or floating base, from

    H q̈ + h + B Σ = τ,      J q̈ + J̇q̇ = 0   (J = −Bᵀ, eq. (11) and the closures' acceleration),

with H by composite rigid bodies (:mod:`.inertia`, the whole nv × nv of a floating base), h = c +
h^G by Newton-Euler at q̈ = 0 (:mod:`.tau`), B and J̇q̇ from :class:`~.closing.LinkClosures` over
the same recursion, and H = Lᵀ D L, the tree-sparse LTDL of :mod:`.joint_space` over v (a floating
base's six velocities a chain above the root joints, its 6 × 6 block dense):

1. y = L⁻ᵀ (τ − h) and Y_k = L⁻ᵀ B_k for each reaction k (``ty_i``, ``Yk y_i``: the upward half of
   the solve, from the leaves);
2. the Delassus matrix G = Bᵀ H⁻¹ B, G_jk = Σ_i Y_ij Y_ik / D_i (``Gd_j_k``), and
   g_j = Bᵀ_j H⁻¹ (τ − h) − J̇q̇_j = Σ_i Y_ij y_i / D_i − ``Cb_j`` (``gs_j``);
3. G Σ = g by G's own LDLᵀ (a dense r × r, the same factorisation over a chain: ``GD_k``,
   ``GiD_k``, ``GL_k_i``; r divisions), the outputs ``sigma_j``;
4. q̈ = H⁻¹ (τ − h − B Σ) = L⁻¹ D⁻¹ (y − Y Σ) (``z_i``, then the downward half, ``qdd_i``).

Constraints that are redundant at every state (two closures holding the same motion) make G
singular everywhere: a pivot of G that is 0 at generic rational states is an input error naming
the closure, as a zero pivot of H names its link (:func:`~.joint_space.check_pivots`). Where they
are redundant at the state given (a singular posture), ``eval`` refuses it naming the closure
(:func:`check_solvable`), and the code divides by the pivot as it is: infinite or NaN values.
The constraint's drift is not corrected (no Baumgarte terms): J q̈ + J̇q̇ = 0 holds exactly.
"""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np

from ..errors import InputError
from ..graph import CalculatingGraph, Func
from ..mechanism import Mechanism
from .closing import LinkClosures, closure_meta
from .fd import free_forces, inertia_entries
from .joint_space import TreeLTDL, check_pivots, torque_inputs
from .links import LinkFrames
from .registry import register
from .vectors import Terms

SINGULAR = 1e-10
"""How small a pivot of G's LDLᵀ may be against the largest before ``eval`` calls the solve
singular at that state (:func:`check_solvable`)."""


@register("fd-constrained", "forward dynamics q̈ and the reactions Σ of loops and contacts, from H "
          "(composite rigid bodies), h (Newton-Euler), B, J̇q̇ and LTDL", gives=("qdd", "sigma"), floating=True)
def form_fd_constrained(mech: Mechanism) -> CalculatingGraph:
    """The starting graph of q̈ (``qdd_i``) and Σ (``sigma_j``) of a mechanism with closures."""
    if not mech.loops:
        raise InputError("the form fd-constrained solves for the reactions of loops and contacts, and "
                         "this mechanism has none: use --form fd or fd-crba", file="--form",
                         element=mech.name)
    lf = LinkFrames(mech, velocity=True)
    motion, b = free_forces(lf, torque_inputs(lf))
    closures = LinkClosures(lf)
    bias = closures.bias(motion, gravity=True)
    B = closures.entries()
    nv, r = mech.nv, mech.reactions
    ltdl = TreeLTDL(lf, inertia_entries(lf))  # over v, a floating base's six a chain at the root
    y = ltdl.upward(b, "t")
    Y = [ltdl.upward([B.get((i, k)) for i in range(nv)], f"Y{k + 1}") for k in range(r)]
    iD = ltdl.iD

    def over_D(u: Sequence[str | None], w: Sequence[str | None]) -> Terms:
        return [(1, [u[i], w[i], iD[i]]) for i in range(nv) if u[i] is not None and w[i] is not None]

    G = {(j, k): lf.formula(f"Gd_{j + 1}_{k + 1}", over_D(Y[j], Y[k])) for j in range(r) for k in range(j, r)}
    g = [lf.formula(f"gs_{j + 1}", over_D(Y[j], y) + [(-1, [bias[j]])]) for j in range(r)]
    delassus = TreeLTDL(lf, G, parent=list(range(-1, r - 1)), prefix="G")  # G dense: a chain
    sigma = delassus.solve(g, "sigma")
    z = [lf.formula(f"z_{i + 1}", ([(1, [y[i]])] if y[i] else [])
                    + [(-1, [Y[k][i], sigma[k]]) for k in range(r) if Y[k][i] is not None]) for i in range(nv)]
    qdd = ltdl.downward(z, "qdd")
    graph = lf.run_outputs(qdd + sigma)
    closure_meta(graph, mech)
    names = mech.closure_names()
    owner = [name for name, lp in zip(names, mech.loops) for _ in range(lp.reactions)]
    graph.meta["delassus"] = {"reciprocals": list(delassus.iD), "closures": owner}
    ov = nv - mech.n

    def refusal(code: str) -> InputError:
        if code.startswith("G"):
            k = int(code.rsplit("_", 1)[1]) - 1
            return InputError("its reactions are redundant with the other closures' at every state "
                              "(BᵀH⁻¹B is singular: no motion tells its reactions from theirs)",
                              file=mech.source or mech.name, element=owner[k])
        k = int(code.rsplit("_", 1)[1]) - 1
        if k < ov:
            return InputError("the floating base's composite inertia is singular at every state (a "
                              "mechanism without mass?)", file=mech.source or mech.name, element="base_body")
        jt = mech.joints[k - ov]
        return InputError(f"the pivot of link '{jt.name}' is 0 at every state (a massless chain end, or a "
                          "subtree without inertia about the joint's axis): forward dynamics would divide "
                          "by it", file=mech.source or mech.name, element=f"joint '{jt.name}'")

    pivots = {**{code: k for k, code in enumerate(ltdl.iD)}, **{code: nv + k for k, code in enumerate(delassus.iD)}}
    check_pivots(graph, mech, pivots, "", refusal=refusal)
    return graph


def check_solvable(graph: CalculatingGraph, q: np.ndarray, inputs: Mapping[str, np.ndarray],
                   params: Mapping[str, float] | None = None) -> None:
    """For a graph of ``fd-constrained`` (reduced or not): refuse a state where its closures are
    redundant, G = BᵀH⁻¹B singular: a pivot of its LDLᵀ 0, or below :data:`SINGULAR` times the
    largest, naming the closure of that reaction. Any other graph passes."""
    spec = graph.meta.get("delassus")
    if not spec:
        return
    from ..evaluate import Evaluator

    pairs = [(str(graph[c].arg), name) for c, name in zip(spec["reciprocals"], spec["closures"])  # type: ignore[index]
             if c in graph and graph[c].func is Func.RECIPROCAL]
    if not pairs:
        return
    values = Evaluator(graph, params, only=[d for d, _ in pairs]).outputs_at(q, **inputs)
    pivots = [abs(float(values[d][0])) for d, _ in pairs]
    largest = max(pivots)
    for k, (D, (_, name)) in enumerate(zip(pivots, pairs)):
        if not D > SINGULAR * largest:
            raise InputError(f"{name}: the closures are redundant at this configuration: the solve for Σ "
                             f"is singular (a pivot of BᵀH⁻¹B is {D:.3g}, the largest {largest:.3g})",
                             file="--q")
