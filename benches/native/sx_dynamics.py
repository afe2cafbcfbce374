"""CasADi's side of the native benchmark: the dynamics of a calcgraph Mechanism in CasADi SX.

What a CasADi user writes by hand (the pip wheel of Pinocchio has no ``pinocchio.casadi``): the
recursive Newton–Euler algorithm in joint frames for τ(q, q̇, q̈), the composite-rigid-body
algorithm for H(q), and CasADi's algorithmic differentiation for the rest:

* ``tau``: Newton–Euler, gravity as a base acceleration of −g;
* ``hG``, ``nle`` (c + h^G) and ``c``: the same with q̇ = q̈ = 0, with q̈ = 0, and with q̈ = 0 and
  no gravity (numeric zeros, which SX folds away);
* ``H``: the composite-rigid-body algorithm (composite mass, first moment and rotational inertia
  about each joint's origin), both halves;
* ``Cmat``: the Coriolis matrix C(q, q̇) = ½ ∂c/∂q̇, whose entries are Σ_l C^i_kl q̇_l with the
  Christoffel symbols C^i_kl of calcgraph's model: Pinocchio's ``computeCoriolisMatrix``
  convention (C q̇ = c, Ḣ − 2C skew-symmetric);
* ``model``: H, the Christoffel symbols C^i_kl = ½ ∂²c_i/∂q̇_k∂q̇_l and h^G, laid out as
  calcgraph's ``NAME_model`` fills its arrays;
* ``Y``: the joint torque regressor ∂τ/∂θ, the jacobian of the same Newton–Euler written with
  each link's standard parameters θ (m, m·c, I about the joint's origin, Pinocchio's order) as
  SX symbols; ``Yb``: its base columns (``columns``);
* ``fd``: forward dynamics q̈(q, q̇, τ) by the articulated-body algorithm (Featherstone's, spatial
  vectors in joint frames, 6×6 products of SX matrices; a floating base the root articulated
  body, its 6×6 solved by a dense LDLᵀ), τ passed as the third input (``qdd``);
* ``dtau``: CasADi's Jacobian of the Newton–Euler τ, ∂τ/∂q then ∂τ/∂q̇ (row-major, n × n each);
  ``dfd``: of the articulated-body q̈, ∂q̈/∂q, ∂q̈/∂q̇ and ∂q̈/∂τ = H⁻¹. For a floating base ∂/∂q is
  along the tangent space, as Pinocchio's: the Jacobian with respect to δ of the dynamics at
  q ⊕ δ (the base's position moved by R δ_v, its quaternion by quat ⊗ (δ_ω/2, 1), the joints by
  δ), at δ = 0 (:func:`tangent_jacobian`).

Frames follow ``tests/reference.py``: joint i's frame sits at the joint, oriented as link i
(Q_i = Q_parent · R(rpy) · Rot(e_i, q_i)); its placement in the parent joint's frame is
(R(rpy), r_{p,i} − r_pp), the link's centre of mass is at −r_ii. A prismatic joint translates its
frame by q_i e_i. The mechanism's exact numbers become floats here.

Every output is a flat vector in row-major order (H[i*n+k], Cmat[i*n+k], C[(i*n+k)*n+l]).

A floating base (Pinocchio's free-flyer) is link 0: q = [position, quaternion x, y, z, w,
joints], v = [linear, angular velocity in the base frame, joints]; the base's rotation is Eigen's
formula of the quaternion, its origin's acceleration v̇ + ω × v (gravity subtracted, in the base
frame), τ's first six entries the wrench on it, H's base block its composite, and the Coriolis
matrix ½ ∂c/∂q̇ plus, in the base's columns k, ½ H_(:,base) (v_b × e_k) (so that Ḣ = C + Cᵀ, as
Pinocchio's ``computeCoriolisMatrix``), and q̈ that of the floating-base articulated-body algorithm
(Featherstone's RBDA §9.3). The Christoffel ``model`` is not built for a floating base.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from calcgraph.compiler.mechanism import BASE, Mechanism

QUANTITIES = ("tau", "H", "hG", "nle", "c", "Cmat", "model", "Y", "Yb", "fd", "dtau", "dfd")
"""What :func:`functions` builds, in this order."""


def _vec(v) -> np.ndarray:
    return np.array([float(x) for x in v], dtype=float)


def _mat(m) -> np.ndarray:
    return np.array([[float(x) for x in row] for row in m], dtype=float)


def _mv(m: np.ndarray, v) -> list:
    """m · v for a numeric 3×3 m and a vector of SX (or numbers): zero entries of m drop out."""
    return [sum((m[r, k] * v[k] for k in range(3) if m[r, k] != 0.0), ca.SX(0)) for r in range(3)]


def _cross(a, b) -> list:
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def _add(a, b) -> list:
    return [x + y for x, y in zip(a, b)]


def _scale(s, a) -> list:
    return [s * x for x in a]


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


class _Joint:
    """Joint i's constant data and its rotation Rot(e, q) as the three SX columns' coefficients."""

    def __init__(self, mech: Mechanism, i: int, q):
        jt = mech.joints[i]
        self.revolute = jt.revolute
        self.parent = jt.parent
        self.axis = _vec(jt.axis)
        self.R = _mat(jt.rotation)  # placement rotation (numeric)
        back = np.zeros(3) if jt.parent == BASE else _vec(mech.joints[jt.parent].to_joint)
        self.offset = _vec(jt.from_parent) - back  # placement translation, parent joint frame
        self.mass = float(jt.mass)
        self.com = -_vec(jt.to_joint)
        self.inertia = _mat(jt.inertia)  # about the centre of mass
        self.q = q[i]
        if self.revolute:
            # Rot(e, q) = (E − e eᵀ) cos q + [e]× sin q + e eᵀ: numeric coefficients, so that the
            # zero entries of an axis along x, y or z drop out and the constant entry stays 1
            e = self.axis
            c, s = ca.cos(q[i]), ca.sin(q[i])
            skew = np.array([[0, -e[2], e[1]], [e[2], 0, -e[0]], [-e[1], e[0], 0]])
            outer = np.outer(e, e)
            cc, ss = np.eye(3) - outer, skew
            self.rot = [[_lin(cc[r, k], c, ss[r, k], s, outer[r, k]) for k in range(3)] for r in range(3)]
        else:
            self.rot = None

    def to_child(self, v) -> list:
        """A vector of the parent joint's frame in this joint's frame: Rot(e, q)ᵀ R(rpy)ᵀ v."""
        w = _mv(self.R.T, v)
        if self.rot is None:
            return w
        return [sum((self.rot[k][r] * w[k] for k in range(3)), ca.SX(0)) for r in range(3)]

    def to_parent(self, v) -> list:
        """A vector of this joint's frame in the parent joint's frame: R(rpy) Rot(e, q) v."""
        w = v if self.rot is None else [sum((self.rot[r][k] * v[k] for k in range(3)), ca.SX(0))
                                        for r in range(3)]
        return _mv(self.R, w)

    def origin(self) -> list:
        """This joint frame's origin in the parent joint's frame."""
        if self.revolute:
            return [ca.SX(x) for x in self.offset]
        return _add([ca.SX(x) for x in self.offset], _mv(self.R, _scale(self.q, self.axis)))


def _lin(a: float, c, b: float, s, k: float):
    """a·c + b·s + k, with the zero terms left out."""
    out = ca.SX(k) if k != 0.0 else None
    for coef, x in ((a, c), (b, s)):
        if coef == 0.0:
            continue
        term = x if coef == 1.0 else (-x if coef == -1.0 else coef * x)
        out = term if out is None else out + term
    return ca.SX(0) if out is None else out


def _joints(mech: Mechanism, q) -> list[_Joint]:
    """The joints, their coordinates the last n entries of q (after a free-flyer's seven)."""
    qj = list(q)[mech.nq - mech.n:]
    return [_Joint(mech, i, qj) for i in range(mech.n)]


class _Base:
    """A floating base (link 0): its body, the rotation of its quaternion, gravity in its frame."""

    def __init__(self, mech: Mechanism, q):
        b = mech.base
        self.mass = float(b.mass)
        self.com = -_vec(b.to_origin)
        self.inertia = _mat(b.inertia)
        x, y, z, w = (q[k] for k in range(3, 7))
        self.R = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                  [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                  [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]

    def gravity(self, g: np.ndarray) -> list:
        """Rᵀ g: gravity in the base frame (zero entries of g drop out)."""
        return [sum((self.R[r][k] * g[r] for r in range(3) if g[r] != 0.0), ca.SX(0)) for k in range(3)]


def rnea(mech: Mechanism, q, qd, qdd, gravity: bool = True, theta=None) -> list:
    """τ_i of the recursive Newton–Euler algorithm, i = 1..n (a list of SX). ``qd`` and ``qdd``
    may hold numeric zeros; ``gravity=False`` leaves g out. With ``theta`` (10n SX: each link's
    m, m·c, Ixx, Ixy, Iyy, Ixz, Iyz, Izz about the joint's origin) the links' inertial parameters
    are those symbols."""
    joints = _joints(mech, q)
    zero = [ca.SX(0)] * 3
    g = _vec(mech.gravity) if gravity else np.zeros(3)
    w, dw, a = [], [], []  # angular velocity and acceleration, linear acceleration of the origin
    force, moment = [], []
    ov = mech.nv - mech.n
    base_w, base_dw, base_a = zero, zero, [ca.SX(-x) for x in g]
    if mech.floating:  # link 0: the twist and spatial acceleration of the free-flyer
        base = _Base(mech, q)
        v0, base_w, dv0, base_dw = qd[0:3], qd[3:6], qdd[0:3], qdd[3:6]
        base_a = _add(_add(dv0, _cross(base_w, v0)), _scale(-1, base.gravity(g)))
        if theta is not None:
            m, h, I = _standard(theta, 0)
            f0 = _add(_add(_scale(m, base_a), _cross(base_dw, h)), _cross(base_w, _cross(base_w, h)))
            n0 = _add(_add(_smv(I, base_dw), _cross(base_w, _smv(I, base_w))), _cross(h, base_a))
        else:
            c = base.com
            f0 = _scale(base.mass, _add(_add(base_a, _cross(base_dw, c)), _cross(base_w, _cross(base_w, c))))
            n0 = _add(_add(_mv(base.inertia, base_dw), _cross(base_w, _mv(base.inertia, base_w))),
                      _cross([ca.SX(x) for x in c], f0))
    qd, qdd = qd[ov:], qdd[ov:]
    for i, jt in enumerate(joints):
        if jt.parent == BASE:
            wp, dwp, ap = base_w, base_dw, base_a
        else:
            wp, dwp, ap = w[jt.parent], dw[jt.parent], a[jt.parent]
        r = jt.origin()
        a_origin = _add(_add(ap, _cross(dwp, r)), _cross(wp, _cross(wp, r)))  # parent frame
        wi, dwi, ai = jt.to_child(wp), jt.to_child(dwp), jt.to_child(a_origin)
        e = jt.axis
        if jt.revolute:
            dwi = _add(_add(dwi, _scale(qd[i], _cross(wi, e))), _scale(qdd[i], e))
            wi = _add(wi, _scale(qd[i], e))
        else:
            ai = _add(_add(ai, _scale(2 * qd[i], _cross(wi, e))), _scale(qdd[i], e))
        w.append(wi)
        dw.append(dwi)
        a.append(ai)
        if theta is not None:  # F = m a + α × h + ω × (ω × h), N = I α + ω × I ω + h × a
            m, h, I = _standard(theta, i + (ov > 0))
            f = _add(_add(_scale(m, ai), _cross(dwi, h)), _cross(wi, _cross(wi, h)))
            force.append(f)
            moment.append(_add(_add(_smv(I, dwi), _cross(wi, _smv(I, wi))), _cross(h, ai)))
            continue
        c = jt.com
        acom = _add(_add(ai, _cross(dwi, c)), _cross(wi, _cross(wi, c)))
        f = _scale(jt.mass, acom)
        moment_c = _add(_mv(jt.inertia, dwi), _cross(wi, _mv(jt.inertia, wi)))
        force.append(f)
        moment.append(_add(moment_c, _cross([ca.SX(x) for x in c], f)))
    tau = [ca.SX(0)] * len(joints)
    for i in reversed(range(len(joints))):  # children come after their parents
        jt = joints[i]
        tau[i] = _dot(jt.axis, moment[i] if jt.revolute else force[i])
        if jt.parent != BASE or mech.floating:
            f = jt.to_parent(force[i])
            m = _add(jt.to_parent(moment[i]), _cross(jt.origin(), f))
            if jt.parent == BASE:
                f0, n0 = _add(f0, f), _add(n0, m)
            else:
                force[jt.parent] = _add(force[jt.parent], f)
                moment[jt.parent] = _add(moment[jt.parent], m)
    return (f0 + n0 + tau) if mech.floating else tau


def _standard(theta, i: int) -> tuple:
    """Link i's m, h (3) and I_O (3×3 rows) from θ (Pinocchio's order)."""
    t = [theta[10 * i + k] for k in range(10)]
    xx, xy, yy, xz, yz, zz = t[4:]
    return t[0], t[1:4], [[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]


def _smv(m, v) -> list:
    """m · v for 3×3 and 3 lists of SX."""
    return [m[r][0] * v[0] + m[r][1] * v[1] + m[r][2] * v[2] for r in range(3)]


def crba(mech: Mechanism, q) -> list[list]:
    """H(q) by the composite-rigid-body algorithm (an n×n list of SX, both halves)."""
    joints = _joints(mech, q)
    n = len(joints)
    # composite body of each joint's subtree, in its joint frame: mass, first moment m·c and
    # rotational inertia about the joint's origin (I_c − m [c]×[c]×)
    mass = [jt.mass for jt in joints]
    first = [[ca.SX(jt.mass * x) for x in jt.com] for jt in joints]
    inertia = []
    for jt in joints:
        cx = _skew(jt.com)
        inertia.append([[ca.SX(v) for v in row] for row in (jt.inertia - jt.mass * cx @ cx)])
    if mech.floating:  # the base's body as the composite at index n (link 0)
        base = _Base(mech, q)
        mass.append(base.mass)
        first.append([ca.SX(base.mass * x) for x in base.com])
        cx = _skew(base.com)
        inertia.append([[ca.SX(v) for v in row] for row in (base.inertia - base.mass * cx @ cx)])
    for i in reversed(range(n)):
        jt = joints[i]
        p = jt.parent
        if p == BASE:
            if not mech.floating:
                continue
            p = n
        r = jt.origin()
        h = jt.to_parent(first[i])
        ri = [jt.to_parent([inertia[i][a_][k] for a_ in range(3)]) for k in range(3)]  # columns of R I
        rir = [jt.to_parent([ri[k][a_] for k in range(3)]) for a_ in range(3)]  # rows of R I Rᵀ
        pxh = _outer_cross(r, h)
        pxp = _outer_cross(r, _scale(mass[i], r))
        mass[p] += mass[i]
        first[p] = _add(first[p], _add(h, _scale(mass[i], r)))
        for a_ in range(3):
            for b in range(3):
                inertia[p][a_][b] = inertia[p][a_][b] + rir[a_][b] - pxp[a_][b] - pxh[a_][b] - pxh[b][a_]
    ov = mech.nv - n
    H = [[ca.SX(0)] * (n + ov) for _ in range(n + ov)]
    if mech.floating:  # [[M 1, −[h]×], [[h]×, I]] of the whole mechanism about the base origin
        h, I = first[n], inertia[n]
        hx = [[0, -h[2], h[1]], [h[2], 0, -h[0]], [-h[1], h[0], 0]]
        for a_ in range(3):
            H[a_][a_] = ca.SX(mass[n]) if not isinstance(mass[n], ca.SX) else mass[n]
            for b in range(3):
                H[a_][3 + b] = -hx[a_][b]
                H[3 + b][a_] = -hx[a_][b]
                H[3 + a_][3 + b] = I[a_][b]
    for i, jt in enumerate(joints):
        e = jt.axis
        if jt.revolute:  # the subtree's momentum for q̇_i = 1: (I e, e × h), as (moment, force)
            mom = [sum((inertia[i][r][k] * e[k] for k in range(3) if e[k] != 0.0), ca.SX(0)) for r in range(3)]
            frc = _cross(e, first[i])
        else:
            mom = _cross(first[i], e)
            frc = _scale(mass[i], e)
        H[ov + i][ov + i] = _dot(e, mom if jt.revolute else frc)
        j = i
        while joints[j].parent != BASE:
            frc = joints[j].to_parent(frc)
            mom = _add(joints[j].to_parent(mom), _cross(joints[j].origin(), frc))
            j = joints[j].parent
            H[ov + i][ov + j] = H[ov + j][ov + i] = _dot(joints[j].axis, mom if joints[j].revolute else frc)
        if mech.floating:  # carried to the base: its six rows (force, then moment)
            frc = joints[j].to_parent(frc)
            mom = _add(joints[j].to_parent(mom), _cross(joints[j].origin(), frc))
            for r, x in enumerate(frc + mom):
                H[r][ov + i] = H[ov + i][r] = x
    return H


def aba(mech: Mechanism, q, qd, tau) -> list:
    """q̈ of the articulated-body algorithm (a list of SX): spatial motion (ω, v) and force (n, f) at
    each joint frame's origin, X_i the transform from the parent's frame, gravity as the base's
    acceleration (0, −g). A floating base (RBDA §9.3) is the root articulated body: its twist
    (ω, v) and body start v_0, I^A_0 and p^A_0, the root links are carried into it, and
    I^A_0 a'_0 = τ_0 − p^A_0 is solved by a dense LDLᵀ (six divisions, as Pinocchio's Dinv of each
    joint), a'_0 = a_0 − (0, Rᵀg); the base's q̈ is (a_0's linear, angular part)."""
    joints = _joints(mech, q)
    n = len(joints)
    ov = mech.nv - n
    qd, tau0, tau = list(qd), list(tau[:ov]), list(tau[ov:])
    v0 = ca.vertcat(*qd[3:6], *qd[0:3]) if mech.floating else None
    qd = qd[ov:]

    def sx(m) -> ca.SX:
        return ca.SX(m)

    def skew(v) -> ca.SX:
        return ca.vertcat(ca.horzcat(0, -v[2], v[1]), ca.horzcat(v[2], 0, -v[0]), ca.horzcat(-v[1], v[0], 0))

    def spatial_inertia(mass: float, c: np.ndarray, inertia: np.ndarray) -> ca.SX:
        cx = _skew(c)
        Ii = np.zeros((6, 6))
        Ii[:3, :3] = inertia - mass * cx @ cx
        Ii[:3, 3:] = mass * cx
        Ii[3:, :3] = -mass * cx
        Ii[3:, 3:] = mass * np.eye(3)
        return sx(Ii)

    X, S, I = [], [], []
    for jt in joints:
        E = ca.horzcat(*[ca.vertcat(*jt.to_child([ca.SX(float(k == j)) for k in range(3)])) for j in range(3)])
        r = ca.vertcat(*jt.origin())
        Xi = ca.SX.zeros(6, 6)
        Xi[:3, :3] = E
        Xi[3:, 3:] = E
        Xi[3:, :3] = -ca.mtimes(E, skew(r))
        X.append(Xi)
        e = [float(x) for x in jt.axis]
        S.append(sx(e + [0, 0, 0]) if jt.revolute else sx([0, 0, 0] + e))
        I.append(spatial_inertia(jt.mass, jt.com, jt.inertia))

    def crm(v, m):  # v ×ₘ m
        return ca.vertcat(ca.cross(v[:3], m[:3]), ca.cross(v[:3], m[3:]) + ca.cross(v[3:], m[:3]))

    def crf(v, f):  # v ×* f
        return ca.vertcat(ca.cross(v[:3], f[:3]) + ca.cross(v[3:], f[3:]), ca.cross(v[:3], f[3:]))

    IA0 = pA0 = None
    if mech.floating:
        base = _Base(mech, q)
        I0 = spatial_inertia(base.mass, base.com, base.inertia)
        IA0, pA0 = I0, crf(v0, ca.mtimes(I0, v0))
    v, c, IA, pA = [None] * n, [None] * n, [None] * n, [None] * n
    for i, jt in enumerate(joints):
        vJ = S[i] * qd[i]
        if jt.parent != BASE:
            v[i] = ca.mtimes(X[i], v[jt.parent]) + vJ
        else:
            v[i] = vJ if v0 is None else ca.mtimes(X[i], v0) + vJ
        c[i] = crm(v[i], vJ)
        IA[i] = I[i]
        pA[i] = crf(v[i], ca.mtimes(I[i], v[i]))
    U, iD, u = [None] * n, [None] * n, [None] * n
    for i in reversed(range(n)):
        U[i] = ca.mtimes(IA[i], S[i])
        iD[i] = 1 / ca.dot(S[i], U[i])  # one division per joint, as Pinocchio's Dinv
        u[i] = tau[i] - ca.dot(S[i], pA[i])
        p = joints[i].parent
        if p != BASE or mech.floating:
            Ud = U[i] * iD[i]
            Ia = IA[i] - ca.mtimes(U[i], Ud.T)
            pa = pA[i] + ca.mtimes(Ia, c[i]) + Ud * u[i]
            XIaX, Xpa = ca.mtimes(X[i].T, ca.mtimes(Ia, X[i])), ca.mtimes(X[i].T, pa)
            if p == BASE:
                IA0, pA0 = IA0 + XIaX, pA0 + Xpa
            else:
                IA[p] = IA[p] + XIaX
                pA[p] = pA[p] + Xpa
    if mech.floating:  # a'_0 from I^A_0 a'_0 = τ_0 − p^A_0, τ_0 as (moment, force)
        a0 = _ldlt_solve(IA0, ca.vertcat(*tau0[3:6], *tau0[0:3]) - pA0)
        gb = base.gravity(_vec(mech.gravity))
        base_qdd = [a0[3 + k] + gb[k] for k in range(3)] + [a0[k] for k in range(3)]
    else:
        a0, base_qdd = sx([0, 0, 0] + [-float(g) for g in mech.gravity]), []
    a, qdd = [None] * n, [None] * n
    for i, jt in enumerate(joints):
        ap = ca.mtimes(X[i], a0 if jt.parent == BASE else a[jt.parent]) + c[i]
        qdd[i] = (u[i] - ca.dot(U[i], ap)) * iD[i]
        a[i] = ap + S[i] * qdd[i]
    return base_qdd + qdd


def _ldlt_solve(A: ca.SX, b: ca.SX) -> ca.SX:
    """x of A x = b for a symmetric positive definite A, by A = L D Lᵀ (one division per pivot)."""
    m = A.size1()
    L = [[None] * m for _ in range(m)]
    D, iD = [None] * m, [None] * m
    for j in range(m):
        D[j] = A[j, j] - sum((L[j][k] * L[j][k] * D[k] for k in range(j)), ca.SX(0))
        iD[j] = 1 / D[j]
        for i in range(j + 1, m):
            L[i][j] = (A[i, j] - sum((L[i][k] * L[j][k] * D[k] for k in range(j)), ca.SX(0))) * iD[j]
    y = [None] * m
    for i in range(m):
        y[i] = b[i] - sum((L[i][k] * y[k] for k in range(i)), ca.SX(0))
    x = [None] * m
    for i in reversed(range(m)):
        x[i] = y[i] * iD[i] - sum((L[k][i] * x[k] for k in range(i + 1, m)), ca.SX(0))
    return ca.vertcat(*x)


def _zero(x) -> bool:
    return isinstance(x, float) and x == 0.0


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def _outer_cross(p, h) -> list[list]:
    """[p]× [h]× as a 3×3 list: entry (a, b) = p_b h_a − δ_ab (p · h)."""
    d = _dot(p, h)
    return [[p[b] * h[a] - (d if a == b else 0) for b in range(3)] for a in range(3)]


def tangent_jacobian(mech: Mechanism, f, q, nv: int) -> ca.SX:
    """∂f(q ⊕ δ)/∂δ at δ = 0, ``f`` a function of q's entries (a list) giving a list of SX: the
    Jacobian in q itself for a fixed base; for a floating base the base's position moves by
    R δ_v and its quaternion (x, y, z, w) by quat ⊗ (δ_ω/2, 1), as Pinocchio's integrate does to
    first order."""
    qs = [q[i] for i in range(q.shape[0])]
    if not mech.floating:
        return ca.jacobian(ca.vertcat(*f(qs)), q)
    d = ca.SX.sym("delta", nv)
    x, y, z, w = qs[3:7]
    R = _Base(mech, qs).R
    p = [qs[r] + sum(R[r][k] * d[k] for k in range(3)) for r in range(3)]
    a, b, c = 0.5 * d[3], 0.5 * d[4], 0.5 * d[5]  # quat ⊗ (a, b, c, 1)
    quat = [w * a + x + y * c - z * b, w * b + y + z * a - x * c, w * c + z + x * b - y * a,
            w - x * a - y * b - z * c]
    moved = p + quat + [qs[7 + k] + d[6 + k] for k in range(nv - 6)]
    J = ca.jacobian(ca.vertcat(*f(moved)), d)
    return ca.substitute(J, d, ca.DM.zeros(nv))


def functions(mech: Mechanism, prefix: str, quantities=QUANTITIES, cse: bool = True,
              columns=None) -> dict[str, ca.Function]:
    """The CasADi Functions ``PREFIX_QUANTITY(q, qd, qdd) -> out`` (each takes all three inputs,
    and ignores those it does not need, as the benchmark calls every implementation); ``Yb``
    keeps the regressor's ``columns`` (default: those of calcgraph's grouping rules)."""
    nq, n, nb = mech.nq, mech.nv, mech.n + mech.floating  # n: the length of v; nb the bodies
    q, qd, qdd = ca.SX.sym("q", nq), ca.SX.sym("qd", n), ca.SX.sym("qdd", n)
    zeros = [0.0] * n
    qs, qds, qdds = [q[i] for i in range(nq)], [qd[i] for i in range(n)], [qdd[i] for i in range(n)]
    built: dict[str, list] = {}

    def c_vector() -> list:
        if "c" not in built:
            built["c"] = rnea(mech, qs, qds, zeros, gravity=False)
        return built["c"]

    def make(what: str) -> list:
        if what == "tau":
            return rnea(mech, qs, qds, qdds)
        if what == "hG":
            return rnea(mech, qs, zeros, zeros)
        if what == "nle":
            return rnea(mech, qs, qds, zeros)
        if what == "c":
            return c_vector()
        if what == "H":
            return [x for row in crba(mech, qs) for x in row]
        if what == "fd":
            return aba(mech, qs, qds, qdds)
        if what == "dtau":
            dq = tangent_jacobian(mech, lambda x: rnea(mech, x, qds, qdds), q, n)
            dv = ca.jacobian(ca.vertcat(*rnea(mech, qs, qds, qdds)), qd)
            return [dq[i, k] for i in range(n) for k in range(n)] + [dv[i, k] for i in range(n) for k in range(n)]
        if what == "dfd":  # τ is the third input
            dq = tangent_jacobian(mech, lambda x: aba(mech, x, qds, qdds), q, n)
            acc = ca.vertcat(*aba(mech, qs, qds, qdds))
            dv, dt = ca.jacobian(acc, qd), ca.jacobian(acc, qdd)
            return [M[i, k] for M in (dq, dv, dt) for i in range(n) for k in range(n)]
        if what in ("Y", "Yb"):
            theta = ca.SX.sym("theta", 10 * nb)
            Y = ca.jacobian(ca.vertcat(*rnea(mech, qs, qds, qdds, theta=theta)), theta)  # linear in θ
            if what == "Y":
                cols = range(10 * nb)
            else:
                from calcgraph.compiler.identification import grouping_rules

                cols = columns if columns is not None else grouping_rules(mech).columns
            return [Y[i, j] for i in range(n) for j in cols]
        c = ca.vertcat(*c_vector())
        dc = ca.jacobian(c, qd)  # ∂c_i/∂q̇_k = 2 Σ_l C^i_kl q̇_l
        if what == "Cmat":
            C = [[0.5 * dc[i, k] for k in range(n)] for i in range(n)]
            if mech.floating:  # + ½ H_(:,base) (v_b × e_k) in the base's columns k
                H = crba(mech, qs)
                v, w = qds[0:3], qds[3:6]
                for k in range(6):
                    e = [1.0 if m == k % 3 else 0.0 for m in range(3)]
                    u = (_cross(w, e), [0.0] * 3) if k < 3 else (_cross(v, e), _cross(w, e))
                    for i in range(n):
                        C[i][k] += 0.5 * sum(H[i][m] * x for m, x in enumerate(u[0] + u[1]) if not _zero(x))
            return [x for row in C for x in row]
        if what == "model":
            if mech.floating:
                raise ValueError("the Christoffel model is not built for a floating base")
            H = [x for row in crba(mech, qs) for x in row]
            C = []
            for i in range(n):
                ddc = ca.jacobian(dc[i, :].T, qd)  # 2 C^i_kl, constant in q̇
                C += [0.5 * ddc[k, l] for k in range(n) for l in range(n)]
            return H + C + rnea(mech, qs, zeros, zeros)
        raise ValueError(f"unknown quantity {what!r}")

    out = {}
    for what in quantities:
        # dense: an entry that folded to a structural zero is still written (the generated code
        # would otherwise pack the nonzeros together)
        expr = ca.densify(ca.vertcat(*[ca.SX(x) if not isinstance(x, ca.SX) else x for x in make(what)]))
        out[what] = ca.Function(f"{prefix}_{what}", [q, qd, qdd], [expr], ["q", "qd", "qdd"], [what],
                                {"cse": cse})
    return out
