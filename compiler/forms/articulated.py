"""The articulated-body algorithm in link frames (Featherstone, Rigid Body Dynamics Algorithms,
§7.3), O(n): forward dynamics q̈(q, q̇, τ) as formulas of a :class:`~.links.LinkFrames` graph.

Spatial vectors are written in link i's frame about its origin O_i, angular part first: a motion
(ω, v), a force (n about O_i, f). The accelerations are *classical*, A_i = (α_i, a_i) with a_i
the acceleration of the point O_i, as the form ``tau`` has them: then

    A_i = X_i A_p + S_i q̈_i + ζ_i,      f_i = I_i A_i + b_i

with X_i the rigid transform from the parent's frame (α ↦ R_iᵀ α, a ↦ R_iᵀ (a + α × d_i)), the
joint's motion subspace S_i = (e_i, 0) (revolute) or (0, e_i) (prismatic), the velocity-product
acceleration ζ_i = (q̇_i ω'_i × e_i, R_iᵀ ω_p × (ω_p × d_i)) (prismatic: (0, R_iᵀ ω_p × (ω_p × d_i)
+ 2 q̇_i ω_i × e_i)), with ω'_i = R_iᵀ ω_p, the rigid-body inertia I_i about O_i (blocks I_O,i,
[h_i]×, m_i·1) and the bias force b_i = (ω_i × I_O,i ω_i, ω_i × (ω_i × h_i)). These relations are
linear in the accelerations and forces exactly as Featherstone's spatial ones, so his algorithm
holds with c_i = ζ_i and p_i = b_i, and needs no linear velocity. Gravity is the base's
acceleration A_0 = (0, −g).

1. Outward: ω_i (``wp_i``, ``w_i``), ω_i's products (``wq_i_k`` = ω_k², ``ww_i_k_l`` = ω_k ω_l), the
   matrix W_i = [ω_i]ײ (``U_i_k_l``), ζ_i (``zw_i_k``, angular; ``zv_i_k``, linear, from
   ``zp_i_k`` = W_p d_i in the parent's frame).
2. Inward, from the leaves, the articulated inertia I^A_i (``IA_i_r_c``, r ≤ c, 1..6) and bias force
   p^A_i (``pA_i_r``): I^A_i = I_i + Σ_c X_cᵀ I^a_c X_c, p^A_i = b_i + Σ_c X_cᵀ p^a_c; then
   U_i = I^A_i S_i (``UA_i_r``), D_i = S_iᵀ U_i (``D_i``, its reciprocal ``iD_i``),
   u_i = τ_i − S_iᵀ p^A_i (``u_i``), and for a link with a parent, with Ū_i = U_i/D_i (``UD_i_r``),
   I^a_i = I^A_i − U_i Ū_iᵀ (``Ia_i_r_c``) and p^a_i = p^A_i + I^a_i ζ_i + Ū_i u_i (``pa_i_r``).
   A child's I^a and p^a reach the parent rotated (``RT_i_r_c`` = R I^a, ``RA_i_r_c`` = R I^a Rᵀ,
   ``Rp_i_r``), then moved from O_c to O_p by d = d_c with D = [d]×:
   A' = A − B D + D Bᵀ − D M D, B' = B + D M, M' = M, n' = n + d × f. Where the joint's axis is a
   coordinate axis ±E_k of its frame (with numbers known), I^a_i S_i = 0 makes I^a_i's row and
   column k zero: they are left out, which ``zero-one`` cannot see (it would need D_i/D_i = 1).
3. Outward: A'_i = X_i A_p + ζ_i (``Ap_i_r``, from ``ad_i_k`` = a_p + α_p × d_i), q̈_i =
   (u_i − U_iᵀ A'_i)/D_i (``v_i``, then the output ``qdd_i``), A_i = A'_i + S_i q̈_i (``Ac_i_r``).

The root of the recursion is :meth:`ArticulatedBodies.base_acceleration`: for a fixed base (0, −g).
A floating base (Pinocchio's free-flyer) is the root articulated body: its twist enters the root
links' ω_p and ζ (``zp`` = W_0 d), its body's I_0 and b_0 start I^A_0 (``IA_0_r_c``) and p^A_0
(``pA_0_r``), into which the root links' I^a and p^a are carried as into any parent; then
I^A_0 A_0 = τ_0 − p^A_0 is solved by a dense LDLᵀ of the 6×6 (six divisions), A_0 being the
base's classical acceleration with gravity, (ω̇, v̇ + ω × v − Rᵀg), and the outward pass starts from
it. The base's q̈ (``qdd_1..6``, v̇ then ω̇ as Pinocchio's free-flyer) comes from A_0.
"""

