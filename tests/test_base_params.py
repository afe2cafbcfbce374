"""Base parameters (compiler/identification.py, calcgraph base-params): the grouping rules and the
numerical method (QR with column pivoting of Y stacked at exact random states) give the same count
and the same combinations on the paper robot, the UR5, the Panda, the Solo 12, random chains and
trees with prismatic joints, and mechanisms with the special geometries the rules single out;
Y_b θ_b = τ against Pinocchio; a sample too small for the rank is reported; bad input exits 2."""

from __future__ import annotations

import json
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from calcgraph.cli import main
from calcgraph.compiler.evaluate import model_arrays
from calcgraph.compiler.standard import standard_parameters
from calcgraph.compiler.identification import (SampleTooSmall, combinations_on, grouping_rules,
                                               numerical_base, qr_pivoted)
from calcgraph.compiler.mechanism import mechanism_from_dict
from calcgraph.compiler.loading import load_mechanism
from calcgraph.identify import regressor_graph
from mechanisms import random_mechanism
from reference import PinocchioReference, PinocchioUrdfReference

ROOT = Path(__file__).resolve().parent.parent
FIXTURES = Path(__file__).resolve().parent / "fixtures"


def _joint(name, axis, from_parent, to_joint, kind="revolute"):
    return {"name": name, "type": kind, "axis": axis, "from_parent": from_parent, "to_joint": to_joint,
            "mass": 1.5, "inertia": [[0.1, 0.01, 0.02], [0.01, 0.2, 0.03], [0.02, 0.03, 0.25]]}


def _special(name, gravity, *joints):
    return lambda: mechanism_from_dict({"name": name, "gravity": gravity, "joint": list(joints)})


SPECIAL = {  # the geometries each rule is about, with gravity along and across their axes
    "scara": _special("scara", [0, 0, -9.81], _joint("a", [0, 0, 1], [0, 0, 0.3], [-0.2, 0.01, 0.02]),
                      _joint("b", [0, 0, 1], [0.2, 0, 0], [-0.15, 0.02, 0.01]),
                      _joint("c", [0, 0, 1], [0.15, 0, 0], [0.01, 0.02, 0.1], "prismatic"),
                      _joint("d", [0, 0, 1], [0, 0, -0.1], [0.01, 0.02, 0.03])),
    "planar-vertical": _special("planar", [0, 0, -9.81], _joint("a", [0, 1, 0], [0, 0, 0], [-0.2, 0.01, 0.02]),
                                _joint("b", [0, 1, 0], [0.2, 0, 0], [-0.15, 0.02, 0.01]),
                                _joint("c", [0, 1, 0], [0.15, 0, 0], [-0.1, 0.02, 0.03])),
    "cylindrical": _special("cyl", [0, -9.81, 0], _joint("a", [0, 0, 1], [0, 0, 0], [0.01, 0.01, 0.02]),
                            _joint("b", [0, 0, 1], [0, 0, 0.2], [0.01, 0.02, 0.01], "prismatic"),
                            _joint("c", [1, 0, 0], [0, 0, 0.1], [-0.1, 0.02, 0.03], "prismatic")),
    "coaxial-no-gravity": _special("coax", [0, 0, 0], _joint("a", [1, 0, 0], [0, 0, 0], [0.01, 0.01, 0.02]),
                                   _joint("b", [1, 0, 0], [0.3, 0, 0], [0.01, 0.02, 0.01])),
    "translating": _special("ppr", [0, 0, -9.81],
                            _joint("a", [0, 0, 1], [0, 0, 0], [0.01, 0.01, 0.02], "prismatic"),
                            _joint("b", [1, 0, 0], [0, 0, 0.2], [0.01, 0.02, 0.01], "prismatic"),
                            _joint("c", [0, 1, 0], [0, 0, 0.1], [-0.1, 0.02, 0.03])),
}

