"""The constrained forward dynamics of loops and contacts (issue 24, the form ``fd-constrained``):
q̈ and Σ together against a direct KKT solve from Pinocchio's crba, nonLinearEffects and frame
Jacobians (tests/constraints.py), against Pinocchio's constraintDynamics where its conventions
match, against the project's own inverse forms, across the fixed- and the floating-base locomotion
mechanism, in code, and the bad inputs."""

from __future__ import annotations

import ctypes
import json

import numpy as np
import pinocchio as pin
import pytest

from calcgraph.api import build
from calcgraph.cli import main
from calcgraph.compiler.errors import InputError
from calcgraph.compiler.evaluate import Evaluator, model_arrays
from calcgraph.compiler.forms import form_model
from calcgraph.compiler.loading import load_mechanism
from constraints import ConstraintReference, random_closures, random_state
from test_loops import EXAMPLES, b_of, bias_graph, example, pinocchio_constraints, relative, write_file

# (seed, joints, loops, contacts, floating), closures independent together: 1-4 loops, fixed and floating
RANDOM = [(1, 8, 1, 0, False), (3, 9, 2, 1, False), (8, 11, 4, 0, False), (1, 8, 1, 2, True),
          (11, 9, 2, 2, True), (6, 10, 4, 0, True), (7, 7, 0, 3, True)]
NAMES = ["five_bar", "delta_robot", "locomotion_8dof", "locomotion_8dof_contacts", "solo12"]


def mechanism(which):
    return example(which) if isinstance(which, str) else random_closures(*which, independent=True)


def consistent(mech, Q, V):
    """The velocities V projected onto the closures' null space at Q (J q̇ = 0)."""
    B = b_of(form_model(mech, "tau"), Q)
    out = V.copy()
    for t in range(len(Q)):
        J = -B[t].T
        out[t] -= np.linalg.pinv(J) @ (J @ V[t])
    return out


@pytest.mark.parametrize("which", NAMES + RANDOM, ids=NAMES + [f"seed{c[0]}-{c[2]}loops-{c[3]}contacts-"
                                                            f"{'floating' if c[4] else 'fixed'}" for c in RANDOM])
def test_qdd_and_sigma_are_the_kkt_solution(which):
    """At random states (any q̇: J̇q̇ is the rate of J along q̇), 1e-9 relative."""
    mech = mechanism(which)
    graph = form_model(mech, "fd-constrained")
    graph.verify()
    ref = ConstraintReference(mech)
    rng = np.random.default_rng(2)
    Q, V, _ = random_state(mech, rng, 5)
    T = rng.normal(scale=5, size=V.shape)
    arr = model_arrays(graph, Q, qd=V, tau=T)
    assert arr["qdd"].shape == (5, mech.nv) and arr["sigma"].shape == (5, mech.reactions)
    for t in range(len(Q)):
        qdd, sigma = ref.constrained(Q[t], V[t], T[t])
        assert relative(arr["qdd"][t], qdd) < 1e-9 and relative(arr["sigma"][t], sigma) < 1e-9, t


@pytest.mark.parametrize("name", ["delta_robot", "solo12"])
def test_qdd_and_sigma_are_pinocchios_constraint_dynamics(name):
    """Pinocchio's constraintDynamics (CONTACT_3D between the two frames, LOCAL_WORLD_ALIGNED) at
    velocities that keep the closures: its q̈, and its λ is Σ."""
    mech = example(name)
    graph = form_model(mech, "fd-constrained")
    ref = ConstraintReference(mech)
    models, datas = pinocchio_constraints(ref)
    rng = np.random.default_rng(4)
    Q, V, _ = random_state(mech, rng, 4)
    V = consistent(mech, Q, V)
    T = rng.normal(scale=5, size=V.shape)
    arr = model_arrays(graph, Q, qd=V, tau=T)
    for t in range(len(Q)):
        a = pin.constraintDynamics(ref.model, ref.data, ref._q_to_pin(Q[t]), ref._to_pin(V[t]),
                                   ref._to_pin(T[t]), models, datas)
        assert relative(arr["qdd"][t], ref._to_file_vec(a)) < 1e-9
        assert relative(arr["sigma"][t], np.concatenate([d.contact_force.linear for d in datas])) < 1e-9


