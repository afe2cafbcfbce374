"""Forward dynamics (the forms fd, fd-crba) and H⁻¹ (minv): against Pinocchio's aba and
computeMinverse at random states, against the project's own inverse forms (H q̈ + c + h^G = τ,
H⁻¹ H = 1), at near-singular states against the exact value of the same model, the pivot checks at
generation time and at run time, the command line and the code targets."""

from __future__ import annotations

import ctypes
import importlib.util
import json
import subprocess
from fractions import Fraction as F

import attrs
import numpy as np
import pytest

from calcgraph.api import build, report
from calcgraph.cli import main
from calcgraph.compiler.errors import InputError
from calcgraph.compiler.evaluate import model_arrays
from calcgraph.compiler.forms import form_model
from calcgraph.compiler.identification import exact_values
from calcgraph.compiler.loading import load_mechanism
from calcgraph.passes.zero_one import ZeroOne
from reference import PinocchioReference, random_states, robots

FD = ("fd", "fd-crba")
ROBOTS = robots()
TOL = 1e-9


def formed(mech, form):
    """The starting graph of ``form`` after zero-one, verified."""
    g = form_model(mech, form)
    ZeroOne().run(g)
    g.verify()
    return g


def relative(got, want):
    """The largest difference relative to max(1, max |want|)."""
    return float(np.max(np.abs(got - want)) / max(1.0, float(np.max(np.abs(want)))))


@pytest.fixture(scope="module", params=sorted(ROBOTS))
def robot(request):
    mech, ref = ROBOTS[request.param]()
    return request.param, mech, ref, {f: formed(mech, f) for f in (*FD, "minv", "tau", "inertia")}


def test_forward_dynamics_and_the_inverse_inertia_match_pinocchio(robot):
    name, mech, ref, graphs = robot
    Q, V, T = random_states(mech.n, 6)
    for form in FD:
        qdd = model_arrays(graphs[form], Q, qd=V, tau=T)["qdd"]
        for t in range(len(Q)):
            assert relative(qdd[t], ref.aba(Q[t], V[t], T[t])) <= TOL, f"{name} {form} at q={Q[t]}"
    Minv = model_arrays(graphs["minv"], Q)["Minv"]
    for t in range(len(Q)):
        assert relative(Minv[t], ref.minverse(Q[t])) <= TOL, f"{name} minv at q={Q[t]}"


def test_forward_dynamics_inverts_the_projects_own_inverse_dynamics(robot):
    """τ(q, q̇, fd(q, q̇, τ)) = τ by the form tau, and H⁻¹ H = 1 by the form inertia."""
    name, mech, ref, graphs = robot
    Q, V, T = random_states(mech.n, 6, seed=8)
    H = model_arrays(graphs["inertia"], Q)["H"]
    Minv = model_arrays(graphs["minv"], Q)["Minv"]
    for form in FD:
        qdd = model_arrays(graphs[form], Q, qd=V, tau=T)["qdd"]
        back = model_arrays(graphs["tau"], Q, qd=V, qdd=qdd)["tau"]
        np.testing.assert_allclose(back, T, rtol=0, atol=1e-9 * max(1.0, np.abs(T).max()), err_msg=f"{name} {form}")
    for t in range(len(Q)):
        np.testing.assert_allclose(Minv[t] @ H[t], np.eye(mech.n), rtol=0, atol=1e-9, err_msg=name)


@pytest.mark.parametrize("form", [*FD, "minv"])
def test_the_recursive_pipeline_keeps_forward_dynamics(form, paper_path):
    mech = load_mechanism(paper_path)
    ref = PinocchioReference(mech)
    result = build(paper_path, "recursive", form=form, verify=True)
    Q, V, T = random_states(mech.n, 4, seed=5)
    arrays = model_arrays(result.graph, Q, qd=V, tau=T)
    for t in range(len(Q)):
        want = ref.minverse(Q[t]) if form == "minv" else ref.aba(Q[t], V[t], T[t])
        assert relative(arrays["Minv" if form == "minv" else "qdd"][t], want) <= TOL


