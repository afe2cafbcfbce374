"""Several loops and contacts (issue 24): the [[loop]] kinds and [[contact]] tables, B stacked over
them in the forms closed and tau, τ + BΣ, fixed and floating base, the examples, a URDF's
constraints file, and the bad inputs.

Pinocchio is the reference (tests/constraints.py): frames at Q and Q' of every closure, B = −Jᵀ
with J the differences of their frame Jacobians (LOCAL_WORLD_ALIGNED) in the Q' axes and the rows
of each kind, and τ + BΣ = rnea − JᵀΣ (rnea + Jᵀλ with λ = −Σ, the force the end link exerts on
what it closes onto), also through external forces on the end links.
"""

from __future__ import annotations

import functools
import json
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from calcgraph.cli import main
from calcgraph.compiler.errors import InputError
from calcgraph.compiler.evaluate import model_arrays
from calcgraph.compiler.forms import form_model
from calcgraph.compiler.loading import load_mechanism
from calcgraph.compiler.mechanism import BASE, WORLD, loop_chain, shared_joints
from constraints import ConstraintReference, random_closures, random_state

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
SOLO = EXAMPLES / "robots" / "solo12.urdf"
SOLO_CONTACTS = EXAMPLES / "robots" / "solo12_contacts.toml"


def example(name: str):
    if name == "solo12":
        return load_mechanism(SOLO, "floating", SOLO_CONTACTS)
    return load_mechanism(EXAMPLES / f"{name}.toml")


EXAMPLE_NAMES = ["five_bar", "delta_robot", "locomotion_8dof", "locomotion_8dof_contacts", "solo12"]

# (seed, joints, loops, contacts, floating): 1-4 loops on fixed and floating trees with prismatic joints
RANDOM = [(1, 8, 1, 0, False), (3, 9, 2, 1, False), (2, 10, 3, 1, False), (8, 11, 4, 0, False),
          (1, 8, 1, 2, True), (11, 9, 2, 2, True), (9, 10, 3, 1, True), (6, 10, 4, 0, True), (7, 7, 0, 3, True)]


IDS = [f"seed{c[0]}-{c[2]}loops-{c[3]}contacts-{'floating' if c[4] else 'fixed'}" for c in RANDOM]


@functools.lru_cache(maxsize=None)
def random_case(case):
    return random_closures(*case)


def b_of(graph, Q):
    """B at the configurations Q (of a tau graph too: B depends on q alone)."""
    from calcgraph.compiler.evaluate import Evaluator

    only = [c for c in graph.outputs if c.startswith("B_")]
    return model_arrays(graph, Q, evaluator=Evaluator(graph, only=only))["B"]


def relative(a, b) -> float:
    return float(np.abs(a - b).max() / max(1.0, np.abs(b).max()))


def check_against_pinocchio(mech, forms, samples=6, seed=0):
    """B of each form and τ + BΣ of tau equal Pinocchio's at random states, 1e-9 relative."""
    ref = ConstraintReference(mech)
    rng = np.random.default_rng(seed)
    Q, V, A = random_state(mech, rng, samples)
    S = rng.normal(scale=20, size=(samples, mech.reactions))
    J = [ref.jacobian(Q[t]) for t in range(samples)]
    for form in forms:
        g = form_model(mech, form)
        g.verify()
        arr = model_arrays(g, Q, qd=V, qdd=A, sigma=S) if form == "tau" else model_arrays(g, Q)
        assert arr["B"].shape == (samples, mech.nv, mech.reactions)
        for t in range(samples):
            assert relative(arr["B"][t], -J[t].T) < 1e-9, (form, t)
            if form == "tau":
                by_force = ref.rnea_with_reactions(Q[t], V[t], A[t], S[t])
                by_jacobian = ref.rnea(Q[t], V[t], A[t]) - J[t].T @ S[t]
                assert relative(arr["tau"][t], by_force) < 1e-9 and relative(by_force, by_jacobian) < 1e-9


