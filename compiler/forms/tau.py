"""The form ``tau``: inverse dynamics τ(q, q̇, q̈) by the recursive Newton-Euler algorithm in link
frames (:mod:`.links`), customised the way SYMORO's generator does: with the numbers known,
``zero-one`` drops the zero terms of each link's geometry and inertia.

Forward recursion, from the base (ω_0 = α_0 = 0, and the base's acceleration a_0 = −g so that
gravity needs no term of its own), for link i with parent p, all in link i's frame:

* ``wp_i`` = R_iᵀ ω_p, ω_i (``w_i``) = wp_i + q̇_i e_i (revolute; wp_i for prismatic);
* ``dwp_i`` = R_iᵀ α_p, α_i (``dw_i``) = dwp_i + q̈_i e_i + q̇_i (wp_i × e_i) (revolute);
* ``U_i`` = [ω_i]ײ + [α_i]× (``ww_i_k_l`` = ω_k ω_l and ``wq_i_k`` = ω_k² shared by its
  entries), so that α × r + ω × (ω × r) = U r for any r fixed on the link;
* ``ap_i`` = a_p + U_p d_i, the acceleration of O_i in the parent's frame, and
  a_i (``a_i``) = R_iᵀ ap_i (+ q̈_i e_i + 2 q̇_i (ω_i × e_i) for a prismatic joint);

the body's force and moment about O_i (``F_i``, ``N_i``), with h_i = m_i c_i and I_O,i:

* F_i = m_i a_i + U_i h_i (its m_i a_i carried apart, see :meth:`Rnea.backward`),
  N_i = I_O,i α_i + ω_i × (I_O,i ω_i) + h_i × a_i, the gyroscopic term as
  a quadratic form in the products ``ww``/``wq`` that U has already formed
  (:meth:`~compiler.forms.links.LinkFrames.gyroscopic`);

backward recursion, from the leaves: f_i = F_i + Σ_c ``fp_c``, n_i = N_i + Σ_c ``np_c`` with
fp_c = R_c f_c and np_c = R_c n_c + d_c × fp_c; and τ_i = e_i · n_i (revolute) or e_i · f_i
(prismatic), the outputs ``tau_i``. Only what τ needs survives ``zero-one``'s pruning.

For loops and contacts (:mod:`.closing`), the reactions Σ that the closing links (or the world)
exert on the end links are an input (``sigma_1..``, each loop's R* and M* in its Q' components, the
moment about the closing point, stacked over the loops and then the contacts) and
τ = RNEA(q, q̇, q̈) + BΣ (eq. (11)): each wrench acts on its end link m and its opposite on the link
o it closes onto (a floating base's body too), so that the drives supply JᵀΣ less. B itself is an
output (``B_i_j``), formed in link frames.
"""

from __future__ import annotations

from ..graph import CalculatingGraph
from ..mechanism import BASE, Mechanism
from .registry import register
from .links import LinkFrames
from .vectors import Terms, Vec, cross, dot, matvec, plus, terms_of, times


