"""Code of several forms in one file: each function from the cheapest form built, its operators as
the graph counts them, C99 and C++ both clean, and the generated C, Python and NumPy functions
against Pinocchio (rnea, crba, computeGeneralizedGravity, computeCoriolisMatrix)."""

from __future__ import annotations

import ctypes
import subprocess
from pathlib import Path

import numpy as np
import pytest

from calcgraph.api import build
from calcgraph.backends._code import CodePrinter
from calcgraph.cli import main
from calcgraph.compiler.forms import form_of
from calcgraph.compiler.loading import load_mechanism
from calcgraph.emit import emit_files, plan, without_reaction
from reference import robots
from test_backends import c_function, c_operators, compile_c, import_target

ROOT = Path(__file__).resolve().parent.parent
FORMS = ("closed", "tau", "inertia", "gravity", "coriolis")
SHAPES = {"tau": ("n",), "inertia": ("n", "n"), "gravity": ("n",), "coriolis": ("n", "n")}
INPUTS = {"tau": ("q", "qd", "qdd"), "inertia": ("q",), "gravity": ("q",), "coriolis": ("q", "qd")}


ROBOTS = robots()


@pytest.fixture(scope="module", params=["paper", "ur5", "tree"])
def emitted(request, tmp_path_factory):
    mech, ref = ROBOTS[request.param]()
    pipelines = {"closed": "zero-one,cse"}  # the closed form small and fast; the others their default
    graphs = [build(mech, pipelines.get(f), form=f).graph for f in FORMS]
    steps = plan(graphs, ["tau", "inertia", "gravity", "coriolis", "model"])
    files = emit_files(steps, ["c", "python", "numpy"])
    where = tmp_path_factory.mktemp(request.param)
    lib = compile_c({k: v for k, v in files.items() if k.endswith((".c", ".h"))}, where)
    name = CodePrinter(graphs[0]).name
    py = import_target({f"{name}.py": files[f"{name}.py"]}, where / "py")
    nb = import_target({f"{name}_batch.py": files[f"{name}_batch.py"]}, where / "nb")
    return mech, ref, graphs, steps, files, lib, py, nb, name, where


def _call(lib, name, function, n, *arrays):
    args = [np.ascontiguousarray(a, dtype=float) for a in arrays]
    shape = tuple(n for _ in SHAPES[function])
    out = np.full(shape, np.nan)
    p = [a.ctypes.data_as(ctypes.POINTER(ctypes.c_double)) for a in (*args, out)]
    getattr(lib, f"{name}_{function}")(*p)
    return out


def test_each_function_comes_from_the_cheapest_form(emitted):
    _, _, graphs, steps, files, *_ = emitted
    printers = {form_of(g): CodePrinter(g) for g in graphs}
    for graph, function in steps:
        costs = {f: p.cost(function) for f, p in printers.items() if p.how(function)}
        chosen = printers[form_of(graph)].cost(function)
        weight = [c.mult + c.add + 4 * (c.sin + c.cos) for c in costs.values()]
        assert chosen.mult + chosen.add + 4 * (chosen.sin + chosen.cos) == min(weight)
    header = next(v for k, v in files.items() if k.endswith(".h"))
    for graph, function in steps:
        assert f"_{function}: from the form {form_of(graph)}" in header


def test_emitted_functions_cost_what_their_graphs_count(emitted):
    _, _, _, steps, files, _, _, _, name, _ = emitted
    source = files[f"{name}.c"]
    for graph, function in steps:
        assert c_operators(c_function(source, f"{name}_{function}")) == CodePrinter(graph).cost(function), function


def test_generated_functions_match_pinocchio(emitted):
    mech, ref, _, _, _, lib, py, nb, name, _ = emitted
    n = mech.n
    rng = np.random.default_rng(4)
    Q, V, A = rng.uniform(-np.pi, np.pi, (5, n)), rng.normal(0, 2, (5, n)), rng.normal(0, 2, (5, n))
    want = {"tau": lambda t: ref.rnea(Q[t], V[t], A[t]), "inertia": lambda t: ref.H(Q[t]),
            "gravity": lambda t: ref.hG(Q[t]), "coriolis": lambda t: ref.coriolis_matrix(Q[t], V[t])}
    states = {"q": Q, "qd": V, "qdd": A}
    batch = {f: getattr(nb, f)(*(states[a] for a in INPUTS[f])) for f in want}
    for t in range(len(Q)):
        for f, ref_of in want.items():
            args = [states[a][t] for a in INPUTS[f]]
            expected = ref_of(t)
            for got, where in ((_call(lib, name, f, n, *args), "C"), (getattr(py, f)(*args), "Python"),
                               (batch[f][t], "NumPy")):
                np.testing.assert_allclose(got, expected, rtol=0, atol=1e-8, err_msg=f"{where} {f} at q={Q[t]}")


