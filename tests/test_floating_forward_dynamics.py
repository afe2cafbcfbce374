"""Forward dynamics (the forms fd, fd-crba) and H⁻¹ (minv) on a floating base (Pinocchio's
free-flyer): against ``pin.aba`` and ``pin.computeMinverse`` at random states (random unit
quaternions) on Solo 12, ANYmal B, HyQ, Talos and random floating trees with prismatic joints;
against the project's own floating forms (τ(q, v, fd(q, v, τ)) = τ, H⁻¹ H = 1); at near-singular
states against the exact value of the same model; the base's pivot at generation time; the command
line and the code targets."""

from __future__ import annotations

import ctypes
import importlib.util
import json
import subprocess
from fractions import Fraction as F

import attrs
import numpy as np
import pytest

from calcgraph.api import build
from calcgraph.cli import main
from calcgraph.compiler.errors import InputError
from calcgraph.compiler.evaluate import model_arrays
from calcgraph.compiler.forms import form_model
from calcgraph.compiler.identification import exact_values
from calcgraph.compiler.mechanism import BaseBody
from calcgraph.compiler.random_mechanisms import random_mechanism
from reference import PinocchioReference
from test_floating import ROBOTS, random_floating, states
from test_forward_dynamics import formed, relative
from test_real_robots import FIXTURES

FD = ("fd", "fd-crba")
TOL = 1e-9
CHECKED = ("solo12", "anymal_b", "hyq", "talos", "tree", "chain", "tree-wide")


@pytest.fixture(scope="module", params=CHECKED)
def robot(request):
    mech, ref = ROBOTS[request.param]()
    return request.param, mech, ref, {f: formed(mech, f) for f in (*FD, "minv")}


def test_floating_forward_dynamics_and_the_inverse_inertia_match_pinocchio(robot):
    """q̈ of length nv (the base's v̇, ω̇ first) against aba, H⁻¹ (nv × nv) against computeMinverse,
    at random positions, unit quaternions, joint angles, velocities and forces."""
    name, mech, ref, graphs = robot
    Q, V, T = states(mech, 3, seed=11)
    for form in FD:
        qdd = model_arrays(graphs[form], Q, qd=V, tau=T)["qdd"]
        assert qdd.shape == (len(Q), mech.nv)
        for t in range(len(Q)):
            err = relative(qdd[t], ref.aba(Q[t], V[t], T[t]))
            assert err <= TOL, f"{name} {form}: {err:.2e}"
    Minv = model_arrays(graphs["minv"], Q)["Minv"]
    for t in range(len(Q)):
        err = relative(Minv[t], ref.minverse(Q[t]))
        assert err <= TOL, f"{name} minv: {err:.2e}"


@pytest.mark.parametrize("name", ["solo12", "tree"])
def test_floating_forward_dynamics_inverts_the_projects_own_floating_forms(name):
    """H q̈ + c + h^G = τ: the form tau at q̈ = fd(q, v, τ) gives τ back, and H⁻¹ H = 1 with H of
    the form inertia (its base block and rows included)."""
    mech, _ = ROBOTS[name]()
    Q, V, T = states(mech, 3, seed=12)
    H = model_arrays(formed(mech, "inertia"), Q)["H"]
    Minv = model_arrays(formed(mech, "minv"), Q)["Minv"]
    tau = formed(mech, "tau")
    for form in FD:
        qdd = model_arrays(formed(mech, form), Q, qd=V, tau=T)["qdd"]
        back = model_arrays(tau, Q, qd=V, qdd=qdd)["tau"]
        np.testing.assert_allclose(back, T, rtol=0, atol=1e-9 * max(1.0, np.abs(T).max()), err_msg=f"{name} {form}")
    for t in range(len(Q)):
        np.testing.assert_allclose(Minv[t] @ H[t], np.eye(mech.nv), rtol=0, atol=1e-9, err_msg=name)


def _point(t):
    """A rational point (s, c) of the unit circle."""
    t = F(t)
    return 2 * t / (1 + t * t), (1 - t * t) / (1 + t * t)


def _quaternion(a):
    """A rational unit quaternion (x, y, z, w): the inverse stereographic image of a ∈ Q³."""
    a = [F(x) for x in a]
    r = 1 + sum(x * x for x in a)
    return [2 * x / r for x in a] + [(2 - r) / r]


def _light_feet(mech):
    """Solo 12 with feet of 1e-5 of their mass and inertia: H is near-singular."""
    leaves = {i for i in range(mech.n) if not mech.children(i)}
    joints = [attrs.evolve(jt, mass=jt.mass / 10**5, inertia=tuple(tuple(x / 10**5 for x in row) for row in jt.inertia))
              if i in leaves else jt for i, jt in enumerate(mech.joints)]
    return attrs.evolve(mech, joints=joints)