# ----------------------------------------------------------------------------- against Pinocchio

@pytest.mark.parametrize("case", RANDOM, ids=IDS)
def test_random_trees_with_loops_and_contacts_match_pinocchio(case):
    mech = random_case(case)
    check_against_pinocchio(mech, ["tau"] if mech.floating else ["closed", "tau"])


def test_the_random_cases_cover_the_features():
    """Every kind, loops onto the base and onto links, shared revolute joints (whose columns are
    e × (ρ − ρ') while the chain is open), contacts on a link and on a floating base's body."""
    seen = set()
    for case in RANDOM:
        mech = random_case(case)
        assert 1 <= len(mech.loops) <= 4
        for loop in mech.loops:
            seen.add(loop.kind)
            seen.add(("contact", "base" if loop.end == BASE else "link") if loop.contact else
                     ("loop", "floating" if mech.floating else "fixed", "base" if loop.other == BASE else "link"))
            if any(mech.joints[j].revolute for j in shared_joints(mech, loop)):
                seen.add("shared")
            if any(not mech.joints[j].revolute for j, _ in loop_chain(mech, loop)):
                seen.add("prismatic")
    assert {"6d", "3d", "2d", "shared", "prismatic", ("contact", "link"), ("contact", "base"),
            ("loop", "fixed", "link"), ("loop", "fixed", "base"), ("loop", "floating", "link"),
            ("loop", "floating", "base")} <= seen, seen


@pytest.mark.parametrize("name", EXAMPLE_NAMES)
def test_examples_match_pinocchio(name):
    mech = example(name)
    check_against_pinocchio(mech, ["tau"] if mech.floating else ["closed", "tau"], samples=10, seed=3)


@pytest.mark.parametrize("case", [c for c in RANDOM if not c[4]], ids=[i for c, i in zip(RANDOM, IDS) if not c[4]])
def test_closed_and_tau_give_the_same_b(case):
    """The closed form models a fixed base only."""
    mech = random_case(case)
    Q, _, _ = random_state(mech, np.random.default_rng(1), 5)
    np.testing.assert_allclose(model_arrays(form_model(mech, "closed"), Q)["B"],
                               b_of(form_model(mech, "tau"), Q), rtol=0, atol=1e-12)


def test_tau_is_linear_in_sigma_with_b():
    """τ(Σ) − τ(0) = BΣ, B and the wrenches being formed apart (LinkClosures.outputs and .wrenches)."""
    mech = random_closures(11, 9, 2, 2, True)
    g = form_model(mech, "tau")
    Q, V, A = random_state(mech, np.random.default_rng(2), 4)
    S = np.random.default_rng(3).normal(size=(4, mech.reactions))
    with_s = model_arrays(g, Q, qd=V, qdd=A, sigma=S)
    without = model_arrays(g, Q, qd=V, qdd=A, sigma=0 * S)
    np.testing.assert_allclose(with_s["tau"] - without["tau"], np.einsum("nij,nj->ni", with_s["B"], S), atol=1e-10)


def test_solo_contacts_match_pinocchios_own_foot_frames():
    """The constraints file names the URDF's foot links, which fixed joints merge into the lower
    legs: B's columns are −(the foot frames' Jacobians)ᵀ of Pinocchio's own URDF model."""
    from reference import PinocchioUrdfReference

    mech = example("solo12")
    ref = PinocchioUrdfReference(SOLO, mech)
    g = form_model(mech, "tau")
    Q, _, _ = random_state(mech, np.random.default_rng(4), 5)
    B = b_of(g, Q)
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    for t in range(len(Q)):
        pin.computeJointJacobians(ref.model, ref.data, ref._q_to_pin(Q[t]))
        pin.updateFramePlacements(ref.model, ref.data)
        for c, foot in enumerate(("FL_FOOT", "FR_FOOT", "HL_FOOT", "HR_FOOT")):
            Jf = pin.getFrameJacobian(ref.model, ref.data, ref.model.getFrameId(foot), lwa)[:3]
            J = np.zeros((3, mech.nv))
            J[:, ref.perm] = Jf
            np.testing.assert_allclose(B[t][:, 3 * c:3 * c + 3], -J.T, rtol=0, atol=1e-12)


