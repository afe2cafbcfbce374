"""The guards of ``scale`` and ``auto`` (``expand{max-growth}``, ``factor{max-ratio}`` and the term
budgets of ``select{start=auto}``) were measured on the robots README reports. Here they run on
small random robots that no threshold was fitted on (other seeds, other shapes): each pipeline
stays within its budget, never ends dearer than the model its stages start from, keeps every
output through every pass (``--verify``) and gives Pinocchio's model. The held-out figures at
the size of real robots are ``benches/bench_guards.py``'s (README, "Scale")."""

from __future__ import annotations

import pytest

from calcgraph.api import build
from calcgraph.compiler.forms import form_of
from mechanisms import random_arm, random_mechanism
from reference import assert_matches_pinocchio

ROBOTS = {"chain-2-106": lambda: random_mechanism(106, 2, rotated=True),
          "chain-3-101": lambda: random_mechanism(101, 3, prismatic=0.2),  # one revolute, two prismatic
          "tree-4-102": lambda: random_mechanism(102, 4, tree=True, prismatic=0.3, rotated=True),
          "arm-4-8": lambda: random_arm(8, 4)}
"""Small enough for seconds: a skew-axis chain of three revolute joints already takes 10-15 s of
``auto`` (its complete expressions are expanded and factored)."""


@pytest.mark.parametrize("pipeline", ["scale", "auto"])
@pytest.mark.parametrize("robot", sorted(ROBOTS))
def test_the_guarded_pipelines_on_robots_they_were_not_fitted_on(robot, pipeline):
    mech = ROBOTS[robot]()
    result = build(mech, pipeline, verify=True)
    notes = result.report.notes
    assert not [n for n in notes if "budget" in n], notes
    start = build(mech, "zero-one,cse", form=form_of(result.graph)).report.final
    final = result.report.final
    assert final.total < start.total
    if pipeline == "scale":  # each stage's factor measured its subgraph against the guard
        assert sum("(max-ratio=5)" in n for n in notes) == 3, notes
    assert_matches_pinocchio(result.graph, mech, samples=10, seed=3)
