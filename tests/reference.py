"""Pinocchio as the independent reference: a model built from the same Mechanism object.

Joints are added depth-first (crba needs contiguous subtrees)
and the results are permuted back to the file's order; C comes from polarising RNEA with zero
gravity and zero acceleration.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from pathlib import Path

from calcgraph.compiler.mechanism import BASE, Mechanism


def _f(v):
    return np.array([float(x) for x in v], dtype=float)


class PinocchioReference:
    """H, C, h^G of a :class:`Mechanism` computed by Pinocchio."""

    def __init__(self, mech: Mechanism):
        self.mech = mech
        n = mech.n
        order: list[int] = []

        def visit(i: int) -> None:
            order.append(i)
            for c in mech.children(i):
                visit(c)

        for root in mech.children(BASE):
            visit(root)
        self.order = order  # pinocchio joint t (after a free-flyer) holds file joint order[t]
        model = pin.Model()
        ids = {BASE: 0}
        if mech.base is not None:  # Pinocchio's free-flyer, carrying the base's body
            ids[BASE] = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "root_joint")
            b = mech.base
            body = pin.Inertia.Zero()
            body.mass, body.lever = float(b.mass), -_f(b.to_origin)
            body.inertia = np.array([[float(x) for x in row] for row in b.inertia])
            model.appendBodyToJoint(ids[BASE], body, pin.SE3.Identity())
        for i in order:
            jt = mech.joints[i]
            p = jt.parent
            if p == BASE:
                trans = _f(jt.from_parent)
            else:
                trans = _f(jt.from_parent) - _f(mech.joints[p].to_joint)
            rot = np.array([[float(x) for x in row] for row in jt.rotation])
            placement = pin.SE3(rot, trans)
            axis = _f(jt.axis)
            jm = pin.JointModelRevoluteUnaligned(*axis) if jt.revolute else pin.JointModelPrismaticUnaligned(*axis)
            jid = model.addJoint(ids[p], jm, placement, jt.name)
            ids[i] = jid
            inertia = np.array([[float(x) for x in row] for row in jt.inertia])
            body = pin.Inertia.Zero()  # set piecewise: the constructor refuses a non-physical tensor,
            body.mass, body.lever, body.inertia = float(jt.mass), -_f(jt.to_joint), inertia  # as URDFs have
            model.appendBodyToJoint(jid, body, pin.SE3.Identity())
        model.gravity.linear = _f(mech.gravity)
        self.model = model
        self.data = model.createData()
        ov, oq = mech.nv - n, mech.nq - n  # the free-flyer's 6 and 7 first, or nothing
        self.perm = np.array(list(range(ov)) + [ov + i for i in order])  # pin index t -> file index perm[t]
        self.qperm = np.array(list(range(oq)) + [oq + i for i in order])
        self.blocks = list(range(ov // 6)) + [ov // 6 + i for i in order]  # pin body -> file body
        self.n = mech.nv

    def _to_pin(self, v_file: np.ndarray) -> np.ndarray:
        return np.asarray(v_file, dtype=float)[self.perm]

    def _q_to_pin(self, q_file: np.ndarray) -> np.ndarray:
        return np.asarray(q_file, dtype=float)[self.qperm]

    def _to_file_vec(self, v_pin: np.ndarray) -> np.ndarray:
        out = np.zeros(self.n)
        out[self.perm] = v_pin
        return out

    def H(self, q: np.ndarray) -> np.ndarray:
        M = pin.crba(self.model, self.data, self._q_to_pin(q))
        M = np.triu(M) + np.triu(M, 1).T
        out = np.zeros((self.n, self.n))
        out[np.ix_(self.perm, self.perm)] = M
        return out

    def hG(self, q: np.ndarray) -> np.ndarray:
        return self._to_file_vec(pin.computeGeneralizedGravity(self.model, self.data, self._q_to_pin(q)))

    def rnea(self, q, qd, qdd) -> np.ndarray:
        return self._to_file_vec(pin.rnea(self.model, self.data, self._q_to_pin(q), self._to_pin(qd), self._to_pin(qdd)))

    def _to_file_mat(self, M_pin: np.ndarray) -> np.ndarray:
        out = np.zeros((self.n, self.n))
        out[np.ix_(self.perm, self.perm)] = M_pin
        return out

    def torque_regressor(self, q, qd, qdd) -> np.ndarray:
        """Pinocchio's ``computeJointTorqueRegressor`` (n × 10n), rows and each link's block of
        ten columns in the file's joint order."""
        Y = pin.computeJointTorqueRegressor(self.model, self.data, self._q_to_pin(q), self._to_pin(qd),
                                            self._to_pin(qdd))
        cols = np.concatenate([np.arange(10 * j, 10 * j + 10) for j in self.blocks])
        out = np.zeros((self.n, 10 * len(self.blocks)))
        out[np.ix_(self.perm, cols)] = Y
        return out

    def coriolis_matrix(self, q, qd) -> np.ndarray:
        """Pinocchio's ``computeCoriolisMatrix``: C(q, q̇) with C q̇ = c and Ḣ − 2C skew."""
        return self._to_file_mat(pin.computeCoriolisMatrix(self.model, self.data, self._q_to_pin(q), self._to_pin(qd)))

    def nle(self, q, qd) -> np.ndarray:
        """Pinocchio's ``nonLinearEffects``: c(q, q̇) + h^G(q)."""
        return self._to_file_vec(pin.nonLinearEffects(self.model, self.data, self._q_to_pin(q), self._to_pin(qd)))

    def aba(self, q, qd, tau) -> np.ndarray:
        """Pinocchio's ``aba``: q̈(q, q̇, τ)."""
        return self._to_file_vec(pin.aba(self.model, self.data, self._q_to_pin(q), self._to_pin(qd), self._to_pin(tau)))

    def minverse(self, q) -> np.ndarray:
        """Pinocchio's ``computeMinverse``: H⁻¹(q) (both halves)."""
        M = pin.computeMinverse(self.model, self.data, self._q_to_pin(q))
        return self._to_file_mat(np.triu(M) + np.triu(M, 1).T)

    def rnea_derivatives(self, q, qd, qdd) -> tuple[np.ndarray, np.ndarray]:
        """Pinocchio's ``computeRNEADerivatives``: ∂τ/∂q (along the tangent space for a free-flyer)
        and ∂τ/∂q̇, rows and columns in the file's order."""
        dq, dv, _ = pin.computeRNEADerivatives(self.model, self.data, self._q_to_pin(q), self._to_pin(qd),
                                               self._to_pin(qdd))
        return self._to_file_mat(dq), self._to_file_mat(dv)

    def aba_derivatives(self, q, qd, tau) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pinocchio's ``computeABADerivatives``: ∂q̈/∂q, ∂q̈/∂q̇ and ∂q̈/∂τ = H⁻¹ (both halves)."""
        dq, dv, Minv = pin.computeABADerivatives(self.model, self.data, self._q_to_pin(q), self._to_pin(qd),
                                                 self._to_pin(tau))
        return self._to_file_mat(dq), self._to_file_mat(dv), self._to_file_mat(np.triu(Minv) + np.triu(Minv, 1).T)

    def gravity_derivatives(self, q) -> np.ndarray:
        """Pinocchio's ``computeGeneralizedGravityDerivatives``: ∂h^G/∂q."""
        return self._to_file_mat(pin.computeGeneralizedGravityDerivatives(self.model, self.data, self._q_to_pin(q)))

    def integrate(self, q, dv) -> np.ndarray:
        """q ⊕ dv by ``pinocchio.integrate`` (dv in the file's order of v), in the file's order of q."""
        out = np.zeros(len(self.qperm))
        out[self.qperm] = pin.integrate(self.model, self._q_to_pin(q), self._to_pin(dv))
        return out

    def C(self, q: np.ndarray) -> np.ndarray:
        """C[i,k,l] = C^i_kl by polarising RNEA with zero gravity and zero acceleration."""
        n = self.n
        g = self.model.gravity.linear.copy()
        self.model.gravity.linear = np.zeros(3)
        try:
            zero = np.zeros(n)
            eye = np.eye(n)
            diag = [self.rnea(q, eye[k], zero) for k in range(n)]
            C = np.zeros((n, n, n))
            for k in range(n):
                C[:, k, k] = diag[k]
                for l in range(k):
                    v = 0.5 * (self.rnea(q, eye[k] + eye[l], zero) - diag[k] - diag[l])
                    C[:, k, l] = v
                    C[:, l, k] = v
        finally:
            self.model.gravity.linear = g
        return C


