"""Derivatives as transformations (compiler/derivatives.py, compiler/forms/transformations.py):
∂τ/∂(q, q̇) against Pinocchio's computeRNEADerivatives and ∂q̈/∂(q, q̇, τ) against
computeABADerivatives at random states (paper robot, UR5, Panda, a random tree with prismatic
joints; the floating-base Solo 12 and HyQ, along the tangent space), ∂h^G/∂q against
computeGeneralizedGravityDerivatives; ∂H/∂q and ∂C(q, q̇)/∂(q, q̇) against central differences of
Pinocchio's crba and computeCoriolisMatrix through pinocchio.integrate; the two modes against each
other on random graphs; central differences of the project's own emitted functions; the passes,
the store and the code targets on derivative graphs; and bad input."""

from __future__ import annotations

import ctypes
import json
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from calcgraph.api import build
from calcgraph.backends._code import CodePrinter
from calcgraph.cli import main
from calcgraph.compiler.derivatives import ONE, jacobian, tangent
from calcgraph.compiler.evaluate import Evaluator, model_arrays
from calcgraph.compiler.forms import FORMS, form_model, get_form
from calcgraph.compiler.graph import Func
from calcgraph.compiler.loading import load_mechanism
from calcgraph.emit import emit_files, plan
from graphs import random_graphs
from hypothesis import given, settings
from reference import robots
from test_backends import compile_c, import_target
from test_floating import ROBOTS as FLOATING
from test_forward_dynamics import formed, relative

ROBOTS = robots()
FIXTURES = Path(__file__).resolve().parent / "fixtures"
TOL = 1e-9
FD_FORMS = ("fd-implicit-derivatives", "fd-crba-derivatives", "fd-derivatives")




def _states(mech, samples, seed):
    """Random (q, q̇, q̈ or τ): a free-flyer's quaternion a random unit 4-vector."""
    rng = np.random.default_rng(seed)
    Q = rng.uniform(-np.pi, np.pi, (samples, mech.nq))
    if mech.floating:
        Q[:, :3] = rng.normal(0, 1, (samples, 3))
        Q[:, 3:7] /= np.linalg.norm(Q[:, 3:7], axis=1)[:, None]
    return Q, rng.normal(0, 2, (samples, mech.nv)), rng.normal(0, 2, (samples, mech.nv))


@pytest.fixture(scope="module", params=["paper", "ur5", "panda", "tree"])
def fixed(request):
    mech, ref = ROBOTS[request.param]()
    return request.param, mech, ref


def _check(name, mech, form, keys, reference, samples, seed, third="qdd"):
    """The arrays ``keys`` of ``form`` against ``reference(q, q̇, third)`` at random states; the
    derivative graph's arrays."""
    Q, V, X = _states(mech, samples, seed)
    arr = model_arrays(formed(mech, form), Q, qd=V, **{third: X})
    for t in range(len(Q)):
        for key, want in zip(keys, reference(Q[t], V[t], X[t])):
            assert relative(arr[key][t], want) <= TOL, f"{name} {form} {key} at q={Q[t]}"
    return arr


def test_tau_derivatives_match_pinocchio(fixed):
    name, mech, ref = fixed
    _check(name, mech, "tau-derivatives", ("dtau_dq", "dtau_dqd"), ref.rnea_derivatives, 5, 1)


@pytest.mark.parametrize("form", FD_FORMS)
def test_fd_derivatives_match_pinocchio(fixed, form):
    name, mech, ref = fixed
    if name == "panda" and form == "fd-derivatives":
        pytest.skip("the articulated-body route of a 7-joint arm takes long to form; the tree checks it")
    _check(name, mech, form, ("dqdd_dq", "dqdd_dqd", "Minv"), ref.aba_derivatives, 4, 2, third="tau")


def test_gravity_derivatives_match_pinocchio(fixed):
    name, mech, ref = fixed
    _check(name, mech, "gravity-derivatives", ("dhG_dq",), lambda q, v, a: (ref.gravity_derivatives(q),), 5, 3)


def _central(f, q, ref, n, h=1e-6):
    """Central differences of f along the tangent space: column k from q ⊕ ±h e_k."""
    cols = []
    for k in range(n):
        e = np.zeros(n)
        e[k] = h
        cols.append((f(ref.integrate(q, e)) - f(ref.integrate(q, -e))) / (2 * h))
    return np.stack(cols, axis=-1)