# ------------------------------------------------------------------------------------ the examples

def _close(mech, q, free, iters=20):
    """Newton's method on the closures' gaps (Pinocchio's frames) over the joints ``free``, with
    J = −Bᵀ of the closed form: the configuration where every loop is closed, near ``q``."""
    ref = ConstraintReference(mech)
    g = form_model(mech, "closed")
    q = np.array(q, dtype=float)
    for _ in range(iters):
        gap = []
        for l, loop in enumerate(mech.loops):
            mq, mo = ref.poses(q, l)
            C = mo.rotation.T
            gap.append(np.concatenate([C @ (mq.translation - mo.translation),
                                       C @ pin.log3(mo.rotation.T @ mq.rotation)])[:loop.reactions])
        gap = np.concatenate(gap)
        if np.abs(gap).max() < 1e-13:
            return q, 0.0
        J = -model_arrays(g, q)["B"][0].T
        q[free] -= np.linalg.solve(J[:, free], gap)
    return q, float(np.abs(gap).max())


def test_five_bar_closes_at_its_stated_posture():
    """With the cranks at the stated angles, Newton's method on the passive joints closes the pin
    at the stated angles, with P at (0, 0, 0.4)."""
    mech = example("five_bar")
    assert mech.n == 4 and mech.reactions == 2 and mech.loops[0].kind == "2d"
    assert all(j.axis == (0, 1, 0) for j in mech.joints)
    stated = np.radians([-43.716, 94.917, 43.716, -94.917])
    q, gap = _close(mech, stated + np.radians([0, 5, 0, -5]), free=[1, 3])
    assert gap == 0.0
    np.testing.assert_allclose(np.degrees(q), np.degrees(stated), atol=5e-3)
    tip, _ = ConstraintReference(mech).poses(q)
    np.testing.assert_allclose(tip.translation, [0, 0, 0.4], atol=1e-4)


def test_delta_robot_home_posture_is_closed():
    mech = example("delta_robot")
    assert mech.n == 12 and [lp.kind for lp in mech.loops] == ["3d"] * 3 and mech.reactions == 9
    assert sum(not j.revolute for j in mech.joints) == 3  # the platform's translations
    home = np.array([0, 0, 0] + [0, np.arcsin(0.6), 0] * 3)
    ref = ConstraintReference(mech)
    for l in range(3):
        mq, mo = ref.poses(home, l)
        assert np.abs(mq.translation - mo.translation).max() < 1e-15
    # three degrees of freedom there: the 9 constraints are independent
    J = -model_arrays(form_model(mech, "closed"), home)["B"][0].T
    assert np.linalg.matrix_rank(J) == 9


def test_locomotion_with_two_contacts_is_the_fixed_example_on_a_free_foot():
    fixed, free = example("locomotion_8dof"), example("locomotion_8dof_contacts")
    assert free.floating and free.joints == fixed.joints and free.nv == fixed.n + 6
    assert [(lp.end, lp.kind) for lp in free.loops] == [(BASE, "6d"), (fixed.loops[0].end, "6d")]
    assert free.loops[1].point == fixed.loops[0].point and free.reactions == 12


# ------------------------------------------------------------------------------------ the format

def _joint(name: str, parent: str, axis: str, from_parent: str) -> str:
    return (f'[[joint]]\nname = "{name}"\nparent = "{parent}"\naxis = {axis}\nfrom_parent = {from_parent}\n'
            'to_joint = [0.0, 0.0, -0.1]\nmass = 1.0\ninertia = [0.01, 0.01, 0.01]\n')


