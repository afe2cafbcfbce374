"""The form ``closed`` (section 2.2.1): the Newton-Euler closed-form model as a calculating graph.

The model is P = H q̈ + q̇ᵀ C q̇ + h^G (eq. (1)), with H, C and h^G from eqs. (2)-(4), summed over
the series of "+" joints of each link for branching mechanisms (eqs. (5)-(6)). The graph is built
formula by formula, as the paper stores it: the joint rotations, the absolute rotation matrices
Q_i, the absolute axes e_i, the vectors r_ji, then every entry of H, C and h^G. No computer algebra
is called on whole matrices.

Every mechanism number is a type-1 variable (:func:`compiler.mechanism.add_parameter`): with its
exact value under its conventional code (``m_2``, ``J_2_xx``, ``r_2_y``, ``p_2_z``, ``g_z``;
numeric-symbolic modelling), which the ``zero-one`` pass folds, or, for a symbol, named by the
symbol and without a value (symbolic modelling). ``meta["theta"]`` lists the symbols in the order
of the parameter vector θ.

Notation (all vectors in the base frame unless said otherwise; i ⪯ j means joint i is in the "+"
series of link j):

* ``Q_i`` (codes ``Q_i_k_l``): rotation of link i's frame, Q_i = Q_p · A0_i · Rot_i(q_i).
* ``e_i``: the axis of joint i; ``r_j_i``: from the centre of mass of link j to joint i.
* ``a_j_i``: the velocity of link j's centre of mass per unit q̇_i: r_ji × e_i for a revolute
  joint (= −e_i × r_ji of eq. (2)), e_i for a prismatic one.
* ``w_j_i``: the axis e_i in link j's frame (e_i · q_jμ of eq. (2)); ``Jw_j_i`` = J_j w_j_i.
* ``b_j_l_k`` = e_l × a_j_k and ``x_j_a_b`` = w_j_a × w_j_b (ε_ab of eq. (3) in link j's frame).

Then, for i ≤ k and k ≥ l, summing over the links j whose "+" series holds every index used:

* H_ik = Σ_j m_j a_ji·a_jk + w_ji·J_j w_jk                                             (eq. (2))
* C^i_kl = Σ_j m_j a_ji·(e_l × a_jk) + ½[J w_ji·x_jlk + x_jik·J w_jl + x_jil·J w_jk]     (eq. (3))
* h^G_i = −Σ_j m_j g·a_ji                                                               (eq. (4))

where the rotational terms need revolute joints and the first term of C^i_kl a revolute joint l.
"""

from __future__ import annotations

from fractions import Fraction
from typing import Iterable

from ..graph import CalculatingGraph, Func
from ..mechanism import (BASE, Mechanism, Scalar, add_parameter, from_parent_code, gravity_code,
                         inertia_code, mass_code, to_joint_code)
from .registry import register
from .vectors import CROSS, Term, formula