class PinocchioUrdfReference(PinocchioReference):
    """The same quantities from ``pinocchio.buildModelFromUrdf`` of the URDF file itself, its
    joints matched to the mechanism's by name (robots without continuous joints)."""

    def __init__(self, path, mech: Mechanism):
        self.mech = mech
        root = (pin.JointModelFreeFlyer(),) if mech.floating else ()
        self.model = pin.buildModelFromUrdf(str(path), *root)
        self.model.gravity.linear = _f(mech.gravity)
        self.data = self.model.createData()
        self.n = mech.nv
        if self.model.nq != mech.nq or self.model.nv != mech.nv:
            raise ValueError(f"{path}: continuous joints are not handled here")
        ov, oq, first = mech.nv - mech.n, mech.nq - mech.n, 1 + mech.floating
        joints = {self.model.names[j]: self.model.joints[j] for j in range(first, self.model.njoints)}
        file_of = {jt.name: i for i, jt in enumerate(mech.joints)}
        self.perm = np.zeros(mech.nv, dtype=int)  # pin index t -> file index
        self.qperm = np.zeros(mech.nq, dtype=int)
        self.perm[:ov], self.qperm[:oq] = np.arange(ov), np.arange(oq)
        for name, j in joints.items():
            self.perm[j.idx_v], self.qperm[j.idx_q] = ov + file_of[name], oq + file_of[name]
        self.blocks = list(range(ov // 6)) + [ov // 6 + file_of[self.model.names[j]]
                                              for j in range(first, self.model.njoints)]


def assert_matches_pinocchio(graph, mech: Mechanism, samples: int = 50, seed: int = 0,
                             atol: float = 1e-9) -> None:
    """H, C and h^G of ``graph`` equal Pinocchio's at ``samples`` random configurations."""
    from calcgraph.compiler.evaluate import model_arrays

    ref = PinocchioReference(mech)
    rng = np.random.default_rng(seed)
    Q = rng.uniform(-np.pi, np.pi, size=(samples, mech.n))
    arr = model_arrays(graph, Q)
    for t in range(samples):
        q = Q[t]
        np.testing.assert_allclose(arr["H"][t], ref.H(q), rtol=0, atol=atol, err_msg=f"H at q={q}")
        np.testing.assert_allclose(arr["hG"][t], ref.hG(q), rtol=0, atol=atol, err_msg=f"hG at q={q}")
        np.testing.assert_allclose(arr["C"][t], ref.C(q), rtol=0, atol=atol, err_msg=f"C at q={q}")


def largest_difference(graph, ref: PinocchioReference, samples: int = 5, seed: int = 5) -> float:
    """How far H, C and h^G of ``graph`` are from ``ref``'s at ``samples`` random configurations:
    the largest difference, relative to the size of the reference's (max(1, max |·|) at each
    configuration). The benches' "vs Pinocchio" column."""
    from calcgraph.compiler.evaluate import model_arrays

    Q = np.random.default_rng(seed).uniform(-np.pi, np.pi, size=(samples, ref.n))
    arr = model_arrays(graph, Q)
    worst = 0.0
    for t in range(samples):
        want = {"H": ref.H(Q[t]), "C": ref.C(Q[t]), "hG": ref.hG(Q[t])}
        scale = max([1.0] + [float(np.max(np.abs(w))) for w in want.values()])
        worst = max([worst] + [float(np.max(np.abs(arr[k][t] - w))) / scale for k, w in want.items()])
    return worst


class PinocchioUrdf:
    """H, C, h^G from ``pinocchio.buildModelFromUrdf``, indexed as our joints (matched by name).
    Continuous joints have nq = 2 in Pinocchio: their configuration is (cos q, sin q)."""

    def __init__(self, path: Path, gravity):
        self.model = pin.buildModelFromUrdf(str(path))
        self.model.gravity.linear = np.array([float(g) for g in gravity])
        self.data = self.model.createData()
        self.names = [self.model.names[i] for i in range(1, self.model.njoints)]

    def config(self, q: np.ndarray, names: list[str]) -> np.ndarray:
        out = np.zeros(self.model.nq)
        for name, x in zip(names, q):
            j = self.model.joints[self.model.getJointId(name)]
            if j.nq == 2:
                out[j.idx_q:j.idx_q + 2] = np.cos(x), np.sin(x)
            else:
                out[j.idx_q] = x
        return out

    def arrays(self, q: np.ndarray, names: list[str]) -> dict[str, np.ndarray]:
        v_index = [self.model.joints[self.model.getJointId(n)].idx_v for n in names]
        n = len(names)
        m, d = self.model, self.data
        qp = self.config(q, names)
        M = pin.crba(m, d, qp)
        M = np.triu(M) + np.triu(M, 1).T
        hG = pin.computeGeneralizedGravity(m, d, qp)
        g = m.gravity.linear.copy()
        m.gravity.linear = np.zeros(3)
        zero = np.zeros(m.nv)

        def rnea(*ks):
            v = np.zeros(m.nv)
            for k in ks:
                v[v_index[k]] += 1.0
            return pin.rnea(m, d, qp, v, zero)[v_index]

        C = np.zeros((n, n, n))
        diag = [rnea(k) for k in range(n)]
        for k in range(n):
            C[:, k, k] = diag[k]
            for l in range(k):
                C[:, k, l] = C[:, l, k] = 0.5 * (rnea(k, l) - diag[k] - diag[l])
        m.gravity.linear = g
        return {"H": M[np.ix_(v_index, v_index)], "C": C, "hG": hG[v_index]}


def assert_matches_pinocchio_urdf(path: Path, graph, mech, samples: int = 50, atol: float = 1e-9):
    """H, C and h^G of ``graph`` equal those of Pinocchio's own URDF parser at random
    configurations."""
    from calcgraph.compiler.evaluate import model_arrays

    ref = PinocchioUrdf(path, mech.gravity)
    names = [j.name for j in mech.joints]
    Q = np.random.default_rng(7).uniform(-np.pi, np.pi, size=(samples, mech.n))
    ours = model_arrays(graph, Q)
    for t in range(samples):
        theirs = ref.arrays(Q[t], names)
        for key in ("H", "C", "hG"):
            np.testing.assert_allclose(ours[key][t], theirs[key], rtol=0, atol=atol,
                                       err_msg=f"{path.name}: {key} at q={Q[t]}")


def robots() -> dict:
    """The robots every form is checked on, each a function giving (mechanism, its Pinocchio
    reference): the paper robot, random chains and trees with prismatic joints and rotated frames,
    and the UR5, Panda and Solo 12 URDFs (Pinocchio's own parser)."""
    from calcgraph.compiler.loading import load_mechanism
    from calcgraph.compiler.random_mechanisms import random_mechanism

    here = Path(__file__).resolve().parent

    def paper():
        mech = load_mechanism(here.parent / "examples" / "paper_6dof.toml")
        return mech, PinocchioReference(mech)

    def urdf(name):
        def make():
            mech = load_mechanism(here / "fixtures" / name)
            return mech, PinocchioUrdfReference(here / "fixtures" / name, mech)
        return make

    def random(seed, n, **kw):
        def make():
            mech = random_mechanism(seed, n, **kw)
            return mech, PinocchioReference(mech)
        return make

    return {"paper": paper, "chain": random(11, 5, rotated=True),
            "prismatic-chain": random(12, 5, prismatic=0.5, rotated=True),
            "tree": random(13, 7, tree=True, prismatic=0.3, rotated=True),
            "ur5": urdf("ur5.urdf"), "panda": urdf("panda_arm.urdf"), "solo12": urdf("solo12.urdf")}


def random_states(n: int, samples: int = 6, seed: int = 3):
    """``samples`` random (q, q̇, q̈) of an n-joint mechanism, as three (samples, n) arrays."""
    rng = np.random.default_rng(seed)
    return rng.uniform(-np.pi, np.pi, (samples, n)), rng.normal(0, 2, (samples, n)), rng.normal(0, 2, (samples, n))
