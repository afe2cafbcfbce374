"""What the recursive forms share: the mechanism in link frames, as formulas of its parameters.

Link i's frame moves with link i. Its origin O_i is joint i's point (for a prismatic joint, that
point slid by q_i along the axis), and its axes are Q_i = Q_p·A0_i·Rot(e_i, q_i), where A0_i is
the constant rotation of the mechanism (``rpy``, quarter turns exact) and e_i the joint's axis in
the link's frame. With e_i a coordinate axis and A0_i a signed permutation, as in most robot files,
the entries of R_i = A0_i·Rot(e_i, q_i) are ±cos q_i, ±sin q_i, 0 and 1 once ``zero-one`` has
folded the numbers: rotating a vector from one link frame to the next costs 4 multiplications and
2 additions, and rotations are never multiplied along the chain. Every quantity of link i is
written in link i's frame.

Codes (i a joint, 1-based; k, l components 1..3):

* inputs ``q_i`` (``SQ_i``, ``CQ_i`` for a revolute joint), ``qd_i``, ``qdd_i``;
* parameters (:mod:`.parameters`, conventional codes of :mod:`compiler.mechanism`): ``el_i_k`` the
  axis, ``A0_i_k_l``, ``p_i_x`` (from the parent's CoM to the joint, in the parent's frame),
  ``r_i_x`` (from the link's CoM to the joint), ``m_i``, ``J_i_xy`` (about the CoM), ``g_z``;
* ``Rot_i_k_l`` (Rodrigues) and ``R_i_k_l`` = (A0_i·Rot_i)_kl: parent-frame components of link i's
  axes, so that v_parent = R_i·v_i;
* ``d0_i_k`` = p_i − r_p: O_i − O_p at q_i = 0, in the parent's frame (p_i for a root joint);
  ``ea_i_k`` = A0_i·e_i and ``P_i_k`` = d0_i + q_i·ea_i for a prismatic joint;
* the inertial parameters about O_i (the standard parameters that make τ linear in them):
  ``h_i_k`` = m_i·c_i with c_i = −r_i the CoM, and ``IO_i_k_l`` = J_i + m_i(|c_i|²·1 − c_i c_iᵀ)
  (k ≤ l).

An axisymmetric leaf (:meth:`LinkFrames.axisymmetric_leaf`: a last link whose centre of mass is on
its axis and whose inertia is symmetric about it) keeps its frame at q_i = 0, R_i = A0_i: turning
about its axis changes nothing of its dynamics, so its sine and cosine drop out of every form.

Numbers enter only through :class:`~compiler.forms.parameters.Parameters`, so with a symbol for a
mass or a length these stay formulas of symbols.
"""

from __future__ import annotations

from fractions import Fraction
from typing import Iterable, Sequence

from ..graph import CalculatingGraph, Func
from ..mechanism import (BASE, FREE_FLYER_NQ, FREE_FLYER_NV, Mechanism, from_parent_code, gravity_code, inertia_code, is_symbolic,
                         mass_code, to_joint_code)
from .parameters import Parameters
from .vectors import Term, Terms, Vec, formula, matvec, plus, terms_of, times

class FloatingBase:
    """The inputs and the body of a floating base (Pinocchio's free-flyer), in the base frame:

    * the orientation ``quaternion`` = (x, y, z, w) = ``q_4..q_7`` (the position ``q_1..q_3`` enters
      no dynamic quantity), and its rotation ``R`` (``Rb_k_l``, base → world, built by
      :class:`LinkFrames` for gravity);
    * the twist: linear velocity ``v`` = ``qd_1..3`` and angular ``w`` = ``qd_4..6``; the spatial
      acceleration (the time derivative of the twist's base-frame components) ``dv`` = ``qdd_1..3``
      and ``dw`` = ``qdd_4..6``;
    * the body (link 0): ``mass``, ``rl`` (r_0), ``J``, and ``h``, ``IO`` about the base origin.
    """

    def __init__(self, g: CalculatingGraph, velocity: bool, acceleration: bool):
        self.quaternion = [f"q_{k}" for k in range(4, 8)]
        for k, code in enumerate(self.quaternion, start=3):
            g.add_coordinate(code, k)
        none: Vec = [None, None, None]
        self.v, self.w, self.dv, self.dw = none, none, none, none
        if velocity:
            self.v, self.w = [f"qd_{k}" for k in (1, 2, 3)], [f"qd_{k}" for k in (4, 5, 6)]
            for k in range(6):
                g.add_input(f"qd_{k + 1}", Func.VELOCITY, k)
        if acceleration:
            self.dv, self.dw = [f"qdd_{k}" for k in (1, 2, 3)], [f"qdd_{k}" for k in (4, 5, 6)]
            for k in range(6):
                g.add_input(f"qdd_{k + 1}", Func.ACCELERATION, k)
        self.mass = ""
        self.rl: Vec = none
        self.J: list[list[str]] = []
        self.h: Vec = none
        self.IO: list[list[str]] = []
        self.R: list[list[str]] = []