def _point(t):
    """A rational point (s, c) of the unit circle."""
    t = F(t)
    return 2 * t / (1 + t * t), (1 - t * t) / (1 + t * t)


def _light_tool(paper_path):
    """The paper robot with a tool of 10 mg and 1e-6 of its inertia: H is near-singular (κ ≈ 7e9)."""
    paper = load_mechanism(paper_path)
    joints = list(paper.joints)
    joints[-1] = attrs.evolve(joints[-1], mass=F(1, 10**5),
                              inertia=tuple(tuple(x / 10**6 for x in row) for row in joints[-1].inertia))
    return attrs.evolve(paper, joints=tuple(joints))


@pytest.mark.parametrize("case", ["ur5 stretched", "ur5 wrist", "panda at zero", "light tool"])
def test_near_singular_states_keep_the_relative_bound(case, root, paper_path):
    """At a stretched arm, a wrist at its singular angle, and with a near-singular H: each entry of
    q̈ within 8·n·κ₂(H)·ε (relative) of its exact value (the same model over the rationals, at the
    same rational point of each joint's circle), and within 1e-9. Measured: at most 1.4e-14 here."""
    files = {"ur5": root / "tests" / "fixtures" / "ur5.urdf", "panda": root / "tests" / "fixtures" / "panda_arm.urdf"}
    robot = case.split()[0]
    mech = _light_tool(paper_path) if robot == "light" else load_mechanism(files[robot])
    points = {"ur5 stretched": [0, 1, 0, 1, 0, 0], "ur5 wrist": [F(1, 3), F(-1, 2), 2, F(1, 5), 0, 3],
              "panda at zero": [0] * 7, "light tool": [F(1, 3), F(-1, 2), 2, F(1, 5), F(1, 4), 3]}[case]
    sc = {i: _point(t) for i, t in enumerate(points)}
    qd = [F(k, 2) for k in (1, -2, 3, 2, -1, 4, 2)][:mech.n]
    tau = [F(3), F(-2), F(1), F(1, 2), F(-1, 3), F(1, 5), F(1, 7)][:mech.n]
    q = np.array([np.arctan2(float(s), float(c)) for s, c in (sc[i] for i in range(mech.n))])
    H = model_arrays(formed(mech, "inertia"), q)["H"][0]
    bound = 8 * mech.n * np.linalg.cond(H) * np.finfo(float).eps
    for form in FD:
        for pipeline in ("zero-one", "zero-one,cse,trig"):
            graph = build(mech, pipeline, form=form).graph
            if pipeline == "zero-one":  # (zero-one is exact: the exact value of the model)
                exact = exact_values(graph, [{"sc": sc, "q": {}, "qd": qd, "tau": tau}])[0]
                exact = np.array([float(F(int(v.p), int(v.q))) for v in exact])
            got = model_arrays(graph, q, qd=np.array([float(x) for x in qd]), tau=np.array([float(x) for x in tau]))["qdd"][0]
            err = np.max(np.abs(got - exact) / np.abs(exact))
            assert err <= min(bound, TOL), f"{case} {form} {pipeline}: {err:.2e} (bound {bound:.2e})"


MASSLESS_END = """
name = "massless-end"
[[joint]]
name = "shoulder"
type = "revolute"
parent = "base"
axis = [0.0, 0.0, 1.0]
from_parent = [0.0, 0.0, 0.0]
to_joint = [-0.5, 0.0, 0.0]
mass = 2.0
inertia = [0.01, 0.1, 0.1]

[[joint]]
name = "flange"
type = "revolute"
parent = "shoulder"
axis = [0.0, 0.0, 1.0]
from_parent = [0.5, 0.0, 0.0]
to_joint = [0.0, 0.0, 0.0]
mass = 0.0
inertia = [0.0, 0.0, 0.0]
"""


