"""Closed kinematic chains (eqs. (7)-(11)): the closing quantities added to a formed graph.

A closed chain is replaced by its equivalent open chain, cut at the end link m; the frame Q on m
and the frame Q' on the link it closes onto (the base or a link o) coincide when the chain is
closed. The joints of the loop (:func:`compiler.mechanism.loop_chain`, in the order of the open
chain from o to m) split into the supplementary set S, the last six, and the basic set u, every
other joint of the mechanism (joints outside the loop have zero columns), in joint order.

Notation, added to that of :mod:`compiler.forms.closed` (vectors in the base frame):

* ``dE`` = Q_m·p: from the CoM of m to the closing point ρ (origin of Q); ``dO`` likewise for ρ'.
* ``rQ_i`` = joint_i − ρ: from the closing point to joint i, the r_mi of eqs. (7)-(8); for a joint
  on o's side it is measured from ρ' (the point of o that meets ρ).
* ``vQ_i``: the velocity of the closing point per unit q̇_i, rQ_i × e_i (= −e_i × r_mi) for a
  revolute joint and e_i for a prismatic one. Its angular velocity per unit q̇_i is e_i (revolute)
  or 0 (prismatic).
* ``Cq_j_k`` = Q'_j · (i, j, k)_k: the matrix C of eq. (8), rows the axes Q'_j in the base frame.

With s_i = +1 for a joint on m's side and −1 on o's side, the relative Jacobian of Q with respect to
Q', in Q' components, has the columns J_i = s_i·(C vQ_i, C e_i). The outputs are

* ``B_i_j`` = −J_ij (i = 1..n, j = 1..6): P = H q̈ + q̇ᵀ C q̇ + h^G + B Σ (eq. (11)), where
  Σ = (R*, M*) (eq. (10)) is the reaction that the closing link exerts on the end link: force, and
  torque about the closing point, in Q' components. B = −Jᵀ because a wrench Σ on the end link
  does the work Jᵀ Σ, which the driving torques need not supply.
* ``A_j_k`` = J_(S_k) linear, ``At_j_k`` (Ã) = J_(S_k) angular (j = 1..3, k = 1..6), and
  ``Bu_j_i`` (B of eq. (8)) = −J_(u_i) linear, ``Bt_j_i`` (B̃) = −J_(u_i) angular (i = 1..n−6),
  so that relation (9) holds as printed,

      [A; Ã] ΔS = [B; B̃] Δu + [C; 0] Δρ + [0; C] Δσ,

  with Δρ = ρ' − ρ and Δσ the small rotation (base frame) that carries the axes Q onto Q'. In the
  paper's terms A_jk = −(e_k × r_mk)·Q'_j, Ã_jk = e_k·Q'_j as eq. (8) prints them, while
  B_ji = (e_i × r_mi)·Q'_j and B̃_ji = −e_i·Q'_j carry the minus sign of the right-hand side of
  eq. (7), which the printed eq. (8) lacks.

Every entry is a formula of the graph's own quantities (Q_i, e_i, r_ji); no computer algebra.
"""

from __future__ import annotations

from typing import Iterable

from .vectors import CROSS, Term, cross, formula, matvec, plus, terms_of
from ..graph import CalculatingGraph
from ..mechanism import BASE, LoopClosure, Mechanism, loop_chain

SUPPLEMENTARY = 6
"""The size of the supplementary set S: closing a chain removes six degrees of freedom."""


def loop_sets(mech: Mechanism, loop: LoopClosure) -> tuple[list[int], list[int]]:
    """(u, S): the basic and the supplementary joints (0-based), S in the order of the
    equivalent open chain (its last six joints), u every other joint in joint order."""
    chain = [j for j, _ in loop_chain(mech, loop)]
    supplementary = chain[-SUPPLEMENTARY:]
    basic = [j for j in range(mech.n) if j not in supplementary]
    return basic, supplementary


