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
from builds import built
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


def _counts(result):
    final = result.report.final
    return final.mult, final.add, final.sin, final.cos


def test_reaches_the_paper_result_and_the_target(paper):
    final = paper.report.final
    assert final.mult <= 140 and final.add <= 107 and final.sin <= 7 and final.cos <= 7  # Table II
    assert _counts(paper) == (92, 57, 4, 4)  # README's first table


@pytest.mark.parametrize("pipeline", ["best", "auto"])
def test_best_and_auto_reach_82_55_4_4_and_match_pinocchio(pipeline):
    """README's count of ``best`` (and of ``auto``, which ends where ``best`` does) on the paper
    robot, and the model it gives against Pinocchio."""
    result = built("examples/paper_6dof.toml", pipeline)
    assert _counts(result) == (82, 55, 4, 4)
    result.graph.verify()
    assert_matches_pinocchio(result.graph, result.mechanism, samples=20, seed=12)


def _angle_coordinates(graph):
    """The coordinates (1-based joint numbers) that the angles of the model's live sines and
    cosines are made of: q2 for sin q2, {2, 3} for sin(q2+q3)."""
    def coordinates(code):
        var = graph[code]
        if var.is_input:
            return {var.index + 1}
        return set().union(*(coordinates(f) for a in var.formula for f, _ in a.factors))

    return {code: coordinates(graph[code].arg) for code in graph.live() if graph[code].is_trig}


def test_no_sine_or_cosine_of_q1_or_q6(paper):
    """The final model computes the sines and cosines of q2, q2+q3, q2+q3+q4 and q5 alone: H, C and
    h^G do not depend on q1 (a turn about the base's vertical) nor, with Table I's numbers (link
    6's J_xx = J_zz), on q6 (docs/ERRATA.md)."""
    angles = _angle_coordinates(paper.graph)
    assert sorted(map(sorted, angles.values())) == sorted(2 * [[2], [2, 3], [2, 3, 4], [5]])


def test_stages_are_the_papers(paper):
    names = [s.name for s in paper.report.stages]
    assert names == ["formed", "zero-one", 'select{start="Q*,e*"}', "expand", "trig", "cse", "products",
                     "monomials", "substitute", "expand", "trig", "cse", "products", "monomials"]
    sub = [s.subgraph for s in paper.report.stages[2:8]]
    assert all(s is not None for s in sub)
    # from its expansion on, every stage makes the Q/e subgraph cheaper (Table II: 543 -> 43 mult),
    sizes = [s.mult + s.add for s in sub[1:]]
    assert all(a > b for a, b in zip(sizes, sizes[1:])), sizes
    # and each stage after the complete graph's expansion makes the whole model cheaper (931 -> 140)
    sizes = [s.count.mult + s.count.add for s in paper.report.stages[9:]]
    assert all(a > b for a, b in zip(sizes, sizes[1:])), sizes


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
    """The passes work from the expressions: with other numbers the model is still right, its
    count is near the original robot's and its angles are the same (the symmetry of link 6 is
    kept, so q6 stays out)."""
    mech = other_numbers(paper.mechanism, seed)
    result = build(mech, "paper", verify=True)
    final, ref = result.report.final, paper.report.final
    assert abs(final.mult - ref.mult) <= 0.15 * ref.mult
    assert abs(final.add - ref.add) <= 0.15 * ref.add
    assert (final.sin, final.cos) == (ref.sin, ref.cos)
    assert sorted(map(sorted, _angle_coordinates(result.graph).values())) == \
        sorted(map(sorted, _angle_coordinates(paper.graph).values()))
    assert_matches_pinocchio(result.graph, mech, samples=50, seed=seed)


@pytest.mark.parametrize("pipeline", ["paper", "best"])
def test_random_inertias(pipeline):
    """The paper robot with random masses and moments (benches/bench_symbolic.py's generic numbers:
    no two alike, link 6 no longer symmetric about its axis): the model matches Pinocchio, and the
    passes find from the expressions that q6 now enters (a fifth angle) while q1 still does not."""
    result = built("examples/paper_6dof.toml", pipeline, variant="generic")
    result.graph.verify()
    assert_matches_pinocchio(result.graph, result.mechanism, samples=20, seed=13)
    angles = _angle_coordinates(result.graph)
    assert {6} in angles.values() and not any(1 in c for c in angles.values())
    assert result.report.final.sin == result.report.final.cos == 5


def test_paper_pipeline_prints_back_as_its_spec():
    from calcgraph.api import resolve_pipeline

    p = resolve_pipeline("paper")
    assert str(parse_pipeline(str(p))) == str(p)
    assert str(p).startswith('zero-one,select{start="Q*,e*"},expand,trig,cse,products,monomials,substitute')
