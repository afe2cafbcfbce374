"""The code of a symbolic model: ``NAME_params(theta, k)`` computes the constants once per
parameter set, every other function takes k (C, Python, NumPy); θ's order is in the header and in
``NAME_theta_names``; given θ, the code matches Pinocchio with those parameters; a numeric model's
code keeps its signatures."""

from __future__ import annotations

import ctypes
import random
import re
from fractions import Fraction

import numpy as np
import pytest

from calcgraph.api import build
from calcgraph.backends.c import emit_c
from calcgraph.backends.numpy_batch import emit_numpy
from calcgraph.backends.python import emit_python
from calcgraph.compiler.mechanism import make_symbolic, with_values
from calcgraph.compiler.loading import load_mechanism
from reference import PinocchioReference
from test_backends import c_function, c_operators, compile_c, import_target

PAPER_HOIST = ('zero-one,select{start="Q*,e*"},expand,trig,cse,products,monomials,substitute,'
               'expand,trig,hoist,cse,products,monomials')


@pytest.fixture(scope="module")
def symbolic(paper_path):
    mech = make_symbolic(load_mechanism(paper_path), "all")
    return mech, build(mech, PAPER_HOIST)


def _theta(mech, seed):
    rng = random.Random(seed)
    values = {n: Fraction(rng.randint(500, 1500), 1000) for n in mech.symbols()}
    return values, np.array([float(values[n]) for n in mech.symbols()])


def _p(a):
    return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))


def test_c_takes_theta_and_k_and_matches_pinocchio(symbolic, tmp_path):
    mech, result = symbolic
    files = emit_c(result.graph)
    name = "industrial_6dof"
    header = files[f"{name}.h"]
    ntheta = int(re.search(r"#define INDUSTRIAL_6DOF_NTHETA (\d+)", header).group(1))
    nk = int(re.search(r"#define INDUSTRIAL_6DOF_NK (\d+)", header).group(1))
    assert ntheta == len(mech.symbols()) == 35 and nk > 0
    assert "[0] g_z," in header and "[4] r_1_z," in header  # θ's order, named
    for sig in ("void industrial_6dof_params(const double *theta, double *k);",
                "void industrial_6dof_model(const double *q, const double *k, double *H, double *C, double *hG);",
                "void industrial_6dof_tau(const double *q, const double *qd, const double *qdd, const double *k, double *tau);",
                "void industrial_6dof_inertia(const double *q, const double *k, double *H);",
                "extern const char *const industrial_6dof_theta_names[INDUSTRIAL_6DOF_NTHETA];"):
        assert sig in header, sig
    lib = compile_c(files, tmp_path / "c")
    names = (ctypes.c_char_p * ntheta).in_dll(lib, f"{name}_theta_names")
    assert [n.decode() for n in names] == list(mech.symbols())
    n = mech.n
    for seed in (1, 2):
        values, theta = _theta(mech, seed)
        k = np.full(nk, np.nan)
        lib.industrial_6dof_params(_p(theta), _p(k))
        assert np.isfinite(k).all()
        ref = PinocchioReference(with_values(mech, values))
        rng = np.random.default_rng(seed)
        for _ in range(5):
            q, qd, qdd = (rng.uniform(-2, 2, n) for _ in range(3))
            H, C, hG, tau, H2 = (np.full(s, np.nan) for s in ((n, n), (n, n, n), n, n, (n, n)))
            lib.industrial_6dof_model(_p(q), _p(k), _p(H), _p(C), _p(hG))
            lib.industrial_6dof_tau(_p(q), _p(qd), _p(qdd), _p(k), _p(tau))
            lib.industrial_6dof_inertia(_p(q), _p(k), _p(H2))
            np.testing.assert_allclose(H, ref.H(q), rtol=0, atol=1e-9)
            np.testing.assert_allclose(C, ref.C(q), rtol=0, atol=1e-9)
            np.testing.assert_allclose(hG, ref.hG(q), rtol=0, atol=1e-9)
            np.testing.assert_allclose(tau, ref.rnea(q, qd, qdd), rtol=0, atol=1e-8)
            np.testing.assert_array_equal(H2, H)


