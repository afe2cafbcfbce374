"""Passes keep their word: options checked when the pipeline is parsed, the shipped pipelines on
any mechanism, cse idempotent, fixpoint stopping when the count stops falling, trig's free
negated angles, negative numbers on the command line."""

from __future__ import annotations

import typing
from fractions import Fraction

import attrs
import numpy as np
import pytest

from calcgraph.api import build, named_pipelines
from calcgraph.backends.text import print_text
from calcgraph.cli import main
from calcgraph.compiler.counting import count
from calcgraph.compiler.errors import InputError
from calcgraph.compiler.graph import Addend, CalculatingGraph, VarType
from calcgraph.compiler.instruments import StageReport
from calcgraph.compiler.mechanism import mechanism_from_dict
from calcgraph.compiler.pipeline import (REGISTRY, Group, Pass, PassManager, PassResult, Pipeline,
                                         parse_pipeline, pipeline_text_from_toml)
from calcgraph.compiler.textio import parse_graph
from calcgraph.passes.cse import Cse
from calcgraph.passes.trig import Trig


# ------------------------------------------------------------------------------------ options
@pytest.mark.parametrize("spec, message", [
    ("monomials{effort=extreme}", "option 'effort' of pass 'monomials' expects one of fast, default, high, max"),
    ("trig{squares=tan}", "option 'squares' of pass 'trig' expects one of auto, sin, cos"),
    ("factor{effort=3}", "expects one of fast"),
])
def test_a_choice_outside_its_literal_is_refused_when_parsed(paper_path, capsys, spec, message):
    """Exit 2 before any stage runs (no stage table), naming the option and its choices."""
    assert main(["build", str(paper_path), "--pipeline", "zero-one," + spec]) == 2
    out, err = capsys.readouterr()
    assert message in err and out == ""
    with pytest.raises(InputError, match="expects one of"):
        pipeline_text_from_toml(f'[[pass]]\nname = "{spec.split("{")[0]}"\n'
                                f'{spec.split("{")[1].split("=")[0]} = "nonsense"\n', "p.toml")


def _wrong(hint: object) -> list[object]:
    """Values a pipeline might give that are not of the type ``hint``."""
    if hint is bool:
        return [1, "yes", 0.5]
    if hint is int:
        return [True, 1.5, "3", -1]
    if hint is float:
        return [True, "1.5", -0.5, float("nan"), float("inf")]
    if hint is str:
        return [1, True]
    return ["nonsense", 1, True]  # a Literal


@pytest.mark.parametrize("spec", ["expand{max-terms=-1}", "expand{max-growth=-2.5}", "trig{max-rounds=-3}",
                                  "factor{seed=-1}"])
def test_a_negative_count_or_limit_is_refused_when_parsed(paper_path, capsys, spec):
    """A pass's numeric options are counts, limits, costs and seeds: a negative one exits 2 before
    any stage runs, naming the option (``expand{max-terms=-1}`` used to run, expanding nothing)."""
    assert main(["build", str(paper_path), "--pipeline", "zero-one," + spec]) == 2
    out, err = capsys.readouterr()
    key = spec.split("{")[1].split("=")[0]
    assert f"option '{key}' of pass '{spec.split('{')[0]}' expects" in err and "≥ 0" in err and out == ""
    assert "Traceback" not in err


def test_every_option_of_every_pass_is_checked_for_its_type():
    """Each option of each registered pass has a type a pipeline can give (bool, int, float,
    str, or a Literal of them), and a value of any other type is refused with a one-line error."""
    for name, cls in REGISTRY.all().items():
        hints = typing.get_type_hints(cls)
        for f in cls.options():
            hint = hints[f.name]
            assert hint in (bool, int, float, str) or typing.get_origin(hint) is typing.Literal, (name, f.name)
            for value in _wrong(hint):
                with pytest.raises(InputError, match=f"option '{f.name.replace('_', '-')}' of pass '{name}'"):
                    from calcgraph.compiler.pipeline import make_pass
                    make_pass(name, {f.name.replace("_", "-"): value})


def test_an_option_type_no_pipeline_can_give_is_a_programming_error(monkeypatch):
    """A pass whose option has a type no pipeline can give (``list[int]``) registers, and runs
    with that option left at its default; a value for it is a TypeError (the pass's author's
    mistake), not an InputError (the user's)."""
    import calcgraph.compiler.pipeline as pipeline

    @attrs.frozen
    class Odd(Pass):
        name: typing.ClassVar[str] = "odd"
        sizes: list[int] = attrs.field(factory=list)

    registry = pipeline.Registry(load_entry_points=False)
    assert registry.register(Odd) is Odd and registry.get("odd") is Odd
    monkeypatch.setattr(pipeline, "REGISTRY", registry)
    assert pipeline.make_pass("odd", {}) == Odd()
    with pytest.raises(TypeError, match="option 'sizes' of pass 'odd' has the type list\\[int\\], which a pipeline cannot give"):
        pipeline.make_pass("odd", {"sizes": [1]})