from __future__ import annotations

from ..graph import CalculatingGraph
from ..mechanism import BASE, Mechanism
from .joint_space import TreeLTDL, torque_inputs
from .links import LinkFrames
from .tau import Rnea
from .vectors import Terms, Vec, cross, matvec, plus, terms_of, times

Sym6 = dict  # (r, c), r ≤ c, 0..5 -> code, or None for an entry that is zero by construction
Vec6 = list  # six codes or None


def skew(d: Vec) -> list[list[str | None]]:
    """[d]× as a 3×3 matrix of codes (None for 0)."""
    return [[None, d[2], d[1]], [d[2], None, d[0]], [d[1], d[0], None]]


SKEW_SIGN = ((0, -1, 1), (1, 0, -1), (-1, 1, 0))
"""The signs of the entries of [d]× (the codes of :func:`skew` are d's components)."""


class Rotation:
    """R X Rᵀ of a 3×3 matrix X of link i's frame, in its parent's frame (R = R_i). Where link i
    turns about a coordinate axis σE_k of its frame (R_i = A0_i Rot(σE_k, q_i)), Rot X Rotᵀ is
    written with the joint's ``ss_i`` = s², ``sc_i`` = s c, ``S2_i`` = 2 s c and ``c2_i`` = 1 − 2 s²
    (with (k, a, b) cyclic, the (a, b) block of a symmetric X turns by the double angle: 4
    multiplications, and the rows and columns k by the angle: 4 more; a full X has 12), where A0_i
    is a signed permutation, which costs nothing once ``zero-one`` has folded it. Otherwise R X Rᵀ
    is formed from R_i's entries."""

    def __init__(self, lf: LinkFrames, i0: int):
        self.lf, self.i0, self.i = lf, i0, i0 + 1
        jt = lf.m.joints[i0]
        k = coordinate_axis(jt.axis)
        permutation = all(sum(x != 0 for x in row) == 1 and all(x in (0, 1, -1) for x in row) for row in jt.rotation)
        self.axis = k if lf.turning[i0] and permutation else None  # (else A0's products cost more)
        if self.axis is not None:
            self.sigma = 1 if jt.axis[k] > 0 else -1
            i, s, c = self.i, lf.sin[i0], lf.cos[i0]
            g = lf.g
            self.ss = f"ss_{i}" if f"ss_{i}" in g else lf.formula(f"ss_{i}", [(1, [s, s])])
            self.sc = f"sc_{i}" if f"sc_{i}" in g else lf.formula(f"sc_{i}", [(1, [s, c])])

    def _extra(self, name: str, terms: Terms) -> str:
        code = f"{name}_{self.i}"
        return code if code in self.lf.g else self.lf.formula(code, terms)

    def rotate(self, prefix: str, X: list[list[str | None]], symmetric: bool) -> list[list[str | None]]:
        lf, i0 = self.lf, self.i0
        if self.axis is None:  # R X Rᵀ from R's entries: T = R X, then T Rᵀ
            R = lf.R[i0]
            T = [lf.vector(f"{prefix}T_{k + 1}", [matvec(R, [X[0][l], X[1][l], X[2][l]])[k] for l in range(3)])
                 for k in range(3)]
            return self._square(prefix, lambda k, l: dot_terms(T[k], R[l]), symmetric)
        k = self.axis
        a, b = (k + 1) % 3, (k + 2) % 3
        sg, s, c, ss, sc = self.sigma, lf.sin[i0], lf.cos[i0], self.ss, self.sc
        Y: dict[tuple[int, int], Terms] = {}

        def t(x: str | None, coef: int = 1, *f: str) -> Terms:
            return [(coef, [*f, x])] if x is not None else []

        Y[k, k] = t(X[k][k])
        Y[a, k] = t(X[a][k], 1, c) + t(X[b][k], -sg, s)
        Y[b, k] = t(X[a][k], sg, s) + t(X[b][k], 1, c)
        if not symmetric:
            Y[k, a] = t(X[k][a], 1, c) + t(X[k][b], -sg, s)
            Y[k, b] = t(X[k][a], sg, s) + t(X[k][b], 1, c)
        d = lf.formula(f"{prefix}d", t(X[b][b]) + t(X[a][a], -1)) if X[a][a] or X[b][b] else None
        if symmetric:  # the (a, b) block by the double angle
            S2 = self._extra("S2", [(1, [sc]), (1, [sc])])
            c2 = self._extra("c2", [(1, []), (-1, [ss]), (-1, [ss])])
            yaa = t(X[a][a]) + t(d, 1, ss) + t(X[a][b], -sg, S2)
            Yaa = lf.formula(f"{prefix}aa", yaa) if yaa else None
            Y[a, a] = t(Yaa)
            Y[b, b] = t(X[a][a]) + t(X[b][b]) + t(Yaa, -1)
            Y[a, b] = t(X[a][b], 1, c2) + t(d, -sg, sc)
        else:  # its symmetric part by the double angle; its antisymmetric part stays
            sB = lf.formula(f"{prefix}s", t(X[a][b]) + t(X[b][a])) if X[a][b] or X[b][a] else None
            yaa = t(X[a][a]) + t(d, 1, ss) + t(sB, -sg, sc)
            Yaa = lf.formula(f"{prefix}aa", yaa) if yaa else None
            Y[a, a] = t(Yaa)
            Y[b, b] = t(X[a][a]) + t(X[b][b]) + t(Yaa, -1)
            e_ = t(sB, 1, ss) + t(d, sg, sc)
            e = lf.formula(f"{prefix}e", e_) if e_ else None
            Y[a, b] = t(X[a][b]) + t(e, -1)
            Y[b, a] = t(X[b][a]) + t(e, -1)
        if symmetric:
            for (r, q) in list(Y):
                Y[q, r] = Y[r, q]
        Yc = {rq: lf.formula(f"{prefix}Y_{rq[0] + 1}_{rq[1] + 1}", terms) if terms else None
              for rq, terms in Y.items() if not symmetric or rq[0] <= rq[1]}

        def y(r: int, q: int) -> str | None:
            return Yc.get((r, q)) if not symmetric else Yc.get((min(r, q), max(r, q)))

        A0 = lf.A0[i0]  # A0 Y A0ᵀ: a signed permutation once zero-one has folded it
        return self._square(prefix, lambda r, q: [(1, [A0[r][m], y(m, n), A0[q][n]]) for m in range(3)
                                                  for n in range(3) if y(m, n) is not None], symmetric)

    def _square(self, prefix: str, terms, symmetric: bool) -> list[list[str | None]]:
        out: list[list[str | None]] = [[None] * 3 for _ in range(3)]
        for r in range(3):
            for q in range(3):
                if symmetric and q < r:
                    out[r][q] = out[q][r]
                    continue
                t_ = terms(r, q)
                out[r][q] = self.lf.formula(f"{prefix}_{r + 1}_{q + 1}", t_) if t_ else None
        return out


