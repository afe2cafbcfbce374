"""What the forward-dynamics forms share in joint space: the joint forces τ as inputs, the sparse
factorisation H = Lᵀ D L of the joint-space inertia matrix of a tree, and the check of its pivots.

* :func:`torque_inputs` adds τ_j of each entry of v (``tau_k``, :attr:`Func.TORQUE`, read from the
  array ``tau`` at position k − 1): a floating base's six (the force and the moment on the base, in
  its frame) first, then each joint's at :meth:`~.links.LinkFrames.v_index`, the mirror of the
  form ``tau``'s outputs.
* :class:`TreeLTDL` is Featherstone's LTDL factorisation (Rigid Body Dynamics Algorithms, §6.5):
  H = Lᵀ D L, L unit lower triangular with L_ki ≠ 0 only where i is an ancestor of k, so that a
  branch of the tree never fills in the other branches (in the order of v, parents first, the
  factorisation runs from the last entry to the first), with each entry one formula of the graph:

      D_k = H_kk − Σ_{c ∈ desc(k)} L_ck² D_c,   L_ki = (H_ki − Σ_{c ∈ desc(k)} L_ck L_ci D_c) / D_k

  for i an ancestor of k (computed as Ĥ_ki = H_ki − Σ_c L_ck Ĥ_ci, then L_ki = Ĥ_ki · (1/D_k),
  one reciprocal per entry of v). :meth:`TreeLTDL.solve` gives x of H x = b (Lᵀ y = b upwards,
  then D, then L x = y downwards) and :meth:`TreeLTDL.inverse` H⁻¹ = L⁻¹ D⁻¹ L⁻ᵀ. The tree is
  that of the entries of v (:func:`v_parents`): the joints', and a floating base's six entries as
  a chain at its root, each the parent of the next, so that the base's block is factorised densely
  (six pivots), last, once every branch below it has been eliminated into it. The same class
  factorises any small dense symmetric matrix (a chain: ``parent`` = [−1, 0, 1, ...]), as the
  articulated-body algorithm does at a floating base.
* :func:`check_pivots`: the graph is evaluated exactly (rationals) at generic rational states
  (:func:`compiler.identification.rational_states`); a divisor that is 0 at every one of them is
  0 as a function (a massless chain end, a link whose subtree has no inertia about its axis, a
  massless floating base with one branch), and an input error that names the link (or the base).
  With symbols in the mechanism nothing is checked.
"""

from __future__ import annotations

from typing import Callable, Mapping, Sequence

from ..errors import InputError, ZeroDivisor
from ..graph import CalculatingGraph, Func
from ..mechanism import BASE, FREE_FLYER_NV, Mechanism
from .links import LinkFrames
from .vectors import Terms


def open_tree(mech: Mechanism, form: str) -> None:
    """Refuse a closed chain: the forward-dynamics forms model open chains and trees (a closed
    chain's q̈ and Σ together, from H q̈ + h + BΣ = τ and the loop's acceleration constraint, are
    not built yet)."""
    if mech.loops:
        raise InputError(f"the form {form} models open chains and trees; the forward dynamics of loops and "
                         "contacts (q'' and the reactions together) is --form fd-constrained", file="--form",
                         element=mech.name)


def torque_inputs(lf: LinkFrames) -> list[str]:
    """The force τ_k of each entry of v as an input (``tau_k``, read from the array ``tau`` at
    position k − 1), in the order of v: a floating base's wrench (force, then moment, in its frame)
    first, then joint i0's at ``lf.v_index(i0)``."""
    codes = [f"tau_{k + 1}" for k in range(lf.m.nv)]
    for k, code in enumerate(codes):
        lf.g.add_input(code, Func.TORQUE, k)
    return codes


def v_parents(lf: LinkFrames) -> list[int]:
    """The parent of each entry of v in the tree that :class:`TreeLTDL` factorises (BASE for the
    root): each joint's parent joint; on a floating base its six entries first as a chain (0 ← 1 ←
    … ← 5: H's base block is dense) and the root joints below its last."""
    if not lf.floating:
        return list(lf.parent)
    return [BASE, *range(5)] + [FREE_FLYER_NV - 1 if p == BASE else lf.v_index(p) for p in lf.parent]


def joint_at(lf: LinkFrames, k: int) -> int:
    """The joint whose entry of v is k (BASE for a floating base's six)."""
    first = FREE_FLYER_NV if lf.floating else 0
    return k - first if k >= first else BASE


