"""The native benchmark's reference code (benches/bench_native.py, benches/native/): CasADi's SX
dynamics equal Pinocchio's on random chains and trees, and its operation counter counts calcgraph's
C as compiler.counting counts the graph and CasADi's C as its SX instructions. Nothing is timed."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import numpy as np
import pytest

ca = pytest.importorskip("casadi")

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benches"))

import bench_native  # noqa: E402
import sx_dynamics  # noqa: E402
from bench_generic import count_instructions  # noqa: E402

from calcgraph.api import build  # noqa: E402
from calcgraph.backends.base import needed  # noqa: E402
from calcgraph.backends.c import emit_c  # noqa: E402
from calcgraph.compiler.counting import count  # noqa: E402
from calcgraph.compiler.identification import grouping_rules  # noqa: E402
from calcgraph.compiler.loading import load_mechanism  # noqa: E402
from mechanisms import random_mechanism  # noqa: E402
from reference import PinocchioReference  # noqa: E402


def reference(ref: PinocchioReference, q, qd, qdd) -> dict[str, np.ndarray]:
    """Every quantity of sx_dynamics from Pinocchio, in the benchmark's row-major layout."""
    zero = np.zeros_like(q)
    g = ref.model.gravity.linear.copy()
    ref.model.gravity.linear = np.zeros(3)
    try:
        c = ref.rnea(q, qd, zero)
    finally:
        ref.model.gravity.linear = g
    C = ref.C(q)
    H = ref.H(q)
    Y = ref.torque_regressor(q, qd, qdd)
    columns = list(grouping_rules(ref.mech).columns)
    return {"tau": ref.rnea(q, qd, qdd), "H": H.ravel(), "hG": ref.hG(q), "nle": ref.rnea(q, qd, zero),
            "c": c, "Cmat": np.einsum("ikl,l->ik", C, qd).ravel(),
            "model": np.concatenate([H.ravel(), C.ravel(), ref.hG(q)]), "Y": Y.ravel(),
            "Yb": Y[:, columns].ravel(), "fd": ref.aba(q, qd, qdd),  # (fd takes qdd as the joint forces)
            **derivatives(ref, q, qd, qdd)}


def derivatives(ref: PinocchioReference, q, qd, qdd) -> dict[str, np.ndarray]:
    """The SX Jacobians' references: computeRNEADerivatives and computeABADerivatives (qdd as the
    joint forces), row-major, each matrix after the other."""
    return {"dtau": np.concatenate([m.ravel() for m in ref.rnea_derivatives(q, qd, qdd)]),
            "dfd": np.concatenate([m.ravel() for m in ref.aba_derivatives(q, qd, qdd)])}


@pytest.mark.parametrize("mech", [
    random_mechanism(3, 5, prismatic=0.4, rotated=True),
    random_mechanism(8, 6, tree=True, prismatic=0.3, rotated=True),
    load_mechanism(ROOT / "examples" / "paper_6dof.toml"),
], ids=["chain", "tree", "paper"])
def test_sx_dynamics_match_pinocchio(mech):
    ref = PinocchioReference(mech)
    fs = sx_dynamics.functions(mech, "t")
    assert set(fs) == set(sx_dynamics.QUANTITIES)
    rng = np.random.default_rng(5)
    for _ in range(4):
        q, qd, qdd = rng.uniform(-3, 3, mech.n), rng.uniform(-2, 2, mech.n), rng.uniform(-5, 5, mech.n)
        expected = reference(ref, q, qd, qdd)
        for what, f in fs.items():
            got = np.array(f(q, qd, qdd)).ravel()
            assert f.sparsity_out(0).is_dense(), what
            np.testing.assert_allclose(got, expected[what], rtol=0, atol=1e-10 * max(1, np.abs(expected[what]).max()),
                                       err_msg=what)


def test_sx_dynamics_of_a_floating_base_match_pinocchio():
    """The free-flyer's SX Newton-Euler, CRBA, gravity, c, Coriolis matrix (Pinocchio's, with the
    base columns' ½ H (v × e_k)), regressor, articulated-body algorithm and the Jacobians of
    Newton-Euler and of the articulated-body algorithm along the tangent space equal Pinocchio's
    at random unit quaternions."""
    from test_floating import random_floating, states

    mech = random_floating(21, 5, tree=True, prismatic=0.3, rotated=True)
    ref = PinocchioReference(mech)
    quantities = [q for q in sx_dynamics.QUANTITIES if q not in ("model", "Yb")]
    fs = sx_dynamics.functions(mech, "f", quantities)
    Q, V, A = states(mech, 3)
    n = mech.nv
    for q, v, a in zip(Q, V, A):
        expected = {"tau": ref.rnea(q, v, a), "H": ref.H(q).ravel(), "hG": ref.hG(q), "nle": ref.nle(q, v),
                    "c": ref.nle(q, v) - ref.hG(q), "Cmat": ref.coriolis_matrix(q, v).ravel(),
                    "Y": ref.torque_regressor(q, v, a).ravel(), "fd": ref.aba(q, v, a), **derivatives(ref, q, v, a)}
        for what, f in fs.items():
            got = np.array(f(q, v, a)).ravel()
            assert got.shape == expected[what].shape, what
            np.testing.assert_allclose(got, expected[what], rtol=0,
                                       atol=1e-10 * max(1, np.abs(expected[what]).max()), err_msg=what)
    assert fs["H"].size1_in(0) == mech.nq and fs["H"].size1_in(1) == n