ROBOTS = {
    "paper": lambda: load_mechanism(ROOT / "examples" / "paper_6dof.toml"),
    "ur5": lambda: load_mechanism(FIXTURES / "ur5.urdf"),
    "panda": lambda: load_mechanism(FIXTURES / "panda_arm.urdf"),
    "solo12": lambda: load_mechanism(FIXTURES / "solo12.urdf"),
    "chain": lambda: random_mechanism(51, 6, rotated=True),
    "prismatic-chain": lambda: random_mechanism(52, 5, prismatic=0.5),
    "tree": lambda: random_mechanism(53, 8, tree=True, prismatic=0.3, rotated=True),
    **SPECIAL,
}


@pytest.fixture(scope="module", params=sorted(ROBOTS))
def analysed(request):
    mech = ROBOTS[request.param]()
    graph = regressor_graph(mech)
    return request.param, mech, graph, grouping_rules(mech), numerical_base(graph, samples=24, seed=1)


def test_rules_and_numbers_agree(analysed):
    """The same b as the exact rank of the stacked Y, the same zero columns, and the rules'
    columns with exactly the rules' combinations (W = W_b K on the exact sample)."""
    name, mech, graph, rules, numeric = analysed
    assert rules.count == numeric.rank == numeric.qr_rank == numeric.base.count, name
    checked = combinations_on(numeric.samples, rules.columns, rules.standard, "check")
    assert checked.same_as(rules), name
    W = numeric.samples
    zero = [rules.standard[j] for j in range(W.ncols()) if all(W[i, j] == 0 for i in range(W.nrows()))]
    assert zero == rules.zero_columns()
    # the numerical method's own columns span the same combinations
    from flint import fmpq, fmpq_mat

    def mat(base):
        return [[fmpq(c.numerator, c.denominator) for j in range(W.ncols())
                 for c in [base.combinations[k].get(j, Fraction(0))]] for k in range(base.count)]

    both = mat(rules) + mat(numeric.base)
    stacked = fmpq_mat(len(both), W.ncols(), [x for row in both for x in row])
    assert stacked.rank() == rules.count


def test_the_base_regressor_gives_tau(analysed):
    """Y_b θ_b = τ = rnea, with θ_b = K θ of the mechanism's own parameters, at random float
    states (not the sample's); and Y = Y_b K."""
    name, mech, graph, rules, _ = analysed
    ref = PinocchioUrdfReference(FIXTURES / f"{'panda_arm' if name == 'panda' else name}.urdf", mech) \
        if name in ("ur5", "panda", "solo12") else PinocchioReference(mech)
    rng = np.random.default_rng(4)
    Q, V, A = (rng.uniform(-3, 3, (4, mech.n)), rng.normal(0, 2, (4, mech.n)), rng.normal(0, 2, (4, mech.n)))
    Y = model_arrays(graph, Q, qd=V, qdd=A)["Y"]
    Yb = Y[:, :, list(rules.columns)]
    theta_b = np.array([float(x) for x in rules.values(standard_parameters(mech))])
    K = rules.matrix()
    for t in range(4):
        np.testing.assert_allclose(Yb[t] @ theta_b, ref.rnea(Q[t], V[t], A[t]), rtol=0, atol=1e-8)
        np.testing.assert_allclose(Yb[t] @ K, Y[t], rtol=0, atol=1e-9 * max(1, np.abs(Y[t]).max()))


def test_the_standard_count_is_pinocchios(analysed):
    name, mech, _, rules, _ = analysed
    if name in SPECIAL or name in ("chain", "prismatic-chain", "tree", "paper"):
        model = PinocchioReference(mech).model
    else:
        import pinocchio as pin

        model = pin.buildModelFromUrdf(str(FIXTURES / f"{'panda_arm' if name == 'panda' else name}.urdf"))
    assert len(rules.standard) == 10 * (model.njoints - 1) == 10 * mech.n