def test_negative_numbers_after_q(paper_path, capsys):
    """``eval --q -0.1,0,...`` is the configuration, as ``--q=-0.1,...`` is."""
    q = "-0.1,0,0.2,-0.3,0.4,0.5"
    assert main(["eval", str(paper_path), "--q", q, "--json"]) == 0
    spaced = capsys.readouterr().out
    assert main(["eval", str(paper_path), f"--q={q}", "--json"]) == 0
    assert capsys.readouterr().out == spaced


# ------------------------------------------------------------------------------------ fixpoint
@attrs.frozen
class _Shrink(Pass):
    """Drops one addend of H_1_1 while it has more than ``keep``: the count falls each time."""

    name = "shrink"
    keep: int = 1

    def run(self, graph: CalculatingGraph) -> PassResult:
        f = graph["H_1_1"].formula
        if len(f) <= self.keep:
            return PassResult()
        graph.set_formula("H_1_1", f[1:])
        return PassResult(changed=1)


@attrs.frozen
class _Shuffle(Pass):
    """Rewrites H_1_1 in another order of its addends: a change that leaves the count as it is."""

    name = "shuffle"

    def run(self, graph: CalculatingGraph) -> PassResult:
        f = graph["H_1_1"].formula
        graph.set_formula("H_1_1", f[1:] + f[:1])
        return PassResult(changed=1)


class _Rounds:
    def __init__(self) -> None:
        self.runs = 0
        self.notes: list[str] = []

    def before_pass(self, p, graph) -> None:
        self.runs += 1

    def note(self, text: str) -> None:
        self.notes.append(text)


def _five_addends() -> CalculatingGraph:
    return parse_graph("q_1 = coordinate(1)\nK = cos(q_1)\nH_1_1 = K + 2*K*K + 3*K*K + 4*K + 5*K*K\n"
                       "outputs H_1_1\n")


@pytest.mark.parametrize("passes, rounds", [((_Shrink(),), 5), ((_Shuffle(),), 1), ((_Shrink(keep=3), _Shuffle()), 3)])
def test_fixpoint_stops_when_the_count_stops_falling(passes, rounds):
    """fixpoint{max=10}: the rounds that lower the count, then the one that does not (a change at
    the same count, or none), and no more; a note says so."""
    g = _five_addends()
    seen = _Rounds()
    PassManager(Pipeline((Group("fixpoint", 10, passes),)), [seen]).run(g)
    assert seen.runs == rounds * len(passes)
    assert any(n.startswith(f"fixpoint{{max=10}}(") and f": {rounds} round" in n for n in seen.notes)


def test_repeat_runs_every_round():
    g = _five_addends()
    seen = _Rounds()
    PassManager(Pipeline((Group("repeat", 4, (_Shuffle(),)),)), [seen]).run(g)
    assert seen.runs == 4


# ------------------------------------------------------------------------------------ any mechanism
def _joint(name: str, parent: str, axis, kind: str = "revolute", **extra) -> dict:
    return {"name": name, "type": kind, "parent": parent, "axis": axis, "from_parent": [0, 0, 0.3],
            "to_joint": [0.1, 0.05, 0.2], "mass": Fraction(3, 2),
            "inertia": [Fraction(1, 50), Fraction(3, 100), Fraction(1, 25)], **extra}


SMALL = {
    "RR (planar)": [_joint("a", "base", [0, 0, 1]), _joint("b", "a", [0, 0, 1])],
    "RP": [_joint("a", "base", [0, 0, 1]), _joint("b", "a", [1, 0, 0], "prismatic")],
    "one joint": [_joint("a", "base", [0, 1, 0])],
    "prismatic only": [_joint("a", "base", [0, 0, 1], "prismatic"), _joint("b", "a", [1, 0, 0], "prismatic"),
                       _joint("c", "b", [0, 1, 0], "prismatic")],
}


@pytest.fixture(scope="module", params=sorted(SMALL))
def small(request):
    return mechanism_from_dict({"name": request.param, "gravity": [0, 0, Fraction(-981, 100)],
                                "joint": SMALL[request.param]})


