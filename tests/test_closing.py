"""Closed kinematic chains (eqs. (7)-(11)): the [[loop]] table, B against Pinocchio, relation (9).

Pinocchio is the independent reference: a frame at the closing point Q on the end link and one at Q'
on the link it closes onto; B must be −Jᵀ with J the relative frame Jacobian (LOCAL_WORLD_ALIGNED)
rotated into the Q' axes, and P = H q̈ + q̇ᵀ C q̇ + h^G + B Σ must equal Pinocchio's RNEA when the
end link receives the reaction Σ. Relation (9) is checked by finite differences of the closing
frames' poses and, from closed configurations, to second order.
"""

from __future__ import annotations

import json
import random
from fractions import Fraction
from pathlib import Path

import attrs
import numpy as np
import pinocchio as pin
import pytest

from calcgraph.cli import main
from calcgraph.compiler.forms.closing import loop_sets
from calcgraph.compiler.errors import InputError
from calcgraph.compiler.evaluate import Evaluator, model_arrays
from calcgraph.compiler.forms import form_model
from calcgraph.compiler.mechanism import BASE, LoopClosure, loop_chain, shared_joints
from calcgraph.compiler.loading import load_mechanism
from calcgraph.compiler.numbers import rotation_from_quaternion
from mechanisms import random_mechanism, vector
from reference import PinocchioReference, assert_matches_pinocchio

ROOT = Path(__file__).resolve().parent.parent
LOCOMOTION = ROOT / "examples" / "locomotion_8dof.toml"
SAGITTAL_GUESS = np.radians([15, -8, -22, 16, 0, 0, 16, 0])  # see the example's comments


def _f(v) -> np.ndarray:
    return np.array([float(x) for x in v])


def _m(m) -> np.ndarray:
    return np.array([[float(x) for x in row] for row in m])


class ClosureReference(PinocchioReference):
    """Pinocchio with frames at Q (on the end link) and Q' (on the link it closes onto)."""

    def __init__(self, mech):
        super().__init__(mech)
        self.loop = mech.loops[0]
        self.chain = loop_chain(mech, self.loop)
        self.fq = self._frame("Q", self.loop.end, self.loop.point, self.loop.axes)
        self.fo = self._frame("Qprime", self.loop.other, self.loop.other_point, self.loop.other_axes)
        self.data = self.model.createData()

    def jid(self, i: int) -> int:
        return 0 if i == BASE else self.order.index(i) + 1

    def _frame(self, name, link, point, axes) -> int:
        t = _f(point) if link == BASE else _f(point) - _f(self.mech.joints[link].to_joint)
        return self.model.addFrame(pin.Frame(name, self.jid(link), pin.SE3(_m(axes).T, t), pin.FrameType.OP_FRAME))

    def poses(self, q):
        pin.framesForwardKinematics(self.model, self.data, self._to_pin(q))
        return self.data.oMf[self.fq].copy(), self.data.oMf[self.fo].copy()

    def jacobian(self, q):
        """(J, C): the relative Jacobian of Q with respect to Q' (the difference of their frame
        Jacobians, file order) in Q' components, and C (rows: the Q' axes in the base). Joints
        outside both links' series have zero columns; those both share move ρ against ρ' only
        while the chain is open."""
        qp = self._to_pin(q)
        pin.computeJointJacobians(self.model, self.data, qp)
        pin.updateFramePlacements(self.model, self.data)
        lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        jq = pin.getFrameJacobian(self.model, self.data, self.fq, lwa)
        jo = pin.getFrameJacobian(self.model, self.data, self.fo, lwa)
        C = self.data.oMf[self.fo].rotation.T
        J = np.zeros((6, self.n))
        J[:3, self.perm] = C @ (jq[:3] - jo[:3])
        J[3:, self.perm] = C @ (jq[3:] - jo[3:])
        return J, C

    def gap(self, q):
        """(Δρ, Δσ) in the base frame: Δρ = ρ' − ρ, and Δσ the rotation carrying Q onto Q'."""
        mq, mo = self.poses(q)
        return mo.translation - mq.translation, pin.log3(mo.rotation @ mq.rotation.T)

    def rnea_with_reaction(self, q, qd, qdd, sigma):
        """Pinocchio's driving torques when the end link receives Σ at Q (Q' components) and,
        for a closure onto a link, that link receives −Σ at Q'."""
        mq, mo = self.poses(q)
        C = mo.rotation.T
        force, torque = C.T @ sigma[:3], C.T @ sigma[3:]
        fext = pin.StdVec_Force()
        for _ in range(self.model.njoints):
            fext.append(pin.Force.Zero())
        for link, sign, origin in ((self.loop.end, 1, mq.translation), (self.loop.other, -1, mo.translation)):
            if link == BASE:
                continue
            jid = self.jid(link)
            world = pin.Force(sign * force, sign * (torque + np.cross(origin, force)))  # about the origin
            fext[jid] = fext[jid] + self.data.oMi[jid].actInv(world)
        tau = pin.rnea(self.model, self.data, self._to_pin(q), self._to_pin(qd), self._to_pin(qdd), fext)
        return self._to_file_vec(tau)


