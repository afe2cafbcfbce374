"""The form closed-links (compiler.forms.closed_links): H, the Christoffel symbols C and h^G from
composite rigid bodies in link frames, against Pinocchio (crba, rnea polarised with g = 0 and
q̈ = 0, computeGeneralizedGravity) and against the closed form; the derivative relation it is built
on; its emitted C; bad input."""

from __future__ import annotations

import numpy as np
import pytest

from calcgraph.api import build
from calcgraph.backends._code import CodePrinter
from calcgraph.cli import main
from calcgraph.compiler.errors import InputError
from calcgraph.compiler.evaluate import model_arrays
from calcgraph.compiler.forms import form_model, form_of
from calcgraph.compiler.loading import load_mechanism
from calcgraph.emit import emit_files, plan
from calcgraph.passes.zero_one import ZeroOne
from reference import random_states, robots
from test_backends import CModel, compile_c

ROBOTS = robots()


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_closed_links_matches_pinocchio(name):
    mech, ref = ROBOTS[name]()
    graph = form_model(mech, "closed-links")
    ZeroOne().run(graph)
    graph.verify()
    Q, _, _ = random_states(mech.n, samples=4, seed=8)
    got = model_arrays(graph, Q)
    for t, q in enumerate(Q):
        for key, want in (("H", ref.H), ("C", ref.C), ("hG", ref.hG)):
            np.testing.assert_allclose(got[key][t], want(q), rtol=0, atol=1e-9, err_msg=f"{name} {key} at q={q}")


@pytest.mark.parametrize("name", ["paper", "prismatic-chain", "tree"])
def test_closed_links_equals_the_closed_form(name):
    mech, _ = ROBOTS[name]()
    Q, _, _ = random_states(mech.n, samples=5, seed=9)
    links, closed = model_arrays(form_model(mech, "closed-links"), Q), model_arrays(form_model(mech, "closed"), Q)
    for key in ("H", "C", "hG"):
        np.testing.assert_allclose(links[key], closed[key], rtol=0, atol=1e-10, err_msg=key)
    assert set(form_model(mech, "closed-links").outputs) == set(form_model(mech, "closed").outputs)


def test_the_symbols_give_the_derivatives_of_h():
    """∂H_ik/∂q_l = C^i_kl + C^k_il (the Christoffel symbols of the first kind, ERRATA), by central
    differences of the form's own H on a tree with prismatic joints; and C^i_kl = C^i_lk."""
    mech, _ = ROBOTS["tree"]()
    graph = form_model(mech, "closed-links")
    q = random_states(mech.n, samples=1, seed=4)[0][0]
    C = model_arrays(graph, q[None])["C"][0]
    h = 1e-6
    for l in range(mech.n):
        dq = np.zeros(mech.n)
        dq[l] = h
        dH = (model_arrays(graph, (q + dq)[None])["H"][0] - model_arrays(graph, (q - dq)[None])["H"][0]) / (2 * h)
        np.testing.assert_allclose(dH, C[:, :, l] + C[:, :, l].T, atol=1e-6, err_msg=f"dH/dq_{l + 1}")
    np.testing.assert_allclose(C, C.transpose(0, 2, 1), atol=1e-12)


@pytest.mark.parametrize("name", ["ur5", "tree"])
def test_emitted_model_of_the_cheaper_form_matches_pinocchio(name, tmp_path):
    """emit --form closed,closed-links: NAME_model comes from the cheaper form, and the C of
    closed-links' model agrees with Pinocchio."""
    mech, ref = ROBOTS[name]()
    graphs = [build(mech, "zero-one,cse", form=f).graph for f in ("closed", "closed-links")]
    costs = [CodePrinter(g).cost("model") for g in graphs]
    steps = plan(graphs, ["model"])
    weight = [c.mult + c.add + 4 * (c.sin + c.cos) for c in costs]
    assert form_of(steps[0][0]) == ("closed", "closed-links")[int(np.argmin(weight))]
    files = emit_files([(graphs[1], "model")], ["c"])
    lib = compile_c({k: v for k, v in files.items() if k.endswith((".c", ".h"))}, tmp_path)
    c = CModel(lib, CodePrinter(graphs[1]).name, mech.n)
    for q in random_states(mech.n, samples=3, seed=5)[0]:
        H, C, hG = c.model(q)
        np.testing.assert_allclose(H, ref.H(q), atol=1e-9)
        np.testing.assert_allclose(C, ref.C(q), atol=1e-9)
        np.testing.assert_allclose(hG, ref.hG(q), atol=1e-8)


def test_a_closed_chain_is_refused(root, capsys):
    path = root / "examples" / "locomotion_8dof.toml"
    with pytest.raises(InputError, match="closed-links models open chains and trees"):
        form_model(load_mechanism(path), "closed-links")
    assert main(["build", str(path), "--form", "closed-links"]) == 2
    captured = capsys.readouterr()
    assert captured.err.startswith("calcgraph: error: --form") and "needs --form closed" in captured.err
    assert captured.out == "" and "Traceback" not in captured.err