@pytest.mark.parametrize("pipeline", sorted(named_pipelines()))
def test_shipped_pipelines_run_on_any_mechanism(small, pipeline):
    """Every shipped pipeline, verified after each pass, on a planar RR arm, an RP arm, one joint
    and a prismatic-only chain, where zero-one folds every rotation and axis that
    ``select{start="Q*,e*"}`` would choose: a starting set that matches nothing is a no-op with a
    note, and the model after the pipeline equals the formed one (the Verify instrument)."""
    result = build(small, pipeline, verify=True)
    assert count(result.graph).mult <= count(build(small, "zero-one").graph).mult
    if any(type(p).__name__ == "Select" for p in result.pipeline.passes()):
        matched = [n for n in result.report.notes if "matches" in n]
        assert all("the subgraph is empty" in n for n in matched)


def test_a_starting_set_that_matches_nothing_is_an_empty_subgraph():
    g = parse_graph("q_1 = coordinate(1)\nK = cos(q_1)\nH_1_1 = K*K + 1\noutputs H_1_1\n")
    before = print_text(g)
    report = StageReport()
    PassManager(parse_pipeline('select{start="Q*,e*"},expand,trig,cse,factor,substitute'), [report]).run(g)
    assert print_text(g) == before and g.selection is None
    assert any("no quantity of the model matches 'Q*,e*'" in n for n in report.notes)


# ------------------------------------------------------------------------------------ cse
def _copies_of_copies(g: CalculatingGraph) -> list[tuple[str, str]]:
    def copy_of(code: str) -> str | None:
        v = g[code]
        if v.type != VarType.FORMULA or code in g.analytic or len(v.formula) != 1:
            return None
        a = v.formula[0]
        return a.factors[0][0] if abs(a.coef) == 1 and len(a.factors) == 1 and a.factors[0][1] == 1 else None

    return [(c, x) for c in g.live() if (x := copy_of(c)) is not None and copy_of(x) is not None]


@pytest.mark.parametrize("pipeline", ["paper", "zero-one,expand,trig,cse,products"])
def test_cse_is_idempotent_and_leaves_no_copy_of_a_copy(paper_path, pipeline):
    """After the pipeline, a cse run changes nothing (the printout stays as it is), and no
    quantity is a copy ±X of a copy."""
    g = build(paper_path, pipeline).graph
    first = Cse().run(g)
    text = print_text(g)
    second = Cse().run(g)
    assert second == PassResult() and print_text(g) == text
    assert _copies_of_copies(g) == []
    assert first.changed == 0 or pipeline != "paper"


def test_cse_makes_no_chain_of_copies():
    """Three identical formulas, two outputs among them: every copy refers to the first."""
    g = parse_graph("q_1 = coordinate(1)\nK = cos(q_1)\nA = K*K + K\nB = K*K + K\nC = K*K + K\n"
                    "H_1_1 = A + 1\nH_1_2 = B\nH_2_2 = C\noutputs H_1_1, H_1_2, H_2_2\n")
    Cse().run(g)
    assert _copies_of_copies(g) == [] and Cse().run(g) == PassResult()
    assert g["H_2_2"].formula == (Addend(1, [("H_1_2", 1)]),) or g["H_2_2"].formula == (Addend(1, [("A", 1)]),)


# ------------------------------------------------------------------------------------ trig
ANGLES = """q_1 = coordinate(1)
q_2 = coordinate(2)
q_3 = coordinate(3)
Z_12 = q_1 + q_2
Z_123 = Z_12 + q_3
S_3 = sin(q_3)
K_3 = cos(q_3)
S_12 = sin(Z_12)
K_12 = cos(Z_12)
S_123 = sin(Z_123)
K_123 = cos(Z_123)
H_1_1 := S_12*K_123 - K_12*S_123 + S_3*K_3
outputs H_1_1
"""


def test_trig_takes_the_negated_angle_for_free():
    """Replacing q1+q2 by (q1+q2) − (q1+q2+q3) = −q3 uses q3, which is there: sin(−q3) = −sin q3
    and cos(−q3) = cos q3, no new angle and no addition (it made ZQ_m3 = Z_12 − Z_123)."""
    g = parse_graph(ANGLES)
    trig = Trig()
    start = trig._start(g, sorted(g.analytic))
    state = trig._reduce(start, start.angles)
    b, a = (next(x for x in state.angles if x.var == v) for v in ("Z_12", "Z_123"))
    moved = trig._move(g, state, a, b, -1, choose=True)
    assert sorted(x.var for x in moved.angles) == ["Z_123", "q_3"]
    assert not moved.made and all(x.recipe is None for x in moved.angles)
    rng = np.random.default_rng(1)
    for q in rng.uniform(-3, 3, (5, 3)):
        z12, z123 = q[0] + q[1], q.sum()
        values = {"S_3": np.sin(q[2]), "K_3": np.cos(q[2]), "S_12": np.sin(z12), "K_12": np.cos(z12),
                  "S_123": np.sin(z123), "K_123": np.cos(z123)}
        before, after = state.polys["H_1_1"], moved.polys["H_1_1"]
        assert before.evaluate(values) == pytest.approx(after.evaluate(values), abs=1e-12)


