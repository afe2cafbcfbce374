"""The form ``closed-links``: the closed form's model P = H q̈ + q̇ᵀ C q̇ + h^G (eq. (1)), the same
outputs under the same codes (``H_i_k``, i ≤ k; ``C_i_k_l``, l ≤ k; ``hG_i``), formed from composite
rigid bodies in link frames (:mod:`.links`, :mod:`.inertia`, :mod:`.gravity`) instead of the base
frame's rotations Q_i, so that rotations are never multiplied along the chain.

Spatial notation, every quantity in a link frame: a motion vector is (ω, v) with v the velocity of
the frame's origin, a force (f, n) with n the moment about it, m·f = ω·n + v·f their product. S_a is
joint a's motion axis, (e_a, 0) for a revolute and (0, e_a) for a prismatic joint; IC_c the
composite spatial inertia of c's subtree about O_c (``Mc_c``, ``hc_c``, ``Ic_c``: f = Mc v + ω × hc,
n = Ic ω + hc × v); F_c = IC_c S_c the column force of :func:`.inertia.carried_columns`
(``Ff_c_b``, ``Fn_c_b``: in the frame of each ancestor b). The motion cross product is
(ω, v) × (ω', v') = (ω × ω', ω × v' + v × ω'), ×* its dual on forces, and S_a moves with every
joint above it: ∂S_a/∂q_b = S_b × S_a for b ⪯ a; ∂IC_c/∂q_b = S_b ×* IC_c − IC_c S_b × for b ⪯ c
(the whole subtree turns) and S_b ×* IC_b − IC_b S_b × for c ≺ b (only b's subtree does).

With a ⪯ c (a above or at c on its branch), H_ac = S_a · F_c, and

* ∂H_ac/∂q_b = 0 for b ⪯ a (the whole of S_a and c's subtree turns with q_b);
* ∂H_ac/∂q_b = (S_a × S_b) · F_c for a ≺ b ⪯ c;
* ∂H_ac/∂q_b = (S_a × S_b) · IC_b S_c + (S_c × S_b) · IC_b S_a for c ≺ b;
* 0 for b on another branch.

The Christoffel symbols of the first kind (ERRATA: C^i_kl = ½(∂H_ik/∂q_l + ∂H_il/∂q_k − ∂H_kl/∂q_i),
symmetric in k, l) then vanish unless i, k and l lie on one branch; ordered x ⪯ y ⪯ z, with

* p = ½ (S_x × S_y) · F_z  (``Kp_x_y_z``; 0 for x = y),
* a = ½ ∂H_xy/∂q_z: ½[(S_x × S_z) · IC_z S_y + (S_y × S_z) · IC_z S_x] for y ≺ z (``Ka_x_y_z``),
  and p for y = z,

they are C^x_yz = a + p, C^y_xz = a − p and C^z_xy = p − a (where two indices coincide the
assignments agree). The quantities:

* ``Sw_a_b``, ``Sv_a_b``: S_a in the frame of b ⪰ a: the parent's S_a with its v moved to O_b
  (``So_a_b`` = v + ω × d_b, in the parent's frame), turned by R_bᵀ;
* ``Xw_a_b``, ``Xv_a_b``: ½ S_a × S_b in the frame of b, a ≺ b;
* ``Uf_a_b``, ``Un_a_b``: IC_b S_a in the frame of b, a ≺ b.

h^G is the form ``gravity``'s, from the same composite masses and first moments. Cost O(n³) for
C, as the closed form's, but each entry is a few dot products of link-frame vectors.
"""

from __future__ import annotations

from fractions import Fraction

from ..errors import InputError
from ..graph import CalculatingGraph
from ..mechanism import BASE, Mechanism
from .registry import register
from .gravity import gravity_outputs
from .inertia import carried_columns, composites, inertia_outputs
from .links import LinkFrames
from .vectors import Terms, Vec, cross, dot, matvec, plus, terms_of, times

HALF = Fraction(1, 2)
Motion = tuple[Vec, Vec]


def mdot(m: Motion, f: Motion) -> Terms:
    """The terms of the product of a motion vector (ω, v) and a force (f, n): ω·n + v·f."""
    return dot(m[0], f[1]) + dot(m[1], f[0])


