"""The form ``regressor`` (compiler/forms/regressor.py) and the reverse-mode derivatives behind it
(compiler/derivatives.py): Y against Pinocchio's ``computeJointTorqueRegressor`` and Y θ against
``rnea`` at random states, for the paper robot, the UR5, the Panda, the Solo 12 and random chains
and trees with prismatic joints; the column order and the link frame against Pinocchio's
``Inertia.toDynamicParameters``; Y kept by the passes; zero columns; bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from calcgraph.api import build
from calcgraph.cli import main
from calcgraph.compiler.derivatives import gradient
from calcgraph.compiler.errors import InputError
from calcgraph.compiler.evaluate import model_arrays
from calcgraph.compiler.forms import form_model
from calcgraph.compiler.forms.regressor import zero_columns
from calcgraph.compiler.standard import standard_names, standard_parameters
from calcgraph.compiler.graph import VarType
from calcgraph.compiler.mechanism import mechanism_from_dict
from calcgraph.compiler.loading import load_mechanism
from calcgraph.passes.zero_one import ZeroOne
from mechanisms import random_mechanism
from reference import PinocchioReference, PinocchioUrdfReference, random_states, robots

ROOT = Path(__file__).resolve().parent.parent
FIXTURES = Path(__file__).resolve().parent / "fixtures"


ROBOTS = robots()


@pytest.fixture(scope="module", params=sorted(ROBOTS))
def robot(request):
    mech, ref = ROBOTS[request.param]()
    graph = form_model(mech, "regressor")
    ZeroOne().run(graph)
    graph.verify()
    return request.param, mech, ref, graph


def _states(n, samples=5, seed=7):
    return random_states(n, samples, seed)


def test_the_regressor_is_pinocchios(robot):
    """Y = computeJointTorqueRegressor, and Y θ = rnea with θ the mechanism's own parameters."""
    name, mech, ref, graph = robot
    Q, V, A = _states(mech.n)
    Y = model_arrays(graph, Q, qd=V, qdd=A)["Y"]
    assert Y.shape == (len(Q), mech.n, 10 * mech.n)
    theta = np.array([float(x) for x in standard_parameters(mech)])
    scale = max(1.0, np.abs(Y).max())
    for t in range(len(Q)):
        Yp = ref.torque_regressor(Q[t], V[t], A[t])
        assert Yp.shape == Y[t].shape  # the standard-parameter count is Pinocchio's
        np.testing.assert_allclose(Y[t], Yp, rtol=0, atol=1e-9 * scale, err_msg=f"{name}, state {t}")
        np.testing.assert_allclose(Y[t] @ theta, ref.rnea(Q[t], V[t], A[t]), rtol=0, atol=1e-8,
                                   err_msg=f"{name}: Y θ against rnea, state {t}")


@pytest.mark.parametrize("name", ["ur5.urdf", "panda_arm.urdf", "solo12.urdf"])
def test_the_link_frame_is_pinocchios_joint_frame(name):
    """θ of a URDF robot in the order of Y's columns is Pinocchio's toDynamicParameters of each
    joint's inertia (fixed links merged into it, about the joint frame's origin)."""
    mech = load_mechanism(FIXTURES / name)
    model = pin.buildModelFromUrdf(str(FIXTURES / name))
    theta = np.array([float(x) for x in standard_parameters(mech)]).reshape(mech.n, 10)
    for i, jt in enumerate(mech.joints):
        expected = model.inertias[model.getJointId(jt.name)].toDynamicParameters()
        np.testing.assert_allclose(theta[i], expected, rtol=0, atol=1e-12, err_msg=jt.name)


def test_column_names_and_the_toml_convention():
    """Per link m, mx, my, mz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz about the joint: for a mechanism
    file the CoM is at −r_ii and I_O = J + m(|c|² − c cᵀ)."""
    assert standard_names(2)[:10] == ["m_1", "mx_1", "my_1", "mz_1", "Ixx_1", "Ixy_1", "Iyy_1",
                                      "Ixz_1", "Iyz_1", "Izz_1"]
    mech = mechanism_from_dict({"name": "one", "joint": [{
        "name": "a", "axis": [0, 0, 1], "from_parent": [0, 0, 0], "to_joint": [-0.1, 0, -0.2],
        "mass": 2, "inertia": [0.1, 0.2, 0.3]}]})
    body = pin.Inertia(2.0, np.array([0.1, 0.0, 0.2]), np.diag([0.1, 0.2, 0.3]))
    np.testing.assert_allclose([float(x) for x in standard_parameters(mech)], body.toDynamicParameters(),
                               rtol=0, atol=1e-15)