def test_inertia_and_coriolis_derivatives_against_central_differences_of_pinocchio():
    mech, ref = ROBOTS["tree"]()
    n = mech.nv
    dH = formed(mech, "inertia-derivatives")
    dC = formed(mech, "coriolis-derivatives")
    Q, V, _ = _states(mech, 3, 4)
    for t in range(len(Q)):
        got = model_arrays(dH, Q[t])["dH_dq"][0]
        assert relative(got, _central(ref.H, Q[t], ref, n)) <= 1e-7
        arr = model_arrays(dC, Q[t], qd=V[t])
        want_q = _central(lambda q: ref.coriolis_matrix(q, V[t]), Q[t], ref, n)
        assert relative(arr["dCmat_dq"][0], want_q) <= 1e-7
        want_v = np.stack([ref.coriolis_matrix(Q[t], np.eye(n)[k]) for k in range(n)], axis=-1)
        assert relative(arr["dCmat_dqd"][0], want_v) <= TOL  # C is linear in q̇


@pytest.fixture(scope="module", params=["solo12", "hyq"])
def floating(request):
    mech, ref = FLOATING[request.param]()  # (HyQ skipped where example-robot-data is not installed)
    return request.param, mech, ref


def test_floating_tau_derivatives_match_pinocchio_along_the_tangent_space(floating):
    """∂τ/∂q of a free-flyer: the base's position columns are 0, its orientation's come through the
    quaternion's 4 × 3 tangent map; against computeRNEADerivatives, which agrees with central
    differences through pinocchio.integrate."""
    name, mech, ref = floating
    arr = _check(name, mech, "tau-derivatives", ("dtau_dq", "dtau_dqd"), ref.rnea_derivatives, 3, 5)
    assert np.all(arr["dtau_dq"][:, :, :3] == 0)
    Q, V, A = _states(mech, 1, 5)
    fd = _central(lambda q: ref.rnea(q, V[0], A[0]), Q[0], ref, mech.nv)
    assert relative(fd, ref.rnea_derivatives(Q[0], V[0], A[0])[0]) <= 1e-7


@pytest.mark.parametrize("form", FD_FORMS)
def test_floating_fd_derivatives_match_pinocchio_along_the_tangent_space(floating, form):
    """∂q̈/∂q (columns along pinocchio.integrate), ∂q̈/∂q̇ and H⁻¹ of a free-flyer against
    computeABADerivatives: the three routes on Solo 12, the implicit one (what emit chooses) on HyQ."""
    name, mech, ref = floating
    if name == "hyq" and form != "fd-implicit-derivatives":
        pytest.skip("each route is checked on Solo 12; HyQ checks the implicit one")
    arr = _check(name, mech, form, ("dqdd_dq", "dqdd_dqd", "Minv"), ref.aba_derivatives, 3, 10, third="tau")
    assert np.all(arr["dqdd_dq"][:, :, :3] == 0)


def test_floating_gravity_derivatives_match_pinocchio(floating):
    name, mech, ref = floating
    _check(name, mech, "gravity-derivatives", ("dhG_dq",), lambda q, v, a: (ref.gravity_derivatives(q),), 3, 9)


@settings(max_examples=30, deadline=None)
@given(random_graphs(symbols=False, reciprocals=True))
def test_forward_and_reverse_modes_agree_on_random_graphs(g):
    """The two modes and the columns' seeds on random graphs with sines, cosines and reciprocals
    (each checked by verify): a column of two seeds is the sum of its seeds' columns."""
    xs = g.inputs(Func.COORDINATE)
    cols = [{x: ONE} for x in xs] + [{xs[0]: ONE, xs[-1]: (Fraction(2), None)} if len(xs) > 1 else {xs[0]: (Fraction(3), None)}]
    outs = list(g.outputs)
    made = {}
    for mode in ("forward", "reverse"):
        h = g.copy()
        nm = {(i, j): f"D{mode}_{i}_{j}" for i in range(len(outs)) for j in range(len(cols))}
        jacobian(h, outs, cols, lambda i, j: nm.get((i, j)), mode=mode)
        h.outputs = list(nm.values())
        h.prune()
        h.verify()
        made[mode] = Evaluator(h).outputs_at(np.random.default_rng(0).uniform(0.5, 1.5, (3, len(xs))))
    for i in range(len(outs)):
        for j in range(len(cols)):
            np.testing.assert_allclose(made["forward"][f"Dforward_{i}_{j}"], made["reverse"][f"Dreverse_{i}_{j}"],
                                       rtol=1e-9, atol=1e-12)
        fw = made["forward"]
        np.testing.assert_allclose(fw[f"Dforward_{i}_{len(xs)}"],
                                   fw[f"Dforward_{i}_0"] + 2 * fw[f"Dforward_{i}_{len(xs) - 1}"], rtol=1e-9, atol=1e-12)


