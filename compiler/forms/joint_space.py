"""What the forward-dynamics forms share in joint space: the joint forces τ as inputs, the sparse
factorisation H = Lᵀ D L of the joint-space inertia matrix of a tree, and the check of its pivots.

* :func:`torque_inputs` adds τ_j of each joint (``tau_i``, :attr:`Func.TORQUE`, read from the
  array ``tau`` at the joint's entry of v, :meth:`~.links.LinkFrames.v_index`), the mirror of the
  form ``tau``'s outputs; a floating base adds its six entries (the wrench on the base) there.
* :class:`TreeLTDL` is Featherstone's LTDL factorisation (Rigid Body Dynamics Algorithms, §6.5):
  H = Lᵀ D L, L unit lower triangular with L_ki ≠ 0 only where i is an ancestor of k, so that a
  branch of the tree never fills in the other branches (in joint order, parents first, the
  factorisation runs from the last joint to the first), with each entry one formula of the graph:

      D_k = H_kk − Σ_{c ∈ desc(k)} L_ck² D_c,   L_ki = (H_ki − Σ_{c ∈ desc(k)} L_ck L_ci D_c) / D_k

  for i an ancestor of k (computed as Ĥ_ki = H_ki − Σ_c L_ck Ĥ_ci, then L_ki = Ĥ_ki · (1/D_k),
  one reciprocal per joint). :meth:`TreeLTDL.solve` gives x of H x = b (Lᵀ y = b upwards, then
  D, then L x = y downwards) and :meth:`TreeLTDL.inverse` H⁻¹ = L⁻¹ D⁻¹ L⁻ᵀ.
* :func:`check_pivots`: the graph is evaluated exactly (rationals) at generic rational states
  (:func:`compiler.identification.rational_states`); a divisor that is 0 at every one of them is
  0 as a function (a massless chain end, a link whose subtree has no inertia about its axis), and
  an input error that names the link. With symbols in the mechanism nothing is checked.
"""

from __future__ import annotations

from typing import Mapping, Sequence

from ..errors import InputError, ZeroDivisor
from ..graph import CalculatingGraph, Func
from ..mechanism import BASE, Mechanism
from .links import LinkFrames
from .vectors import Terms


def open_tree(mech: Mechanism, form: str) -> None:
    """Refuse a closed chain: the forward-dynamics forms model open chains and trees (a closed
    chain's q̈ and Σ together, from H q̈ + h + BΣ = τ and the loop's acceleration constraint, are
    not built yet)."""
    if mech.loops:
        raise InputError(f"the form {form} models open chains and trees; the forward dynamics of a closed "
                         "chain (q'' and the closing reaction together) is not built yet: for its inverse "
                         "dynamics use --form tau or closed", file="--form", element=mech.name)


def torque_inputs(lf: LinkFrames) -> list[str]:
    """The joint force τ of each joint as an input (``tau_i``, read from the array ``tau`` at the
    joint's entry of v), joint by joint as ``lf.qd``."""
    codes = [f"tau_{lf.v_index(i0) + 1}" for i0 in range(lf.n)]
    for i0, code in enumerate(codes):
        lf.g.add_input(code, Func.TORQUE, lf.v_index(i0))
    return codes


def ancestors(parent: Sequence[int], i: int) -> list[int]:
    """The joints between joint i and the base, nearest first (not i itself)."""
    out = []
    while parent[i] != BASE:
        i = parent[i]
        out.append(i)
    return out


