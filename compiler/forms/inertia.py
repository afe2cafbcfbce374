"""The form ``inertia``: H(q) by composite rigid bodies in link frames (:mod:`.links`), O(n²).

Backward recursion, from the leaves: the subtree of link i as one rigid body about O_i, in link i's
frame, with its mass ``Mc_i``, first moment ``hc_i`` and inertia ``Ic_i_k_l`` (k ≤ l):

* ``hr_c`` = R_c hc_c and ``Ir_c`` = R_c Ic_c R_cᵀ (through ``Tr_c`` = R_c Ic_c): child c's composite
  in its parent's frame, still about O_c;
* moved to O_i by d = d_c (Steiner, with ``dh_c`` = d · hr_c):
  ``hp_c`` = hr_c + Mc_c d,
  ``Ip_c`` = Ir_c + Mc_c (|d|² 1 − d dᵀ) + 2 (d · hr_c) 1 − d hr_cᵀ − hr_c dᵀ;
* Mc_i = m_i + Σ_c Mc_c, hc_i = h_i + Σ_c hp_c, Ic_i = I_O,i + Σ_c Ip_c.

Then each column j: the spatial force that the subtree of j needs for a unit q̇_j, about O_j in
frame j, ``Ff_j_j`` = e_j × hc_j and ``Fn_j_j`` = Ic_j e_j (revolute), or Mc_j e_j and hc_j × e_j
(prismatic); it is carried up to each ancestor i (``Ff_j_i`` = R_c Ff_j_c,
``Fn_j_i`` = R_c Fn_j_c + d_c × Ff_j_i) and projected on its joint: H_ij = e_i · Fn_j_i (revolute)
or e_i · Ff_j_i (prismatic). Entries of joints on different branches are 0.

A floating base (Pinocchio's free-flyer, whose velocity is the base's twist in its frame) is one
more body at the root: the composite of the whole mechanism about the base origin (``Mc_0``,
``hc_0``, ``Ic_0``, with the base's own body) is H's 6 × 6 block of the base,
[[Mc_0 1, −[hc_0]×], [[hc_0]×, Ic_0]] (linear rows and columns first), and each column j carried
up to the base (``Ff_j_0``, ``Fn_j_0``) gives the six entries of the base's rows.
"""

from __future__ import annotations

from ..graph import CalculatingGraph
from ..mechanism import BASE, Mechanism
from .registry import register
from .links import LinkFrames
from .vectors import Terms, Vec, cross, dot, matvec, plus, terms_of, times


Composite = tuple[str, Vec, list[list[str]]]
"""(Mc, hc, Ic): a composite body's mass, first moment and inertia about a frame's origin."""


def composites(lf: LinkFrames) -> tuple[list[str], list[Vec], list[list[str]], Composite | None]:
    """(Mc, hc, Ic) of every link's subtree about its joint frame's origin, and that of the whole
    mechanism about a floating base's origin (None for a fixed base)."""
    n = lf.n
    Mc: list[str] = [""] * n
    hc: list[Vec] = [None] * n  # type: ignore[list-item]
    Ic: list[list[str]] = [None] * n  # type: ignore[list-item]
    hp: list[Vec] = [None] * n  # type: ignore[list-item]
    Ip: list[list[list[Terms]]] = [None] * n  # type: ignore[list-item]
    for i0 in reversed(range(n)):
        i = i0 + 1
        kids = lf.children[i0]
        Mc[i0] = lf.formula(f"Mc_{i}", [(1, [lf.mass[i0]])] + [(1, [Mc[c]]) for c in kids])
        hc[i0] = lf.vector(f"hc_{i}", plus(terms_of(lf.h[i0]), *(terms_of(hp[c]) for c in kids)))
        I = [[""] * 3 for _ in range(3)]
        for k in range(3):
            for l in range(k, 3):
                terms: Terms = [(1, [lf.IO[i0][k][l]])] + [t for c in kids for t in Ip[c][k][l]]
                I[k][l] = I[l][k] = lf.formula(f"Ic_{i}_{k + 1}_{l + 1}", terms)
        Ic[i0] = I
        if lf.parent[i0] == BASE and not lf.floating:
            continue
        R, d = lf.R[i0], lf.d[i0]
        hr = lf.vector(f"hr_{i}", lf.up(i0, hc[i0]))
        T = [lf.vector(f"Tr_{i}_{k + 1}", [matvec(R, [I[0][l], I[1][l], I[2][l]])[k] for l in range(3)])
             for k in range(3)]
        Ir = [[None] * 3 for _ in range(3)]
        for k in range(3):
            for l in range(k, 3):  # (T Rᵀ)_kl = Σ_m T_km R_lm
                Ir[k][l] = Ir[l][k] = lf.formula(f"Ir_{i}_{k + 1}_{l + 1}", dot(T[k], R[l]))
        hp[i0] = lf.vector(f"hp_{i}", plus(terms_of(hr), times([Mc[i0]], terms_of(d))))
        dh = lf.formula(f"dh_{i}", dot(d, hr))
        shift = [[None] * 3 for _ in range(3)]
        for k in range(3):
            for l in range(k, 3):
                terms = [(1, [Ir[k][l]]), (-1, [Mc[i0], d[k], d[l]]), (-1, [d[k], hr[l]]), (-1, [hr[k], d[l]])]
                if k == l:
                    terms += [(1, [Mc[i0], d[t], d[t]]) for t in range(3)] + [(2, [dh])]
                shift[k][l] = shift[l][k] = [(c, f) for c, f in terms if all(x is not None for x in f)]
        Ip[i0] = shift
    base = None
    if lf.base is not None:
        b, kids = lf.base, lf.roots
        M0 = lf.formula("Mc_0", [(1, [b.mass])] + [(1, [Mc[c]]) for c in kids])
        h0 = lf.vector("hc_0", plus(terms_of(b.h), *(terms_of(hp[c]) for c in kids)))
        I0 = [[""] * 3 for _ in range(3)]
        for k in range(3):
            for l in range(k, 3):
                terms = [(1, [b.IO[k][l]])] + [t for c in kids for t in Ip[c][k][l]]
                I0[k][l] = I0[l][k] = lf.formula(f"Ic_0_{k + 1}_{l + 1}", terms)
        base = (M0, h0, I0)
    return Mc, hc, Ic, base