def test_the_code_costs_what_the_report_counts_per_configuration_and_per_parameter_set(symbolic):
    mech, result = symbolic
    last = result.report.stages[-1]
    source = emit_c(result.graph)["industrial_6dof.c"]
    assert c_operators(c_function(source, "industrial_6dof_model")) == last.count
    once = c_operators(c_function(source, "industrial_6dof_params"))
    assert (once.mult, once.add) == (last.per_parameter_set.mult, last.per_parameter_set.add)
    assert "theta" not in "".join(c_function(source, "industrial_6dof_model"))


def test_python_and_numpy_take_theta_the_same_way(symbolic, tmp_path):
    mech, result = symbolic
    py = import_target(emit_python(result.graph), tmp_path / "py")
    nb = import_target(emit_numpy(result.graph), tmp_path / "nb")
    assert py.THETA_NAMES == nb.THETA_NAMES == mech.symbols() and py.NTHETA == 35
    values, theta = _theta(mech, 3)
    k = py.params(theta)
    assert k.shape == (py.NK,)
    np.testing.assert_array_equal(nb.params(list(theta)), k)
    ref = PinocchioReference(with_values(mech, values))
    Q = np.random.default_rng(3).uniform(-2, 2, size=(4, mech.n))
    H, C, hG = nb.model(Q, k)
    for t, q in enumerate(Q):
        Hp, Cp, hGp = py.model(q, k)
        np.testing.assert_allclose(Hp, ref.H(q), rtol=0, atol=1e-9)
        np.testing.assert_allclose(Cp, ref.C(q), rtol=0, atol=1e-9)
        np.testing.assert_allclose(hGp, ref.hG(q), rtol=0, atol=1e-9)
        np.testing.assert_allclose(H[t], Hp, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(C[t], Cp, rtol=1e-13, atol=1e-13)
        qd = np.ones(mech.n)
        np.testing.assert_allclose(py.tau(q, qd, qd, k), ref.rnea(q, qd, qd), rtol=0, atol=1e-8)
        np.testing.assert_allclose(nb.tau(Q[t:t + 1], [qd], [qd], k)[0], ref.rnea(q, qd, qd), rtol=0, atol=1e-8)
    for call in (lambda: py.params(theta[:-1]), lambda: py.model(Q[0], k[:-1]), lambda: nb.model(Q, list(k) + [0.0])):
        with pytest.raises(ValueError, match="values; the model has"):
            call()


def test_a_numeric_models_code_keeps_its_signatures(paper_path):
    graph = build(paper_path, "zero-one").graph
    header = emit_c(graph)["industrial_6dof.h"]
    assert "void industrial_6dof_model(const double *q, double *H, double *C, double *hG);" in header
    assert "params" not in header and "NTHETA" not in header and "const double *k" not in header
    module = emit_python(graph)["industrial_6dof.py"]
    assert "def model(q):" in module and "def params" not in module and "THETA_NAMES" not in module


def test_a_symbolic_closed_chain_has_closure_with_k(tmp_path):
    from calcgraph.compiler.evaluate import model_arrays
    from conftest import ROOT

    mech = make_symbolic(load_mechanism(ROOT / "examples" / "locomotion_8dof.toml"))
    result = build(mech, "zero-one,hoist")
    py = import_target(emit_python(result.graph), tmp_path / "py")
    assert "closure" in dir(py)
    values, theta = _theta(mech, 4)
    k = py.params(theta)
    q = np.random.default_rng(4).uniform(-1, 1, mech.n)
    expected = model_arrays(result.graph, q, {n: float(v) for n, v in values.items()})
    np.testing.assert_allclose(py.closure(q, k), expected["B"][0], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(py.model(q, k)[0], expected["H"][0], rtol=1e-12, atol=1e-12)