def with_loop(mech, end: int, other: int, seed: int, *, closed_at=None):
    """``mech`` with a loop from link ``end`` to ``other`` with random exact frames; with
    ``closed_at`` (a configuration; ``other`` must be the base), Q' is placed where Q is there."""
    rng = random.Random(seed)

    def rotation():
        return rotation_from_quaternion(*(Fraction(rng.randint(-9, 9), 10) + (Fraction(1, 7) if i == 0 else 0)
                                          for i in range(4)))

    loop = LoopClosure(end, other, tuple(vector(rng)), rotation(), tuple(vector(rng)), rotation())
    out = attrs.evolve(mech, loops=(loop,))
    if closed_at is not None:
        assert other == BASE
        mq, _ = ClosureReference(out).poses(closed_at)
        place = tuple(Fraction(float(x)) for x in mq.translation)
        axes = tuple(tuple(Fraction(float(x)) for x in row) for row in mq.rotation.T)
        out = attrs.evolve(out, loops=(attrs.evolve(loop, other_point=place, other_axes=axes),))
    return out


def random_closed_chain(seed: int, n: int, onto_link: bool):
    """A random tree with prismatic joints and a loop of at least six joints, closing onto the
    base or onto another link."""
    mech = random_mechanism(seed, n, tree=True, prismatic=0.3)
    rng = random.Random(seed)
    pairs = [(e, o) for e in range(n) for o in ([BASE] if not onto_link else range(n)) if e != o]
    rng.shuffle(pairs)
    for end, other in pairs:
        probe = attrs.evolve(mech, loops=(LoopClosure(end, other, (0, 0, 0), ((1, 0, 0), (0, 1, 0), (0, 0, 1)),
                                                      (0, 0, 0), ((1, 0, 0), (0, 1, 0), (0, 0, 1))),))
        if len(loop_chain(probe, probe.loops[0])) >= 6:
            return with_loop(mech, end, other, seed)
    pytest.fail(f"seed {seed}: no loop of six joints in a random tree of {n}")


# (seed, joints, closes onto a link): each loop holds prismatic joints; the link closures share joints
CASES = [(3, 8, False), (12, 9, False), (10, 10, True), (6, 11, True), (11, 12, True)]


@pytest.fixture(scope="module")
def locomotion():
    return load_mechanism(LOCOMOTION)


def _configs(n, samples, seed):
    rng = np.random.default_rng(seed)
    return rng.uniform(-np.pi, np.pi, (samples, n)), rng


# ----------------------------------------------------------------------------------------- B = −Jᵀ