@settings(max_examples=20, deadline=None)
@given(random_graphs(symbols=False, reciprocals=True))
def test_derivatives_are_central_differences_of_the_graph(g):
    xs = g.inputs(Func.COORDINATE)
    outs = list(g.outputs)
    h = g.copy()
    nm = {(i, j): f"D_{i}_{j}" for i in range(len(outs)) for j in range(len(xs))}
    jacobian(h, outs, [{x: ONE} for x in xs], lambda i, j: nm.get((i, j)))
    h.outputs = list(nm.values())
    q = np.random.default_rng(1).uniform(0.5, 1.5, (2, len(xs)))
    got = Evaluator(h).outputs_at(q)
    f = Evaluator(g)
    for j in range(len(xs)):
        fd, noise = {}, {}
        for step in (1e-6, 1e-5):
            e = np.zeros(len(xs))
            e[j] = step
            plus, minus = f.outputs_at(q + e), f.outputs_at(q - e)
            for o in outs:  # the difference quotient, and its rounding: eps |f| / step
                fd[o, step] = (plus[o] - minus[o]) / (2 * step)
                noise[o, step] = 64 * np.finfo(float).eps * np.maximum(np.abs(plus[o]), np.abs(minus[o])) / step
        for i, o in enumerate(outs):
            ref, tol = fd[o, 1e-6], 1e-5 * np.maximum(1, np.abs(fd[o, 1e-6])) + noise[o, 1e-6]
            # the random graphs reach values near 1e29, whose derivatives a difference quotient
            # cannot resolve: only where two steps agree is it a reference
            sound = np.abs(fd[o, 1e-5] - ref) <= tol + noise[o, 1e-5]
            assert np.all(np.abs(got[nm[i, j]] - ref)[sound] <= tol[sound])


def test_a_derivative_not_asked_for_is_not_formed(paper_path):
    g = form_model(load_mechanism(paper_path), "tau")
    xs = g.inputs(Func.COORDINATE)[:2]
    outs = list(g.outputs)[:2]
    tangent(g, outs, [{x: ONE} for x in xs], lambda i, j: f"T_{i}_{j}" if i == j else None)
    assert "T_0_0" in g and "T_1_1" in g and "T_0_1" not in g


# ------------------------------------------------------------------------------------ the interface
def test_the_forms_and_their_arguments():
    assert get_form("tau-derivatives").gives == ("dtau_dq", "dtau_dqd")
    assert get_form("tau-derivatives:tau/q").gives == ("dtau_dq",)
    assert get_form("fd-implicit-derivatives").base == "fd-crba"
    assert "tau-derivatives:tau/q+qd" in FORMS and FORMS.get("tau-derivatives:tau/x") is None
    assert get_form("coriolis-derivatives:c+Cmat/qd").gives == ("dc_dqd", "dCmat_dqd")


def test_tau_wrt_qdd_is_h_and_a_subset_of_kinds(paper_path):
    mech = load_mechanism(paper_path)
    Q, V, A = _states(mech, 3, 6)
    H = model_arrays(formed(mech, "inertia"), Q)["H"]
    arr = model_arrays(formed(mech, "tau-derivatives:tau/qdd+q"), Q, qd=V, qdd=A)
    np.testing.assert_allclose(arr["H"], H, rtol=0, atol=1e-12)
    full = model_arrays(formed(mech, "tau-derivatives"), Q, qd=V, qdd=A)
    np.testing.assert_allclose(arr["dtau_dq"], full["dtau_dq"], rtol=0, atol=1e-12)
    assert "dtau_dqd" not in arr