def test_the_c_compiles_as_cpp_with_restrict(emitted):
    _, _, _, _, _, _, _, _, name, where = emitted
    src = where / f"{name}.c"
    r = subprocess.run(["g++", "-O2", "-Wall", "-Wextra", "-Werror", "-x", "c++", "-c", str(src),
                        "-o", str(where / "cpp.o")], capture_output=True, text=True)
    assert r.returncode == 0 and not r.stderr, r.stderr


def test_closed_chain_tau_takes_no_sigma_and_closure_gives_b(tmp_path):
    """τ of the form tau for a closed chain is emitted with Σ = 0: the same P as the closed form's
    eq. (1), and B from NAME_closure, taken from the form that gives it cheaper (tau's link
    frames, on the locomotion mechanism), equal to the closed form's."""
    mech = load_mechanism(ROOT / "examples" / "locomotion_8dof.toml")
    tau = build(mech, "zero-one", form="tau").graph
    assert tau.inputs("sigma") and not without_reaction(tau).inputs("sigma")
    closed = build(mech, "zero-one", form="closed").graph
    steps = plan([without_reaction(tau), closed], ["tau", "closure"])
    cheaper = min((tau, closed), key=lambda g: CodePrinter(g).cost("closure").total)
    assert [form_of(g) for g, _ in steps] == ["tau", form_of(cheaper)] == ["tau", "tau"]
    py = import_target({k: v for k, v in emit_files(steps, ["python"]).items()}, tmp_path / "loop")
    ref = import_target({k: v for k, v in emit_files(plan([closed], ["tau", "closure"]), ["python"]).items()},
                        tmp_path / "closed")
    rng = np.random.default_rng(2)
    for _ in range(3):
        q, v, a = rng.uniform(-1, 1, mech.n), rng.normal(size=mech.n), rng.normal(size=mech.n)
        np.testing.assert_allclose(py.tau(q, v, a), ref.tau(q, v, a), atol=1e-9)
        assert py.closure(q).shape == (mech.n, 6)
        np.testing.assert_allclose(py.closure(q), ref.closure(q), atol=1e-12)


def test_emit_cli_picks_functions_and_forms(paper_path, tmp_path, capsys):
    assert main(["emit", str(paper_path), "--form", "tau,gravity", "--functions", "gravity,tau",
                 "--target", "c", "-o", str(tmp_path)]) == 0
    header = (tmp_path / "industrial_6dof.h").read_text()
    assert "void industrial_6dof_tau(const double *q, const double *qd, const double *qdd, double *tau);" in header
    assert "void industrial_6dof_gravity(const double *q, double *g);" in header
    assert "_model" not in header and "_inertia" not in header
    assert main(["emit", str(paper_path), "--form", "inertia", "--pipeline", "inertia=zero-one",
                 "--target", "python", "-o", str(tmp_path)]) == 0
    assert "inertia() comes from the form inertia" in (tmp_path / "industrial_6dof.py").read_text()


@pytest.mark.parametrize("args, option, message", [
    (["--form", "tau", "--functions", "closure"], "--functions", "'closure' needs B, which no form built here gives"),
    (["--form", "tau", "--functions", "inertia"], "--functions", "'inertia' needs H"),
    (["--functions", "tau,lagrange"], "--functions", "unknown function 'lagrange'"),
    (["--form", "tau,newton"], "--form", "unknown form 'newton'"),
    (["--form", "tau", "--pipeline", "inertia=zero-one"], "--pipeline", "the form 'inertia', which --form does not build"),
])
def test_bad_emit_input_exits_2(paper_path, tmp_path, capsys, args, option, message):
    assert main(["emit", str(paper_path), *args, "--target", "c", "-o", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"calcgraph: error: {option}") and message in err
    assert list(tmp_path.iterdir()) == []


def test_symbolic_code_comes_from_one_form(paper_path, tmp_path, capsys):
    """A symbolic model's functions read its constants k (NAME_params): one form's, so several
    symbolic forms at once exit 2; one form gives params first, then its function."""
    assert main(["emit", str(paper_path), "--symbolic", "--form", "tau,gravity", "--target", "c",
                 "-o", str(tmp_path)]) == 2
    assert "--form: the code of a symbolic model comes from one form" in capsys.readouterr().err
    assert main(["emit", str(paper_path), "--symbolic", "--form", "gravity", "--target", "c",
                 "-o", str(tmp_path)]) == 0
    header = (tmp_path / "industrial_6dof.h").read_text()
    assert "void industrial_6dof_params(const double *theta, double *k);" in header
    assert "void industrial_6dof_gravity(const double *q, const double *k, double *g);" in header
