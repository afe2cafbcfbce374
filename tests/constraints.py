"""Pinocchio as the reference for loops and contacts: frames at Q and Q' of every closure of a
:class:`Mechanism` (fixed or floating base), their stacked Jacobian, the driving torques when each
end link receives its reaction, and the constrained dynamics as a direct KKT solve.

The Jacobian of a closure is the difference of the two frames' Jacobians (LOCAL_WORLD_ALIGNED:
the velocity of the frame's origin and its angular velocity, world components), rotated into the
Q' axes, its rows those of the closure's kind (the linear three for "3d", the first two for
"2d"). A contact's Q' is a frame of the universe joint (fixed in the world). Random mechanisms
with several loops and contacts are made here too.
"""

from __future__ import annotations

import random
from fractions import Fraction

import attrs
import numpy as np
import pinocchio as pin

from calcgraph.compiler.errors import InputError
from calcgraph.compiler.mechanism import (BASE, KINDS, WORLD, BaseBody, LoopClosure, check_closures)
from calcgraph.compiler.numbers import rotation_from_quaternion
from mechanisms import full_inertia, random_mechanism, vector
from reference import PinocchioReference


def _f(v) -> np.ndarray:
    return np.array([float(x) for x in v])


def _m(m) -> np.ndarray:
    return np.array([[float(x) for x in row] for row in m])


class ConstraintReference(PinocchioReference):
    """Pinocchio with frames at Q (on each end link) and Q' (on the link it closes onto, or the
    world), in the order of ``mech.loops``."""

    def __init__(self, mech):
        super().__init__(mech)
        self.frames = []
        for l, loop in enumerate(mech.loops):
            fq = self._frame(f"Q{l}", loop.end, loop.point, loop.axes)
            fo = self._frame(f"Qp{l}", loop.other, loop.other_point, loop.other_axes)
            self.frames.append((fq, fo))
        self.data = self.model.createData()

    def jid(self, link: int) -> int:
        """The Pinocchio joint that carries a link: 0 (the universe) for the world and a fixed
        base, the free-flyer for a floating base's body."""
        if link == WORLD or (link == BASE and not self.mech.floating):
            return 0
        if link == BASE:
            return 1
        return self.order.index(link) + 1 + self.mech.floating

    def _frame(self, name, link, point, axes) -> int:
        t = _f(point) if link < 0 else _f(point) - _f(self.mech.joints[link].to_joint)
        return self.model.addFrame(pin.Frame(name, self.jid(link), pin.SE3(_m(axes).T, t), pin.FrameType.OP_FRAME))

    def q_pin(self, q):
        return self._q_to_pin(q)

    def poses(self, q, l: int = 0):
        pin.framesForwardKinematics(self.model, self.data, self._q_to_pin(q))
        fq, fo = self.frames[l]
        return self.data.oMf[fq].copy(), self.data.oMf[fo].copy()

    def _stacked(self, of) -> np.ndarray:
        """Each closure's rows of ``of(frame of Q, frame of Q')`` (world components, linear rows
        first) in the Q' axes, stacked."""
        rows = []
        for loop, (fq, fo) in zip(self.mech.loops, self.frames):
            C = self.data.oMf[fo].rotation.T
            x = of(fq) - of(fo)
            rows.append(np.concatenate([C @ x[:3], C @ x[3:]])[:loop.reactions])
        return np.concatenate(rows)

    def jacobian(self, q) -> np.ndarray:
        """J (total reactions × nv, file order): each closure's rows, stacked."""
        pin.computeJointJacobians(self.model, self.data, self._q_to_pin(q))
        pin.updateFramePlacements(self.model, self.data)
        lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

        def frame(f):
            J = np.zeros((6, self.n))
            J[:, self.perm] = pin.getFrameJacobian(self.model, self.data, f, lwa)
            return J

        return self._stacked(frame)

    def bias(self, q, qd) -> np.ndarray:
        """J̇ q̇ (total reactions), the time derivative of J along q̇ applied to q̇: with x the
        velocity of ρ against ρ' and of m's rotation against o's (world components), and a its
        rate at q̈ = 0 (each frame's classical acceleration, LOCAL_WORLD_ALIGNED), C (a − ω_o × x)
        in the Q' axes (C, Q'’s rows, turns with o: Ċ = −C [ω_o]×)."""
        zero = np.zeros(self.model.nv)
        pin.forwardKinematics(self.model, self.data, self._q_to_pin(q), self._to_pin(qd), zero)
        pin.updateFramePlacements(self.model, self.data)
        lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        rows = []
        for loop, (fq, fo) in zip(self.mech.loops, self.frames):
            C = self.data.oMf[fo].rotation.T
            vq, vo = (pin.getFrameVelocity(self.model, self.data, f, lwa).vector for f in (fq, fo))
            aq, ao = (pin.getFrameClassicalAcceleration(self.model, self.data, f, lwa).vector for f in (fq, fo))
            x, a, w = vq - vo, aq - ao, vo[3:]
            rows.append(np.concatenate([C @ (a[:3] - np.cross(w, x[:3])), C @ (a[3:] - np.cross(w, x[3:]))])
                        [:loop.reactions])
        return np.concatenate(rows)

    def rnea_with_reactions(self, q, qd, qdd, sigma) -> np.ndarray:
        """Pinocchio's τ when each end link receives its Σ at ρ (Q' components, the moment about
        ρ) and the link it closes onto (not the world, nor a fixed base) −Σ at ρ'."""
        pin.framesForwardKinematics(self.model, self.data, self._q_to_pin(q))
        fext = pin.StdVec_Force()
        for _ in range(self.model.njoints):
            fext.append(pin.Force.Zero())
        at = 0
        for loop, (fq, fo) in zip(self.mech.loops, self.frames):
            s = np.zeros(6)
            s[:loop.reactions] = sigma[at:at + loop.reactions]
            at += loop.reactions
            mq, mo = self.data.oMf[fq], self.data.oMf[fo]
            force, torque = mo.rotation @ s[:3], mo.rotation @ s[3:]
            for link, sign, origin in ((loop.end, 1, mq.translation), (loop.other, -1, mo.translation)):
                jid = self.jid(link)
                if jid == 0:
                    continue
                world = pin.Force(sign * force, sign * (torque + np.cross(origin, force)))  # about the origin
                fext[jid] = fext[jid] + self.data.oMi[jid].actInv(world)
        tau = pin.rnea(self.model, self.data, self._q_to_pin(q), self._to_pin(qd), self._to_pin(qdd), fext)
        return self._to_file_vec(tau)

    def constrained(self, q, qd, tau):
        """(q̈, Σ) of H q̈ + nle + BΣ = τ with B = −Jᵀ and J q̈ + J̇q̇ = 0: the KKT system
        [[H, −Jᵀ], [J, 0]] [q̈; Σ] = [τ − nle; −J̇q̇] solved directly."""
        H, nle, J, b = self.H(q), self.nle(q, qd), self.jacobian(q), self.bias(q, qd)
        r = J.shape[0]
        K = np.block([[H, -J.T], [J, np.zeros((r, r))]])
        x = np.linalg.solve(K, np.concatenate([tau - nle, -b]))
        return x[:self.n], x[self.n:]