SEVERAL = ('name = "several"\nbase = "floating"\n[base_body]\nmass = 2.0\n'
           + _joint("a", "base", "[0.0, 0.0, 1.0]", "[0.1, 0.0, 0.0]")
           + _joint("b", "a", "[0.0, 1.0, 0.0]", "[0.0, 0.0, 0.2]")
           + _joint("c", "b", "[1.0, 0.0, 0.0]", "[0.0, 0.0, 0.2]")
           + _joint("d", "base", "[0.0, 1.0, 0.0]", "[-0.1, 0.0, 0.0]") + """
[[loop]]
end = "c"
closes_on = "d"
end_point = [0.0, 0.0, 0.1]
on_point = [0.0, 0.0, 0.1]
kind = "3d"
[[loop]]
end = "b"
closes_on = "base"
end_point = [0.0, 0.0, 0.1]
on_point = [0.0, 0.0, 0.3]
kind = "2d"
[[contact]]
link = "d"
point = [0.0, 0.0, -0.1]
axes = [[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
[[contact]]
link = "base"
point = [0.0, 0.0, -0.05]
kind = "3d"
""")


def write_file(tmp_path, text, name="m.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_several_loops_and_contacts_load_in_the_order_of_sigma(tmp_path):
    mech = load_mechanism(write_file(tmp_path, SEVERAL))
    assert [(lp.end, lp.other, lp.kind) for lp in mech.loops] == [(2, 3, "3d"), (1, BASE, "2d"),
                                                                  (3, WORLD, "6d"), (BASE, WORLD, "3d")]
    assert mech.closure_names() == ["loop #1", "loop #2", "contact #1", "contact #2"]
    assert mech.reactions == 14 and mech.reaction_offsets() == [0, 3, 5, 11]
    assert mech.loops[2].other_axes[1] == (-1, 0, 0)
    g = form_model(mech, "tau")
    assert g.meta["reactions"] == 14 and [c["columns"] for c in g.meta["closures"]] == [[1, 3], [4, 5], [6, 11], [12, 14]]
    assert g.inputs("sigma") == [f"sigma_{j}" for j in range(1, 15)]
    check_against_pinocchio(mech, ["tau"], samples=4)


def test_one_loop_keeps_its_outputs(tmp_path):
    """Today's one-loop model: B_i_1..6 and the matrices of eq. (8), only for one 6d loop."""
    g = form_model(example("locomotion_8dof"), "closed")
    kinds = {c.split("_")[0] for c in g.outputs} - {"H", "C", "hG"}
    assert kinds == {"B", "Cq", "A", "At", "Bu", "Bt"} and g.meta["reactions"] == 6
    g = form_model(example("delta_robot"), "closed")
    assert {c.split("_")[0] for c in g.outputs} - {"H", "C", "hG"} == {"B"} and "loop" not in g.meta


BAD = [  # (what, edit of SEVERAL, element, key, words)
    ("a loop between a link and itself", ('closes_on = "d"', 'closes_on = "c"'), "loop #1", "closes_on",
     "cannot close onto itself"),
    ("unknown link of a loop", ('closes_on = "d"', 'closes_on = "e"'), "loop #1", "closes_on", "unknown link 'e'"),
    ("unknown link of a contact", ('link = "d"', 'link = "foot"'), "contact #1", "link", "unknown link 'foot'"),
    ("contact on the base of a fixed base", ('base = "floating"\n[base_body]\nmass = 2.0\n', ""), "contact #2",
     "link", "needs a floating base"),
    ("unknown kind", ('kind = "2d"', 'kind = "1d"'), "loop #2", "kind", "expected one of '6d', '3d', '2d'"),
    ("more reactions than the loop's joints", ('kind = "2d"', 'kind = "6d"'), "loop #2", "end",
     "joined by 2 joints; its 6 reactions"),
    ("a point held by two joints", ('kind = "2d"', 'kind = "3d"'), "loop #2", "end",
     "joined by 2 joints; its 3 reactions (kind '3d') need at least 3"),
    ("unknown key in a contact", ('point = [0.0, 0.0, -0.05]', 'point = [0.0, 0.0, -0.05]\nnormal = 1'),
     "contact #2", "normal", "unknown key"),
    ("missing point", ('point = [0.0, 0.0, -0.1]\n', ""), "contact #1", "point", "missing key"),
    ("axes not orthonormal", ("[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]", "[-1.0, 0.0, 0.0], [0.0, 0.5, 1.0]]"),
     "contact #1", "axes", "not orthonormal"),
    ("contact not a table", ('name = "several"', 'name = "several"\ncontact = 3'), None, "contact",
     "expected [[contact]] tables"),
]


@pytest.mark.parametrize("what,edit,element,key,words", BAD, ids=[b[0] for b in BAD])
def test_bad_closure_is_a_clear_error(tmp_path, capsys, what, edit, element, key, words):
    assert edit[0] in SEVERAL, edit[0]
    text = SEVERAL.replace(edit[0], edit[1], 1)
    if key == "contact":  # a top-level key cannot follow the [[contact]] tables
        text = text[:text.index("[[contact]]")]
    p = write_file(tmp_path, text, "bad.toml")
    with pytest.raises(InputError) as info:
        load_mechanism(p)
    assert (info.value.element, info.value.key) == (element, key), str(info.value)
    out = tmp_path / "printout.txt"
    assert main(["print", str(p), "--form", "tau", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert str(p) in err and (element or "") in err and f"key '{key}'" in err and words in err, err
    assert not out.exists()


def test_a_planar_loop_of_kind_3d_is_refused_naming_2d(tmp_path):
    text = (EXAMPLES / "five_bar.toml").read_text().replace('kind = "2d"', 'kind = "3d"')
    with pytest.raises(InputError, match='only 2 of those 3 directions.*a planar loop is kind = "2d"') as info:
        load_mechanism(write_file(tmp_path, text))
    assert (info.value.element, info.value.key) == ("loop #1", "kind")


def test_a_fixed_base_refuses_a_contact_on_the_base(tmp_path, capsys):
    p = write_file(tmp_path, SEVERAL)
    assert main(["eval", str(p), "--base", "fixed", "--q=0,0,0,0"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "contact #2" in err and "needs a floating base" in err


# ------------------------------------------------------------------------- eval, --sigma, the code

def test_eval_prints_b_and_takes_sigma_of_its_length(capsys):
    mech = example("solo12")
    q = [0.1, -0.2, 0.3, 0.0, 0.0, 0.0, 1.0] + [0.1, 0.7, -1.4, -0.1, 0.7, -1.4, 0.1, -0.7, 1.4, -0.1, -0.7, 1.4]
    v = [0.2] * 18
    sigma = [0.5 * k for k in range(12)]
    csv = lambda x: ",".join(map(str, x))  # noqa: E731
    args = ["eval", str(SOLO), "--base", "floating", "--constraints", str(SOLO_CONTACTS), "--form", "tau",
            "--pipeline", "zero-one", f"--q={csv(q)}", f"--qd={csv(v)}", f"--qdd={csv(v)}", "--json"]
    assert main(args + [f"--sigma={csv(sigma[:6])}"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("calcgraph: error: --sigma") and "expected 12" in err
    assert main(args + [f"--sigma={csv(sigma)}"]) == 0
    doc = json.loads(capsys.readouterr().out)
    B, tau = np.array(doc["B"]), np.array(doc["tau"])
    assert B.shape == (18, 12)
    ref = ConstraintReference(mech)
    J = ref.jacobian(np.array(q))
    np.testing.assert_allclose(B, -J.T, atol=1e-12)
    np.testing.assert_allclose(tau, ref.rnea(np.array(q), np.array(v), np.array(v)) - J.T @ sigma, atol=1e-9)


def test_eval_of_the_closed_form_prints_b_of_every_loop(capsys):
    q = [0.1, 0.0, -0.1, 0.2, 0.6, 0.0, -0.1, 0.5, 0.1, 0.0, 0.7, 0.0]
    assert main(["eval", str(EXAMPLES / "delta_robot.toml"), "--q=" + ",".join(map(str, q)), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert np.array(doc["B"]).shape == (12, 9) and "A" not in doc
    np.testing.assert_allclose(np.array(doc["B"]), -ConstraintReference(example("delta_robot")).jacobian(np.array(q)).T,
                               atol=1e-12)


def test_emitted_code_fills_b_of_every_closure(tmp_path):
    """NAME_closure(q, B) fills nv × r in C, Python and NumPy: the quadruped on four contacts."""
    from calcgraph.api import build
    from calcgraph.emit import emit_files, plan, without_reaction
    from test_backends import compile_c, import_target

    mech = example("solo12")
    graph = without_reaction(build(mech, "zero-one", form="tau").graph)
    files = emit_files(plan([graph], ["closure"]), ["python", "c", "numpy"])
    where = tmp_path / "solo"
    py = import_target({k: v for k, v in files.items() if k.endswith(".py") and "batch" not in k}, where)
    Q, _, _ = random_state(mech, np.random.default_rng(6), 4)
    B = b_of(graph, Q)
    for t in range(len(Q)):
        np.testing.assert_allclose(np.array(py.closure(Q[t])), B[t], rtol=0, atol=1e-12)
    header = next(v for k, v in files.items() if k.endswith(".h"))
    assert "_closure(const double *q, double *B)" in header and "#define SOLO_NSIGMA 12" in header
    assert "B[i*12+j]" in header
    lib = compile_c({k: v for k, v in files.items() if k.endswith((".c", ".h"))}, where)
    import ctypes

    fn = getattr(lib, f"{graph.name.replace('-', '_')}_closure")
    out = np.zeros(mech.nv * mech.reactions)
    fn(Q[0].ctypes.data_as(ctypes.POINTER(ctypes.c_double)), out.ctypes.data_as(ctypes.POINTER(ctypes.c_double)))
    np.testing.assert_allclose(out.reshape(mech.nv, mech.reactions), B[0], rtol=0, atol=1e-12)


# ------------------------------------------------------------------------ a URDF's constraints file

def test_constraints_file_gives_a_urdf_its_contacts_and_converts(tmp_path):
    """convert writes the closures as [[contact]] tables that load back to the same mechanism."""
    from calcgraph.convert import convert_text

    mech = example("solo12")
    assert [lp.kind for lp in mech.loops] == ["3d"] * 4 and all(lp.contact for lp in mech.loops)
    text = convert_text(SOLO, base="floating", constraints=SOLO_CONTACTS)
    assert text.count("[[contact]]") == 4
    back = load_mechanism(write_file(tmp_path, text))
    assert [j.name for j in back.joints] == [j.name for j in mech.joints] and len(back.loops) == 4
    for a, b in zip(back.loops, mech.loops):  # numbers that do not terminate: 40 digits
        assert (a.end, a.other, a.kind, a.other_axes) == (b.end, b.other, b.kind, b.other_axes)
        assert max(abs(x - y) for x, y in zip(a.point, b.point)) < 1e-35
    Q, _, _ = random_state(mech, np.random.default_rng(8), 3)
    np.testing.assert_allclose(b_of(form_model(back, "tau"), Q), b_of(form_model(mech, "tau"), Q), rtol=0, atol=1e-14)


BAD_CONSTRAINTS = [
    ("a frame that does not exist", '[[contact]]\nlink = "FL_TOE"\npoint = [0.0, 0.0, 0.0]\n', "floating",
     "contact #1: key 'link'", "unknown link 'FL_TOE'"),
    ("joint names are not links", '[[contact]]\nlink = "FL_KFE"\npoint = [0.0, 0.0, 0.0]\n', "floating",
     "contact #1: key 'link'", "unknown link 'FL_KFE'"),
    ("a contact on the fixed base", '[[contact]]\nlink = "base_link"\npoint = [0.0, 0.0, 0.0]\n', None,
     "contact #1: key 'link'", "needs a floating base"),
    ("another table", '[joint]\nname = "x"\n', "floating", "key 'joint'", "holds contact, loop tables"),
    ("nothing", '', "floating", "constraints.toml", "no [[loop]] or [[contact]] table"),
    ("a loop of a foot onto its own leg", '[[loop]]\nend = "FL_FOOT"\ncloses_on = "FL_LOWER_LEG"\n'
     'end_point = [0.0, 0.0, 0.0]\non_point = [0.0, 0.0, 0.0]\n', "floating", "loop #1: key 'closes_on'",
     "cannot close onto itself"),
]


@pytest.mark.parametrize("what,text,base,where,words", BAD_CONSTRAINTS, ids=[b[0] for b in BAD_CONSTRAINTS])
def test_bad_constraints_file(tmp_path, capsys, what, text, base, where, words):
    p = write_file(tmp_path, text, "constraints.toml")
    args = ["print", str(SOLO), "--constraints", str(p), "--form", "tau", "-o", str(tmp_path / "out.txt")]
    assert main(args + (["--base", base] if base else [])) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert str(p) in err and where in err and words in err, err
    assert not (tmp_path / "out.txt").exists()


def test_constraints_apply_to_a_urdf_only(tmp_path, capsys):
    assert main(["print", str(EXAMPLES / "five_bar.toml"), "--constraints", str(SOLO_CONTACTS)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("calcgraph: error: --constraints") and "a constraints file is for a URDF" in err
    assert main(["print", str(SOLO), "--constraints", str(tmp_path / "none.toml")]) == 2
    assert "no such file" in capsys.readouterr().err
    db = tmp_path / "m.db"
    assert main(["build", str(EXAMPLES / "five_bar.toml"), "--save", str(db)]) == 0
    capsys.readouterr()
    assert main(["eval", str(db), "--constraints", str(SOLO_CONTACTS), "--q=0,0,0,0"]) == 2
    assert "--constraints applies to a URDF" in capsys.readouterr().err


# ------------------------------------------------- the acceleration constraint (constrained FD's parts)

def bias_graph(mech):
    """J̇q̇ of every closure (LinkClosures.bias over Newton-Euler's forward recursion at q̈ = 0
    without gravity): what the constrained forward dynamics adds to B."""
    from calcgraph.compiler.forms.closing import LinkClosures
    from calcgraph.compiler.forms.links import LinkFrames
    from calcgraph.compiler.forms.tau import Rnea

    lf = LinkFrames(mech, velocity=True)
    motion = Rnea(lf, acceleration=False, gravity=False)
    motion.forward()
    outputs = LinkClosures(lf).bias(motion)
    graph = lf.run_outputs(outputs)
    graph.verify()
    return graph, outputs


@pytest.mark.parametrize("which", [*IDS, *EXAMPLE_NAMES])
def test_bias_is_the_rate_of_the_jacobian(which):
    """J̇q̇ = d/dt(J) q̇ at any velocity, against Pinocchio's frame velocities and classical
    accelerations (tests/constraints.py's bias)."""
    from calcgraph.compiler.evaluate import Evaluator

    mech = random_case(RANDOM[IDS.index(which)]) if which in IDS else example(which)
    graph, outputs = bias_graph(mech)
    ref = ConstraintReference(mech)
    Q, V, _ = random_state(mech, np.random.default_rng(5), 4)
    values = Evaluator(graph).outputs_at(Q, qd=V)
    for t in range(len(Q)):
        assert relative(np.array([values[c][t] for c in outputs]), ref.bias(Q[t], V[t])) < 1e-9


def pinocchio_constraints(ref: ConstraintReference):
    """Pinocchio's own constraint models of the mechanism's 3d closures (CONTACT_3D between the
    frames of Q and Q', LOCAL_WORLD_ALIGNED), their data, initialised for constraintDynamics."""
    models = pin.StdVec_RigidConstraintModel()
    for loop, (fq, fo) in zip(ref.mech.loops, ref.frames):
        assert loop.kind == "3d"
        a, b = ref.model.frames[fq], ref.model.frames[fo]
        models.append(pin.RigidConstraintModel(pin.ContactType.CONTACT_3D, ref.model, a.parentJoint, a.placement,
                                               b.parentJoint, b.placement, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED))
    datas = pin.StdVec_RigidConstraintData()
    for m in models:
        datas.append(m.createData())
    pin.initConstraintDynamics(ref.model, ref.data, models, datas)
    return models, datas


@pytest.mark.parametrize("name", ["solo12", "delta_robot", "five_bar", "locomotion_8dof_contacts"])
def test_constrained_dynamics_from_calcgraphs_parts_is_pinocchios(name):
    """H (inertia), h = τ at q̈ = 0 (tau), B and J̇q̇: the KKT solve [[H, B], [−Bᵀ, 0]] [q̈; Σ] =
    [τ − h; −J̇q̇] gives Pinocchio's q̈ and Σ (its crba, nonLinearEffects and frame Jacobians), and,
    for 3d closures at velocities that keep them (Jq̇ = 0), its constraintDynamics with CONTACT_3D
    in LOCAL_WORLD_ALIGNED, whose λ is Σ, the force on the end link. (Pinocchio's 6D constraint is
    the relative twist at the first frame, which is calcgraph's J only where the frames meet.)"""
    from calcgraph.compiler.evaluate import Evaluator

    mech = example(name)
    tau_graph, H_graph = form_model(mech, "tau"), form_model(mech, "inertia")
    bias, outputs = bias_graph(mech)
    ref = ConstraintReference(mech)
    pinocchio = pinocchio_constraints(ref) if all(lp.kind == "3d" for lp in mech.loops) else None
    rng = np.random.default_rng(9)
    Q, V, _ = random_state(mech, rng, 4)
    T = rng.normal(scale=5, size=V.shape)
    r = mech.reactions
    B = b_of(tau_graph, Q)
    for t in range(len(Q)):  # velocities that keep the closures
        J = -B[t].T
        V[t] -= np.linalg.pinv(J) @ (J @ V[t])
    h = model_arrays(tau_graph, Q, qd=V, qdd=0 * V, sigma=np.zeros((len(Q), r)))["tau"]
    H = model_arrays(H_graph, Q)["H"]
    values = Evaluator(bias).outputs_at(Q, qd=V)
    b = np.stack([values[c] for c in outputs], axis=1)
    for t in range(len(Q)):
        q, v, tau = Q[t], V[t], T[t]
        x = np.linalg.solve(np.block([[H[t], B[t]], [-B[t].T, np.zeros((r, r))]]), np.concatenate([tau - h[t], -b[t]]))
        qdd, sigma = x[:mech.nv], x[mech.nv:]
        qdd_ref, sigma_ref = ref.constrained(q, v, tau)
        assert relative(qdd, qdd_ref) < 1e-9 and relative(sigma, sigma_ref) < 1e-9
        if pinocchio is not None:
            models, datas = pinocchio
            a = pin.constraintDynamics(ref.model, ref.data, ref._q_to_pin(q), ref._to_pin(v), ref._to_pin(tau),
                                       models, datas)
            assert relative(qdd, ref._to_file_vec(a)) < 1e-9
            assert relative(sigma, np.concatenate([d.contact_force.linear for d in datas])) < 1e-9
