"""The form ``coriolis``: the velocity terms c(q, q̇) = q̇ᵀ C q̇ and the Coriolis matrix
Cmat(q, q̇) with Cmat q̇ = c and Ḣ − 2 Cmat skew-symmetric, in link frames (:mod:`.links`).

* c (outputs ``c_i``) is the recursive Newton-Euler algorithm of :mod:`.tau` with q̈ = 0 and g = 0.
* Cmat (outputs ``Cmat_i_k``) is the Christoffel one, Cmat_ik = Σ_l C^i_kl q̇_l with C^i_kl the
  Christoffel symbols of the closed form: the convention of Pinocchio's ``computeCoriolisMatrix``,
  which it equals (tests/test_forms.py). Since C^i_kl = C^i_lk, column k of Cmat is the
  polarisation of c: Cmat e_k = B(q̇, e_k), where B(a, b) is the symmetric bilinear form with
  B(v, v) = c(v). B is the recursive algorithm with each product of two velocity-linear factors
  x(v)·y(v) replaced by ½[x(a) y(b) + x(b) y(a)]; with b = e_k, the b-side quantities vanish
  outside the subtree of joint k, so column k costs a forward recursion over that subtree and a
  backward one up to the base (O(n²) for the matrix).

Column k's quantities (link i in the subtree of k, its frame), a = q̇, b = e_k:

* ``Ku_k_i`` = ω_i(e_k): e_k at i = k (revolute k; 0 for prismatic), R_iᵀ Ku_k_p below;
* ``Kal_k_i`` = α_i(a, b): ½ (wp_k × e_k) at i = k, R_iᵀ α_p + ½ q̇_i (Ku_k_i × e_i) below;
* the symmetric part of [ω(a)]×[ω(b)]× (``KP_k_i_a_b`` = ω_a·u_b, ``KS_k_i_a_b`` = KP_ab + KP_ba,
  ``KD_k_i_a`` the diagonal), so that V r = Sym r + α × r stands for the U r of :mod:`.tau`;
* ``Kap_k_i`` = acc_p + V_p d_i and ``Kac_k_i`` = R_iᵀ Kap_k_i (+ q̇_i (Ku_k_i × e_i) for a
  prismatic i; at a prismatic k itself, ω_k × e_k);
* body terms ``KF_k_i`` = m acc + V h (for a revolute i without m acc, which the backward
  recursion adds after the rotation as m Kap, as :meth:`~compiler.forms.tau.Rnea.backward` does), ``KN_k_i`` = I_O α + ½[ω × (I_O u) + u × (I_O ω)] + h × acc
  (the gyroscopic term as the quadratic form of :mod:`.tau` in the symmetrised products), and the
  backward recursion ``Kf``, ``Kn``, ``Kfp``, ``Knp`` up to the base.

Cmat_ik = e_i · Kn_k_i (revolute i) or e_i · Kf_k_i (prismatic i) where i is k, above k or below
it, and 0 where i and k are on different branches.
"""

from __future__ import annotations

from fractions import Fraction

from ..graph import CalculatingGraph
from ..mechanism import BASE, Mechanism
from .registry import register
from .links import LinkFrames
from .vectors import CROSS, Terms, Vec, cross, dot, matvec, plus, terms_of, times
from .tau import Rnea

HALF = Fraction(1, 2)