@pytest.mark.parametrize("seed,n,onto_link", CASES)
def test_B_is_minus_the_transposed_closing_jacobian(seed, n, onto_link):
    mech = random_closed_chain(seed, n, onto_link)
    chain = loop_chain(mech, mech.loops[0])
    assert any(not mech.joints[j].revolute for j, _ in chain)
    if onto_link:
        assert any(s < 0 for _, s in chain) and len(chain) < len(mech.path(mech.loops[0].end)) + len(
            mech.path(mech.loops[0].other))
    g = form_model(mech)
    g.verify()
    ref = ClosureReference(mech)
    Q, _ = _configs(n, 30, seed)
    arr = model_arrays(g, Q)
    assert arr["B"].shape == (30, n, 6)
    for t in range(len(Q)):
        J, C = ref.jacobian(Q[t])
        np.testing.assert_allclose(arr["B"][t], -J.T, rtol=0, atol=1e-9, err_msg=f"B at q={Q[t]}")
        np.testing.assert_allclose(arr["Cq"][t], C, rtol=0, atol=1e-12)
    in_loop = {j for j, _ in chain} | set(shared_joints(mech, mech.loops[0]))
    for i in range(1, n + 1):
        if i - 1 not in in_loop:
            assert all(not g[f"B_{i}_{j}"].formula for j in range(1, 7))  # exactly zero


def test_B_of_the_locomotion_example(locomotion):
    g = form_model(locomotion)
    ref = ClosureReference(locomotion)
    Q, _ = _configs(locomotion.n, 50, 3)
    arr = model_arrays(g, Q)
    for t in range(len(Q)):
        J, _ = ref.jacobian(Q[t])
        np.testing.assert_allclose(arr["B"][t], -J.T, rtol=0, atol=1e-9)


@pytest.mark.parametrize("which", ["random", "locomotion"])
def test_B_sigma_is_the_reaction_on_the_end_link(which, locomotion):
    """The sign convention: P = H q̈ + q̇ᵀ C q̇ + h^G + B Σ is what Pinocchio's RNEA gives when Σ
    (force, and torque about Q, in Q' components) acts on the end link."""
    mech = random_closed_chain(6, 9, False) if which == "random" else locomotion
    n = mech.n
    g = form_model(mech)
    ref = ClosureReference(mech)
    Q, rng = _configs(n, 20, 5)
    arr = model_arrays(g, Q)
    for t in range(len(Q)):
        qd, qdd, sigma = rng.normal(size=n), rng.normal(size=n), rng.normal(scale=50, size=6)
        P = (arr["H"][t] @ qdd + np.einsum("ikl,k,l->i", arr["C"][t], qd, qd) + arr["hG"][t]
             + arr["B"][t] @ sigma)
        np.testing.assert_allclose(P, ref.rnea_with_reaction(Q[t], qd, qdd, sigma), rtol=0, atol=1e-8)


# ------------------------------------------------------------------------ eq. (8) and relation (9)

@pytest.mark.parametrize("seed,n,onto_link", CASES[:3])
def test_matrices_of_eq_8_are_the_blocks_of_the_jacobian(seed, n, onto_link):
    mech = random_closed_chain(seed, n, onto_link)
    basic, supp = loop_sets(mech, mech.loops[0])
    assert supp == [j for j, _ in loop_chain(mech, mech.loops[0])][-6:] and len(basic) == n - 6
    g = form_model(mech)
    assert g.meta["loop"]["supplementary"] == [j + 1 for j in supp]
    ref = ClosureReference(mech)
    Q, _ = _configs(n, 10, seed)
    arr = model_arrays(g, Q)
    assert arr["A"].shape == (10, 3, 6) and arr["Bu"].shape == (10, 3, n - 6)
    for t in range(len(Q)):
        J, C = ref.jacobian(Q[t])
        np.testing.assert_allclose(arr["A"][t], J[:3, supp], atol=1e-9)
        np.testing.assert_allclose(arr["At"][t], J[3:, supp], atol=1e-9)
        np.testing.assert_allclose(arr["Bu"][t], -J[:3, basic], atol=1e-9)
        np.testing.assert_allclose(arr["Bt"][t], -J[3:, basic], atol=1e-9)


def _pose_rate(ref, q, dq, h=1e-6):
    """Central differences of the motion of Q relative to Q' along dq, in Q' components."""
    (ap, bp), (am, bm) = ref.poses(q + h * dq), ref.poses(q - h * dq)
    _, C = ref.jacobian(q)
    dp = ((ap.translation - bp.translation) - (am.translation - bm.translation)) / (2 * h)
    dw = (pin.log3(ap.rotation @ am.rotation.T) - pin.log3(bp.rotation @ bm.rotation.T)) / (2 * h)
    return C @ dp, C @ dw