def test_paper_robot_combinations_are_exact(paper_path):
    """The grouping rules' combinations for the paper robot (rational geometry): exact decimals,
    e.g. link 1, turning about the vertical axis, keeps only Izz_1 with what its children move
    into it, and its other nine columns are 0."""
    mech = load_mechanism(paper_path)
    rules = grouping_rules(mech)
    assert rules.count == 36
    names = rules.names()
    k = names.index("IzzR_1")
    assert rules.standard[rules.columns[k]] == "Izz_1"
    assert all(isinstance(c, Fraction) for row in rules.combinations for c in row.values())
    combo = {rules.standard[j]: c for j, c in rules.combinations[k].items()}
    assert combo["Izz_1"] == combo["Izz_2"] == 1  # joint 2 turns about x: λ = Izz_2 moves to link 1
    assert combo["m_3"] == Fraction("0.64")  # m_3 moved to O_2, 0.8 off axis 1
    assert rules.zero_columns()[:9] == ["m_1", "mx_1", "my_1", "mz_1", "Ixx_1", "Ixy_1", "Iyy_1", "Ixz_1", "Iyz_1"]
    assert rules.describe(k).startswith("IzzR_1 = Izz_1 + ")


def test_qr_with_column_pivoting():
    rng = np.random.default_rng(0)
    A = rng.normal(size=(12, 5))
    A[:, 3] = 2 * A[:, 0] - A[:, 1]
    A[:, 4] *= 10
    perm, diag = qr_pivoted(A)
    assert perm[0] == 4  # the largest column first
    assert np.sum(diag > 1e-9 * diag[0]) == 4
    R = np.linalg.qr(A[:, perm])[1]
    np.testing.assert_allclose(np.abs(np.diag(R))[:4], diag[:4], rtol=1e-10)


def test_a_sample_too_small_is_reported_not_guessed(paper_path):
    graph = regressor_graph(load_mechanism(paper_path))
    with pytest.raises(SampleTooSmall, match="still growing at 4 random states"):
        numerical_base(graph, samples=4)
    with pytest.raises(SampleTooSmall, match="at least 3"):
        numerical_base(graph, samples=2)


def test_cli_prints_the_base_parameters(paper_path, capsys):
    assert main(["base-params", str(paper_path)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("industrial-6dof: 60 standard parameters, 36 base parameters (grouping rules;")
    assert "the same count, the same zero columns, and the rules' columns give the rules' combinations" in out
    assert "\nIzzR_1 = Izz_1 + " in out
    assert main(["base-params", str(paper_path), "--json", "--method", "numeric"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["count"] == doc["rules"]["count"] == doc["numerical"]["rank"] == 36 and doc["agree"]
    assert doc["method"] == "QR with column pivoting" and len(doc["base"]) == 36
    mech = load_mechanism(paper_path)
    theta = dict(zip(doc["standard"], standard_parameters(mech)))
    for b in doc["base"]:  # each value is its combination of the standard parameters
        assert b["value"] == pytest.approx(float(sum(Fraction(c) * theta[p] for p, c in b["combination"].items())))


@pytest.mark.parametrize("args, message", [
    (["examples/locomotion_8dof.toml"], "key 'loop': the regressor and the base parameters"),
    (["model.db"], "model.db: base-params takes a mechanism file"),
    (["examples/paper_6dof.toml", "--samples", "4"], "--samples: the rank of Y is still growing"),
    (["examples/paper_6dof.toml", "--samples", "1"], "take at least 3"),
    (["examples/paper_6dof.toml", "--samples", "100000"], "--samples: 100000 states: at most 200"),
])
def test_bad_input_exits_2(args, message, capsys, monkeypatch):
    monkeypatch.chdir(ROOT)
    assert main(["base-params", *args]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_the_identification_example_recovers_the_truth_without_noise(capsys):
    """examples/identification: least squares through the emitted NumPy base regressor, on torques
    from Pinocchio's rnea; without noise the estimates are the true base parameters."""
    import importlib.util

    path = ROOT / "examples" / "identification" / "identify_panda.py"
    spec = importlib.util.spec_from_file_location("identify_panda", path)
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    assert example.main(["--noise", "0", "--samples", "300"]) == 0
    out = capsys.readouterr().out
    assert "43 base parameters; 300 states" in out
    rows = [line.split() for line in out.splitlines()[5:]]
    assert len(rows) == 43
    for name, truth, estimate, *_ in rows:
        assert abs(float(estimate) - float(truth)) <= 1e-4 * max(1.0, abs(float(truth))), name