def _light_base():
    """A random floating chain whose base weighs 10 mg: the base's articulated inertia (a single
    chain's, rank 5, plus the base's own) is near-singular."""
    mech = random_floating(34, 4, prismatic=0.3, rotated=True)
    b = mech.base
    return attrs.evolve(mech, base=BaseBody(F(1, 10**5), b.to_origin, tuple(tuple(x / 10**5 for x in row)
                                                                           for row in b.inertia)))


@pytest.mark.parametrize("case", ["solo stretched", "solo light feet", "light base"])
def test_floating_near_singular_states_keep_the_relative_bound(case):
    """At Solo 12 with its legs stretched (every joint at 0), with feet of 1e-5 of their mass, and
    a chain on a base of 10 mg: each entry of q̈ within 8·nv·κ₂(H)·ε (relative) of its exact value
    (the same model over the rationals, at a rational unit quaternion and rational points of each
    joint's circle). Measured: Solo 12 stretched (κ₂(H) ≈ 2e4) and with light feet (5e8) at most
    2.3e-14; the light base (κ₂(H) ≈ 1e7) 5.3e-9 (fd) and 1.4e-8 (fd-crba), under its bound 1.7e-7."""
    solo, _ = ROBOTS["solo12"]()
    mech = {"solo stretched": solo, "solo light feet": _light_feet(solo), "light base": _light_base()}[case]
    points = [0] * mech.n if case == "solo stretched" else [F(k, 7) for k in (3, -5, 2, 6, -1, 4, 1, -3, 5, -2, 2, 1)][:mech.n]
    oq = 7
    quat = _quaternion([F(1, 3), F(-1, 2), F(1, 5)])
    exact_q = {0: F(1, 2), 1: F(-1, 3), 2: F(1, 4), **{3 + k: x for k, x in enumerate(quat)}}
    sc = {}
    for i, jt in enumerate(mech.joints):
        if jt.revolute:
            sc[oq + i] = _point(points[i])
        else:
            exact_q[oq + i] = F(points[i])
    qd = [F((-1) ** k * (k % 5 + 1), 3) for k in range(mech.nv)]
    tau = [F((-1) ** k * (k % 4 + 1), 2) for k in range(mech.nv)]
    q = np.zeros(mech.nq)
    for k, x in exact_q.items():
        q[k] = float(x)
    for k, (s, c) in sc.items():
        q[k] = np.arctan2(float(s), float(c))
    H = model_arrays(formed(mech, "inertia"), q)["H"][0]
    bound = 8 * mech.nv * np.linalg.cond(H) * np.finfo(float).eps
    for form in FD:
        for pipeline in ("zero-one", "zero-one,cse,trig"):
            graph = build(mech, pipeline, form=form).graph
            if pipeline == "zero-one":  # (zero-one is exact: the exact value of the model)
                exact = exact_values(graph, [{"sc": sc, "q": exact_q, "qd": qd, "tau": tau}])[0]
                exact = np.array([float(F(int(v.p), int(v.q))) for v in exact])
            got = model_arrays(graph, q, qd=np.array([float(x) for x in qd]),
                               tau=np.array([float(x) for x in tau]))["qdd"][0]
            err = np.max(np.abs(got - exact) / np.abs(exact))
            assert err <= bound, f"{case} {form} {pipeline}: {err:.2e} (bound {bound:.2e})"


@pytest.mark.parametrize("form", [*FD, "minv"])
def test_a_massless_base_on_one_chain_is_an_input_error_naming_the_base(form):
    """A floating base without mass carrying one chain cannot resist the chain turning about its
    first joint: the base's pivot is 0 at every state, an input error that names the base."""
    mech = attrs.evolve(random_mechanism(35, 3, rotated=True), base=BaseBody())
    with pytest.raises(InputError, match="articulated inertia of the floating base is singular") as exc:
        form_model(mech, form)
    assert exc.value.key == "base_body"


@pytest.mark.parametrize("form", [*FD, "minv"])
def test_the_registry_says_the_forward_dynamics_forms_model_a_floating_base(form):
    from calcgraph.compiler.forms import FORMS

    assert FORMS[form].floating


def _text(v):
    return ",".join(repr(float(x)) for x in v)