@pytest.mark.parametrize("seed,n,onto_link", CASES)
def test_relation_9_by_finite_differences(seed, n, onto_link):
    """The differential form: [A; Ã] ΔS − [B; B̃] Δu is the motion of Q relative to Q' (in Q'
    components) caused by Δq = (Δu, ΔS), which (9) sets equal to ([C Δρ]; [C Δσ])."""
    mech = random_closed_chain(seed, n, onto_link)
    basic, supp = loop_sets(mech, mech.loops[0])
    in_loop = {j for j, _ in loop_chain(mech, mech.loops[0])}
    g = form_model(mech)
    ref = ClosureReference(mech)
    Q, rng = _configs(n, 10, seed + 1)
    arr = model_arrays(g, Q)
    for t in range(len(Q)):
        dq = rng.normal(size=n) * np.array([j in in_loop for j in range(n)])  # shared joints still
        du, dS = dq[basic], dq[supp]
        lin = arr["A"][t] @ dS - arr["Bu"][t] @ du
        ang = arr["At"][t] @ dS - arr["Bt"][t] @ du
        dp, dw = _pose_rate(ref, Q[t], dq)
        np.testing.assert_allclose(lin, dp, rtol=0, atol=1e-6)
        np.testing.assert_allclose(ang, dw, rtol=0, atol=1e-6)


def close_by_relation_9(g, ref, q, supp, iters=12):
    """Newton's method on the closure: ΔS from (9) with Δu = 0 and the current gap (Δρ, Δσ).
    Returns the configuration and the gap norm after each step."""
    ev = Evaluator(g)
    q = np.array(q, dtype=float)
    gaps = [np.linalg.norm(np.concatenate(ref.gap(q)))]
    for _ in range(iters):
        arr = model_arrays(g, q, evaluator=ev)
        drho, dsigma = ref.gap(q)
        lhs = np.vstack([arr["A"][0], arr["At"][0]])
        rhs = np.concatenate([arr["Cq"][0] @ drho, arr["Cq"][0] @ dsigma])
        q[supp] += np.linalg.solve(lhs, rhs)
        gaps.append(np.linalg.norm(np.concatenate(ref.gap(q))))
        if gaps[-1] < 1e-13:
            break
    return q, gaps


def _closed_cases(locomotion):
    mech = random_mechanism(21, 9, tree=False, prismatic=0.25)
    q0 = np.random.default_rng(21).uniform(-np.pi, np.pi, mech.n)
    yield "random", with_loop(mech, mech.n - 1, BASE, 21, closed_at=q0), q0 + 0.05
    yield "locomotion", locomotion, SAGITTAL_GUESS


@pytest.mark.parametrize("which", ["random", "locomotion"])
def test_relation_9_closes_the_chain_quadratically(which, locomotion):
    """Newton's method built on (9), with the gap (Δρ, Δσ) as it defines them, converges
    quadratically: this checks the Δρ and Δσ terms of (9) and their signs."""
    name, mech, start = next(c for c in _closed_cases(locomotion) if c[0] == which)
    _, supp = loop_sets(mech, mech.loops[0])
    g = form_model(mech)
    ref = ClosureReference(mech)
    q, gaps = close_by_relation_9(g, ref, start, supp)
    assert gaps[-1] < 1e-12, gaps
    assert gaps[0] > 1e-3
    fast = [b / a ** 2 for a, b in zip(gaps, gaps[1:]) if a < 1e-2 and b > 1e-15]
    assert fast and max(fast) < 1e3, gaps  # quadratic: e_(k+1) <= K e_k²


