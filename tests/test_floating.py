"""Floating-base mechanisms (issue 21): Pinocchio's free-flyer conventions, every form that models
one checked against ``pinocchio.buildModelFromUrdf(path, pin.JointModelFreeFlyer())`` (or the same
mechanism built joint by joint) at random states, against the fixed-base model with the base held
still, and the bad inputs."""

from __future__ import annotations

import json
import math
import warnings
from fractions import Fraction
from pathlib import Path

import attrs
import numpy as np
import pinocchio as pin
import pytest

from calcgraph.cli import main
from calcgraph.compiler.errors import InputError, InputWarning
from calcgraph.compiler.evaluate import model_arrays
from calcgraph.compiler.forms import FORMS, form_model
from calcgraph.compiler.identification import combinations_on, grouping_rules, numerical_base
from calcgraph.compiler.loading import load_mechanism
from calcgraph.compiler.mechanism import BaseBody, Mechanism
from calcgraph.compiler.random_mechanisms import random_mechanism
from calcgraph.compiler.standard import standard_parameters
from calcgraph.passes.zero_one import ZeroOne
from reference import PinocchioReference, PinocchioUrdfReference
from test_real_robots import FIXTURES, _installed

FLOATING_FORMS = ("tau", "inertia", "gravity", "coriolis", "regressor")


def random_floating(seed: int, n: int, **kw) -> Mechanism:
    """A random tree (prismatic joints, rotated frames) on a floating base with a random body."""
    mech = random_mechanism(seed, n, **kw)
    rng = np.random.default_rng(seed)
    a, b, c = sorted(rng.uniform(0.05, 0.5, 3))
    body = BaseBody(Fraction(str(round(rng.uniform(1, 5), 3))),
                    tuple(Fraction(str(round(x, 3))) for x in rng.uniform(-0.2, 0.2, 3)),
                    ((Fraction(str(round(a + b, 3))), 0, 0), (0, Fraction(str(round(b + c, 3))), 0),
                     (0, 0, Fraction(str(round(a + c, 3))))))
    return attrs.evolve(mech, base=body)


def urdf(path_of):
    def make():
        path = path_of()
        with warnings.catch_warnings():  # mimic joints, placeholder inertias: tested elsewhere
            warnings.simplefilter("ignore", InputWarning)
            mech = load_mechanism(path, base="floating")
        return mech, PinocchioUrdfReference(path, mech)
    return make


def built(seed, n, **kw):
    def make():
        mech = random_floating(seed, n, **kw)
        return mech, PinocchioReference(mech)
    return make


ERD = {"hyq": "hyq_description/robots/hyq_no_sensors.urdf", "talos": "talos_data/robots/talos_full_v2.urdf",
       "g1": "g1_description/urdf/g1_29dof_rev_1_0.urdf", "icub": "icub_description/robots/icub.urdf",
       "romeo": "romeo_description/urdf/romeo.urdf", "solo12_erd": "solo_description/robots/solo12.urdf"}
ROBOTS = {"solo12": urdf(lambda: FIXTURES / "solo12.urdf"), "anymal_b": urdf(lambda: FIXTURES / "anymal_b.urdf"),
          "anymal_c": urdf(lambda: FIXTURES / "anymal_c.urdf"),
          **{name: urdf(lambda rel=rel: _installed(rel)) for name, rel in ERD.items()},
          "tree": built(31, 6, tree=True, prismatic=0.4, rotated=True),
          "chain": built(32, 4, prismatic=0.5, rotated=True),
          "tree-wide": built(33, 9, tree=True, prismatic=0.3, rotated=True)}
SMALL = ("solo12", "anymal_b", "tree", "chain", "tree-wide")
"""The robots whose Coriolis matrix and regressor are checked too (the others' are large)."""