def test_qdd_and_sigma_satisfy_the_inverse_forms():
    """τ of the form tau at (q̈, Σ) is the τ given, and J q̈ + J̇q̇ = 0 with B and J̇q̇ formed apart."""
    mech = random_closures(11, 9, 2, 2, True, independent=True)
    rng = np.random.default_rng(6)
    Q, V, _ = random_state(mech, rng, 4)
    T = rng.normal(scale=5, size=V.shape)
    arr = model_arrays(form_model(mech, "fd-constrained"), Q, qd=V, tau=T)
    tau = model_arrays(form_model(mech, "tau"), Q, qd=V, qdd=arr["qdd"], sigma=arr["sigma"])["tau"]
    np.testing.assert_allclose(tau, T, rtol=0, atol=1e-8)
    graph, outputs = bias_graph(mech)
    values = Evaluator(graph).outputs_at(Q, qd=V)
    bias = np.stack([values[c] for c in outputs], axis=1)
    B = b_of(form_model(mech, "tau"), Q)
    np.testing.assert_allclose(-np.einsum("nij,ni->nj", B, arr["qdd"]) + bias, 0, atol=1e-8)


def test_the_locomotion_mechanism_on_a_free_foot_moves_as_on_a_fixed_one():
    """locomotion_8dof (left foot the fixed base, a 6d loop) and locomotion_8dof_contacts (left foot
    a floating base on a 6d contact): with the left foot at rest where the fixed base is, the same
    τ gives the same joint accelerations and the same reaction on the right foot, and the left
    foot stays at rest."""
    fixed, free = example("locomotion_8dof"), example("locomotion_8dof_contacts")
    rng = np.random.default_rng(3)
    q, tau = rng.uniform(-0.5, 0.5, (3, 8)), rng.normal(scale=20, size=(3, 8))
    v = consistent(fixed, q, rng.normal(size=(3, 8)))
    a = model_arrays(form_model(fixed, "fd-constrained"), q, qd=v, tau=tau)
    zeros = np.zeros((3, 6))
    b = model_arrays(form_model(free, "fd-constrained"), np.hstack([zeros[:, :3], np.tile([0, 0, 0, 1.0], (3, 1)), q]),
                     qd=np.hstack([zeros, v]), tau=np.hstack([zeros, tau]))
    np.testing.assert_allclose(b["qdd"][:, 6:], a["qdd"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(b["qdd"][:, :6], 0, atol=1e-9)
    np.testing.assert_allclose(b["sigma"][:, 6:], a["sigma"], rtol=0, atol=1e-9)


def test_the_reduced_model_equals_the_formed_one():
    mech = example("delta_robot")
    formed = form_model(mech, "fd-constrained")
    reduced = build(mech, None, form="fd-constrained").graph  # its default pipeline, recursive
    reduced.verify()
    rng = np.random.default_rng(7)
    Q, V, _ = random_state(mech, rng, 50)
    T = rng.normal(scale=5, size=V.shape)
    before, after = model_arrays(formed, Q, qd=V, tau=T), model_arrays(reduced, Q, qd=V, tau=T)
    for kind in ("qdd", "sigma"):
        np.testing.assert_allclose(after[kind], before[kind], rtol=1e-9, atol=1e-9 * np.abs(before[kind]).max())


# ------------------------------------------------------------------------------------------ code

def test_code_fills_qdd_and_sigma(tmp_path):
    """NAME_fd_constrained(q, qd, tau, qdd, sigma) in C, Python and NumPy: the evaluator's values."""
    from calcgraph.emit import emit_files, plan
    from test_backends import compile_c, import_target

    mech = example("solo12")
    graph = build(mech, "zero-one", form="fd-constrained").graph
    files = emit_files(plan([graph], ["fd_constrained"]), ["python", "c", "numpy"])
    header = next(v for k, v in files.items() if k.endswith(".h"))
    assert "void solo_fd_constrained(const double *q, const double *qd, const double *tau, double *qdd, " \
           "double *sigma);" in header and "#define SOLO_NSIGMA 12" in header
    rng = np.random.default_rng(8)
    Q, V, _ = random_state(mech, rng, 3)
    T = rng.normal(scale=5, size=V.shape)
    arr = model_arrays(graph, Q, qd=V, tau=T)
    py = import_target({k: v for k, v in files.items() if k == "solo.py"}, tmp_path / "py")
    batch = import_target({k: v for k, v in files.items() if k.endswith(".py") and k != "solo.py"}, tmp_path / "np")
    lib = compile_c({k: v for k, v in files.items() if k.endswith((".c", ".h"))}, tmp_path / "c")
    fn = lib.solo_fd_constrained
    as_ptr = lambda x: x.ctypes.data_as(ctypes.POINTER(ctypes.c_double))  # noqa: E731
    qdd_n, sigma_n = batch.fd_constrained(Q, V, T)
    for t in range(len(Q)):
        qdd, sigma = py.fd_constrained(Q[t], V[t], T[t])
        np.testing.assert_allclose(qdd, arr["qdd"][t], rtol=0, atol=1e-9)
        np.testing.assert_allclose(sigma, arr["sigma"][t], rtol=0, atol=1e-9)
        out_q, out_s = np.zeros(mech.nv), np.zeros(mech.reactions)
        fn(as_ptr(np.ascontiguousarray(Q[t])), as_ptr(np.ascontiguousarray(V[t])), as_ptr(np.ascontiguousarray(T[t])),
           as_ptr(out_q), as_ptr(out_s))
        np.testing.assert_allclose(out_q, arr["qdd"][t], rtol=0, atol=1e-9)
        np.testing.assert_allclose(out_s, arr["sigma"][t], rtol=0, atol=1e-9)
    np.testing.assert_allclose(qdd_n, arr["qdd"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(sigma_n, arr["sigma"], rtol=0, atol=1e-9)


# ------------------------------------------------------------------------------------ bad input

ARM = """name = "arm"
[[joint]]
name = "a"
parent = "base"
axis = [0.0, 1.0, 0.0]
from_parent = [0.0, 0.0, 0.0]
to_joint = [0.0, 0.0, -0.25]
mass = 1.0
inertia = [0.02, 0.02, 0.001]
[[joint]]
name = "b"
axis = [0.0, 1.0, 0.0]
from_parent = [0.0, 0.0, 0.25]
to_joint = [0.0, 0.0, -0.25]
mass = 1.0
inertia = [0.02, 0.02, 0.001]
[[contact]]
link = "b"
point = [0.0, 0.0, 0.25]
axes = [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]]
kind = "2d"
"""
"""A planar two-link arm whose tip is pinned in its plane: singular where the arm is stretched."""


def test_eval_prints_qdd_and_sigma_and_refuses_a_singular_state(tmp_path, capsys):
    p = write_file(tmp_path, ARM)
    args = ["eval", str(p), "--form", "fd-constrained", "--qd=0.1,-0.2", "--tau=1,2", "--json"]
    assert main(args + ["--q=0.3,0.5"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(doc) == {"qdd", "sigma"} and len(doc["sigma"]) == 2
    assert main(args + ["--q=0.3,0"]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.count("\n") == 1
    assert captured.err.startswith("calcgraph: error: --q: contact #1: the closures are redundant at this "
                                   "configuration: the solve for Σ is singular")


def test_closures_redundant_at_every_state_are_refused(tmp_path, capsys):
    """Two contacts that hold the same point: G = BᵀH⁻¹B is singular at every state."""
    p = write_file(tmp_path, ARM + ARM[ARM.index("[[contact]]"):])
    mech = load_mechanism(p)  # each contact on its own is fine
    with pytest.raises(InputError, match="redundant with the other closures' at every state") as info:
        form_model(mech, "fd-constrained")
    assert info.value.element in ("contact #1", "contact #2")
    assert main(["build", str(p), "--form", "fd-constrained"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(p) in err and "contact #" in err and "Traceback" not in err


def test_the_forms_say_which_takes_closures(capsys):
    assert main(["build", str(EXAMPLES / "paper_6dof.toml"), "--form", "fd-constrained"]) == 2
    assert "has none: use --form fd or fd-crba" in capsys.readouterr().err
    for form in ("fd", "fd-crba"):
        assert main(["build", str(EXAMPLES / "five_bar.toml"), "--form", form]) == 2
        assert "is --form fd-constrained" in capsys.readouterr().err