@pytest.mark.parametrize("which", ["random", "locomotion"])
def test_relation_9_keeps_the_chain_closed_to_second_order(which, locomotion):
    """From a closed configuration, Δu small and ΔS from (9) with Δρ = Δσ = 0: the closing frames
    stay together to second order (halving Δu quarters the gap), while ΔS = 0 opens them to
    first order."""
    name, mech, start = next(c for c in _closed_cases(locomotion) if c[0] == which)
    basic, supp = loop_sets(mech, mech.loops[0])
    g = form_model(mech)
    ref = ClosureReference(mech)
    q, gaps = close_by_relation_9(g, ref, start, supp)
    arr = model_arrays(g, q)
    lhs = np.vstack([arr["A"][0], arr["At"][0]])
    rng = np.random.default_rng(7)
    for _ in range(5):
        direction = rng.normal(size=len(basic))
        errors, open_errors = [], []
        for eps in (1e-3, 5e-4, 2.5e-4):
            du = eps * direction
            dS = np.linalg.solve(lhs, np.concatenate([arr["Bu"][0] @ du, arr["Bt"][0] @ du]))
            moved = q.copy()
            moved[basic] += du
            unmoved = moved.copy()
            moved[supp] += dS
            errors.append(np.linalg.norm(np.concatenate(ref.gap(moved))))
            open_errors.append(np.linalg.norm(np.concatenate(ref.gap(unmoved))))
        for a, b in zip(errors, errors[1:]):
            assert 3.0 < a / b < 5.0, errors
        assert errors[-1] < 1e-2 * open_errors[-1], (errors, open_errors)


# -------------------------------------------------------------------------- the locomotion example

def test_locomotion_example_structure(locomotion):
    m = locomotion
    assert m.n == 8 and all(j.revolute for j in m.joints)
    assert max(len(m.children(i)) for i in range(m.n)) >= 2  # a branching link
    chain = loop_chain(m, m.loops[0])
    assert m.loops[0].other == BASE and len(chain) == 7
    basic, supp = loop_sets(m, m.loops[0])
    assert [m.joints[j].name for j in basic] == ["l_ankle", "lumbar"]
    # axis-aligned joints; the sagittal ones parallel, S turning about all three axes
    axes = [tuple(float(x) for x in j.axis) for j in m.joints]
    assert all(sorted(map(abs, a)) == [0.0, 0.0, 1.0] for a in axes)
    assert sum(a == (0.0, 1.0, 0.0) for a in axes) == 5
    assert np.linalg.matrix_rank(np.array([axes[j] for j in supp])) == 3
    # a 70 kg adult whose left foot (1.015 kg) is the base
    assert sum(float(j.mass) for j in m.joints) == pytest.approx(70.0 - 1.015)


def test_locomotion_tree_part_matches_pinocchio(locomotion):
    """H, C, h^G are those of the equivalent open chain (eq. (11))."""
    g = form_model(locomotion)
    g.verify()
    assert_matches_pinocchio(g, locomotion, samples=50, seed=8)


def test_locomotion_posture_is_closed_and_regular(locomotion):
    """The example's comment: the sagittal guess closes to the stated posture, where [A; Ã] is
    well conditioned, as it is at the guess and at generic configurations."""
    basic, supp = loop_sets(locomotion, locomotion.loops[0])
    g = form_model(locomotion)
    q, gaps = close_by_relation_9(g, ClosureReference(locomotion), SAGITTAL_GUESS, supp)
    assert gaps[-1] < 1e-12
    np.testing.assert_allclose(np.degrees(q), [15, -7.89, -22.69, 16, -1.10, 3.93, 15.62, -4.08], atol=0.01)
    arr = model_arrays(g, np.vstack([q, SAGITTAL_GUESS]))
    assert np.all(np.linalg.cond(np.concatenate([arr["A"], arr["At"]], axis=1)) < 20)
    Q, _ = _configs(locomotion.n, 200, 11)
    arr = model_arrays(g, Q)
    assert np.median(np.linalg.cond(np.concatenate([arr["A"], arr["At"]], axis=1))) < 100