def random_state(mech, rng, samples: int):
    """(Q, V, A): configurations (a random unit quaternion for a floating base) and velocities."""
    nq, nv = mech.nq, mech.nv
    Q = rng.uniform(-np.pi, np.pi, (samples, nq))
    if mech.floating:
        Q[:, :3] = rng.normal(size=(samples, 3))
        quat = rng.normal(size=(samples, 4))
        Q[:, 3:7] = quat / np.linalg.norm(quat, axis=1, keepdims=True)
    return Q, rng.normal(size=(samples, nv)), rng.normal(size=(samples, nv))


def _rotation(rng: random.Random):
    return rotation_from_quaternion(*(Fraction(rng.randint(-9, 9), 10) + (Fraction(1, 7) if i == 0 else 0)
                                      for i in range(4)))


def random_closures(seed: int, n: int, loops: int, contacts: int = 0, floating: bool = False,
                    independent: bool = False):
    """A random tree of ``n`` joints (prismatic ones among them) with ``loops`` loops and
    ``contacts`` contacts of random kinds and exact random frames, each one that
    :func:`check_closures` accepts; a floating base with a random body when ``floating``; with
    ``independent``, closures whose reactions are independent together (J's rank at a random
    state), as the constrained dynamics needs."""
    rng = random.Random(seed)
    mech = random_mechanism(seed, n, tree=True, prismatic=0.3)
    if floating:
        mech = attrs.evolve(mech, base=BaseBody(Fraction(rng.randint(1, 50), 10), vector(rng, 0.1),
                                                full_inertia(rng)))
    kinds = list(KINDS)
    closures: list[LoopClosure] = []
    links = list(range(n)) + [BASE]
    for want, contact in ((loops, False), (contacts, True)):
        made = 0
        for _ in range(500):
            if made == want:
                break
            end = rng.choice(links if contact and floating else range(n))
            other = WORLD if contact else rng.choice(links)
            if other == end:
                continue
            loop = LoopClosure(end, other, tuple(vector(rng)), _rotation(rng), tuple(vector(rng)), _rotation(rng),
                               rng.choice(kinds))
            try:
                check_closures(attrs.evolve(mech, loops=(loop,)))
            except InputError:
                continue
            if independent:
                trial = attrs.evolve(mech, loops=tuple(closures) + (loop,))
                q = random_state(trial, np.random.default_rng(seed), 1)[0][0]
                if np.linalg.matrix_rank(ConstraintReference(trial).jacobian(q)) < trial.reactions:
                    continue
            closures.append(loop)
            made += 1
        assert made == want, f"seed {seed}: no {'contact' if contact else 'loop'} fits"
    return attrs.evolve(mech, loops=tuple(closures))