class _Closer:
    """Adds the closing quantities of one loop to the starting graph formed by closed.py."""

    def __init__(self, graph: CalculatingGraph, mech: Mechanism, loop: LoopClosure):
        self.g, self.m, self.loop = graph, mech, loop

    def formula(self, code: str, terms: Iterable[Term]) -> str:
        return formula(self.g, code, terms)

    def params(self) -> None:
        lp = self.loop
        for k in range(3):
            self.g.add_parameter(f"lpE_{k + 1}", lp.point[k])
            self.g.add_parameter(f"lpO_{k + 1}", lp.other_point[k])
            for l in range(3):
                self.g.add_parameter(f"laO_{k + 1}_{l + 1}", lp.other_axes[k][l])

    def closing_points(self) -> None:
        """dE = Q_m·p and, when o is a link, dO = Q_o·p'."""
        m, o = self.loop.end + 1, self.loop.other + 1
        for k in (1, 2, 3):
            self.formula(f"dE_{k}", [(1, [f"Q_{m}_{k}_{l}", f"lpE_{l}"]) for l in (1, 2, 3)])
            if self.loop.other != BASE:
                self.formula(f"dO_{k}", [(1, [f"Q_{o}_{k}_{l}", f"lpO_{l}"]) for l in (1, 2, 3)])

    def axes(self) -> None:
        """Cq_j_k, the matrix C of eq. (8): Q'_j = Q_o · (row j of the on_axes)."""
        o = self.loop.other + 1
        for j in (1, 2, 3):
            for k in (1, 2, 3):
                if self.loop.other == BASE:
                    terms: list[Term] = [(1, [f"laO_{j}_{k}"])]
                else:
                    terms = [(1, [f"Q_{o}_{k}_{l}", f"laO_{j}_{l}"]) for l in (1, 2, 3)]
                self.formula(f"Cq_{j}_{k}", terms)

    def velocities(self, chain: list[tuple[int, int]]) -> None:
        """rQ_i = r_(side link),i − d and vQ_i = rQ_i × e_i for each revolute joint of the loop."""
        for j0, side in chain:
            if not self.m.joints[j0].revolute:
                continue
            i = j0 + 1
            link, d = (self.loop.end + 1, "dE") if side > 0 else (self.loop.other + 1, "dO")
            for k in (1, 2, 3):
                self.formula(f"rQ_{i}_{k}", [(1, [f"r_{link}_{i}_{k}"]), (-1, [f"{d}_{k}"])])
            r = [f"rQ_{i}_{k}" for k in (1, 2, 3)]
            e = [f"e_{i}_{k}" for k in (1, 2, 3)]
            for c, (y, z) in enumerate(CROSS, start=1):
                self.formula(f"vQ_{i}_{c}", [(1, [r[y], e[z]]), (-1, [r[z], e[y]])])

    def outputs(self, chain: list[tuple[int, int]]) -> list[str]:
        """B_i_j (eq. (11)) and the matrices of eq. (8) as copies of its entries."""
        side = dict(chain)
        outs: list[str] = []
        for i in range(1, self.m.n + 1):
            s = side.get(i - 1, 0)
            revolute = self.m.joints[i - 1].revolute
            v = [f"vQ_{i}_{k}" if revolute else f"e_{i}_{k}" for k in (1, 2, 3)]
            for j in (1, 2, 3):
                terms = [(-s, [f"Cq_{j}_{k}", v[k - 1]]) for k in (1, 2, 3)] if s else []
                outs.append(self.formula(f"B_{i}_{j}", terms))
            for j in (1, 2, 3):
                terms = [(-s, [f"Cq_{j}_{k}", f"e_{i}_{k}"]) for k in (1, 2, 3)] if s and revolute else []
                outs.append(self.formula(f"B_{i}_{j + 3}", terms))
        outs += [f"Cq_{j}_{k}" for j in (1, 2, 3) for k in (1, 2, 3)]
        basic, supplementary = loop_sets(self.m, self.loop)
        for name, joints, sign, offset in (("A", supplementary, -1, 0), ("At", supplementary, -1, 3),
                                           ("Bu", basic, 1, 0), ("Bt", basic, 1, 3)):
            for j in (1, 2, 3):
                for k, joint in enumerate(joints, start=1):
                    outs.append(self.formula(f"{name}_{j}_{k}", [(sign, [f"B_{joint + 1}_{j + offset}"])]))
        return outs

    def run(self) -> None:
        chain = loop_chain(self.m, self.loop)
        self.params()
        self.closing_points()
        self.axes()
        self.velocities(chain)
        self.g.outputs = list(self.g.outputs) + self.outputs(chain)
        basic, supplementary = loop_sets(self.m, self.loop)
        self.g.meta.update(loop={
            "end": self.m.joints[self.loop.end].name,
            "closes_on": "base" if self.loop.other == BASE else self.m.joints[self.loop.other].name,
            "chain": [j + 1 for j, _ in chain],
            "supplementary": [j + 1 for j in supplementary],
            "basic": [j + 1 for j in basic],
        })
        self.g.relevel()