def test_trig_makes_a_new_angle_the_positive_way_round():
    """A new angle is q2 − q3 or q2 + q3 (first coordinate positive), never −q2 − q3."""
    g = parse_graph(ANGLES)
    trig = Trig()
    start = trig._start(g, sorted(g.analytic))
    state = trig._reduce(start, start.angles)
    b, a = (next(x for x in state.angles if x.var == v) for v in ("q_3", "Z_123"))
    moved = trig._move(g, state, a, b, -1, choose=True)  # q3 − (q1+q2+q3) = −(q1+q2)
    assert {x.var for x in moved.angles} == {"Z_12", "Z_123"}
    b, a = (next(x for x in state.angles if x.var == v) for v in ("Z_12", "q_3"))
    far = trig._move(g, state, a, b, -1, choose=True)  # q1+q2 − q3
    new = [x for x in far.angles if x.recipe]
    assert [x.combo for x in new] == [((0, 1), (1, 1), (2, -1))] and new[0].var == "ZQ_1_2_m3"


# ------------------------------------------------------------------- measured starting sets
def test_auto_pipeline_does_no_worse_than_paper_on_the_paper_robot():
    """``auto`` (three select{start=auto} stages) against the paper's own route: no more mult and
    no more add on the paper's robot, and the starting sets were measured, not named (its count,
    82/55/4/4, is pinned in tests/test_paper_pipeline.py)."""
    from builds import built

    auto = built("examples/paper_6dof.toml", "auto")
    paper = count(built("examples/paper_6dof.toml", "paper").graph)
    final = count(auto.graph)
    assert final.mult <= paper.mult and final.add <= paper.add
    assert any("whose expansions fit in 30 terms" in n for n in auto.report.notes)


def test_auto_pipeline_on_a_urdf_robot_equals_pinocchio(root):
    """The UR5 (not the paper's robot) through ``auto``, verified after every pass and against
    Pinocchio's own URDF parser."""
    from reference import assert_matches_pinocchio_urdf

    path = root / "tests/fixtures/ur5.urdf"
    result = build(path, "auto", verify=True)
    assert count(result.graph).mult < count(build(path, "zero-one").graph).mult / 10
    assert_matches_pinocchio_urdf(path, result.graph, result.mechanism, samples=20)


# ------------------------------------------------------------------- a pipeline's own form
def test_scale_is_made_for_closed_links_and_equals_pinocchio(root):
    """``scale`` names its form: a build without --form gets closed-links, an explicit --form
    wins; the model equals Pinocchio's on a skew-axis arm the paper never saw (the Panda)."""
    from calcgraph.compiler.forms import form_of
    from reference import assert_matches_pinocchio_urdf

    path = root / "tests/fixtures/panda_arm.urdf"
    result = build(path, "scale", verify=True)
    assert form_of(result.graph) == "closed-links"
    assert count(result.graph).mult <= count(build(path, "recursive", form="closed-links").graph).mult
    assert_matches_pinocchio_urdf(path, result.graph, result.mechanism, samples=10)
    ur5 = root / "tests/fixtures/ur5.urdf"
    assert form_of(build(ur5, "scale", form="closed").graph) == "closed"


def test_emit_with_a_pipeline_that_names_its_form_builds_that_form(root, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    assert main(["emit", str(root / "tests/fixtures/ur5.urdf"), "--pipeline", "scale", "--target", "c",
                 "-o", str(out)]) == 0
    assert "closed-links" in (out / "ur5.c").read_text()


@pytest.mark.parametrize("value, message", [('"links"', "expected the name of a model form"),
                                            ("3", "expected the name of a model form")])
def test_a_pipeline_file_with_a_bad_form_exits_2(paper_path, tmp_path, capsys, value, message):
    bad = tmp_path / "p.toml"
    bad.write_text(f'form = {value}\npipeline = "zero-one"\n')
    before = bad.read_text()
    assert main(["build", str(paper_path), "--pipeline", str(bad)]) == 2
    err = capsys.readouterr().err
    assert message in err and "p.toml" in err and "form" in err and "Traceback" not in err
    assert bad.read_text() == before
