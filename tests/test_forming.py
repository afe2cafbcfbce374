"""Model forming (eqs. (2)-(6)) against Pinocchio, the independent reference."""

import pytest

from calcgraph.compiler.forms import form_model
from calcgraph.compiler.loading import load_mechanism
from calcgraph.compiler.pipeline import PassManager, parse_pipeline
from mechanisms import random_mechanism
from reference import assert_matches_pinocchio


def test_paper_robot_matches_pinocchio(paper_path):
    mech = load_mechanism(paper_path)
    g = form_model(mech)
    g.verify()
    assert_matches_pinocchio(g, mech, samples=60)


@pytest.mark.parametrize("n", range(2, 9))
def test_random_serial_chain_matches_pinocchio(n):
    mech = random_mechanism(100 + n, n)
    g = form_model(mech)
    g.verify()
    PassManager(parse_pipeline("zero-one")).run(g)
    g.verify()
    assert_matches_pinocchio(g, mech, samples=50, seed=n)


def test_outputs_are_named_and_complete(paper_path):
    g = form_model(load_mechanism(paper_path))
    n = 6
    assert len([o for o in g.outputs if o.startswith("H_")]) == n * (n + 1) // 2
    assert len([o for o in g.outputs if o.startswith("C_")]) == n * n * (n + 1) // 2
    assert [o for o in g.outputs if o.startswith("hG_")] == [f"hG_{i}" for i in range(1, 7)]
    assert "C_2_6_5" in g.outputs and "C_2_5_6" not in g.outputs


@pytest.mark.parametrize("seed,n", [(1, 5), (2, 7), (3, 9), (4, 12)])
def test_random_tree_with_prismatic_joints_matches_pinocchio(seed, n):
    """Branching links (eqs. (5)-(6)) and prismatic joints."""
    mech = random_mechanism(seed, n, tree=True, prismatic=0.35)
    assert any(not j.revolute for j in mech.joints) and any(j.revolute for j in mech.joints)
    assert len({j.parent for j in mech.joints}) < n  # some link branches
    g = form_model(mech)
    PassManager(parse_pipeline("zero-one")).run(g)
    g.verify()
    assert_matches_pinocchio(g, mech, samples=50, seed=seed)


@pytest.mark.parametrize("seed", [5, 6])
def test_rotated_link_frames_match_pinocchio(seed):
    """A constant rotation of each link frame at q = 0 (the optional ``rpy`` key)."""
    mech = random_mechanism(seed, 6, tree=True, prismatic=0.2, rotated=True)
    g = form_model(mech)
    PassManager(parse_pipeline("zero-one")).run(g)
    assert_matches_pinocchio(g, mech, samples=50, seed=seed)