@pytest.mark.parametrize("form, message", [
    ("tau-derivatives:qdd/q", "the derivative of 'qdd' with respect to q: the form tau gives no output 'qdd' "
                              "(it gives: tau)"),
    ("tau-derivatives:tau/tau", "the derivative of tau with respect to 'tau': the form tau takes no input "
                                "'tau' (it takes: q, qd, qdd)"),
    ("gravity-derivatives:hG/qd", "takes no input 'qd' (it takes: q)"),
    ("fd-implicit-derivatives:Minv/q", "gives no output 'Minv' (it gives: qdd)"),
    ("tau-derivatives:tau", "expected tau-derivatives:OF/WRT"),
    ("tau-derivative", "unknown form 'tau-derivative' (known: closed, "),
])
def test_bad_derivatives_exit_2(paper_path, tmp_path, capsys, form, message):
    """Every command that takes --form: one line naming the option, exit 2, nothing written."""
    for command in (["build", str(paper_path)], ["eval", str(paper_path), "--q=0,0,0,0,0,0"],
                    ["print", str(paper_path)], ["compare", str(paper_path), "--pipelines", "zero-one,cse"],
                    ["emit", str(paper_path), "--target", "c", "-o", str(tmp_path)]):
        assert main([*command, "--form", form]) == 2, command
        err = capsys.readouterr().err
        assert message in err and "--form" in err, (command, err)
        assert "Traceback" not in err and len(err.strip().splitlines()) == 1, command
    assert not any(tmp_path.iterdir())