def states(mech: Mechanism, samples: int, seed: int = 5):
    """Random (q, v, a): a random position and unit quaternion, joint coordinates, velocities and
    accelerations (Pinocchio's free-flyer layout)."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(-1.5, 1.5, (samples, mech.nq))
    quat = rng.normal(size=(samples, 4))
    q[:, 3:7] = quat / np.linalg.norm(quat, axis=1, keepdims=True)
    return q, rng.normal(0, 1.5, (samples, mech.nv)), rng.normal(0, 1.5, (samples, mech.nv))


def close(ours, theirs, what):
    scale = max(1.0, float(np.max(np.abs(theirs))))
    err = float(np.max(np.abs(np.asarray(ours) - np.asarray(theirs)))) / scale
    assert err <= 1e-9, f"{what}: relative error {err:.3g}"


@pytest.mark.parametrize("robot", sorted(ROBOTS))
def test_floating_forms_match_pinocchio(robot):
    """τ (rnea), H (crba), h^G (computeGeneralizedGravity) at random states; and on the small
    robots c (nonLinearEffects − h^G), the Coriolis matrix (computeCoriolisMatrix) and the
    regressor (computeJointTorqueRegressor)."""
    mech, ref = ROBOTS[robot]()
    assert mech.floating and (mech.nq, mech.nv) == (ref.model.nq, ref.model.nv) == (mech.n + 7, mech.n + 6)
    Q, V, A = states(mech, 3)
    forms = FLOATING_FORMS if robot in SMALL else ("tau", "inertia", "gravity")
    for form in forms:
        graph = form_model(mech, form)
        assert (graph.nq, graph.nv) == (mech.nq, mech.nv)
        arr = model_arrays(graph, Q, qd=V, qdd=A)
        for t in range(len(Q)):
            q, v, a = Q[t], V[t], A[t]
            if form == "tau":
                close(arr["tau"][t], ref.rnea(q, v, a), f"{robot} tau")
            elif form == "inertia":
                close(arr["H"][t], ref.H(q), f"{robot} H")
            elif form == "gravity":
                close(arr["hG"][t], ref.hG(q), f"{robot} hG")
            elif form == "coriolis":
                close(arr["c"][t], ref.nle(q, v) - ref.hG(q), f"{robot} c")
                close(arr["Cmat"][t], ref.coriolis_matrix(q, v), f"{robot} Cmat")
            else:
                close(arr["Y"][t], ref.torque_regressor(q, v, a), f"{robot} Y")


@pytest.mark.parametrize("robot", ["solo12", "tree"])
def test_held_still_the_floating_model_is_the_fixed_one(robot):
    """With the base at rest (v_base = a_base = 0, identity orientation), the joints' torques, H's
    joint block, h^G's joint rows and the Coriolis matrix's joint block are the fixed-base
    model's; the base's rows of τ are the wrench that holds the base still."""
    mech, ref = ROBOTS[robot]()
    fixed = attrs.evolve(mech, base=None)
    Q, V, A = states(mech, 3)
    Q[:, 3:7] = [0, 0, 0, 1]
    V[:, :6] = 0
    A[:, :6] = 0
    j = slice(6, None)
    for form, key in (("tau", "tau"), ("inertia", "H"), ("gravity", "hG"), ("coriolis", "Cmat")):
        ours = model_arrays(form_model(mech, form), Q, qd=V, qdd=A)[key]
        theirs = model_arrays(form_model(fixed, form), Q[:, 7:], qd=V[:, 6:], qdd=A[:, 6:])[key]
        close(ours[(slice(None), j, j)] if ours.ndim == 3 else ours[:, j], theirs, f"{robot} {form}")
    tau = model_arrays(form_model(mech, "tau"), Q, qd=V, qdd=A)["tau"]
    for t in range(len(Q)):
        close(tau[t, :6], ref.rnea(Q[t], V[t], A[t])[:6], f"{robot} base wrench")


def test_coriolis_matrix_satisfies_hdot():
    """Ḣ = Cmat + Cmatᵀ along the free-flyer's motion (q ⊕ v·dt by pin.integrate): the property
    that makes the base's columns Pinocchio's, not the polarisation of c."""
    mech, ref = ROBOTS["tree"]()
    Q, V, _ = states(mech, 2)
    H, Cm = form_model(mech, "inertia"), form_model(mech, "coriolis")
    for t in range(2):
        q, v = Q[t], V[t]
        qp = ref._q_to_pin(q)
        eps = 1e-6
        hi = pin.integrate(ref.model, qp, ref._to_pin(v) * eps)
        lo = pin.integrate(ref.model, qp, -ref._to_pin(v) * eps)
        back = np.argsort(ref.qperm)
        Hd = (model_arrays(H, hi[back][None])["H"][0] - model_arrays(H, lo[back][None])["H"][0]) / (2 * eps)
        C = model_arrays(Cm, q[None], qd=v[None])["Cmat"][0]
        assert np.max(np.abs(Hd - C - C.T)) < 1e-5


@pytest.mark.parametrize("robot", ["solo12", "tree"])
def test_floating_base_parameters(robot):
    """The grouping rules of a floating base (its body free, every link regrouping into its
    parent, no restricted motion) give the numerical base: the same columns, the same exact
    combinations; Y θ = τ with the base's ten parameters first."""
    mech, ref = ROBOTS[robot]()
    graph = form_model(mech, "regressor")
    ZeroOne().run(graph)
    rules = grouping_rules(mech)
    numeric = numerical_base(graph, 40, 0)
    assert len(rules.columns) == len(numeric.base.columns)
    assert combinations_on(numeric.samples, rules.columns, rules.standard, "check").same_as(rules)
    assert rules.standard[:10] == ("m_0", "mx_0", "my_0", "mz_0", "Ixx_0", "Ixy_0", "Iyy_0", "Ixz_0", "Iyz_0", "Izz_0")
    assert set(range(10)) <= set(rules.columns)  # a free body's ten parameters all act
    Q, V, A = states(mech, 2)
    Y = model_arrays(graph, Q, qd=V, qdd=A)["Y"]
    theta = np.array([float(x) for x in standard_parameters(mech)])
    for t in range(2):
        close(Y[t] @ theta, ref.rnea(Q[t], V[t], A[t]), f"{robot} Y theta")