def test_passes_keep_the_regressor():
    """The default pipeline of the recursive forms keeps every entry of Y (the Verify instrument
    at random states) and lowers its cost below zero-one's."""
    mech = random_mechanism(31, 4, prismatic=0.3)
    result = build(mech, form="regressor", verify=True)
    assert str(result.pipeline).startswith("zero-one,cse,select")
    stages = result.report.stages
    assert stages[-1].count.mult < stages[1].count.mult < stages[0].count.mult
    ref = PinocchioReference(mech)
    Q, V, A = _states(mech.n, samples=3)
    Y = model_arrays(result.graph, Q, qd=V, qdd=A)["Y"]
    for t in range(3):
        np.testing.assert_allclose(Y[t], ref.torque_regressor(Q[t], V[t], A[t]), atol=1e-9)


def test_zero_columns_are_reported(paper_path, capsys):
    """Link 1 of the paper robot turns about the vertical base axis: its columns but Izz_1's are
    0, and so is every mass column of a revolute joint's link whose origin never moves."""
    graph = form_model(load_mechanism(paper_path), "regressor")
    ZeroOne().run(graph)
    zero = zero_columns(graph)
    assert zero[:9] == ["m_1", "mx_1", "my_1", "mz_1", "Ixx_1", "Ixy_1", "Iyy_1", "Ixz_1", "Iyz_1"]
    assert "Izz_1" not in zero and "m_2" in zero  # O_2 is on the fixed axis 1
    Q, V, A = _states(6, samples=20)
    Y = model_arrays(graph, Q, qd=V, qdd=A)["Y"]
    numerically_zero = [standard_names(6)[j] for j in range(60) if np.abs(Y[:, :, j]).max() == 0]
    assert zero == numerically_zero
    assert main(["build", str(paper_path), "--form", "regressor"]) == 0
    out = capsys.readouterr().out
    assert f"note: identically zero columns of Y ({len(zero)}): m_1, mx_1," in out


def test_eval_prints_y(paper_path, capsys):
    q, v, a = [0.3, -1.2, 0.7, 2.0, -0.4, 1.1], [0.5, -1, 2, 0.1, -0.7, 1.3], [1, 0.2, -0.3, 0.8, -2, 0.4]
    csv = lambda x: ",".join(map(str, x))  # noqa: E731
    assert main(["eval", str(paper_path), "--form", "regressor", f"--q={csv(q)}", f"--qd={csv(v)}",
                 f"--qdd={csv(a)}", "--json"]) == 0
    Y = np.array(json.loads(capsys.readouterr().out)["Y"])
    mech = load_mechanism(paper_path)
    ref = PinocchioReference(mech)
    np.testing.assert_allclose(Y, ref.torque_regressor(np.array(q), np.array(v), np.array(a)), atol=1e-9)


def test_symbols_in_the_mechanism_do_not_enter_y(paper_path):
    """Symbolic masses and inertias (--symbolic) are replaced by θ: Y is the numeric one."""
    numeric = form_model(load_mechanism(paper_path), "regressor")
    symbolic = build(paper_path, "zero-one", form="regressor", symbolic="inertial").graph
    assert not [c for c in symbolic.live() if symbolic[c].type == VarType.PARAMETER and symbolic[c].value is None]
    Q, V, A = _states(6, samples=2)
    np.testing.assert_allclose(model_arrays(symbolic, Q, qd=V, qdd=A)["Y"],
                               model_arrays(numeric, Q, qd=V, qdd=A)["Y"], atol=1e-12)


def test_gradient_of_tau_in_qd_and_q_is_exact():
    """The reverse-mode transformation on its own: ∂τ/∂q̇ and ∂τ/∂q (through sin and cos) of the
    tau form against central differences."""
    mech = random_mechanism(41, 3, prismatic=0.4, rotated=True)
    graph = form_model(mech, "tau")
    taus = list(graph.outputs)
    wrt = graph.inputs()[:2 * mech.n]  # q_1..q_n, qd_1..qd_n
    assert [graph[c].func.value for c in wrt] == ["q"] * 3 + ["qd"] * 3
    names = lambda i, j: f"D_{i + 1}_{j + 1}"  # noqa: E731
    gradient(graph, taus, wrt, names=names)
    graph.outputs = [names(i, j) for i in range(3) for j in range(6)]
    graph.prune()
    graph.verify()
    from calcgraph.compiler.evaluate import Evaluator

    tau = Evaluator(form_model(mech, "tau"))
    D = Evaluator(graph)
    rng = np.random.default_rng(2)
    q, v, a = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
    got = D.outputs_at(q, qd=v, qdd=a)
    h = 1e-6
    for j in range(6):
        dq, dv = np.zeros(3), np.zeros(3)
        (dq if j < 3 else dv)[j % 3] = h
        plus = tau.outputs_at(q + dq, qd=v + dv, qdd=a)
        minus = tau.outputs_at(q - dq, qd=v - dv, qdd=a)
        for i, out in enumerate(taus):
            fd = (plus[out][0] - minus[out][0]) / (2 * h)
            assert abs(got[names(i, j)][0] - fd) < 1e-6 * max(1, abs(fd)), (i, j)