def test_c_operations_count_calcgraph_c_as_the_graph():
    mech = random_mechanism(2, 3, prismatic=0.3)
    graph = build(mech, "zero-one").graph
    files = emit_c(graph, "cnt")
    source = files["cnt.c"]
    assert bench_native.prototypes(files["cnt.h"], "cnt") == {
        "model": [(True, "q"), (False, "H"), (False, "C"), (False, "hG")],
        "tau": [(True, "q"), (True, "qd"), (True, "qdd"), (False, "tau")],
        "inertia": [(True, "q"), (False, "H")]}
    got = bench_native.c_operations(source, "cnt_model")
    assert got.pop("other") == 0
    assert got == count(graph).as_dict()
    inertia = count(graph, needed(graph, [o for o in graph.outputs if o.startswith("H_")]))
    assert {k: v for k, v in bench_native.c_operations(source, "cnt_inertia").items() if k != "other"} == \
        inertia.as_dict()


def test_c_operations_count_casadi_c_as_its_instructions(tmp_path):
    mech = random_mechanism(4, 3, rotated=True)
    fs = sx_dynamics.functions(mech, "cas_cnt", quantities=("tau", "H", "Cmat"))
    gen = ca.CodeGenerator("cas_cnt.c", {"with_header": True})
    for f in fs.values():
        gen.add(f)
    gen.generate(str(tmp_path) + "/")
    source = (tmp_path / "cas_cnt.c").read_text()
    for what, f in fs.items():
        inner = re.search(rf"int {f.name()}\(const casadi_real\*\* arg.*?return (casadi_f\d+)\(", source, re.S)
        assert inner is not None
        assert bench_native.c_operations(source, inner.group(1)) == count_instructions(f), what


def test_pinocchio_model_file_keeps_the_joints(tmp_path):
    """The text model for the C++ harness: an unaligned axis along +x/+y/+z becomes RX/RY/RZ."""
    mech = load_mechanism(ROOT / "examples" / "paper_6dof.toml")
    path = tmp_path / "m.txt"
    bench_native.write_model(bench_native.pinocchio_model(ROOT / "examples" / "paper_6dof.toml", mech), path)
    lines = [x.split() for x in path.read_text().splitlines() if not x.startswith("#")]
    assert lines[0][0] == "gravity" and [float(x) for x in lines[0][1:]] == [0.0, 0.0, -9.81]
    assert [x[1] for x in lines[1:]] == ["RZ", "RX", "RX", "RX", "RZ", "RY"]
    assert [int(x[0]) for x in lines[1:]] == list(range(6))
    assert all(len(x) == 2 + 3 + 9 + 3 + 1 + 3 + 9 for x in lines[1:])


def test_adapters_follow_the_prototypes():
    """Functions that main's C target does not emit yet are picked up from their prototypes; an
    output the row does not need goes to scratch, one with another input is left out."""
    protos = {"tau": [(True, "q"), (True, "qd"), (True, "qdd"), (False, "tau")],
              "gravity": [(True, "q"), (False, "g")],
              "coriolis": [(True, "q"), (True, "qd"), (False, "c"), (False, "Cmat")],
              "model": [(True, "q"), (False, "H"), (False, "C"), (False, "hG")],
              "closure": [(True, "q"), (False, "B")],
              "inertia": [(True, "q"), (True, "sigma"), (False, "H")]}
    source, rows = bench_native.calcgraph_adapters("x", protos, 3)
    assert [(r["quantity"], r["via"]) for r in rows] == [
        ("tau", "x_tau"), ("hG", "x_gravity"), ("Cmat", "x_coriolis"), ("c", "x_coriolis"), ("model", "x_model"),
        ("nle", "x_tau(q, q̇, 0)")]
    assert "x_gravity(q, out + 0);" in source
    assert "x_coriolis(q, qd, scratch, out + 0);" in source and "x_coriolis(q, qd, out + 0, scratch);" in source
    assert "x_model(q, out + 0, out + 9, out + 36);" in source
    assert "x_tau(q, qd, zero, out);" in source and "x_tau(q, zero, zero, out)" not in source
    _, rows = bench_native.calcgraph_adapters("x", {"tau": protos["tau"]}, 3, form="tau")
    assert [(r["quantity"], r["via"]) for r in rows] == [
        ("tau", "x_tau [--form tau]"), ("nle", "x_tau(q, q̇, 0) [--form tau]"), ("hG", "x_tau(q, 0, 0) [--form tau]")]


def test_regressor_rows(tmp_path):
    """NAME_regressor and NAME_base_regressor become the rows Y and Yb, and the model file lists
    the base columns that the harness's Pinocchio rows keep."""
    protos = {"regressor": [(True, "q"), (True, "qd"), (True, "qdd"), (False, "Y")],
              "base_regressor": [(True, "q"), (True, "qd"), (True, "qdd"), (False, "Yb")]}
    source, rows = bench_native.calcgraph_adapters("x", protos, 3, form="regressor")
    assert [(r["quantity"], r["via"]) for r in rows] == [
        ("Y", "x_regressor [--form regressor]"), ("Yb", "x_base_regressor [--form regressor]")]
    assert "x_base_regressor(q, qd, qdd, out + 0);" in source
    mech = load_mechanism(ROOT / "examples" / "paper_6dof.toml")
    path = tmp_path / "m.txt"
    columns = list(grouping_rules(mech).columns)
    bench_native.write_model(bench_native.pinocchio_model(ROOT / "examples" / "paper_6dof.toml", mech), path,
                             columns)
    line = next(x.split() for x in path.read_text().splitlines() if x.startswith("base_columns"))
    assert [int(c) for c in line[1:]] == columns and len(columns) == 36