def carried_columns(lf: LinkFrames, Mc: list[str], hc: list[Vec], Ic: list[list[str]],
                    base: Composite | None = None
                    ) -> tuple[dict[tuple[int, int], tuple[Vec, Vec]], dict[tuple[int, int], Terms]]:
    """The spatial force F_j = IC_j S_j of each column j in the frame of j and of every ancestor i
    (``Ff_j_i``, ``Fn_j_i``; (i, j) → (Ff, Fn), 0-based joints), and the terms of H_ij = S_i · F_j
    keyed by the positions of i and j in v; with a floating base's composite ``base``, also the
    base's rows (F_j carried to the base, ``Ff_j_0``, ``Fn_j_0``) and its 6 × 6 block."""
    cols: dict[tuple[int, int], tuple[Vec, Vec]] = {}
    entries: dict[tuple[int, int], Terms] = {}
    for j0 in range(lf.n):
        j = j0 + 1
        e = lf.el[j0]
        if lf.rev[j0]:
            ff, fn = cross(e, hc[j0]), matvec(Ic[j0], e)
        else:
            ff, fn = times([Mc[j0]], terms_of(e)), cross(hc[j0], e)
        Ff, Fn = lf.vector(f"Ff_{j}_{j}", ff), lf.vector(f"Fn_{j}_{j}", fn)
        cols[j0, j0] = Ff, Fn
        c0, jv = j0, lf.v_index(j0)
        entries[jv, jv] = dot(e, Fn if lf.rev[j0] else Ff)
        while lf.parent[c0] != BASE or (base is not None and c0 != BASE):
            i0 = lf.parent[c0]
            k = i0 + 1 if i0 != BASE else 0
            Ff_up = lf.vector(f"Ff_{j}_{k}", lf.up(c0, Ff))
            Fn = lf.vector(f"Fn_{j}_{k}", plus(lf.up(c0, Fn), cross(lf.d[c0], Ff_up)))
            Ff = Ff_up
            cols[i0, j0] = Ff, Fn
            if i0 == BASE:  # the base's rows: force, then moment about its origin
                for r, x in enumerate(Ff + Fn):
                    entries[r, jv] = [(1, [x])] if x is not None else []
                break
            entries[lf.v_index(i0), jv] = dot(lf.el[i0], Fn if lf.rev[i0] else Ff)
            c0 = i0
    if base is not None:
        M0, h0, I0 = base
        for a in range(3):
            entries[a, a] = [(1, [M0])]
            for b in range(3):  # −[h]× above the diagonal: (−[h]×)_ab = −ε_abm h_m
                if a != b:
                    m = 3 - a - b
                    sign = 1 if (a, b) in ((1, 0), (2, 1), (0, 2)) else -1  # [h]×_ab = sign h_m
                    entries[a, 3 + b] = [(-sign, [h0[m]])] if h0[m] is not None else []
            for b in range(a, 3):
                entries[3 + a, 3 + b] = [(1, [I0[a][b]])]
    return cols, entries


def inertia_outputs(lf: LinkFrames, entries: dict[tuple[int, int], Terms]) -> list[str]:
    """The outputs ``H_i_k``, i ≤ k, over the positions of v (0 for joints on different branches)."""
    n = lf.m.nv
    return [lf.formula(f"H_{i + 1}_{k + 1}", entries.get((i, k), [])) for i in range(n) for k in range(i, n)]


@register("inertia", "H(q) by composite rigid bodies in link frames", gives=("H",), floating=True)
def form_inertia(mech: Mechanism) -> CalculatingGraph:
    """The starting graph of H_i_k, i ≤ k (outputs ``H_i_k``)."""
    lf = LinkFrames(mech)
    _, entries = carried_columns(lf, *composites(lf))
    return lf.run_outputs(inertia_outputs(lf, entries))
