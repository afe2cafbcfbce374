"""The form ``gravity``: h^G(q), the joint forces that hold the mechanism at rest against gravity,
from the composite first moments in link frames (:mod:`.links`).

Gravity is uniform, so the moment of the weights of link i's subtree about O_i is
hc_i × ag_i: ``ag_i`` = R_iᵀ ag_p is the base's acceleration −g in link i's frame (``a0`` = −g),
and hc_i (``hc_i``) the subtree's first moment of mass about O_i, with Mc_i (``Mc_i``) its mass:

* Mc_i = m_i + Σ_c Mc_c,   hc_i = h_i + Σ_c (R_c hc_c + Mc_c d_c),

over the children c of i (``hp_c`` = R_c hc_c + Mc_c d_c). Then h^G_i = e_i · (hc_i × ag_i) for a
revolute joint and e_i · (Mc_i ag_i) for a prismatic one (outputs ``hG_i``): the recursive
Newton-Euler algorithm at q̇ = q̈ = 0, with one cross product per joint instead of a force and a
moment per link.

For a floating base, ``a0`` = −g_b (gravity in the base frame, from the base's quaternion) and the
base's six rows are the force and moment that hold the whole mechanism, Mc_0 a0 and hc_0 × a0,
with Mc_0 and hc_0 (``Mc_0``, ``hc_0``) the whole mechanism's mass and first moment about the base
origin.
"""

from __future__ import annotations

from ..graph import CalculatingGraph
from ..mechanism import BASE, Mechanism
from .registry import register
from .links import LinkFrames
from .vectors import Vec, cross, dot, plus, terms_of, times


Moments = tuple[list[str], list[Vec], "tuple[str, Vec] | None"]
"""(Mc, hc, base): every subtree's mass and first moment about its joint frame's origin, and the
whole mechanism's about a floating base's origin (None for a fixed base)."""


def first_moments(lf: LinkFrames) -> Moments:
    """(Mc, hc, base): the mass and first moment about O_i of every link's subtree, in its frame,
    and of the whole mechanism about a floating base's origin (None for a fixed base)."""
    n = lf.n
    Mc: list[str] = [""] * n
    hc: list[Vec] = [None] * n  # type: ignore[list-item]
    hp: list[Vec] = [None] * n  # type: ignore[list-item]
    for i0 in reversed(range(n)):
        i = i0 + 1
        Mc[i0] = lf.formula(f"Mc_{i}", [(1, [lf.mass[i0]])] + [(1, [Mc[c]]) for c in lf.children[i0]])
        hc[i0] = lf.vector(f"hc_{i}", plus(terms_of(lf.h[i0]), *(terms_of(hp[c]) for c in lf.children[i0])))
        if lf.parent[i0] != BASE or lf.floating:
            hp[i0] = lf.vector(f"hp_{i}", plus(lf.up(i0, hc[i0]), times([Mc[i0]], terms_of(lf.d[i0]))))
    base = None
    if lf.base is not None:
        M0 = lf.formula("Mc_0", [(1, [lf.base.mass])] + [(1, [Mc[c]]) for c in lf.roots])
        base = (M0, lf.vector("hc_0", plus(terms_of(lf.base.h), *(terms_of(hp[c]) for c in lf.roots))))
    return Mc, hc, base


def gravity_outputs(lf: LinkFrames, prefix: str = "hG", moments: Moments | None = None) -> list[str]:
    """The h^G_i of a :class:`LinkFrames` graph, as ``prefix_k`` (k the position in v); ``moments``
    when the graph already holds them (:func:`first_moments`, or the composites of :mod:`.inertia`)."""
    n = lf.n
    a0 = lf.vector("a0", [[(-1, [g])] for g in lf.gravity_b])
    ag: list[Vec] = []
    for i0 in range(n):
        p = lf.parent[i0]
        ag.append(lf.vector(f"ag_{i0 + 1}", lf.down(i0, a0 if p == BASE else ag[p])))
    Mc, hc, base = moments if moments is not None else first_moments(lf)
    outs = []
    if base is not None:
        M0, h0 = base
        wrench = times([M0], terms_of(a0)) + cross(h0, a0)
        outs = [lf.formula(f"{prefix}_{k + 1}", wrench[k]) for k in range(6)]
    for i0 in range(n):
        e = lf.el[i0]
        if lf.rev[i0]:
            terms = [t for k, comp in enumerate(cross(hc[i0], ag[i0])) for c, f in comp
                     for t in [(c, [e[k], *f])]]
        else:
            terms = times([Mc[i0]], [dot(e, ag[i0])])[0]
        outs.append(lf.formula(f"{prefix}_{lf.v_index(i0) + 1}", terms))
    return outs


@register("gravity", "h^G(q) from the composite first moments in link frames", gives=("hG",), floating=True)
def form_gravity(mech: Mechanism) -> CalculatingGraph:
    """The starting graph of h^G_i (outputs ``hG_i``)."""
    lf = LinkFrames(mech)
    return lf.run_outputs(gravity_outputs(lf))