# ------------------------------------------------------------------------------------ the graph as any other
def test_the_default_pipeline_verified_the_store_and_eval(paper_path, tmp_path, capsys):
    mech = load_mechanism(paper_path)
    result = build(mech, form="tau-derivatives", verify=True)
    assert str(result.pipeline) == "zero-one,cse"
    db = tmp_path / "d.db"
    assert main(["build", str(paper_path), "--form", "tau-derivatives", "--save", str(db)]) == 0
    capsys.readouterr()
    q, v, a = "0.1,0.2,0.3,0.4,0.5,0.6", "1,0,0,0,0,1", "0,1,0,0,1,0"
    assert main(["eval", str(db), f"--q={q}", f"--qd={v}", f"--qdd={a}", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    _, ref = ROBOTS["paper"]()
    dq, dv = ref.rnea_derivatives(*(np.array([float(x) for x in s.split(",")]) for s in (q, v, a)))
    assert relative(np.array(doc["dtau_dq"]), dq) <= TOL and relative(np.array(doc["dtau_dqd"]), dv) <= TOL


@pytest.fixture(scope="module")
def emitted(tmp_path_factory):
    mech, ref = ROBOTS["tree"]()
    graphs = [build(mech, form=f).graph for f in ("tau-derivatives", "fd-implicit-derivatives", "fd-crba-derivatives")]
    graphs += [build(mech, "zero-one,cse", form=f).graph for f in ("tau", "fd-crba")]
    steps = plan(graphs, ["tau", "fd", "tau_derivatives", "fd_derivatives"])
    files = emit_files(steps, ["c", "python", "numpy"])
    where = tmp_path_factory.mktemp("derivs")
    lib = compile_c({k: v for k, v in files.items() if k.endswith((".c", ".h"))}, where)
    name = CodePrinter(graphs[0]).name
    py = import_target({f"{name}.py": files[f"{name}.py"]}, where / "py")
    nb = import_target({f"{name}_batch.py": files[f"{name}_batch.py"]}, where / "nb")
    return mech, ref, graphs, steps, lib, py, nb, name


def test_each_derivative_function_from_the_cheapest_route(emitted):
    _, _, graphs, steps, *_ = emitted
    chosen = dict((f, g) for g, f in steps)
    costs = [CodePrinter(g).cost("fd_derivatives").weighted(4) for g in graphs[1:3]]
    assert CodePrinter(chosen["fd_derivatives"]).cost("fd_derivatives").weighted(4) == min(costs)


def _c(lib, name, function, n, arrays, shapes):
    args = [np.ascontiguousarray(a, dtype=float) for a in arrays]
    out = [np.full(shape, np.nan) for shape in shapes]
    getattr(lib, f"{name}_{function}")(*(a.ctypes.data_as(ctypes.POINTER(ctypes.c_double)) for a in (*args, *out)))
    return out


def test_the_code_targets_match_pinocchio(emitted):
    mech, ref, _, _, lib, py, nb, name = emitted
    n = mech.nv
    Q, V, A = _states(mech, 3, 7)
    batch_tau = nb.tau_derivatives(Q, V, A)
    batch_fd = nb.fd_derivatives(Q, V, A)
    for t in range(len(Q)):
        want = (*ref.rnea_derivatives(Q[t], V[t], A[t]), *ref.aba_derivatives(Q[t], V[t], A[t]))
        for where, got_tau, got_fd in (
                ("C", _c(lib, name, "tau_derivatives", n, (Q[t], V[t], A[t]), [(n, n)] * 2),
                 _c(lib, name, "fd_derivatives", n, (Q[t], V[t], A[t]), [(n, n)] * 3)),
                ("Python", py.tau_derivatives(Q[t], V[t], A[t]), py.fd_derivatives(Q[t], V[t], A[t])),
                ("NumPy", [b[t] for b in batch_tau], [b[t] for b in batch_fd])):
            for got, expected in zip((*got_tau, *got_fd), want):
                assert relative(np.asarray(got), expected) <= TOL, where


def test_the_c_derivatives_are_central_differences_of_the_c_dynamics(emitted):
    """NAME_tau_derivatives and NAME_fd_derivatives against central differences of NAME_tau and
    NAME_fd, all four the emitted C."""
    mech, _, _, _, lib, _, _, name = emitted
    n = mech.nv
    Q, V, A = _states(mech, 2, 8)
    step = 1e-6
    for t in range(len(Q)):
        for f, d, outs in (("tau", "tau_derivatives", 2), ("fd", "fd_derivatives", 3)):
            def call(q, v, a):
                return _c(lib, name, f, n, (q, v, a), [(n,)])[0]
            got = _c(lib, name, d, n, (Q[t], V[t], A[t]), [(n, n)] * outs)
            E = np.eye(n) * step
            for k, (dq, dv, da) in enumerate(((E, 0 * E, 0 * E), (0 * E, E, 0 * E), (0 * E, 0 * E, E))[:outs]):
                fd = np.stack([(call(Q[t] + dq[j], V[t] + dv[j], A[t] + da[j])
                                - call(Q[t] - dq[j], V[t] - dv[j], A[t] - da[j])) / (2 * step) for j in range(n)], axis=-1)
                assert relative(got[k], fd) <= 1e-6, (d, k)


def test_emit_without_a_form_chooses_the_derivatives_asked_for(paper_path, tmp_path, capsys):
    """--functions tau_derivatives,fd_derivatives without --form: the derivative forms are
    candidates, the cheapest route of each is emitted and named in the header, and its code agrees
    with Pinocchio; not asked for, no derivative is emitted."""
    assert main(["emit", str(paper_path), "--functions", "tau_derivatives,fd_derivatives", "--quick",
                 "--target", "python", "-o", str(tmp_path)]) == 0
    capsys.readouterr()
    (source,) = tmp_path.glob("*.py")
    text = source.read_text()
    assert "from the form tau-derivatives" in text and "fd-crba-derivatives (derivatives)" in text
    module = import_target({source.name: text}, tmp_path / "import")
    _, ref = ROBOTS["paper"]()
    Q, V, A = _states(load_mechanism(paper_path), 1, 11)
    for got, want in zip((*module.tau_derivatives(Q[0], V[0], A[0]), *module.fd_derivatives(Q[0], V[0], A[0])),
                         (*ref.rnea_derivatives(Q[0], V[0], A[0]), *ref.aba_derivatives(Q[0], V[0], A[0]))):
        assert relative(np.asarray(got), want) <= TOL
    plain = tmp_path / "plain"
    plain.mkdir()
    assert main(["emit", str(paper_path), "--quick", "--target", "python", "-o", str(plain)]) == 0
    assert "derivatives" not in next(plain.glob("*.py")).read_text()


def test_derivatives_of_a_closed_chain_are_not_chosen(tmp_path, capsys):
    five_bar = Path(__file__).resolve().parent.parent / "examples" / "five_bar.toml"
    assert main(["emit", str(five_bar), "--functions", "tau_derivatives", "--quick", "--target", "c",
                 "-o", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "--functions" in err and "'tau_derivatives' is given by no form" in err and len(err.strip().splitlines()) == 1
    assert not any(tmp_path.iterdir())