def add_closure(graph: CalculatingGraph, mech: Mechanism) -> None:
    """Add B (eq. (11)) and A, Ã, B, B̃, C (eq. (8)) of the mechanism's closed chain to ``graph``,
    the starting graph that :func:`compiler.forms.closed.form_closed` formed for its open chain."""
    for loop in mech.loops:
        _Closer(graph, mech, loop).run()


def reaction_wrenches(lf) -> dict[int, tuple[list, list]]:
    """For the form ``tau`` (:mod:`.tau`): the closing reaction Σ (inputs ``sigma_1..6``: R* then
    M*, in Q' components, M* about the closing point) as external wrenches in link frames, for the
    backward recursion of the Newton-Euler algorithm: −Σ on the end link m (it is what the closing
    link exerts there, which the drives need not supply) and +Σ on the link o it closes onto.
    Returned as {link: (force terms, moment terms about its frame's origin)}.

    Σ is carried from Q' (the rows of ``on_axes`` in o's frame) to m's frame along the loop's joints
    (:func:`compiler.mechanism.loop_chain`): up from o to the links both sides share, then down to
    m; codes ``ZF``/``ZM`` in o's frame and ``ZF_i``/``ZM_i`` in frame i on the way."""
    from ..graph import Func

    out: dict[int, tuple[list, list]] = {}

    def act(link: int, force: list, moment: list) -> None:
        if link in out:  # a link in several loops takes every wrench
            force, moment = plus(out[link][0], force), plus(out[link][1], moment)
        out[link] = (force, moment)

    for loop in lf.m.loops:
        g, P = lf.g, lf.params
        sigma = []
        for j in range(6):
            g.add_input(f"sigma_{j + 1}", Func.REACTION, j)
            sigma.append(f"sigma_{j + 1}")
        axes = P.matrix("laO", loop.other_axes)
        axes_t = [[axes[l][k] for l in range(3)] for k in range(3)]  # Q' components -> o's frame
        F = lf.vector("ZF", matvec(axes_t, sigma[:3]))
        M = lf.vector("ZM", matvec(axes_t, sigma[3:]))
        if loop.other != BASE:
            arm = lf.vector("ZrO", plus(terms_of(P.vector("lpO", loop.other_point)),
                                        terms_of(lf.rl[loop.other], -1)))
            act(loop.other, terms_of(F), plus(terms_of(M), cross(arm, F)))
        for j, side in loop_chain(lf.m, loop):
            step = lf.up if side < 0 else lf.down
            F, M = lf.vector(f"ZF_{j + 1}", step(j, F)), lf.vector(f"ZM_{j + 1}", step(j, M))
        arm = lf.vector("ZrE", plus(terms_of(P.vector("lpE", loop.point)), terms_of(lf.rl[loop.end], -1)))
        act(loop.end, terms_of(F, -1), plus(terms_of(M, -1), cross(arm, F, -1)))
    return out