class LinkFrames:
    """Builds the shared part of a recursive form's graph: inputs, parameters, the joint
    transforms and the inertial parameters in link frames (see the module's docstring)."""

    def __init__(self, mech: Mechanism, velocity: bool = False, acceleration: bool = False):
        self.m = mech
        self.n = mech.n
        self.g = CalculatingGraph(mech.name)
        self.params = Parameters(self.g)
        self.rev = [jt.revolute for jt in mech.joints]
        self.parent = [jt.parent for jt in mech.joints]
        self.children = [mech.children(i) for i in range(mech.n)]
        self.roots = mech.children(BASE)
        """The joints that hang from the base."""
        self.turning = [jt.revolute and not self.axisymmetric_leaf(i) for i, jt in enumerate(mech.joints)]
        """Whether link i's frame turns with q_i (see :meth:`axisymmetric_leaf`)."""
        self.floating = mech.floating
        self.base: FloatingBase | None = None
        """The floating base's inputs and body (None for a fixed base)."""
        self._inputs(velocity, acceleration)
        self._numbers()
        self._geometry()
        self._inertials()
        self.g.meta.update(dof=mech.n, nq=mech.nq, nv=mech.nv, mechanism=mech.name,
                           theta=list(mech.symbols()), joints=[jt.name for jt in mech.joints],
                           revolute=list(self.rev))
        if self.floating:
            self.g.meta["floating"] = True

    def v_index(self, i0: int) -> int:
        """The 0-based position of joint i0's velocity (and acceleration, torque) in v."""
        return i0 + (FREE_FLYER_NV if self.floating else 0)

    # -- building ----------------------------------------------------------------------------------
    def formula(self, code: str, terms: Iterable[Term]) -> str:
        return formula(self.g, code, terms)

    def vector(self, prefix: str, comps: Sequence[Terms], keep: bool = False) -> Vec:
        """``prefix_1..3`` from the terms of each component; a component without terms is None
        (zero by construction), unless ``keep``."""
        return [self.formula(f"{prefix}_{k + 1}", t) if t or keep else None for k, t in enumerate(comps)]

    def run_outputs(self, codes: list[str]) -> CalculatingGraph:
        self.g.outputs = codes
        self.g.relevel()
        return self.g

    # -- inputs and numbers ------------------------------------------------------------------------
    def axisymmetric_leaf(self, i0: int) -> bool:
        """Whether link i is a leaf whose body, with its numbers known, is unchanged by turning
        about its own revolute axis: its centre of mass on the axis (r_i ∥ e_i) and its inertia
        J_i = λ·1 + μ·e eᵀ (a flange, a tool, a symmetric wrist). Then every quantity of link i can
        be written in its frame at q_i = 0 (R_i = A0_i): its sine and cosine are never needed, nor
        the rotations into its frame and back. A link that a closed chain acts on keeps its frame."""
        jt = self.m.joints[i0]
        if not jt.revolute or self.children[i0] or is_symbolic((jt.mass, jt.to_joint, jt.inertia)):
            return False
        if any(i0 in (loop.end, loop.other) for loop in self.m.loops):
            return False
        e, r, J = jt.axis, jt.to_joint, jt.inertia
        if sum((x * x for x in e), Fraction(0)) != 1:
            return False
        if any(r[a] * e[b] != r[b] * e[a] for a in range(3) for b in range(3)):
            return False
        Je = [sum((J[k][l] * e[l] for l in range(3)), Fraction(0)) for k in range(3)]
        along = sum((Je[k] * e[k] for k in range(3)), Fraction(0))  # e·J·e (|e| = 1)
        if any(Je[k] != along * e[k] for k in range(3)):
            return False  # e is not a principal axis
        # J = λ (1 − e eᵀ) + along e eᵀ: λ from any unit vector across e, e.g. the trace
        lam = (sum((J[k][k] for k in range(3)), Fraction(0)) - along) / 2
        return all(J[k][l] == lam * ((k == l) - e[k] * e[l]) + along * e[k] * e[l]
                   for k in range(3) for l in range(3))

    def _inputs(self, velocity: bool, acceleration: bool) -> None:
        """The inputs of each joint: ``q[i0]``, ``qd[i0]``, ``qdd[i0]`` (codes), and ``sin[i0]``,
        ``cos[i0]`` of a joint whose frame turns (None otherwise). Forms use these lists, never
        the codes written out."""
        g, n = self.g, self.n
        oq, ov = (FREE_FLYER_NQ, FREE_FLYER_NV) if self.floating else (0, 0)
        self.q = [f"q_{oq + i}" for i in range(1, n + 1)]
        self.qd = [f"qd_{ov + i}" for i in range(1, n + 1)]
        self.qdd = [f"qdd_{ov + i}" for i in range(1, n + 1)]
        self.sin: list[str | None] = [None] * n
        self.cos: list[str | None] = [None] * n
        if self.floating:
            self.base = FloatingBase(g, velocity, acceleration)
        for i0 in range(n):
            g.add_coordinate(self.q[i0], oq + i0)
            if self.turning[i0]:
                self.sin[i0], self.cos[i0] = f"SQ_{oq + i0 + 1}", f"CQ_{oq + i0 + 1}"
                g.add_trig(Func.SIN, self.q[i0], self.sin[i0])
                g.add_trig(Func.COS, self.q[i0], self.cos[i0])
        for i0 in range(n):
            if velocity:
                g.add_input(self.qd[i0], Func.VELOCITY, ov + i0)
            if acceleration:
                g.add_input(self.qdd[i0], Func.ACCELERATION, ov + i0)

    def _numbers(self) -> None:
        P = self.params
        self.gravity = P.vector(gravity_code, self.m.gravity)
        if self.base is not None:
            body = self.m.base
            self.base.mass = P.number(mass_code(0), body.mass)
            self.base.rl = P.vector(lambda k: to_joint_code(0, k), body.to_origin)
            self.base.J = P.matrix(lambda k, l: inertia_code(0, k, l), body.inertia, symmetric=True)
        self.el, self.A0, self.pl, self.rl, self.mass, self.J = [], [], [], [], [], []
        for i, jt in enumerate(self.m.joints, start=1):
            self.el.append(P.vector(f"el_{i}", jt.axis))
            self.A0.append(P.matrix(f"A0_{i}", jt.rotation))
            self.pl.append(P.vector(lambda k: from_parent_code(i, k), jt.from_parent))
            self.rl.append(P.vector(lambda k: to_joint_code(i, k), jt.to_joint))
            self.mass.append(P.number(mass_code(i), jt.mass))
            self.J.append(P.matrix(lambda k, l: inertia_code(i, k, l), jt.inertia, symmetric=True))

    def _geometry(self) -> None:
        """Rot_i, R_i = A0_i·Rot_i, and the offsets d_i of O_i from O_p in the parent's frame."""
        self.R: list[list[list[str]]] = []
        self.d: list[Vec] = []
        for i0 in range(self.n):
            i = i0 + 1
            e, A0 = self.el[i0], self.A0[i0]
            if self.turning[i0]:
                s, c = self.sin[i0], self.cos[i0]
                rot = [[""] * 3 for _ in range(3)]
                for k in range(3):
                    for l in range(3):
                        terms: Terms = [(1, [e[k], e[l]]), (-1, [c, e[k], e[l]])]
                        if k == l:
                            terms.append((1, [c]))
                        else:  # [e]x_kl
                            mth = 3 - k - l
                            terms.append((1 if (k, l) in ((1, 0), (2, 1), (0, 2)) else -1, [s, e[mth]]))
                        rot[k][l] = self.formula(f"Rot_{i}_{k + 1}_{l + 1}", terms)
                self.R.append([[self.formula(f"R_{i}_{k + 1}_{l + 1}", [(1, [A0[k][m], rot[m][l]]) for m in range(3)])
                                for l in range(3)] for k in range(3)])
            else:
                self.R.append(A0)
            p = self.parent[i0]
            d0 = [[(1, [self.pl[i0][k]])] + ([(-1, [self.rl[p][k]])] if p != BASE else []) for k in range(3)]
            d = self.vector(f"d0_{i}", d0)
            if not self.rev[i0]:
                ea = self.vector(f"ea_{i}", matvec(A0, e))
                d = self.vector(f"P_{i}", plus(terms_of(d), times([self.q[i0]], terms_of(ea))))
            self.d.append(d)

    def _inertials(self) -> None:
        """h_i = m_i·c_i and I_O,i about O_i, with c_i = −r_i (Steiner); for a floating base, its
        body's (link 0) about the base frame's origin."""
        self.h: list[Vec] = []
        self.IO: list[list[str]] = []
        for i0 in range(self.n):
            h, IO = self._about_origin(i0 + 1, self.mass[i0], self.rl[i0], self.J[i0])
            self.h.append(h)
            self.IO.append(IO)
        if self.base is not None:
            self.base.h, self.base.IO = self._about_origin(0, self.base.mass, self.base.rl, self.base.J)
        self._base_gravity()

    def _about_origin(self, i: int, m: str, r: Vec, J: list[list[str]]) -> tuple[Vec, list[list[str]]]:
        h = self.vector(f"h_{i}", [[(-1, [m, r[k]])] for k in range(3)])
        IO = [[""] * 3 for _ in range(3)]
        for k in range(3):
            for l in range(k, 3):
                terms: Terms = [(1, [J[k][l]]), (-1, [m, r[k], r[l]])]
                if k == l:
                    terms += [(1, [m, r[t], r[t]]) for t in range(3)]
                IO[k][l] = IO[l][k] = self.formula(f"IO_{i}_{k + 1}_{l + 1}", terms)
        return h, IO

    def _base_gravity(self) -> None:
        """Gravity in the floating base's frame, ``gb_k`` = (Rᵀ g)_k, R the rotation of the unit
        quaternion (x, y, z, w) = ``q_4..q_7`` written as Pinocchio (Eigen) writes it:
        R = 1 + 2w[v]× + 2[v]×², v = (x, y, z), which is a rotation only for a unit quaternion.
        The fixed base's gravity is g itself."""
        self.gravity_b: Vec = self.gravity
        """Gravity in the base frame: g for a fixed base, ``gb`` for a floating one."""
        if self.base is None:
            return
        x, y, z, w = self.base.quaternion
        v = (x, y, z)
        R = [[""] * 3 for _ in range(3)]
        for k in range(3):
            for l in range(3):
                if k == l:  # 1 − 2(v_a² + v_b²)
                    terms: Terms = [(1, [])] + [(-2, [v[a], v[a]]) for a in range(3) if a != k]
                else:  # 2 v_k v_l ∓ 2 w v_m
                    m = 3 - k - l
                    sign = 1 if (k, l) in ((1, 0), (2, 1), (0, 2)) else -1
                    terms = [(2, [v[k], v[l]]), (2 * sign, [w, v[m]])]
                R[k][l] = self.formula(f"Rb_{k + 1}_{l + 1}", terms)
        self.base.R = R
        self.gravity_b = self.vector("gb", [[(1, [R[j][k], self.gravity[j]]) for j in range(3)]
                                               for k in range(3)])

    def gyroscopic(self, i0: int, product, diff: str) -> list[Terms]:
        """ω × (I_O ω) of link i as a quadratic form in the products of ω's components, which the
        recursions already form: ``product(a, b)`` gives the terms of ω_a ω_b (a ≤ b, [] for 0).
        With (k, l, m) cyclic,

            (ω × I ω)_k = I_mk ω_l ω_k − I_lk ω_m ω_k + (I_mm − I_ll) ω_l ω_m + I_lm (ω_l² − ω_m²),

        ``Ig_i_k`` = I_mm − I_ll (folded to a number by ``zero-one`` unless it holds symbols) and
        ``diff_k`` = ω_l² − ω_m²: one multiplication per component for a diagonal I_O."""
        I, i = (self.IO[i0], i0 + 1) if i0 != BASE else (self.base.IO, 0)  # type: ignore[union-attr]
        P = lambda a, b: product(min(a, b), max(a, b))  # noqa: E731
        out: list[Terms] = []
        for k, (l, m) in enumerate(((1, 2), (2, 0), (0, 1))):
            code = f"Ig_{i}_{k + 1}"
            if code not in self.g:
                self.formula(code, [(1, [I[m][m]]), (-1, [I[l][l]])])
            t: Terms = [(c, [I[m][k], *f]) for c, f in P(l, k)] + [(-c, [I[l][k], *f]) for c, f in P(m, k)]
            t += [(c, [code, *f]) for c, f in P(l, m)]
            squares = P(l, l) + [(-c, f) for c, f in P(m, m)]
            if squares:
                t.append((1, [I[l][m], self.formula(f"{diff}_{k + 1}", squares)]))
            out.append(t)
        return out

    # -- rotations -----------------------------------------------------------------------------------
    def up(self, i0: int, v: Sequence[str | None]) -> list[Terms]:
        """R_i·v: a vector of link i's frame in its parent's frame."""
        return matvec(self.R[i0], v)

    def down(self, i0: int, v: Sequence[str | None]) -> list[Terms]:
        """R_iᵀ·v: a vector of the parent's frame in link i's frame."""
        Rt = [[self.R[i0][l][k] for l in range(3)] for k in range(3)]
        return matvec(Rt, v)

    def subtree(self, i0: int) -> list[int]:
        """Joint i0 and every joint below it, parents first."""
        out, stack = [], [i0]
        while stack:
            j = stack.pop()
            out.append(j)
            stack.extend(reversed(self.children[j]))
        return sorted(out)