class LinkChristoffel:
    """Builds the Christoffel symbols of a :class:`LinkFrames` graph from its composites."""

    def __init__(self, lf: LinkFrames):
        self.lf = lf
        self.Mc, self.hc, self.Ic, _ = composites(lf)
        self.cols, self.entries = carried_columns(lf, self.Mc, self.hc, self.Ic)
        self.above = [set(lf.m.path(j)) for j in range(lf.n)]
        """The joints of each joint's branch from the base down to it, itself included."""
        self.S: dict[tuple[int, int], Motion] = {}
        self.X: dict[tuple[int, int], Motion] = {}
        self.U: dict[tuple[int, int], Motion] = {}
        self._axes()
        self.a: dict[tuple[int, int, int], str | None] = {}
        self.p: dict[tuple[int, int, int], str | None] = {}

    def _axes(self) -> None:
        """S_a in every frame below it, ½ S_a × S_b and IC_b S_a."""
        lf, zero = self.lf, [None, None, None]
        for b0 in range(lf.n):
            b, e = b0 + 1, lf.el[b0]
            self.S[b0, b0] = (e, zero) if lf.rev[b0] else (zero, e)
            p = lf.parent[b0]
            if p == BASE:
                continue
            Sb = self.S[b0, b0]
            for a0 in sorted(self.above[p]):
                w, v = self.S[a0, p]
                wb = lf.vector(f"Sw_{a0 + 1}_{b}", lf.down(b0, w))
                moved = lf.vector(f"So_{a0 + 1}_{b}", plus(terms_of(v), cross(w, lf.d[b0])))
                vb = lf.vector(f"Sv_{a0 + 1}_{b}", lf.down(b0, moved))
                self.S[a0, b0] = (wb, vb)
                xw = cross(wb, Sb[0], HALF)
                xv = plus(cross(wb, Sb[1], HALF), cross(vb, Sb[0], HALF))
                self.X[a0, b0] = (lf.vector(f"Xw_{a0 + 1}_{b}", xw), lf.vector(f"Xv_{a0 + 1}_{b}", xv))
                uf = plus(times([self.Mc[b0]], terms_of(vb)), cross(wb, self.hc[b0]))
                un = plus(matvec(self.Ic[b0], wb), cross(self.hc[b0], vb))
                self.U[a0, b0] = (lf.vector(f"Uf_{a0 + 1}_{b}", uf), lf.vector(f"Un_{a0 + 1}_{b}", un))

    def on_branch(self, x: int, y: int, z: int) -> bool:
        """Whether x ⪯ y ⪯ z on one branch (0-based, x ≤ y ≤ z)."""
        return x in self.above[y] and y in self.above[z]

    def half_p(self, x: int, y: int, z: int) -> str | None:
        """p = ½ (S_x × S_y) · F_z, x ⪯ y ⪯ z; None where it is 0 by construction."""
        if (x, y, z) not in self.p:
            code = None
            if x != y:
                terms = mdot(self.X[x, y], self.cols[y, z])
                code = self.lf.formula(f"Kp_{x + 1}_{y + 1}_{z + 1}", terms) if terms else None
            self.p[x, y, z] = code
        return self.p[x, y, z]

    def half_a(self, x: int, y: int, z: int) -> str | None:
        """a = ½ ∂H_xy/∂q_z, x ⪯ y ⪯ z; None where it is 0 by construction."""
        if y == z:
            return self.half_p(x, y, z)
        if (x, y, z) not in self.a:
            if x != y:
                terms = mdot(self.X[x, z], self.U[y, z]) + mdot(self.X[y, z], self.U[x, z])
            else:  # (S_x × S_z) · IC_z S_x, without ½ S_x × S_z's ½ and a factor 2
                Sx, Sz = self.S[x, z], self.S[z, z]
                motion = (cross(Sx[0], Sz[0]), plus(cross(Sx[0], Sz[1]), cross(Sx[1], Sz[0])))
                Uf, Un = self.U[x, z]
                terms = [(c, [*f, u]) for part, force in ((motion[0], Un), (motion[1], Uf))
                         for comp, u in zip(part, force) if u is not None for c, f in comp]
            self.a[x, y, z] = self.lf.formula(f"Ka_{x + 1}_{y + 1}_{z + 1}", terms) if terms else None
        return self.a[x, y, z]

    def symbol(self, i: int, k: int, l: int) -> Terms:
        """The terms of C^i_kl (0-based)."""
        x, y, z = sorted((i, k, l))
        if not self.on_branch(x, y, z):
            return []
        a, p = self.half_a(x, y, z), self.half_p(x, y, z)
        sa, sp = (1, 1) if i == x else (1, -1) if i == y else (-1, 1)
        return [(s, [c]) for s, c in ((sa, a), (sp, p)) if c is not None]

    def outputs(self) -> list[str]:
        """``C_i_k_l`` for every i and l ≤ k, in the order of the closed form."""
        n, lf = self.lf.n, self.lf
        return [lf.formula(f"C_{i + 1}_{k + 1}_{l + 1}", self.symbol(i, k, l))
                for i in range(n) for k in range(n) for l in range(k + 1)]


@register("closed-links", "H, the Christoffel symbols C and h^G from composite rigid bodies in link frames",
          gives=("H", "C", "hG"))
def form_closed_links(mech: Mechanism) -> CalculatingGraph:
    """The starting graph of the closed form's outputs ``H_i_k``, ``C_i_k_l`` and ``hG_i``, formed
    in link frames (open chains and trees; a closed chain's B needs ``--form closed`` or ``tau``)."""
    if mech.loops:
        raise InputError("the form closed-links models open chains and trees; a closed chain's B needs "
                         "--form closed or --form tau", file="--form", element=mech.name)
    lf = LinkFrames(mech)
    ch = LinkChristoffel(lf)
    outs = inertia_outputs(lf, ch.entries) + ch.outputs()
    outs += gravity_outputs(lf, moments=(ch.Mc, ch.hc, None))
    return lf.run_outputs(outs)