def dot_terms(a: Vec, b: Vec) -> Terms:
    return [(1, [x, y]) for x, y in zip(a, b) if x is not None and y is not None]


def entry(X: Sym6, r: int, c: int) -> str | None:
    return X.get((min(r, c), max(r, c)))


def coordinate_axis(axis) -> int | None:
    """k if the (numeric) axis is along ±E_k, else None."""
    nonzero = [k for k in range(3) if axis[k] != 0]
    return nonzero[0] if len(nonzero) == 1 else None


class ArticulatedBodies:
    """The articulated-body algorithm over a :class:`LinkFrames` graph (see the module)."""

    def __init__(self, lf: LinkFrames, tau: list[str]):
        self.lf = lf
        self.tau = tau
        self.n = lf.n
        self.rnea = Rnea(lf)
        self.rnea.products = [None] * lf.n  # type: ignore[list-item]

    # -- building ----------------------------------------------------------------------------------
    def vec6(self, prefix: str, comps: list[Terms]) -> Vec6:
        return [self.lf.formula(f"{prefix}_{r + 1}", t) if t else None for r, t in enumerate(comps)]

    def sym6(self, prefix: str, comps: dict[tuple[int, int], Terms]) -> Sym6:
        return {rc: self.lf.formula(f"{prefix}_{rc[0] + 1}_{rc[1] + 1}", t) if t else None
                for rc, t in comps.items()}

    def motion_subspace(self, i0: int) -> Vec6:
        e = self.lf.el[i0]
        return [*e, None, None, None] if self.lf.rev[i0] else [None, None, None, *e]

    def free_index(self, i0: int) -> int | None:
        """The index (0..5) of S_i's one nonzero entry where the joint's axis is a coordinate axis."""
        k = coordinate_axis(self.lf.m.joints[i0].axis)
        if k is None:
            return None
        return k if self.lf.rev[i0] else 3 + k

    # -- 1. velocities -----------------------------------------------------------------------------
    def velocities(self) -> None:
        lf = self.lf
        n = self.n
        self.w: list[Vec] = [None] * n  # type: ignore[list-item]
        self.W: list[list[list[str | None]]] = [None] * n  # type: ignore[list-item]
        self.products: list[tuple[list, dict]] = [None] * n  # type: ignore[list-item]
        self.zeta: list[Vec6] = [None] * n  # type: ignore[list-item]
        self.base_w: Vec = [None, None, None]
        """The base's ω: 0 for a fixed base, the twist's angular part for a floating one."""
        self.base_W: list[list[str | None]] | None = None
        if lf.base is not None:
            self.base_w = lf.base.w
            self.base_W = self.square(0, self.base_w)
        for i0 in range(n):
            i, p, e = i0 + 1, lf.parent[i0], lf.el[i0]
            wp = lf.vector(f"wp_{i}", lf.down(i0, self.base_w if p == BASE else self.w[p]))
            if lf.rev[i0]:
                w = lf.vector(f"w_{i}", plus(terms_of(wp), times([lf.qd[i0]], terms_of(e))))
                za = times([lf.qd[i0]], cross(wp, e))
            else:
                w, za = wp, [[], [], []]
            self.w[i0] = w
            self.W[i0] = self.square(i, w)
            zl: list[Terms] = [[], [], []]
            W_p = self.base_W if p == BASE else self.W[p]
            if W_p is not None:
                zp = lf.vector(f"zp_{i}", matvec(W_p, lf.d[i0]))
                zl = lf.down(i0, zp)
            if not lf.rev[i0]:
                zl = plus(zl, times([lf.qd[i0]], cross(w, e, 2)))
            self.zeta[i0] = [*lf.vector(f"zw_{i}", za), *lf.vector(f"zv_{i}", zl)]

    def square(self, i: int, w: Vec) -> list[list[str | None]]:
        """W = [ω]ײ (``U_i_k_l``, the U of :class:`~.tau.Rnea` without α), from the products ``wq``,
        ``ww``, which :meth:`bias` shares (link 0: a floating base)."""
        W = self.rnea.u_matrix(i, w, [None, None, None])
        if i:
            self.products[i - 1] = self.rnea.products[i - 1]
        else:
            self.base_products = self.rnea.base_products
        return W

    # -- 2. articulated inertias -------------------------------------------------------------------
    def rigid(self, i0: int) -> dict[tuple[int, int], Terms]:
        """The terms of I_i (blocks I_O, [h]×, m·1) about O_i (i0 = BASE: a floating base's body)."""
        lf = self.lf
        if i0 == BASE:
            IO, h, m = lf.base.IO, lf.base.h, lf.base.mass  # type: ignore[union-attr]
        else:
            IO, h, m = lf.IO[i0], lf.h[i0], lf.mass[i0]
        out: dict[tuple[int, int], Terms] = {(r, c): [] for r in range(6) for c in range(r, 6)}
        for k in range(3):
            for l in range(k, 3):
                out[k, l].append((1, [IO[k][l]]))
            for l in range(3):
                sign, comp = SKEW_SIGN[k][l], skew(h)[k][l]
                if comp is not None:
                    out[k, 3 + l].append((sign, [comp]))
            out[3 + k, 3 + k].append((1, [m]))
        return out

    def bias(self, i0: int) -> list[Terms]:
        """b_i = (ω × I_O ω, ω × (ω × h) = W h) (i0 = BASE: a floating base's body)."""
        lf = self.lf
        wq, ww = self.base_products if i0 == BASE else self.products[i0]
        W, h = (self.base_W, lf.base.h) if i0 == BASE else (self.W[i0], lf.h[i0])  # type: ignore[union-attr]

        def product(x: int, y: int) -> Terms:
            code = wq[x] if x == y else ww.get((x, y))
            return [(1, [code])] if code else []

        return [*lf.gyroscopic(i0, product, f"wd_{i0 + 1 if i0 != BASE else 0}"), *matvec(W, h)]

    def inertias(self) -> None:
        lf = self.lf
        n = self.n
        IA_terms = [self.rigid(i0) for i0 in range(n)]
        pA_terms = [self.bias(i0) for i0 in range(n)]
        base_IA = self.rigid(BASE) if lf.floating else None
        base_pA = self.bias(BASE) if lf.floating else None
        self.IA: list[Sym6] = [None] * n  # type: ignore[list-item]
        self.U: list[Vec6] = [None] * n  # type: ignore[list-item]
        self.D: list[str] = [""] * n
        self.iD: list[str] = [""] * n
        self.u: list[str] = [""] * n
        for i0 in reversed(range(n)):
            i, p = i0 + 1, lf.parent[i0]
            IA = self.IA[i0] = self.sym6(f"IA_{i}", IA_terms[i0])
            pA = self.vec6(f"pA_{i}", pA_terms[i0])
            S = self.motion_subspace(i0)
            U = self.U[i0] = self.vec6(f"UA_{i}", [[(1, [entry(IA, r, c), S[c]]) for c in range(6)
                                                    if S[c] is not None and entry(IA, r, c) is not None]
                                                   for r in range(6)])
            self.D[i0] = lf.formula(f"D_{i}", [(1, [S[r], U[r]]) for r in range(6) if S[r] and U[r]])
            self.iD[i0] = f"iD_{i}"
            lf.g.add_reciprocal(self.D[i0], self.iD[i0])
            self.u[i0] = lf.formula(f"u_{i}", [(1, [self.tau[lf.v_index(i0)]])]
                                    + [(-1, [S[r], pA[r]]) for r in range(6) if S[r] and pA[r]])
            if p == BASE and not lf.floating:
                continue
            Ud = self.vec6(f"UD_{i}", [[(1, [U[r], self.iD[i0]])] if U[r] else [] for r in range(6)])
            free = self.free_index(i0)
            Ia_terms: dict[tuple[int, int], Terms] = {}
            for (r, c), code in IA.items():
                if free in (r, c):
                    Ia_terms[r, c] = []  # I^a S = 0
                    continue
                t: Terms = [(1, [code])] if code else []
                if U[r] and Ud[c]:
                    t.append((-1, [U[r], Ud[c]]))
                Ia_terms[r, c] = t
            Ia = self.sym6(f"Ia_{i}", Ia_terms)
            z = self.zeta[i0]
            pa = self.vec6(f"pa_{i}", [([(1, [pA[r]])] if pA[r] else [])
                                       + [(1, [entry(Ia, r, c), z[c]]) for c in range(6) if z[c] and entry(Ia, r, c)]
                                       + ([(1, [Ud[r], self.u[i0]])] if Ud[r] else []) for r in range(6)])
            into_IA, into_pA = (base_IA, base_pA) if p == BASE else (IA_terms[p], pA_terms[p])
            for rc, t in self.carried(i0, Ia).items():
                into_IA[rc] += t  # type: ignore[index]
            for r, t in enumerate(self.carried_force(i0, pa)):
                into_pA[r] += t  # type: ignore[index]
        if lf.floating:
            self.base_IA = self.sym6("IA_0", base_IA)  # type: ignore[arg-type]
            self.base_pA = self.vec6("pA_0", base_pA)  # type: ignore[arg-type]

    def carried(self, i0: int, Ia: Sym6) -> dict[tuple[int, int], Terms]:
        """The terms of X_iᵀ I^a_i X_i in the parent's frame, about its origin."""
        lf = self.lf
        i = i0 + 1
        blocks = [[[entry(Ia, 3 * br + k, 3 * bc + l) for l in range(3)] for k in range(3)]
                  for br, bc in ((0, 0), (0, 1), (1, 1))]
        rot = Rotation(lf, i0)
        A_, B_, M_ = (rot.rotate(f"RA{name}_{i}", X, symmetric=name != "B")
                      for name, X in zip("ABM", blocks))
        X: Sym6 = {}
        for k in range(3):
            for l in range(3):
                X[k, 3 + l] = B_[k][l]
                if l >= k:
                    X[k, l], X[3 + k, 3 + l] = A_[k][l], M_[k][l]
        # moved by d: A' = A − B D + D Bᵀ − D M D, B' = B + D M, M' = M
        d = lf.d[i0]
        Dm, Ds = skew(d), SKEW_SIGN

        def A(k: int, l: int) -> str | None:
            return entry(X, k, l)

        def B(k: int, l: int) -> str | None:
            return X.get((k, 3 + l))

        def M(k: int, l: int) -> str | None:
            return entry(X, 3 + k, 3 + l)

        out: dict[tuple[int, int], Terms] = {}
        for k in range(3):
            for l in range(3):
                t: Terms = [(1, [B(k, l)])] if B(k, l) else []
                t += [(Ds[k][m], [Dm[k][m], M(m, l)]) for m in range(3) if Dm[k][m] and M(m, l)]
                out[k, 3 + l] = t
            for l in range(k, 3):
                t = [(1, [A(k, l)])] if A(k, l) else []
                t += [(-Ds[m][l], [B(k, m), Dm[m][l]]) for m in range(3) if B(k, m) and Dm[m][l]]
                t += [(Ds[k][m], [Dm[k][m], B(l, m)]) for m in range(3) if Dm[k][m] and B(l, m)]
                t += [(-Ds[k][a] * Ds[b][l], [Dm[k][a], M(a, b), Dm[b][l]]) for a in range(3) for b in range(3)
                      if Dm[k][a] and M(a, b) and Dm[b][l]]
                out[k, l] = t
                out[3 + k, 3 + l] = [(1, [M(k, l)])] if M(k, l) else []
        return out

    def carried_force(self, i0: int, pa: Vec6) -> list[Terms]:
        """The terms of X_iᵀ p^a_i: (R n + d × R f, R f)."""
        lf = self.lf
        i = i0 + 1
        n_, f = lf.vector(f"Rp_{i}", lf.up(i0, pa[:3])), lf.vector(f"Rf_{i}", lf.up(i0, pa[3:]))
        return [*plus(terms_of(n_), cross(lf.d[i0], f)), *terms_of(f)]

    # -- 3. accelerations --------------------------------------------------------------------------
    def base_acceleration(self) -> Vec6:
        """A_0 of the base: (0, −g) for a fixed base. A floating base's is the unknown of
        I^A_0 A_0 = τ_0 − p^A_0 (τ_0 the wrench on the base as (moment, force)), solved by the dense
        LDLᵀ of :class:`~.joint_space.TreeLTDL` over the six entries (``B`` codes, six divisions,
        pivots ``BiD_k``; the solution ``Ab_k``): A_0 = (ω̇, v̇ + ω × v − Rᵀg) of the free-flyer, classical and with
        gravity, as :meth:`~.tau.Rnea.base_motion` has it."""
        lf = self.lf
        if lf.base is None:
            return [None, None, None, *lf.vector("a0", [[(-1, [g])] for g in lf.gravity])]
        IA = {rc: code for rc, code in self.base_IA.items() if code is not None}
        self.base_ltdl = TreeLTDL(lf, IA, parent=[BASE, *range(5)], prefix="B")
        wrench = [*self.tau[3:6], *self.tau[0:3]]  # (moment, force): the order of spatial forces here
        rhs = [lf.formula(f"r0_{k + 1}", [(1, [wrench[k]])] + ([(-1, [self.base_pA[k]])] if self.base_pA[k] else []))
               for k in range(6)]
        return list(self.base_ltdl.solve(rhs, "Ab"))

    def base_outputs(self, A0: Vec6) -> list[str]:
        """A floating base's q̈ from its A_0: (v̇ = a_0 − ω × v + Rᵀg, ω̇ = α_0), ``qdd_1..6``."""
        lf = self.lf
        base = lf.base
        if base is None:
            return []
        dv = plus(terms_of(A0[3:]), cross(base.w, base.v, -1), terms_of(lf.gravity_b))
        return [*(lf.formula(f"qdd_{k + 1}", dv[k]) for k in range(3)),
                *(lf.formula(f"qdd_{k + 4}", [(1, [A0[k]])]) for k in range(3))]

    def accelerations(self) -> list[str]:
        lf = self.lf
        n = self.n
        A: list[Vec6] = [None] * n  # type: ignore[list-item]
        base = self.base_acceleration()
        out: list[str] = self.base_outputs(base)
        for i0 in range(n):
            i, p = i0 + 1, lf.parent[i0]
            Ap = base if p == BASE else A[p]
            ad = lf.vector(f"ad_{i}", plus(terms_of(Ap[3:]), cross(Ap[:3], lf.d[i0])))
            z = self.zeta[i0]
            Aq = self.vec6(f"Ap_{i}", [*plus(lf.down(i0, Ap[:3]), terms_of(z[:3])),
                                       *plus(lf.down(i0, ad), terms_of(z[3:]))])
            U = self.U[i0]
            v = lf.formula(f"v_{i}", [(1, [self.u[i0]])] + [(-1, [U[r], Aq[r]]) for r in range(6) if U[r] and Aq[r]])
            qdd = lf.formula(f"qdd_{lf.v_index(i0) + 1}", [(1, [v, self.iD[i0]])])
            out.append(qdd)
            if lf.children[i0]:
                S = self.motion_subspace(i0)
                A[i0] = self.vec6(f"Ac_{i}", [([(1, [Aq[r]])] if Aq[r] else []) + ([(1, [S[r], qdd])] if S[r] else [])
                                              for r in range(6)])
        return out

    def pivots(self) -> dict[str, int]:
        """The reciprocal of each D_i and its joint (a floating base's six: BASE)."""
        out = {self.iD[i0]: i0 for i0 in range(self.n)}
        if self.lf.floating:
            out.update({code: BASE for code in self.base_ltdl.pivots()})
        return out


def articulated_graph(mech: Mechanism) -> tuple[CalculatingGraph, dict[str, int]]:
    """The starting graph of q̈ by the articulated-body algorithm (outputs ``qdd_i``), and its
    pivots (reciprocal → joint)."""
    lf = LinkFrames(mech, velocity=True)
    aba = ArticulatedBodies(lf, torque_inputs(lf))
    aba.velocities()
    aba.inertias()
    return lf.run_outputs(aba.accelerations()), aba.pivots()