class TreeLTDL:
    """H = Lᵀ D L of a tree's joint-space inertia matrix, as formulas of ``lf``'s graph.

    ``H`` gives the code of each entry H_ik (i ≤ k, 0-based; None or missing for 0). ``prefix``
    starts the codes of the factors: ``{prefix}D_k``, ``{prefix}iD_k`` (1/D_k), ``{prefix}L_k_i``."""

    def __init__(self, lf: LinkFrames, H: Mapping[tuple[int, int], str | None], prefix: str = ""):
        self.lf = lf
        self.parent = lf.parent
        self.n = lf.n
        self.prefix = prefix
        self.children = lf.children
        n = self.n
        self.D: list[str] = [""] * n
        self.iD: list[str] = [""] * n
        self.L: dict[tuple[int, int], str | None] = {}
        hat: dict[tuple[int, int], str | None] = {}  # Ĥ_ki, i an ancestor of k (or k itself)

        def h(i: int, k: int) -> str | None:
            return H.get((min(i, k), max(i, k)))

        for k in reversed(range(n)):
            desc = [c for c in lf.subtree(k) if c != k]
            for i in [k, *ancestors(self.parent, k)]:
                terms: Terms = [(1, [h(i, k)])] if h(i, k) is not None else []
                for c in desc:  # Ĥ_ki = H_ki − Σ_c L_ck Ĥ_ci (c below k: i is an ancestor of c too)
                    if self.L.get((c, k)) is not None and hat.get((c, i)) is not None:
                        terms.append((-1, [self.L[c, k], hat[c, i]]))  # type: ignore[list-item]
                if i == k:
                    self.D[k] = lf.formula(f"{prefix}D_{k + 1}", terms)
                    self.iD[k] = f"{prefix}iD_{k + 1}"
                    lf.g.add_reciprocal(self.D[k], self.iD[k])
                    hat[k, k] = self.D[k]
                else:
                    hat[k, i] = lf.formula(f"{prefix}Hh_{k + 1}_{i + 1}", terms) if terms else None
                    self.L[k, i] = (lf.formula(f"{prefix}L_{k + 1}_{i + 1}", [(1, [hat[k, i], self.iD[k]])])
                                    if hat[k, i] is not None else None)

    def pivots(self) -> dict[str, int]:
        """The reciprocal of each pivot D_k and its joint k."""
        return {self.iD[k]: k for k in range(self.n)}

    def solve(self, b: Sequence[str | None], prefix: str) -> list[str]:
        """x of H x = b (b per joint, None for 0), as ``{prefix}_k``."""
        lf, n = self.lf, self.n
        y: list[str | None] = [None] * n
        for j in reversed(range(n)):  # Lᵀ y = b, from the leaves
            terms: Terms = [(1, [b[j]])] if b[j] is not None else []
            terms += [(-1, [self.L[c, j], y[c]]) for c in lf.subtree(j) if c != j
                      and self.L.get((c, j)) is not None and y[c] is not None]
            y[j] = lf.formula(f"{prefix}y_{j + 1}", terms) if terms else None
        x: list[str] = [""] * n
        for i in range(n):  # L x = D⁻¹ y, from the base
            terms = [(1, [y[i], self.iD[i]])] if y[i] is not None else []
            terms += [(-1, [self.L[i, a], x[a]]) for a in ancestors(self.parent, i) if self.L.get((i, a)) is not None]
            x[i] = lf.formula(f"{prefix}_{i + 1}", terms)
        return x

    def inverse(self, prefix: str) -> dict[tuple[int, int], str]:
        """H⁻¹ = N D⁻¹ Nᵀ with N = L⁻¹ (unit lower triangular, N_ia ≠ 0 only for a an ancestor of i):
        entry (i, k), i ≤ k, is Σ_m N_im N_km / D_m over the common ancestors m of i and k (and
        themselves), as ``{prefix}_i_k``; 0-based keys."""
        lf, n = self.lf, self.n
        N: dict[tuple[int, int], str | None] = {}
        for i in range(n):  # N_ia = −L_ia − Σ_{m between a and i} L_im N_ma
            up = ancestors(self.parent, i)
            for a in up:
                terms: Terms = [(-1, [self.L[i, a]])] if self.L.get((i, a)) is not None else []
                for m in up[:up.index(a)]:
                    if self.L.get((i, m)) is not None and N.get((m, a)) is not None:
                        terms.append((-1, [self.L[i, m], N[m, a]]))  # type: ignore[list-item]
                N[i, a] = lf.formula(f"{prefix}N_{i + 1}_{a + 1}", terms) if terms else None
        G: dict[tuple[int, int], str | None] = {}  # N_km / D_m
        for k in range(n):
            G[k, k] = self.iD[k]
            for m in ancestors(self.parent, k):
                G[k, m] = lf.formula(f"{prefix}G_{k + 1}_{m + 1}", [(1, [N[k, m], self.iD[m]])]) \
                    if N.get((k, m)) is not None else None
        out: dict[tuple[int, int], str] = {}
        for i in range(n):
            line_i = [i, *ancestors(self.parent, i)]
            for k in range(i, n):
                line_k = set([k, *ancestors(self.parent, k)])
                terms = []
                for m in line_i:
                    if m not in line_k:
                        continue
                    nim = None if m == i else N.get((i, m))
                    if G.get((k, m)) is None or (m != i and nim is None):
                        continue
                    terms.append((1, [G[k, m]] if m == i else [nim, G[k, m]]))
                out[i, k] = lf.formula(f"{prefix}_{i + 1}_{k + 1}", terms)
        return out


def check_pivots(graph: CalculatingGraph, mech: Mechanism, pivots: Mapping[str, int], what: str,
                 states: int = 2) -> None:
    """Refuse a mechanism one of whose pivots (the reciprocals ``pivots``, each with its joint) is
    0 as a function of the state: an input error naming the link (see the module's docstring).
    ``what`` says what the pivot is, for the message."""
    if mech.symbols() or not pivots:
        return
    from ..identification import exact_values, rational_states

    probe = graph.copy()
    probe.outputs = sorted(pivots)  # the reciprocals: evaluating one divides by its pivot
    zero: dict[str, int] = {}
    for state in rational_states(mech, states, seed=7):
        try:
            exact_values(probe, [state])
            return  # every pivot is nonzero at a generic state
        except ZeroDivisor as exc:
            zero.setdefault(exc.code, 0)
            zero[exc.code] += 1
    code = max(zero, key=lambda c: (zero[c], -pivots[c]))  # zero at every state: the first such
    jt = mech.joints[pivots[code]]
    raise InputError(f"{what} of link '{jt.name}' is 0 at every state (a massless chain end, or a "
                     "subtree without inertia about the joint's axis): forward dynamics would divide "
                     "by it", file=mech.source or mech.name, element=f"joint '{jt.name}'")