class Polarised:
    """Column k of the Coriolis matrix: the bilinear recursion B(q̇, e_k) over a graph that the
    recursion of c (an :class:`~compiler.forms.tau.Rnea` without q̈ and g) already fills. ``k0`` is
    a joint (0-based), or for a floating base one of the base's six velocities (``base`` 0..5,
    ``k0`` = BASE)."""

    def __init__(self, lf: LinkFrames, rnea: Rnea, k0: int, base: int | None = None):
        self.lf, self.rnea, self.k0, self.b = lf, rnea, k0, base
        self.k = (base if base is not None else lf.v_index(k0)) + 1
        """The column's position in v (1-based), which names its quantities."""

    def sym(self, i: int, x: Vec, y: Vec) -> tuple[dict, dict, dict]:
        """The codes of ½(x yᵀ + y xᵀ) − (x·y) 1 without its ½: off-diagonal sums S_ab (a < b)
        and the diagonal D_a = −(x_b y_b + x_c y_c); and the products P_ab = x_a y_b."""
        lf, k = self.lf, self.k
        P = {(a, b): lf.formula(f"KP_{k}_{i}_{a + 1}_{b + 1}", [(1, [x[a], y[b]])])
             for a in range(3) for b in range(3) if x[a] is not None and y[b] is not None}
        S = {}
        for a in range(3):
            for b in range(a + 1, 3):
                t = [(1, [P[a, b]])] if (a, b) in P else []
                t += [(1, [P[b, a]])] if (b, a) in P else []
                if t:
                    S[a, b] = S[b, a] = lf.formula(f"KS_{k}_{i}_{a + 1}_{b + 1}", t)
        D = {}
        for a in range(3):
            t = [(-1, [P[b, b]]) for b in range(3) if b != a and (b, b) in P]
            if t:
                D[a] = lf.formula(f"KD_{k}_{i}_{a + 1}", t)
        return S, D, P

    @staticmethod
    def apply(SD: tuple[dict, dict, dict], al: Vec, r: Vec) -> list[Terms]:
        """V r = Sym r + α × r: the off-diagonal sums take the ½ into r's coefficient."""
        S, D, _ = SD
        out: list[Terms] = []
        for a in range(3):
            t: Terms = [(1, [D[a], r[a]])] if a in D and r[a] is not None else []
            t += [(HALF, [S[a, b], r[b]]) for b in range(3) if b != a and (a, b) in S and r[b] is not None]
            out.append(t)
        return plus(out, cross(al, r))

    def seed(self) -> tuple[list[int], dict, dict, dict]:
        """The links the column's velocity e_k moves (parents first) and the quantities of the
        bilinear form at the link where it starts: (links, u, α, acc). At joint k: u = e_k
        (revolute), α = ½ wp_k × e_k, acc = ω_k × e_k (prismatic). At a floating base, for its
        velocity (u_v, u_ω) = e_k, with (v, ω) its twist: u = u_ω, α = ½ ω × u_ω and acc = ω × u_v.
        These base terms are those of the polarised recursion plus ½ H_(:,base) (v × e_k), the
        correction that makes Cmat Pinocchio's (Ḣ = Cmat + Cmatᵀ) when the base's velocity is a
        twist rather than the derivative of coordinates."""
        lf, rnea, k0 = self.lf, self.rnea, self.k0
        zero: Vec = [None, None, None]
        if self.b is not None:
            k, b = self.k, self.b
            w = rnea.base_w
            if b < 3:  # a linear velocity of the base: acc = ω × e_b
                acc = [[(1, [w[y]])] if z == b else [(-1, [w[z]])] if y == b else [] for y, z in CROSS]
                al, u = [[], [], []], zero
            else:
                u = lf.vector(f"Ku_{k}_0", [[(1, [])] if m == b - 3 else [] for m in range(3)])
                al, acc = cross(w, u, HALF), [[], [], []]
            return (list(range(lf.n)), {BASE: u}, {BASE: lf.vector(f"Kal_{k}_0", al)},
                    {BASE: lf.vector(f"Kac_{k}_0", acc)})
        e, i = lf.el[k0], k0 + 1
        u = e if lf.rev[k0] else zero
        al_t = cross(rnea.wp[k0], e, HALF) if lf.rev[k0] else [[], [], []]
        acc_t = [[], [], []] if lf.rev[k0] else cross(rnea.w[k0], e)
        return (lf.subtree(k0), {k0: u}, {k0: lf.vector(f"Kal_{self.k}_{i}", al_t)},
                {k0: lf.vector(f"Kac_{self.k}_{i}", acc_t)})

    def body(self, i0: int, SD, al: Vec, acc: Vec, mass: bool) -> tuple[Vec, Vec]:
        """The body terms ``KF`` (with m acc where ``mass``) and ``KN`` of link i0 (BASE: the
        floating base's body)."""
        lf, k = self.lf, self.k
        i = i0 + 1 if i0 != BASE else 0
        b = lf.base
        h, IO, m = (lf.h[i0], lf.IO[i0], lf.mass[i0]) if i0 != BASE else (b.h, b.IO, b.mass)  # type: ignore[union-attr]
        ma = [times([m], terms_of(acc))] if mass else []
        F = lf.vector(f"KF_{k}_{i}", plus(self.apply(SD, al, h), *ma))
        S, D, P = SD

        def product(x: int, y: int) -> Terms:
            if x == y:
                return [(1, [P[x, x]])] if (x, x) in P else []
            return [(HALF, [S[x, y]])] if (x, y) in S else []

        gyro = lf.gyroscopic(i0, product, f"Kwd_{k}_{i}")
        return F, lf.vector(f"KN_{k}_{i}", plus(matvec(IO, al), gyro, cross(h, acc)))

    def column(self) -> list[Terms]:
        """The terms of Cmat_ik for every position i of v (empty where i is on another branch)."""
        lf, rnea, k0, k = self.lf, self.rnea, self.k0, self.k
        zero: Vec = [None, None, None]
        sub, u, al, acc = self.seed()
        accp, SD, F, N = {}, {}, {}, {}
        if self.b is not None:
            SD[BASE] = self.sym(0, rnea.base_w, u[BASE])
            F[BASE], N[BASE] = self.body(BASE, SD[BASE], al[BASE], acc[BASE], mass=True)
        for i0 in sub:
            i, e = i0 + 1, lf.el[i0]
            w = rnea.w[i0]
            if i0 != k0:
                p = lf.parent[i0]
                u[i0] = lf.vector(f"Ku_{k}_{i}", lf.down(i0, u[p]))
                al_t = lf.down(i0, al[p])
                ap = lf.vector(f"Kap_{k}_{i}", plus(terms_of(acc[p]), self.apply(SD[p], al[p], lf.d[i0])))
                accp[i0] = ap
                acc_t = lf.down(i0, ap)
                if lf.rev[i0]:
                    al_t = plus(al_t, times([lf.qd[i0]], cross(u[i0], e, HALF)))
                else:
                    acc_t = plus(acc_t, times([lf.qd[i0]], cross(u[i0], e)))
                al[i0] = lf.vector(f"Kal_{k}_{i}", al_t)
                acc[i0] = lf.vector(f"Kac_{k}_{i}", acc_t)
            SD[i0] = self.sym(i, w, u[i0])
            F[i0], N[i0] = self.body(i0, SD[i0], al[i0], acc[i0], mass=not lf.rev[i0])  # as in tau's backward
        above = []
        j = lf.parent[k0] if k0 != BASE else BASE
        while j != BASE:
            above.append(j)
            j = lf.parent[j]
        related = sorted(set(sub) | set(above))
        f, nm, fp, np_ = {}, {}, {}, {}
        for i0 in reversed(related):
            i = i0 + 1
            ft, nt = terms_of(F.get(i0, zero)), terms_of(N.get(i0, zero))
            for c in lf.children[i0]:
                if c in fp:
                    ft, nt = plus(ft, terms_of(fp[c])), plus(nt, terms_of(np_[c]))
            f[i0], nm[i0] = lf.vector(f"Kf_{k}_{i}", ft), lf.vector(f"Kn_{k}_{i}", nt)
            if lf.parent[i0] != BASE or lf.floating:
                mass = [times([lf.mass[i0]], terms_of(accp[i0]))] if lf.rev[i0] and i0 in accp else []
                fp[i0] = lf.vector(f"Kfp_{k}_{i}", plus(lf.up(i0, f[i0]), *mass))
                np_[i0] = lf.vector(f"Knp_{k}_{i}", plus(lf.up(i0, nm[i0]), cross(lf.d[i0], fp[i0])))
        out: list[Terms] = []
        if lf.floating:  # the base's rows: the wrench on it, force then moment
            ft, nt = terms_of(F.get(BASE, zero)), terms_of(N.get(BASE, zero))
            for c in lf.roots:
                if c in fp:
                    ft, nt = plus(ft, terms_of(fp[c])), plus(nt, terms_of(np_[c]))
            out = ft + nt
        return out + [dot(lf.el[i0], nm[i0] if lf.rev[i0] else f[i0]) if i0 in f else [] for i0 in range(lf.n)]


@register("coriolis", "c = q̇ᵀ C q̇ and the Coriolis matrix Cmat(q, q̇) in link frames",
          gives=("c", "Cmat"), floating=True)
def form_coriolis(mech: Mechanism) -> CalculatingGraph:
    """The starting graph of c_i and Cmat_i_k (outputs ``c_i``, then ``Cmat_i_k`` row by row)."""
    lf = LinkFrames(mech, velocity=True)
    rnea = Rnea(lf, acceleration=False, gravity=False)
    rnea.forward()
    rnea.body()
    rnea.backward()
    outs = rnea.projections("c")
    columns = [Polarised(lf, rnea, BASE, b).column() for b in range(6)] if lf.floating else []
    columns += [Polarised(lf, rnea, k0).column() for k0 in range(lf.n)]
    nv = mech.nv
    outs += [lf.formula(f"Cmat_{i + 1}_{k + 1}", columns[k][i]) for i in range(nv) for k in range(nv)]
    return lf.run_outputs(outs)