class _Former:
    """Builds the starting calculating graph of one mechanism."""

    def __init__(self, mech: Mechanism):
        self.m = mech
        self.g = CalculatingGraph(mech.name)
        self.paths = [mech.path(j) for j in range(mech.n)]
        self.p: dict[str, str] = {}

    # -- helpers ---------------------------------------------------------------------------------
    def formula(self, code: str, terms: Iterable[Term]) -> str:
        return formula(self.g, code, terms)

    def param(self, code: str, value: Scalar) -> str:
        """The mechanism number ``value``, conventional code ``code``, as a type-1 variable; the
        code that formulas use for it (a symbol's own name, for a symbol)."""
        self.p[code] = add_parameter(self.g, code, value)
        return self.p[code]

    def g_(self, k: int) -> str:
        return self.p[gravity_code(k - 1)]

    def m_(self, i: int) -> str:
        return self.p[mass_code(i)]

    def J_(self, i: int, k: int, l: int) -> str:
        return self.p[inertia_code(i, k - 1, l - 1)]

    def rl(self, i: int, k: int) -> str:
        return self.p[to_joint_code(i, k - 1)]

    def pl(self, i: int, k: int) -> str:
        return self.p[from_parent_code(i, k - 1)]

    # -- the steps -------------------------------------------------------------------------------
    def inputs(self) -> None:
        g, m = self.g, self.m
        for i, jt in enumerate(m.joints, start=1):
            g.add_coordinate(f"q_{i}", i - 1)
            if jt.revolute:
                g.add_trig(Func.SIN, f"q_{i}", f"SQ_{i}")
                g.add_trig(Func.COS, f"q_{i}", f"CQ_{i}")
        for k in range(3):
            self.param(gravity_code(k), m.gravity[k])
        for i, jt in enumerate(m.joints, start=1):
            for k in range(3):
                self.param(f"el_{i}_{k + 1}", jt.axis[k])
                self.param(to_joint_code(i, k), jt.to_joint[k])
                self.param(from_parent_code(i, k), jt.from_parent[k])
                for l in range(3):
                    self.param(f"A0_{i}_{k + 1}_{l + 1}", jt.rotation[k][l])
            self.param(mass_code(i), jt.mass)
            for k in range(3):
                for l in range(k, 3):
                    self.param(inertia_code(i, k, l), jt.inertia[k][l])

    def rotations(self) -> None:
        """Rot_i (Rodrigues), T_i = Q_p·A0_i, Q_i = T_i·Rot_i and e_i = T_i·el_i."""
        for i, jt in enumerate(self.m.joints, start=1):
            e = [f"el_{i}_{k}" for k in (1, 2, 3)]
            if jt.revolute:
                s, c = f"SQ_{i}", f"CQ_{i}"
                for k in range(3):
                    for l in range(3):
                        terms: list[Term] = [(1, [e[k], e[l]]), (-1, [c, e[k], e[l]])]
                        if k == l:
                            terms.append((1, [c]))
                        else:
                            # [e]x_kl: (0,-e3,e2; e3,0,-e1; -e2,e1,0)
                            mth = 3 - k - l
                            sign = 1 if (k, l) in ((1, 0), (2, 1), (0, 2)) else -1
                            terms.append((sign, [s, e[mth]]))
                        self.formula(f"Rot_{i}_{k + 1}_{l + 1}", terms)
            p = jt.parent
            for k in range(3):
                for l in range(3):
                    if p == BASE:
                        terms = [(1, [f"A0_{i}_{k + 1}_{l + 1}"])]
                    else:
                        terms = [(1, [f"Q_{p + 1}_{k + 1}_{mth + 1}", f"A0_{i}_{mth + 1}_{l + 1}"])
                                 for mth in range(3)]
                    self.formula(f"T_{i}_{k + 1}_{l + 1}", terms)
            for k in range(3):
                for l in range(3):
                    if jt.revolute:
                        terms = [(1, [f"T_{i}_{k + 1}_{mth + 1}", f"Rot_{i}_{mth + 1}_{l + 1}"])
                                 for mth in range(3)]
                    else:
                        terms = [(1, [f"T_{i}_{k + 1}_{l + 1}"])]
                    self.formula(f"Q_{i}_{k + 1}_{l + 1}", terms)
            for k in range(3):
                self.formula(f"e_{i}_{k + 1}", [(1, [f"T_{i}_{k + 1}_{mth + 1}", e[mth]])
                                                  for mth in range(3)])

    def vectors(self) -> None:
        """D_c = joint_p − joint_c, and r_j_i = joint_i − CoM_j for every i in j's series, where a
        joint's point is the one fixed on its parent link (a prismatic joint's link slides along
        e_i by q_i from it)."""
        for c, jt in enumerate(self.m.joints, start=1):
            p = jt.parent
            if p == BASE:
                continue
            for k in range(1, 4):
                self.formula(f"u_{c}_{k}", [(1, [self.rl(p + 1, k)]), (-1, [self.pl(c, k)])])
            for k in range(1, 4):
                self.formula(f"D_{c}_{k}", [(1, [f"Q_{p + 1}_{k}_{mth}", f"u_{c}_{mth}"]) for mth in (1, 2, 3)]
                             + self._slide(p + 1, k))
        for j in range(1, self.m.n + 1):
            for k in range(1, 4):
                self.formula(f"r_{j}_{j}_{k}", [(1, [f"Q_{j}_{k}_{mth}", self.rl(j, mth)]) for mth in (1, 2, 3)]
                             + self._slide(j, k))
            path = self.paths[j - 1]
            for pos in range(len(path) - 2, -1, -1):
                i, child = path[pos] + 1, path[pos + 1] + 1
                for k in range(1, 4):
                    self.formula(f"r_{j}_{i}_{k}", [(1, [f"r_{j}_{child}_{k}"]), (1, [f"D_{child}_{k}"])])

    def _slide(self, i: int, k: int) -> list[Term]:
        """−q_i·e_i (component k) when joint i is prismatic: its link slides away from the joint's
        point on the parent link."""
        if self.m.joints[i - 1].revolute:
            return []
        return [(-1, [f"q_{i}", f"e_{i}_{k}"])]

    def a(self, j: int, i: int) -> list[str]:
        """The codes of a_j_i (1-based joint numbers)."""
        if self.m.joints[i - 1].revolute:
            return [f"a_{j}_{i}_{k}" for k in (1, 2, 3)]
        return [f"e_{i}_{k}" for k in (1, 2, 3)]

    def jacobians(self) -> None:
        for j in range(1, self.m.n + 1):
            for i0 in self.paths[j - 1]:
                i = i0 + 1
                if not self.m.joints[i0].revolute:
                    continue
                r = [f"r_{j}_{i}_{k}" for k in (1, 2, 3)]
                e = [f"e_{i}_{k}" for k in (1, 2, 3)]
                for c, (y, z) in enumerate(CROSS, start=1):  # a = r × e
                    self.formula(f"a_{j}_{i}_{c}", [(1, [r[y], e[z]]), (-1, [r[z], e[y]])])
            for k0 in self.paths[j - 1]:
                k = k0 + 1
                ajk = self.a(j, k)
                for l0 in self.paths[j - 1]:
                    if l0 > k0:
                        break
                    l = l0 + 1
                    if not self.m.joints[l0].revolute:
                        continue
                    el = [f"e_{l}_{c}" for c in (1, 2, 3)]
                    for c, (y, z) in enumerate(CROSS, start=1):  # b = e_l × a_jk
                        self.formula(f"b_{j}_{l}_{k}_{c}", [(1, [el[y], ajk[z]]), (-1, [el[z], ajk[y]])])

    def link_frames(self) -> None:
        """w_j_i = Q_jᵀ e_i, Jw_j_i = J_j w_j_i and x_j_a_b = w_j_a × w_j_b, for revolute i, a, b."""
        for j in range(1, self.m.n + 1):
            rev = [i0 + 1 for i0 in self.paths[j - 1] if self.m.joints[i0].revolute]
            for i in rev:
                for mu in (1, 2, 3):
                    self.formula(f"w_{j}_{i}_{mu}", [(1, [f"Q_{j}_{k}_{mu}", f"e_{i}_{k}"]) for k in (1, 2, 3)])
                for mu in (1, 2, 3):
                    self.formula(f"Jw_{j}_{i}_{mu}", [(1, [self.J_(j, mu, nu), f"w_{j}_{i}_{nu}"])
                                                      for nu in (1, 2, 3)])
            for pa, a in enumerate(rev):
                for b in rev[pa + 1:]:
                    wa = [f"w_{j}_{a}_{c}" for c in (1, 2, 3)]
                    wb = [f"w_{j}_{b}_{c}" for c in (1, 2, 3)]
                    for c, (y, z) in enumerate(CROSS, start=1):
                        self.formula(f"x_{j}_{a}_{b}_{c}", [(1, [wa[y], wb[z]]), (-1, [wa[z], wb[y]])])
            for k in (1, 2, 3):
                self.formula(f"G_{j}_{k}", [(1, [self.m_(j), self.g_(k)])])

    def _x(self, j: int, a: int, b: int) -> tuple[int, list[str]]:
        """(sign, codes) of w_j_a × w_j_b; (0, []) when a = b."""
        if a == b:
            return 0, []
        if a < b:
            return 1, [f"x_{j}_{a}_{b}_{c}" for c in (1, 2, 3)]
        return -1, [f"x_{j}_{b}_{a}_{c}" for c in (1, 2, 3)]

    def _common(self, *joints: int) -> list[int]:
        """Links j (1-based) whose series of "+" joints holds every given joint (1-based)."""
        need = {i - 1 for i in joints}
        return [j + 1 for j in range(self.m.n) if need <= set(self.paths[j])]

    def outputs(self) -> None:
        n = self.m.n
        rev = [jt.revolute for jt in self.m.joints]
        outs: list[str] = []
        for i in range(1, n + 1):
            for k in range(i, n + 1):
                terms: list[Term] = []
                for j in self._common(i, k):
                    ai, ak = self.a(j, i), self.a(j, k)
                    terms += [(1, [self.m_(j), ai[c], ak[c]]) for c in range(3)]
                    if rev[i - 1] and rev[k - 1]:
                        terms += [(1, [f"w_{j}_{i}_{mu}", f"Jw_{j}_{k}_{mu}"]) for mu in (1, 2, 3)]
                outs.append(self.formula(f"H_{i}_{k}", terms))
        half = Fraction(1, 2)
        for i in range(1, n + 1):
            for k in range(1, n + 1):
                for l in range(1, k + 1):
                    terms = []
                    for j in self._common(i, k, l):
                        ai = self.a(j, i)
                        if rev[l - 1]:
                            b = [f"b_{j}_{l}_{k}_{c}" for c in (1, 2, 3)]
                            terms += [(1, [self.m_(j), ai[c], b[c]]) for c in range(3)]
                        if rev[i - 1] and rev[k - 1] and rev[l - 1]:
                            jw = {t: [f"Jw_{j}_{t}_{c}" for c in (1, 2, 3)] for t in (i, k, l)}
                            for sx, (u, v), t in ((self._x(j, l, k), (l, k), i),
                                                  (self._x(j, i, k), (i, k), l),
                                                  (self._x(j, i, l), (i, l), k)):
                                sign, x = sx
                                if sign:
                                    terms += [(sign * half, [jw[t][c], x[c]]) for c in range(3)]
                    outs.append(self.formula(f"C_{i}_{k}_{l}", terms))
        for i in range(1, n + 1):
            terms = []
            for j in self._common(i):
                ai = self.a(j, i)
                terms += [(-1, [f"G_{j}_{c + 1}", ai[c]]) for c in range(3)]
            outs.append(self.formula(f"hG_{i}", terms))
        self.g.outputs = outs

    def run(self) -> CalculatingGraph:
        self.inputs()
        self.rotations()
        self.vectors()
        self.jacobians()
        self.link_frames()
        self.outputs()
        self.g.meta.update(dof=self.m.n, mechanism=self.m.name, theta=list(self.m.symbols()),
                           joints=[jt.name for jt in self.m.joints],
                           revolute=[jt.revolute for jt in self.m.joints])
        self.g.relevel()
        return self.g


@register("closed", "H, the Christoffel symbols C and h^G of the Newton-Euler closed form (and B)",
          gives=("H", "C", "hG"), closed_chain=("B",))
def form_closed(mech: Mechanism) -> CalculatingGraph:
    """Form the complete starting calculating graph of H, C and h^G for ``mech``, and of B and the
    matrices of eq. (8) when it has a closed chain (:mod:`compiler.forms.closing`)."""
    graph = _Former(mech).run()
    if mech.loops:
        from .closing import add_closure

        add_closure(graph, mech)
    return graph