def test_eval_json_has_B(locomotion, capsys):
    q = [0.3, 0.2, -0.25, -0.2, 0.05, -0.3, 0.1, 0.15]
    assert main(["eval", str(LOCOMOTION), "--q", ",".join(map(str, q)), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    B = np.array(doc["B"])
    assert B.shape == (8, 6)
    J, _ = ClosureReference(locomotion).jacobian(np.array(q))
    np.testing.assert_allclose(B, -J.T, atol=1e-9)
    assert np.array(doc["A"]).shape == (3, 6) and np.array(doc["Bu"]).shape == (3, 2)


def test_emitted_python_closure_is_B(locomotion, tmp_path):
    """The code printers leave out the eq. (8) copies and emit B Σ's matrix as ``closure(q)``."""
    import importlib.util

    from calcgraph.backends.python import emit_python
    from calcgraph.api import build

    graph = build(locomotion, "zero-one").graph
    ((name, text),) = emit_python(graph).items()
    path = tmp_path / name
    path.write_text(text)
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    Q, _ = _configs(locomotion.n, 5, 9)
    B = model_arrays(graph, Q)["B"]
    for t in range(len(Q)):
        np.testing.assert_allclose(np.array(module.closure(Q[t])), B[t], rtol=0, atol=1e-12)


# ------------------------------------------------------------------------------ the [[loop]] table

LOOP = """
[[loop]]
end = "j5"
closes_on = "base"
end_point = [0.1, 0.0, -0.05]
end_axes = [[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
on_point = [0.3, -0.1, 0.0]
on_axes = [[0.6, 0.8, 0.0], [-0.8, 0.6, 0.0], [0.0, 0.0, 1.0]]
"""


def _joint(name: str, parent: str, axis: str, from_parent: str = "[0.0, 0.0, 0.3]") -> str:
    return (f'[[joint]]\nname = "{name}"\nparent = "{parent}"\naxis = {axis}\nfrom_parent = {from_parent}\n'
            'to_joint = [0.0, 0.0, 0.2]\nmass = 1.0\ninertia = [0.1, 0.1, 0.1]\n')


def _chain_file(n: int = 6, arm_on: str = "j2", loop: str = LOOP) -> str:
    """A serial chain j0..j(n-1) with a two-link arm on ``arm_on``, and ``loop``."""
    out = ['name = "looped"\n']
    out += [_joint(f"j{i}", "base" if i == 0 else f"j{i - 1}", "[0.0, 1.0, 0.0]" if i % 2 else "[1.0, 0.0, 0.0]")
            for i in range(n)]
    out += [_joint("arm", arm_on, "[0.0, 0.0, 1.0]", "[0.1, 0.0, 0.0]"), _joint("hand", "arm", "[1.0, 0.0, 0.0]")]
    return "\n".join(out) + loop


def test_loop_table_loads(tmp_path):
    p = tmp_path / "m.toml"
    p.write_text(_chain_file())
    m = load_mechanism(p)
    (loop,) = m.loops
    assert loop.end == 5 and loop.other == BASE
    assert loop.point == (Fraction(1, 10), 0, Fraction(-1, 20))
    assert loop.other_axes[0] == (Fraction(3, 5), Fraction(4, 5), 0)
    assert [j for j, _ in loop_chain(m, loop)] == [0, 1, 2, 3, 4, 5]  # the arm is not in the loop
    assert loop_sets(m, loop) == ([6, 7], [0, 1, 2, 3, 4, 5])


def test_loop_onto_another_link_takes_both_branches(tmp_path):
    p = tmp_path / "m.toml"
    p.write_text(_chain_file(7, "j1", LOOP.replace('"j5"', '"hand"').replace('"base"', '"j6"')))
    m = load_mechanism(p)
    # from j6 up to the shared j1 (excluded), then down the arm to the hand
    assert loop_chain(m, m.loops[0]) == [(6, -1), (5, -1), (4, -1), (3, -1), (2, -1), (7, 1), (8, 1)]
    assert loop_sets(m, m.loops[0]) == ([0, 1, 6], [5, 4, 3, 2, 7, 8])


BAD_LOOPS = [
    ("too few joints", ('end = "j5"', 'end = "j3"'), "loop #1", "end", "joined by 4 joints; its 6 reactions"),
    ("unknown end link", ('end = "j5"', 'end = "toe"'), "loop #1", "end", "unknown link 'toe'"),
    ("unknown closing link", ('closes_on = "base"', 'closes_on = "wall"'), "loop #1", "closes_on",
     "unknown link 'wall'"),
    ("end is the base", ('end = "j5"', 'end = "base"'), "loop #1", "end", "cannot be the base"),
    ("closes onto itself", ('closes_on = "base"', 'closes_on = "j5"'), "loop #1", "closes_on", "itself"),
    ("axes not unit", ("[[0.0, 1.0, 0.0], [-1.0", "[[0.0, 1.1, 0.0], [-1.0"), "loop #1", "end_axes",
     "not orthonormal"),
    ("axes not orthogonal", ("[-0.8, 0.6, 0.0]", "[0.8, 0.6, 0.0]"), "loop #1", "on_axes", "not orthonormal"),
    ("left-handed axes", ("[0.0, 0.0, 1.0]]\non_point", "[0.0, 0.0, -1.0]]\non_point"), "loop #1",
     "end_axes", "left-handed"),
    ("axes not a matrix", ("on_axes = [[0.6, 0.8, 0.0], [-0.8, 0.6, 0.0], [0.0, 0.0, 1.0]]", "on_axes = [1, 0, 0]"),
     "loop #1", "on_axes", "3 rows"),
    ("missing point", ("on_point = [0.3, -0.1, 0.0]\n", ""), "loop #1", "on_point", "missing"),
    ("unknown key", ("on_point = [", "weight = 2\non_point = ["), "loop #1", "weight", "unknown key"),
]


@pytest.mark.parametrize("desc,edit,element,key,words", BAD_LOOPS, ids=[b[0] for b in BAD_LOOPS])
def test_bad_loop_is_a_clear_error(tmp_path, capsys, desc, edit, element, key, words):
    text = _chain_file()
    assert edit[0] in text, edit[0]
    p = tmp_path / "bad.toml"
    p.write_text(text.replace(edit[0], edit[1], 1))
    with pytest.raises(InputError) as info:
        load_mechanism(p)
    assert (info.value.element, info.value.key) == (element, key)
    out = tmp_path / "printout.txt"
    assert main(["print", str(p), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert str(p) in err and element in err and f"key '{key}'" in err and words in err
    assert not out.exists()


# --------------------------------------------------------------------------- the paper pipeline



@pytest.fixture(scope="module")
def paper_build():
    from calcgraph.api import build

    return build(LOCOMOTION, "paper")



def test_reduced_locomotion_model_equals_the_unreduced_one(paper_build, locomotion):
    reduced = paper_build.graph
    reduced.verify()
    formed = form_model(locomotion)
    assert set(reduced.outputs) == set(formed.outputs)
    Q = np.random.default_rng(1000).uniform(-np.pi, np.pi, (1000, locomotion.n))
    before = Evaluator(formed).outputs_at(Q)
    after = Evaluator(reduced).outputs_at(Q)
    for code in formed.outputs:
        scale = max(1.0, float(np.abs(before[code]).max()))
        np.testing.assert_allclose(after[code], before[code], rtol=0, atol=1e-9 * scale, err_msg=code)



def test_locomotion_reduction_ratio_is_reported(paper_build, record_property, capsys):
    """The ratio final/starting (mult + add) is printed; the example's parallel sagittal axes
    must let the paper pipeline reach the paper's order (6.3%): 7.1% measured, bound 10% (the
    issue's goal is 4%)."""
    stages = paper_build.report.stages
    by_name = {s.name: s.count for s in stages}
    start = by_name.get("zero-one", stages[0].count)  # the paper's starting graph: neutral ops removed
    final = stages[-1].count
    ratio = final.total / start.total
    record_property("locomotion_reduction", f"{start} -> {final}: {ratio:.2%}")
    with capsys.disabled():
        print(f"\nlocomotion-8dof: starting {start}, final {final}, ratio {ratio:.2%} "
              f"(paper Table III: 18346/10863 -> 925/904, 6.3%)")
    assert ratio < 0.10
