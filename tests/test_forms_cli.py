"""``--form`` on the command line: eval prints each form's outputs, build reports its stages, and bad
input (an unknown form, inputs of the wrong length or missing) exits 2 naming the option."""

from __future__ import annotations

import json

import numpy as np
import pytest

from calcgraph.cli import main
from calcgraph.compiler.loading import load_mechanism
from reference import PinocchioReference

Q = [0.3, -1.2, 0.7, 2.0, -0.4, 1.1]
QD = [0.5, -1.0, 2.0, 0.1, -0.7, 1.3]
QDD = [1.0, 0.2, -0.3, 0.8, -2.0, 0.4]


def _csv(v):
    return ",".join(map(str, v))


def _eval(paper_path, capsys, *args):
    assert main(["eval", str(paper_path), f"--q={_csv(Q)}", "--json", *args]) == 0
    return {k: np.array(v) for k, v in json.loads(capsys.readouterr().out).items()}


def test_eval_each_form_matches_pinocchio(paper_path, capsys):
    ref = PinocchioReference(load_mechanism(paper_path))
    q, v, a = np.array(Q), np.array(QD), np.array(QDD)
    doc = _eval(paper_path, capsys, "--form", "tau", f"--qd={_csv(QD)}", f"--qdd={_csv(QDD)}")
    assert set(doc) == {"tau"}
    np.testing.assert_allclose(doc["tau"], ref.rnea(q, v, a), atol=1e-9)
    doc = _eval(paper_path, capsys, "--form", "inertia")
    assert set(doc) == {"H"}
    np.testing.assert_allclose(doc["H"], ref.H(q), atol=1e-9)
    doc = _eval(paper_path, capsys, "--form", "gravity")
    assert set(doc) == {"hG"}
    np.testing.assert_allclose(doc["hG"], ref.hG(q), atol=1e-9)
    doc = _eval(paper_path, capsys, "--form", "coriolis", f"--qd={_csv(QD)}")
    assert set(doc) == {"c", "Cmat"} and doc["Cmat"].shape == (6, 6)
    np.testing.assert_allclose(doc["Cmat"], ref.coriolis_matrix(q, v), atol=1e-9)
    np.testing.assert_allclose(doc["c"], ref.nle(q, v) - ref.hG(q), atol=1e-9)


def test_build_reports_the_stages_of_a_form(paper_path, capsys):
    assert main(["build", str(paper_path), "--form", "tau", "--pipeline", "zero-one,cse", "--report", "json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["form"] == "tau" and [s["name"] for s in doc["stages"]] == ["formed", "zero-one", "cse"]
    assert doc["stages"][1]["mult"] < doc["stages"][0]["mult"]


def test_print_a_form(paper_path, capsys):
    assert main(["print", str(paper_path), "--form", "gravity"]) == 0
    out = capsys.readouterr().out
    assert "\nhG_2 = " in out and "H_1_1" not in out


@pytest.mark.parametrize("args, option, message", [
    (["build", "--form", "newton"], "--form", "unknown form 'newton' (known: closed, tau, inertia, gravity, coriolis, regressor, closed-links, fd, fd-crba, minv, fd-constrained, tau-derivatives, "
     "gravity-derivatives, inertia-derivatives, coriolis-derivatives, fd-derivatives, fd-crba-derivatives, fd-implicit-derivatives)"),
    (["build", "--form", "tau,inertia"], "--form", "one form"),
    (["eval", f"--q={_csv(Q)}", "--form", "tau", f"--qd={_csv(QD[:5])}", f"--qdd={_csv(QDD)}"],
     "--qd", "expected 6 comma-separated numbers"),
    (["eval", f"--q={_csv(Q)}", "--form", "tau", f"--qd={_csv(QD)}"], "--qdd", "needs qdd"),
    (["eval", f"--q={_csv(Q)}", "--form", "tau", f"--qd={_csv(QD)}", "--qdd=1,2,3,4,5,x"], "--qdd", "'x' is not a number"),
    (["eval", f"--q={_csv(Q)}", "--form", "coriolis", f"--qd={_csv(QD)}", "--qdd=1,2"], "--qdd", "expected 6"),
    (["eval", f"--q={_csv(Q)}", "--sigma=1,2,3"], "--sigma", "expected 6"),
    (["compare", "--pipelines", "zero-one", "--form", "nope"], "--form", "unknown form 'nope'"),
])
def test_bad_form_input_exits_2(paper_path, capsys, args, option, message):
    assert main([args[0], str(paper_path), *args[1:]]) == 2
    captured = capsys.readouterr()
    assert captured.err.startswith(f"calcgraph: error: {option}") and message in captured.err
    assert captured.out == "" and "Traceback" not in captured.err


def test_eval_tau_of_a_closed_chain_takes_sigma(root, capsys):
    """τ of the locomotion mechanism's closed chain: H q̈ + q̇ᵀ C q̇ + h^G + B Σ of the closed form."""
    mech = root / "examples" / "locomotion_8dof.toml"
    q, qd, qdd, sigma = [0.1] * 8, [0.2] * 8, [-0.3] * 8, [10, -5, 30, 1, 2, -3]
    args = ["eval", str(mech), f"--q={_csv(q)}", "--json"]
    assert main(args + ["--form", "tau", f"--qd={_csv(qd)}", f"--qdd={_csv(qdd)}"]) == 2
    assert "--sigma: the form 'tau' needs sigma" in capsys.readouterr().err
    assert main(args + ["--form", "tau", f"--qd={_csv(qd)}", f"--qdd={_csv(qdd)}", f"--sigma={_csv(sigma)}"]) == 0
    tau = np.array(json.loads(capsys.readouterr().out)["tau"])
    assert main(args) == 0
    doc = {k: np.array(v) for k, v in json.loads(capsys.readouterr().out).items()}
    P = doc["H"] @ qdd + np.einsum("ikl,k,l->i", doc["C"], qd, qd) + doc["hG"] + doc["B"] @ sigma
    np.testing.assert_allclose(tau, P, atol=1e-9)
