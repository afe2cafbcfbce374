"""The paper's reduction (calcgraph/pipelines/paper.toml) on the paper robot, on the same robot
with other numbers, and its correctness."""

import random

import attrs
import numpy as np
import pytest

from calcgraph.api import build
from calcgraph.compiler.evaluate import model_arrays
from calcgraph.compiler.forms import form_model
from calcgraph.compiler.loading import load_mechanism
from calcgraph.compiler.pipeline import PassManager, parse_pipeline
from mechanisms import rational
from reference import assert_matches_pinocchio


def other_numbers(mech, seed):
    """The same robot with every non-zero length, mass and moment scaled by a random factor in
    [0.5, 1.5]; moments that are equal within a link stay equal (its symmetry is the robot's)."""
    rng = random.Random(seed)
    joints = []
    for j in mech.joints:
        def f():
            return rational(rng, 0.5, 1.5)

        moments = [j.inertia[k][k] for k in range(3)]
        while True:
            factor: dict = {}
            new = [m * factor.setdefault(m, f()) for m in moments]
            a, b, c = sorted(new)
            if a + b >= c:
                break
        inertia = tuple(tuple(new[k] if k == l else 0 for l in range(3)) for k in range(3))
        joints.append(attrs.evolve(j, to_joint=tuple(x * f() for x in j.to_joint),
                                   from_parent=tuple(x * f() for x in j.from_parent),
                                   mass=j.mass * f(), inertia=inertia))
    return attrs.evolve(mech, joints=tuple(joints), name=f"{mech.name}-other-{seed}")


@pytest.fixture(scope="module")
def paper(paper_path):
    return build(paper_path, "paper", verify=True)


def test_reaches_the_paper_result_and_the_target(paper):
    final = paper.report.final
    assert final.mult <= 140 and final.add <= 107 and final.sin <= 7 and final.cos <= 7  # Table II
    assert final.mult <= 100 and final.add <= 85 and final.sin <= 4 and final.cos <= 4  # the target


def test_stages_are_the_papers(paper):
    names = [s.name for s in paper.report.stages]
    assert names == ["formed", "zero-one", 'select{start="Q*,e*"}', "expand", "trig", "cse", "products",
                     "monomials", "substitute", "expand", "trig", "cse", "products", "monomials"]
    sub = [s.subgraph for s in paper.report.stages[2:8]]
    assert all(s is not None for s in sub)
    assert sub[-1].mult < sub[1].mult  # the Q/e subgraph shrinks (Table II: 768 -> 43)
    counts = [s.count.mult for s in paper.report.stages[9:]]
    assert counts == sorted(counts, reverse=True)[: len(counts)] or counts[-1] == min(counts)


def test_reduced_model_equals_unreduced_at_1000_configurations(paper, paper_path):
    unreduced = form_model(load_mechanism(paper_path))
    Q = np.random.default_rng(7).uniform(-np.pi, np.pi, (1000, 6))
    a, b = model_arrays(paper.graph, Q), model_arrays(unreduced, Q)
    for key in ("H", "C", "hG"):
        scale = np.maximum(np.abs(b[key]), 1.0)
        assert np.all(np.abs(a[key] - b[key]) <= 1e-10 * scale), key


def test_reduced_model_matches_pinocchio(paper):
    paper.graph.verify()
    assert_matches_pinocchio(paper.graph, paper.mechanism, samples=50, seed=11)


@pytest.mark.parametrize("seed", [1, 2])
def test_counts_are_real_on_other_numbers(paper, seed):
    """The passes work from the expressions: with other numbers the model is still right and its
    count is near the original robot's."""
    mech = other_numbers(paper.mechanism, seed)
    result = build(mech, "paper", verify=True)
    final, ref = result.report.final, paper.report.final
    assert abs(final.mult - ref.mult) <= 0.15 * ref.mult
    assert abs(final.add - ref.add) <= 0.15 * ref.add
    assert (final.sin, final.cos) == (ref.sin, ref.cos)
    assert_matches_pinocchio(result.graph, mech, samples=50, seed=seed)


def test_paper_pipeline_prints_back_as_its_spec():
    from calcgraph.api import resolve_pipeline

    p = resolve_pipeline("paper")
    assert str(parse_pipeline(str(p))) == str(p)
    assert str(p).startswith('zero-one,select{start="Q*,e*"},expand,trig,cse,products,monomials,substitute')