@pytest.mark.parametrize("make, message", [
    (lambda: load_mechanism(ROOT / "examples" / "locomotion_8dof.toml"), "closes a chain"),
    (lambda: mechanism_from_dict({"name": "ghost", "joint": [
        {"name": "a", "axis": [0, 0, 1], "from_parent": [0, 0, 0], "to_joint": [0, 0, 0], "mass": 0,
         "inertia": [0, 0, 0]}]}), "no inertial parameters"),
])
def test_what_identification_cannot_take(make, message):
    with pytest.raises(InputError, match=message):
        form_model(make(), "regressor")


def test_bad_input_exits_2(tmp_path, capsys):
    massless = tmp_path / "massless.urdf"
    massless.write_text('<robot name="m"><link name="base"/><link name="l1"/>'
                        '<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>'
                        '<axis xyz="0 0 1"/></joint></robot>')
    for mech, message in [(ROOT / "examples" / "locomotion_8dof.toml", "key 'loop': the regressor"),
                          (massless, "massless.urdf: no inertial parameters")]:
        assert main(["build", str(mech), "--form", "regressor"]) == 2
        err = capsys.readouterr().err
        assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


@pytest.fixture(scope="module")
def emitted(tmp_path_factory):
    """The regressor of the Panda (default pipeline) emitted as C, Python and NumPy."""
    from calcgraph.emit import emit_files

    from test_backends import compile_c, import_target

    path = FIXTURES / "panda_arm.urdf"
    mech = load_mechanism(path)
    graph = build(mech, form="regressor").graph
    files = emit_files(graph, ["c", "python", "numpy"])
    where = tmp_path_factory.mktemp("regressor")
    lib = compile_c({k: v for k, v in files.items() if k.endswith((".c", ".h"))}, where / "c")
    py = import_target({k: v for k, v in files.items() if k == "panda.py"}, where / "py")
    batch = import_target({k: v for k, v in files.items() if k.endswith("_batch.py")}, where / "np")
    return mech, PinocchioUrdfReference(path, mech), graph, files, lib, py, batch


def test_emitted_regressors_are_pinocchios(emitted):
    """NAME_regressor(q, qd, qdd, Y) in C, Python and NumPy equals computeJointTorqueRegressor;
    NAME_base_regressor(q, qd, qdd, Yb) gives Yb θ_b = rnea."""
    import ctypes

    from calcgraph.compiler.identification import grouping_rules

    mech, ref, graph, files, lib, py, batch = emitted
    n, rules = mech.n, grouping_rules(mech)
    b = rules.count
    assert graph.meta["base"]["columns"] == list(rules.columns)
    theta_b = np.array([float(x) for x in rules.values(standard_parameters(mech))])
    Q, V, A = _states(n, samples=4)
    p = lambda a: a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))  # noqa: E731
    Yn, Ybn = batch.regressor(Q, V, A), batch.base_regressor(Q, V, A)
    assert Yn.shape == (4, n, 10 * n) and Ybn.shape == (4, n, b)
    for t in range(4):
        q, v, a = (np.ascontiguousarray(x[t]) for x in (Q, V, A))
        Yc, Ybc = np.full((n, 10 * n), np.nan), np.full((n, b), np.nan)
        lib.panda_regressor(p(q), p(v), p(a), p(Yc))
        lib.panda_base_regressor(p(q), p(v), p(a), p(Ybc))
        expected = ref.torque_regressor(q, v, a)
        tau = ref.rnea(q, v, a)
        for Y, Yb, what in [(Yc, Ybc, "C"), (py.regressor(q, v, a), py.base_regressor(q, v, a), "Python"),
                            (Yn[t], Ybn[t], "NumPy")]:
            np.testing.assert_allclose(Y, expected, rtol=0, atol=1e-10, err_msg=what)
            np.testing.assert_allclose(Yb @ theta_b, tau, rtol=0, atol=1e-9, err_msg=what)
            np.testing.assert_allclose(Yb, Y[:, list(rules.columns)], rtol=0, atol=0, err_msg=what)


def test_emitted_regressor_costs_what_the_graph_counts(emitted):
    from calcgraph.compiler.counting import count

    from test_backends import c_function, c_operators

    _, _, graph, files, *_ = emitted
    source = files["panda.c"]
    assert c_operators(c_function(source, "panda_regressor")) == count(graph)
    header = files["panda.h"]
    assert ("void panda_regressor(const double *q, const double *qd, const double *qdd, double *Y);"
            in header)
    assert "void panda_base_regressor(const double *q, const double *qd, const double *qdd, double *Yb);" in header
    assert "panda_model" not in header and "Yb[i*43+j]" in header


def test_emit_takes_a_form(tmp_path, capsys):
    assert main(["emit", str(FIXTURES / "ur5.urdf"), "--form", "regressor", "--target", "c",
                 "-o", str(tmp_path)]) == 0
    assert "ur5_base_regressor(" in (tmp_path / "ur5.h").read_text()
    assert main(["emit", str(FIXTURES / "ur5.urdf"), "--form", "newton", "--target", "c", "-o", str(tmp_path)]) == 2
    assert "unknown form 'newton'" in capsys.readouterr().err