class Rnea:
    """The recursive Newton-Euler algorithm over a :class:`LinkFrames` graph. Without
    ``acceleration`` q̈ = 0, without ``gravity`` g = 0 (``coriolis`` uses it for c = q̇ᵀ C q̇)."""

    def __init__(self, lf: LinkFrames, acceleration: bool = True, gravity: bool = True):
        self.lf = lf
        self.acceleration = acceleration
        self.gravity = gravity

    def forward(self) -> None:
        lf = self.lf
        n = lf.n
        self.w: list[Vec] = [None] * n  # type: ignore[list-item]
        self.wp: list[Vec] = [None] * n  # type: ignore[list-item]
        self.dw: list[Vec] = [None] * n  # type: ignore[list-item]
        self.U: list[list[list[str | None]]] = [None] * n  # type: ignore[list-item]
        self.products: list[tuple[list, dict]] = [None] * n  # type: ignore[list-item]
        self.a: list[Vec] = [None] * n  # type: ignore[list-item]
        self.ap: list[Vec] = [None] * n  # type: ignore[list-item]
        self.base_motion()
        for i0 in range(n):
            i, p = i0 + 1, lf.parent[i0]
            e = lf.el[i0]
            w_p = self.base_w if p == BASE else self.w[p]
            dw_p = self.base_dw if p == BASE else self.dw[p]
            wp = lf.vector(f"wp_{i}", lf.down(i0, w_p))
            dwp = lf.vector(f"dwp_{i}", lf.down(i0, dw_p))
            if lf.rev[i0]:
                w = lf.vector(f"w_{i}", plus(terms_of(wp), times([lf.qd[i0]], terms_of(e))))
                dw_terms = plus(terms_of(dwp), times([lf.qd[i0]], cross(wp, e)))
                if self.acceleration:
                    dw_terms = plus(dw_terms, times([lf.qdd[i0]], terms_of(e)))
                dw = lf.vector(f"dw_{i}", dw_terms)
            else:
                w, dw = wp, dwp
            self.w[i0], self.wp[i0], self.dw[i0] = w, wp, dw
            self.U[i0] = self.u_matrix(i, w, dw)
            a_p = self.base_a if p == BASE else self.a[p]
            U_p = self.base_U if p == BASE else self.U[p]
            ap = lf.vector(f"ap_{i}", plus(terms_of(a_p), matvec(U_p, lf.d[i0])))
            self.ap[i0] = ap
            a_terms = lf.down(i0, ap)
            if not lf.rev[i0]:
                a_terms = plus(a_terms, times([lf.qd[i0]], cross(w, e, 2)))
                if self.acceleration:
                    a_terms = plus(a_terms, times([lf.qdd[i0]], terms_of(e)))
            self.a[i0] = lf.vector(f"a_{i}", a_terms)

    def base_motion(self) -> None:
        """The motion of the base that the root links hang from, in its frame: ω, α, the
        acceleration of its origin with −g (``a0``; so that gravity needs no term of its own) and
        U. A fixed base is still: a0 = −g. A floating base (:class:`~.links.FloatingBase`) moves
        with its twist (v, ω) and spatial acceleration (v̇, ω̇): its origin's acceleration is
        v̇ + ω × v, and its body's own force and moment (``F_0``, ``N_0``) are formed with the links'."""
        lf = self.lf
        zero: Vec = [None, None, None]
        base = lf.base
        g = [[(-1, [x])] for x in lf.gravity_b] if self.gravity else [[], [], []]
        if base is None:
            self.base_w, self.base_dw = zero, zero
            self.base_a = lf.vector("a0", g)
            self.base_U: list[list[str | None]] = [[None] * 3 for _ in range(3)]
            return
        self.base_w = base.w
        self.base_dw = base.dw if self.acceleration else zero
        acc = terms_of(base.dv) if self.acceleration else [[], [], []]
        self.base_a = lf.vector("a0", plus(acc, cross(base.w, base.v), g))
        self.base_U = self.u_matrix(0, self.base_w, self.base_dw)

    def u_matrix(self, i: int, w: Vec, dw: Vec) -> list[list[str | None]]:
        """U = [ω]ײ + [α]×: U_kk = −(ω_l² + ω_m²), U_kl = ω_k ω_l ∓ α_m."""
        lf = self.lf
        wq = [lf.formula(f"wq_{i}_{k + 1}", [(1, [w[k], w[k]])]) if w[k] else None for k in range(3)]
        ww: dict[tuple[int, int], str] = {}
        for k in range(3):
            for l in range(k + 1, 3):
                if w[k] and w[l]:
                    ww[k, l] = ww[l, k] = lf.formula(f"ww_{i}_{k + 1}_{l + 1}", [(1, [w[k], w[l]])])
        U: list[list[str | None]] = [[None] * 3 for _ in range(3)]
        for k in range(3):
            for l in range(3):
                if k == l:
                    terms: Terms = [(-1, [wq[t]]) for t in range(3) if t != k and wq[t]]
                else:
                    m = 3 - k - l
                    sign = 1 if (k, l) in ((1, 0), (2, 1), (0, 2)) else -1  # [α]× = (0,-α3,α2; α3,0,-α1; ...)
                    terms = ([(1, [ww[k, l]])] if (k, l) in ww else []) + ([(sign, [dw[m]])] if dw[m] else [])
                U[k][l] = lf.formula(f"U_{i}_{k + 1}_{l + 1}", terms) if terms else None
        if i:
            self.products[i - 1] = wq, ww
        else:
            self.base_products = wq, ww
        return U

    def body(self) -> None:
        """F_i = m a + U h and N_i = I_O α + ω × (I_O ω) + h × a (and F_0, N_0 of a floating
        base's body, with its m a)."""
        lf = self.lf
        self.F: list[Vec] = []
        self.N: list[Vec] = []
        for i0 in range(lf.n):
            F, N = self._body(i0 + 1, self.a[i0], self.dw[i0], self.U[i0], lf.h[i0], lf.IO[i0],
                              self.products[i0], None if lf.rev[i0] else lf.mass[i0], i0)
            self.F.append(F)
            self.N.append(N)
        if lf.base is not None:
            b = lf.base
            self.base_F, self.base_N = self._body(0, self.base_a, self.base_dw, self.base_U, b.h, b.IO,
                                                  self.base_products, b.mass, BASE)

    def _body(self, i: int, a: Vec, dw: Vec, U, h: Vec, IO, products, mass: str | None, i0: int
              ) -> tuple[Vec, Vec]:
        """``F_i`` (with m a where ``mass`` is given, see :meth:`backward`) and ``N_i``."""
        lf = self.lf
        wq, ww = products

        def product(x: int, y: int) -> Terms:
            code = wq[x] if x == y else ww.get((x, y))
            return [(1, [code])] if code else []

        ma = [] if mass is None else [times([mass], terms_of(a))]
        F = lf.vector(f"F_{i}", plus(matvec(U, h), *ma))
        gyro = lf.gyroscopic(i0, product, f"wd_{i}")
        return F, lf.vector(f"N_{i}", plus(matvec(IO, dw), gyro, cross(h, a)))

    def backward(self, external: dict[int, tuple[list[Terms], list[Terms]]] | None = None) -> None:
        """f_i, n_i from the leaves; ``external`` adds (force, moment about O_i) terms to a link.

        For a revolute joint the force is carried without its m_i a_i part (``fh_i``, from F_i =
        U_i h_i): R_i (m_i a_i) = m_i ap_i since a_i = R_iᵀ ap_i, so fp_i = m_i ap_i + R_i fh_i, and
        a link whose h_i is 0 and that has no children needs neither a_i nor a rotation of its
        force. A prismatic joint's τ needs its whole force in its frame (``f_i``)."""
        lf = self.lf
        n = lf.n
        self.f: list[Vec] = [None] * n  # type: ignore[list-item]
        self.nm: list[Vec] = [None] * n  # type: ignore[list-item]
        fp: list[Vec] = [None] * n  # type: ignore[list-item]
        np_: list[Vec] = [None] * n  # type: ignore[list-item]
        for i0 in reversed(range(n)):
            i = i0 + 1
            ft, nt = terms_of(self.F[i0]), terms_of(self.N[i0])
            for c in lf.children[i0]:
                ft, nt = plus(ft, terms_of(fp[c])), plus(nt, terms_of(np_[c]))
            if external and i0 in external:
                ft, nt = plus(ft, external[i0][0]), plus(nt, external[i0][1])
            self.f[i0] = lf.vector(f"fh_{i}" if lf.rev[i0] else f"f_{i}", ft)
            self.nm[i0] = lf.vector(f"n_{i}", nt)
            if lf.parent[i0] != BASE or lf.floating:
                mass = [times([lf.mass[i0]], terms_of(self.ap[i0]))] if lf.rev[i0] else []
                fp[i0] = lf.vector(f"fp_{i}", plus(lf.up(i0, self.f[i0]), *mass))
                np_[i0] = lf.vector(f"np_{i}", plus(lf.up(i0, self.nm[i0]), cross(lf.d[i0], fp[i0])))
        if lf.floating:  # the wrench on the floating base, about its origin, in its frame
            ft, nt = terms_of(self.base_F), terms_of(self.base_N)
            for c in lf.roots:
                ft, nt = plus(ft, terms_of(fp[c])), plus(nt, terms_of(np_[c]))
            if external and BASE in external:
                ft, nt = plus(ft, external[BASE][0]), plus(nt, external[BASE][1])
            self.base_f, self.base_n = lf.vector("f_0", ft), lf.vector("n_0", nt)

    def projections(self, prefix: str) -> list[str]:
        """τ_i = e_i · n_i (revolute) or e_i · f_i (prismatic), as ``prefix_k`` with k joint i's
        position in v (1-based); for a floating base first the force and moment on it,
        ``prefix_1..6``."""
        lf = self.lf
        out = []
        if lf.floating:
            wrench = terms_of(self.base_f + self.base_n)
            out = [lf.formula(f"{prefix}_{k + 1}", wrench[k]) for k in range(6)]
        return out + [lf.formula(f"{prefix}_{lf.v_index(i0) + 1}",
                                 dot(lf.el[i0], self.nm[i0] if lf.rev[i0] else self.f[i0]))
                      for i0 in range(lf.n)]


@register("tau", "inverse dynamics τ(q, q̇, q̈) by the recursive Newton-Euler algorithm in link frames",
          gives=("tau",), closed_chain=("B",), floating=True)
def form_tau(mech: Mechanism) -> CalculatingGraph:
    """The starting graph of τ_i (outputs ``tau_i``); for loops and contacts + BΣ (input
    ``sigma``) and B itself (outputs ``B_i_j``, :class:`~.closing.LinkClosures`)."""
    lf = LinkFrames(mech, velocity=True, acceleration=True)
    rnea = Rnea(lf)
    rnea.forward()
    rnea.body()
    closures = None
    if mech.loops:
        from .closing import LinkClosures

        closures = LinkClosures(lf)
    rnea.backward(closures.wrenches() if closures else None)
    outputs = rnea.projections("tau")
    if closures:
        from .closing import closure_meta

        outputs += closures.outputs()
        closure_meta(lf.g, mech)
        lf.g.meta["reaction"] = True
    return lf.run_outputs(outputs)