def ancestors(parent: Sequence[int], i: int) -> list[int]:
    """The joints between joint i and the base, nearest first (not i itself)."""
    out = []
    while parent[i] != BASE:
        i = parent[i]
        out.append(i)
    return out


class TreeLTDL:
    """H = Lᵀ D L of a tree's joint-space inertia matrix, as formulas of ``lf``'s graph.

    ``H`` gives the code of each entry H_ik (i ≤ k, 0-based; None or missing for 0). ``parent``
    is the tree (parents first; default :func:`v_parents`, H over the entries of v). ``prefix``
    starts the codes of the factors: ``{prefix}D_k``, ``{prefix}iD_k`` (1/D_k), ``{prefix}L_k_i``."""

    def __init__(self, lf: LinkFrames, H: Mapping[tuple[int, int], str | None],
                 parent: Sequence[int] | None = None, prefix: str = ""):
        self.lf = lf
        self.parent = list(v_parents(lf) if parent is None else parent)
        self.n = n = len(self.parent)
        self.prefix = prefix
        self.children: list[list[int]] = [[] for _ in range(n)]
        for k, p in enumerate(self.parent):
            if p != BASE:
                self.children[p].append(k)
        self.D: list[str] = [""] * n
        self.iD: list[str] = [""] * n
        self.L: dict[tuple[int, int], str | None] = {}
        hat: dict[tuple[int, int], str | None] = {}  # Ĥ_ki, i an ancestor of k (or k itself)

        def h(i: int, k: int) -> str | None:
            return H.get((min(i, k), max(i, k)))

        for k in reversed(range(n)):
            desc = [c for c in self.subtree(k) if c != k]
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

    def subtree(self, k: int) -> list[int]:
        """Entry k and every entry below it in the tree, in order."""
        out, stack = [], [k]
        while stack:
            j = stack.pop()
            out.append(j)
            stack.extend(self.children[j])
        return sorted(out)

    def pivots(self) -> dict[str, int]:
        """The reciprocal of each pivot D_k and its entry k."""
        return {self.iD[k]: k for k in range(self.n)}

    def solve(self, b: Sequence[str | None], prefix: str) -> list[str]:
        """x of H x = b (b per joint, None for 0), as ``{prefix}_k``."""
        return self.downward(self.upward(b, prefix), prefix)

    def upward(self, b: Sequence[str | None], prefix: str) -> list[str | None]:
        """y of Lᵀ y = b, from the leaves (``{prefix}y_k``, None for 0): the first half of
        :meth:`solve`, so that bᵀ H⁻¹ c = Σ_k y_k z_k / D_k for y, z of b and c."""
        lf, n = self.lf, self.n
        y: list[str | None] = [None] * n
        for j in reversed(range(n)):
            terms: Terms = [(1, [b[j]])] if b[j] is not None else []
            terms += [(-1, [self.L[c, j], y[c]]) for c in self.subtree(j) if c != j
                      and self.L.get((c, j)) is not None and y[c] is not None]
            y[j] = lf.formula(f"{prefix}y_{j + 1}", terms) if terms else None
        return y

    def downward(self, y: Sequence[str | None], prefix: str) -> list[str]:
        """x of L x = D⁻¹ y, from the base (``{prefix}_k``): the second half of :meth:`solve`."""
        lf, n = self.lf, self.n
        x: list[str] = [""] * n
        for i in range(n):
            terms: Terms = [(1, [y[i], self.iD[i]])] if y[i] is not None else []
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
                 states: int = 2, refusal: Callable[[str], InputError] | None = None) -> None:
    """Refuse a mechanism one of whose pivots (the reciprocals ``pivots``, each with its joint, or
    BASE for a floating base's) is 0 as a function of the state: an input error naming the link or
    the base (see the module's docstring). ``what`` says what a joint's pivot is, for the message;
    ``refusal`` (a reciprocal's code → the error) says it otherwise, for pivots that are not a
    joint's (``pivots`` then only orders them)."""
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
    if refusal is not None:
        raise refusal(code)
    if pivots[code] == BASE:
        raise InputError("the articulated inertia of the floating base is singular at every state (a "
                         "massless base whose mechanism cannot resist some motion of it, such as one "
                         "branch turning about its first joint's axis): forward dynamics would divide by 0",
                         file=mech.source or mech.name, key="base_body")
    jt = mech.joints[pivots[code]]
    raise InputError(f"{what} of link '{jt.name}' is 0 at every state (a massless chain end, or a "
                     "subtree without inertia about the joint's axis): forward dynamics would divide "
                     "by it", file=mech.source or mech.name, element=f"joint '{jt.name}'")