def test_eval_prints_qdd_of_length_nv_and_refuses_bad_lengths(capsys):
    mech, ref = ROBOTS["solo12"]()
    Q, V, T = states(mech, 1, seed=13)
    solo = str(FIXTURES / "solo12.urdf")
    head = ["eval", solo, "--base", "floating", "--pipeline", "zero-one"]
    assert main([*head, "--form", "fd", f"--q={_text(Q[0])}", f"--qd={_text(V[0])}", f"--tau={_text(T[0])}",
                 "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(doc) == {"qdd"} and len(doc["qdd"]) == mech.nv == 18
    assert relative(np.array(doc["qdd"]), ref.aba(Q[0], V[0], T[0])) <= TOL
    assert main([*head, "--form", "minv", f"--q={_text(Q[0])}", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert np.array(doc["Minv"]).shape == (18, 18) and relative(np.array(doc["Minv"]), ref.minverse(Q[0])) <= TOL
    for bad, words in (([f"--q={_text(Q[0])}", f"--qd={_text(V[0])}", f"--tau={_text(T[0][6:])}"], "--tau: expected 18"),
                       ([f"--q={_text(Q[0])}", f"--qd={_text(V[0][6:])}", f"--tau={_text(T[0])}"], "--qd: expected 18"),
                       ([f"--q={_text(Q[0][7:])}", f"--qd={_text(V[0])}", f"--tau={_text(T[0])}"], "--q: expected 19"),
                       ([f"--q={_text(Q[0])}", f"--qd={_text(V[0])}"], "--tau: the form 'fd' needs tau")):
        assert main([*head, "--form", "fd", *bad]) == 2
        err = capsys.readouterr().err
        assert words in err and err.count("\n") == 1 and "Traceback" not in err


def _module(path):
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_code_targets_give_floating_fd_and_minv(tmp_path):
    """NAME_fd(q[NQ], qd[NV], tau[NV], qdd[NV]) and NAME_minv(q[NQ], Minv[NV·NV]) in C, fd/minv in
    Python and NumPy, on a random floating tree with prismatic joints, against Pinocchio; emit takes
    NAME_fd from the cheaper of fd and fd-crba."""
    from calcgraph.convert import mechanism_to_toml

    mech, ref = ROBOTS["tree"]()
    path = tmp_path / "tree.toml"
    path.write_text(mechanism_to_toml(mech))
    assert main(["emit", str(path), "--form", "fd,fd-crba,minv", "--pipeline", "zero-one,cse", "--target", "c",
                 "--target", "python", "--target", "numpy", "-o", str(tmp_path)]) == 0
    name = mech.name.replace("-", "_")
    header = (tmp_path / f"{name}.h").read_text()
    assert f"#define {name.upper()}_NQ {mech.nq}" in header and f"#define {name.upper()}_NV {mech.nv}" in header
    lib = tmp_path / f"{name}.so"
    subprocess.run(["gcc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic", "-shared", "-fPIC",
                    str(tmp_path / f"{name}.c"), "-o", str(lib), "-lm"], check=True)
    c = ctypes.CDLL(str(lib))
    py, nb = _module(tmp_path / f"{name}.py"), _module(tmp_path / f"{name}_batch.py")
    Q, V, T = states(mech, 4, seed=14)
    batch_fd, batch_minv = nb.fd(Q, V, T), nb.minv(Q)
    P = ctypes.POINTER(ctypes.c_double)
    for t in range(len(Q)):
        want, want_minv = ref.aba(Q[t], V[t], T[t]), ref.minverse(Q[t])
        args = [np.ascontiguousarray(x, dtype=float) for x in (Q[t], V[t], T[t])]
        qdd, minv = np.zeros(mech.nv), np.zeros(mech.nv * mech.nv)
        c[f"{name}_fd"](*(a.ctypes.data_as(P) for a in args), qdd.ctypes.data_as(P))
        c[f"{name}_minv"](args[0].ctypes.data_as(P), minv.ctypes.data_as(P))
        for got in (qdd, py.fd(Q[t], V[t], T[t]), batch_fd[t]):
            assert relative(got, want) <= TOL
        for got in (minv.reshape(mech.nv, mech.nv), py.minv(Q[t]), batch_minv[t]):
            assert relative(got, want_minv) <= TOL
    from calcgraph.backends._code import CodePrinter
    from calcgraph.emit import build_forms, plan

    graphs = build_forms(str(path), list(FD), {f: "zero-one,cse" for f in FD})
    (graph, function), = plan(graphs, ["fd"])
    costs = {g.meta["form"]: CodePrinter(g).cost("fd").weighted(4) for g in graphs}
    assert function == "fd" and costs[graph.meta["form"]] == min(costs.values())
    assert f"from the form {graph.meta['form']}" in (tmp_path / f"{name}.c").read_text()