def test_forms_without_a_floating_base_refuse_it():
    mech = load_mechanism(FIXTURES / "solo12.urdf", base="floating")
    for name, form in FORMS.items():
        if not form.floating:
            with pytest.raises(InputError, match=f"the form '{name}' does not model a floating base"):
                form_model(mech, name)
    assert {n for n, f in FORMS.items() if f.floating} >= set(FLOATING_FORMS)


def test_toml_floating_base(tmp_path):
    """``base = "floating"`` and ``[base_body]`` in a mechanism file, converted from the URDF and
    read back: the same model."""
    out = tmp_path / "solo.toml"
    assert main(["convert", str(FIXTURES / "solo12.urdf"), "--base", "floating", "-o", str(out)]) == 0
    text = out.read_text()
    assert 'base = "floating"' in text and "[base_body]" in text
    toml = load_mechanism(out)
    mech, ref = ROBOTS["solo12"]()
    assert toml.floating and toml.base == mech.base
    Q, V, A = states(mech, 2)
    arr = model_arrays(form_model(toml, "tau"), Q, qd=V, qdd=A)["tau"]
    for t in range(2):
        close(arr[t], ref.rnea(Q[t], V[t], A[t]), "TOML solo tau")
    assert not load_mechanism(out, base="fixed").floating  # --base overrides the file


def test_cli_eval_floating(capsys):
    mech, ref = ROBOTS["solo12"]()
    Q, V, A = states(mech, 1)
    fmt = lambda x: ",".join(repr(float(v)) for v in x)  # noqa: E731
    rc = main(["eval", str(FIXTURES / "solo12.urdf"), "--base", "floating", "--form", "tau",
               f"--q={fmt(Q[0])}", f"--qd={fmt(V[0])}", f"--qdd={fmt(A[0])}", "--json"])
    assert rc == 0
    close(json.loads(capsys.readouterr().out)["tau"], ref.rnea(Q[0], V[0], A[0]), "eval tau")


BAD = [
    (["build", "{solo}", "--base", "wobbly"], "invalid choice: 'wobbly'"),
    (["build", "{solo}", "--base", "floating", "--form", "closed"], "does not model a floating base"),
    (["build", "{solo}", "--base", "floating", "--form", "closed-links"], "does not model a floating base"),
    (["eval", "{solo}", "--base", "floating", "--form", "gravity", "--q=" + ",".join(["0"] * 19)],
     "the quaternion q_4..q_7 is 0"),
    (["eval", "{solo}", "--base", "floating", "--form", "gravity", "--q=" + ",".join(["0"] * 12)],
     "expected 19 comma-separated numbers"),
    (["eval", "{solo}", "--base", "floating", "--form", "tau", "--q=" + ",".join(["0"] * 6 + ["1"] + ["0"] * 12),
      "--qd=" + ",".join(["0"] * 12), "--qdd=" + ",".join(["0"] * 18)], "expected 18 comma-separated numbers"),
]


def run(argv: list[str]) -> int:
    """``calcgraph ARGV``'s exit status, argparse's own refusals included."""
    try:
        return main(argv)
    except SystemExit as exc:
        return int(exc.code)