@pytest.mark.parametrize("form", [*FD, "minv"])
def test_a_zero_pivot_at_generation_time_is_an_input_error_naming_the_link(form, tmp_path, capsys):
    path = tmp_path / "massless.toml"
    path.write_text(MASSLESS_END)
    with pytest.raises(InputError, match="link 'flange' is 0 at every state"):
        form_model(load_mechanism(path), form)
    assert main(["build", str(path), "--form", form]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "joint 'flange'" in err and "massless.toml" in err


@pytest.mark.parametrize("form", [*FD, "minv"])
def test_a_closed_chain_is_refused_by_name(form, root, capsys):
    assert main(["build", str(root / "examples" / "locomotion_8dof.toml"), "--form", form]) == 2
    err = capsys.readouterr().err
    assert f"--form: locomotion" in err and f"the form {form} models open chains and trees" in err


POINT_MASS = MASSLESS_END.replace('mass = 2.0\ninertia = [0.01, 0.1, 0.1]', 'mass = 0.0\ninertia = [0.0, 0.0, 0.0]') \
    .replace('to_joint = [0.0, 0.0, 0.0]\nmass = 0.0\ninertia = [0.0, 0.0, 0.0]',
             'to_joint = [-0.3, 0.0, 0.0]\nmass = 1.0\ninertia = [0.0, 0.0, 0.0]')
"""A massless link carrying a point mass on a parallel axis: the pivot of the first joint is
m·l₁²·sin² q₂, 0 when the arm is stretched and nowhere else."""


def test_a_pivot_zero_at_some_states_is_built_and_gives_non_finite_values_there(tmp_path):
    path = tmp_path / "point.toml"
    path.write_text(POINT_MASS)
    mech = load_mechanism(path)
    ref = PinocchioReference(mech)
    for form in FD:
        result = build(path, "recursive", form=form)
        q, qd, tau = np.array([0.3, 0.7]), np.array([0.5, -1.0]), np.array([1.0, 2.0])
        np.testing.assert_allclose(model_arrays(result.graph, q, qd=qd, tau=tau)["qdd"][0], ref.aba(q, qd, tau),
                                   rtol=1e-9)
        stretched = model_arrays(result.graph, np.array([0.3, 0.0]), qd=qd, tau=tau)["qdd"][0]
        assert not np.all(np.isfinite(stretched))
        out = tmp_path / form
        out.mkdir()
        assert main(["emit", str(path), "--form", form, "--target", "c", "-o", str(out)]) == 0
        lib = _compile(out / "massless_end.c", out)
        got = _call_fd(lib, "massless_end_fd", [0.3, 0.0], qd, tau)
        assert not np.all(np.isfinite(got))


def _compile(source, where):
    lib = where / (source.stem + ".so")
    subprocess.run(["gcc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic", "-shared", "-fPIC",
                    str(source), "-o", str(lib), "-lm"], check=True)
    return ctypes.CDLL(str(lib))


def _call_fd(lib, name, q, qd, tau):
    P = ctypes.POINTER(ctypes.c_double)
    arrays = [np.ascontiguousarray(x, dtype=float) for x in (q, qd, tau)]
    out = np.zeros(len(q))
    getattr(lib, name)(*(a.ctypes.data_as(P) for a in arrays), out.ctypes.data_as(P))
    return out


def _module(path):
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_code_targets_give_fd_and_minv(tmp_path):
    """NAME_fd(q, qd, tau, qdd) and NAME_minv(q, Minv) in C, and fd/minv in Python and NumPy, each
    from the cheapest form built, against Pinocchio on a random tree with prismatic joints."""
    mech, ref = ROBOTS["tree"]()
    path = tmp_path / "tree.toml"
    _write(mech, path)
    assert main(["emit", str(path), "--form", "fd,fd-crba,minv", "--pipeline", "zero-one,cse", "--target", "c", "--target", "python",
                 "--target", "numpy", "-o", str(tmp_path)]) == 0
    name = mech.name.replace("-", "_")
    header = (tmp_path / f"{name}.h").read_text()
    assert f"void {name}_fd(const double *q, const double *qd, const double *tau, double *qdd);" in header
    assert f"void {name}_minv(const double *q, double *Minv);" in header
    assert "infinite or NaN" in header
    lib = _compile(tmp_path / f"{name}.c", tmp_path)
    py, nb = _module(tmp_path / f"{name}.py"), _module(tmp_path / f"{name}_batch.py")
    Q, V, T = random_states(mech.n, 5, seed=2)
    batch_fd, batch_minv = nb.fd(Q, V, T), nb.minv(Q)
    P = ctypes.POINTER(ctypes.c_double)
    for t in range(len(Q)):
        want, want_minv = ref.aba(Q[t], V[t], T[t]), ref.minverse(Q[t])
        minv = np.zeros(mech.n * mech.n)
        lib[f"{name}_minv"](np.ascontiguousarray(Q[t]).ctypes.data_as(P), minv.ctypes.data_as(P))
        for got in (_call_fd(lib, f"{name}_fd", Q[t], V[t], T[t]), py.fd(Q[t], V[t], T[t]), batch_fd[t]):
            assert relative(got, want) <= TOL
        for got in (minv.reshape(mech.n, mech.n), py.minv(Q[t]), batch_minv[t]):
            assert relative(got, want_minv) <= TOL


def _write(mech, path):
    """A mechanism file of ``mech`` (through the converter the CLI has)."""
    from calcgraph.convert import mechanism_to_toml

    path.write_text(mechanism_to_toml(mech))


def test_eval_prints_qdd_and_minv_and_refuses_bad_torques(paper_path, capsys):
    mech = load_mechanism(paper_path)
    ref = PinocchioReference(mech)
    q, qd, tau = [0.1, -0.4, 0.9, 0.3, -1.2, 2.0], [0.5, -1.0, 0.2, 1.5, -0.3, 0.8], [2.0, -1.0, 3.0, 0.5, 0.1, -0.2]
    text = lambda v: ",".join(map(repr, v))  # noqa: E731
    fast = ["--pipeline", "zero-one"]
    assert main(["eval", str(paper_path), "--form", "fd", *fast, f"--q={text(q)}", f"--qd={text(qd)}",
                 f"--tau={text(tau)}", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(doc) == {"qdd"} and relative(np.array(doc["qdd"]), ref.aba(np.array(q), np.array(qd), np.array(tau))) <= TOL
    assert main(["eval", str(paper_path), "--form", "minv", *fast, f"--q={text(q)}", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(doc) == {"Minv"} and relative(np.array(doc["Minv"]), ref.minverse(np.array(q))) <= TOL
    for bad, words in (([f"--tau={text(tau[:4])}"], "--tau: expected 6"), ([], "--tau: the form 'fd' needs tau"),
                       (["--tau=1,2,x,4,5,6"], "--tau: 'x' is not a number")):
        assert main(["eval", str(paper_path), "--form", "fd", *fast, f"--q={text(q)}", f"--qd={text(qd)}", *bad]) == 2
        err = capsys.readouterr().err
        assert words in err and err.count("\n") == 1
    assert main(["eval", str(paper_path), "--form", "fd", *fast, f"--q={text(q)}", f"--tau={text(tau)}"]) == 2
    assert "--qd: the form 'fd' needs qd" in capsys.readouterr().err


def test_the_stage_table_has_a_div_column_only_where_the_model_divides(paper_path):
    head = report(build(paper_path, "zero-one", form="fd")).splitlines()[1].split()
    assert head == ["stage", "mult", "add", "sin", "cos", "div", "seconds"]
    assert "div" not in report(build(paper_path, "zero-one", form="tau")).splitlines()[1].split()


def test_emit_takes_fd_from_the_cheaper_of_the_two_forms(paper_path, tmp_path):
    from calcgraph.emit import build_forms, plan

    graphs = build_forms(str(paper_path), list(FD), {f: "zero-one,cse" for f in FD})
    (graph, function), = plan(graphs, ["fd"])
    from calcgraph.backends._code import CodePrinter

    costs = {g.meta["form"]: CodePrinter(g).cost("fd").weighted(4) for g in graphs}
    assert function == "fd" and costs[graph.meta["form"]] == min(costs.values())