@pytest.mark.parametrize("argv, message", BAD, ids=[str(i) for i in range(len(BAD))])
def test_bad_floating_input(argv, message, capsys):
    argv = [a.replace("{solo}", str(FIXTURES / "solo12.urdf")) for a in argv]
    assert run(argv) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and err.count("\n") == 1


def test_bad_base_in_files(tmp_path, capsys):
    paper = (Path(__file__).resolve().parent.parent / "examples" / "paper_6dof.toml").read_text()
    cases = {'base = "wobbly"\n': "key 'base': expected 'fixed' or 'floating'",
             "[base_body]\nmass = 1\n": "a [base_body] table needs base = \"floating\"",
             'base = "floating"\n[base_body]\nmass = -1\n': "base_body: key 'mass': mass must not be negative",
             'base = "floating"\n[base_body]\ncolour = 1\n': "base_body: key 'colour': unknown key"}
    for head, message in cases.items():
        f = tmp_path / "m.toml"
        body = paper.split("[[joint]]", 1)
        f.write_text(body[0] + head + "\n[[joint]]" + body[1])
        assert main(["build", str(f)]) == 2
        err = capsys.readouterr().err
        assert message in err and err.count("\n") == 1, err
    db = tmp_path / "m.db"
    assert main(["build", str(FIXTURES / "solo12.urdf"), "--form", "tau", "--save", str(db)]) == 0
    capsys.readouterr()
    assert main(["eval", str(db), "--base", "floating", "--q=" + ",".join(["0"] * 12)]) == 2
    assert "--base applies to a mechanism file" in capsys.readouterr().err
    urdf = tmp_path / "world.urdf"
    urdf.write_text((FIXTURES / "solo12.urdf").read_text().replace(
        '<link name="base_link">', '<link name="world"/><joint name="float" type="floating"><parent '
        'link="world"/><child link="base_link"/></joint><link name="base_link">', 1))
    assert main(["build", str(urdf), "--base", "floating", "--form", "tau"]) == 2
    assert "a floating joint is not supported" in capsys.readouterr().err


def test_a_quaternion_that_is_not_unit_is_used_as_written():
    """Like Pinocchio (Eigen's toRotationMatrix), the rotation is R = 1 + 2w[v]× + 2[v]×² of the
    quaternion as given: a scaled quaternion gives another gravity, not a normalised one."""
    mech, ref = ROBOTS["chain"]()
    Q, V, A = states(mech, 1)
    graph = form_model(mech, "gravity")
    scaled = Q.copy()
    scaled[:, 3:7] *= 2.0
    x, y, z, w = scaled[0, 3:7]
    ours = model_arrays(graph, scaled)["hG"][0]
    theirs = ref.hG(scaled[0])  # Pinocchio uses the quaternion as given too
    close(ours, theirs, "scaled quaternion")
    assert not np.allclose(ours, model_arrays(graph, Q)["hG"][0])
    assert math.isclose(x * x + y * y + z * z + w * w, 4.0)


def test_floating_default_pipeline():
    """The recursive forms but tau default to the ``floating`` pipeline on a floating base; its
    models match Pinocchio and cost no more than ``recursive``'s."""
    from calcgraph.api import build

    mech, ref = ROBOTS["chain"]()
    Q, V, A = states(mech, 2)
    for form, key in (("inertia", "H"), ("gravity", "hG"), ("tau", "tau")):
        result = build(mech, form=form)
        assert (str(result.pipeline) == str(build(mech, "floating", form=form).pipeline)) == (form != "tau")
        assert result.report.final.mult <= build(mech, "recursive", form=form).report.final.mult
        arr = model_arrays(result.graph, Q, qd=V, qdd=A)[key]
        for t in range(2):
            theirs = {"H": ref.H, "hG": ref.hG}[key](Q[t]) if key != "tau" else ref.rnea(Q[t], V[t], A[t])
            close(arr[t], theirs, f"{form} under its default pipeline")


def test_floating_default_pipeline_of_a_file_given_floating_on_the_command_line(tmp_path):
    """A URDF is fixed until ``--base floating`` makes it floating: the default pipeline follows the
    base given, not the file's (it was chosen before the file was read, and was recursive's)."""
    from calcgraph.api import build

    urdf = FIXTURES / "solo12.urdf"
    floating = build(urdf, form="inertia", base="floating")
    assert str(floating.pipeline) == str(build(urdf, "floating", form="inertia", base="floating").pipeline)
    assert str(build(urdf, form="inertia").pipeline) == str(build(urdf, "recursive", form="inertia").pipeline)
