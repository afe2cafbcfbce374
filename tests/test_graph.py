"""The calculating graph: its invariants, its text form and its store."""

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings

from calcgraph.compiler import store
from calcgraph.compiler.errors import GraphError
from calcgraph.compiler.forms import form_model
from calcgraph.compiler.graph import Addend, CalculatingGraph, VarType
from calcgraph.compiler.loading import load_mechanism
from calcgraph.compiler.poly import poly_from_factors
from calcgraph.compiler.textio import dump_graph, parse_graph
from graphs import assert_same_outputs, outputs_at, random_graphs
from calcgraph.passes.zero_one import ZeroOne


def small() -> CalculatingGraph:
    return parse_graph("""
        q_1 = coordinate(1)
        m = parameter(?)
        S_1 = sin(q_1)
        X = 2*S_1*m
        Y = X^2 - 1/3
        outputs Y
    """)


def test_variables_have_code_type_value_level():
    g = small()
    g.verify()
    assert g["m"].type == VarType.PARAMETER and g["m"].value is None
    assert g["S_1"].type == VarType.COORDINATE
    assert g["Y"].type == VarType.FORMULA
    assert [g.level(c) for c in ("q_1", "m", "S_1", "X", "Y")] == [0, 0, 1, 2, 3]
    # the multiply connections carry the serial number of the addend and the exponent
    assert sorted(g.multiply_edges("Y")) == [("X", "Y", 1, 2)]
    assert sorted(g.multiply_edges("X")) == [("S_1", "X", 1, 1), ("m", "X", 1, 1)]


def test_verify_rejects_a_cycle():
    g = small()
    g.set_formula("X", [Addend(1, [("Y", 1)])])
    with pytest.raises(GraphError, match="cycle"):
        g.verify()


def test_verify_rejects_an_exponent_above_two():
    g = small()
    with pytest.raises(GraphError):
        g.set_formula("X", [Addend(1, [("S_1", 3)])])
        g.verify()


def test_verify_rejects_inconsistent_levels():
    g = small()
    g.relevel()
    import attrs

    g.nx.nodes["Y"]["var"] = attrs.evolve(g["Y"], level=1)
    with pytest.raises(GraphError, match="level"):
        g.verify()


def test_verify_rejects_a_missing_output():
    g = small()
    g.outputs.append("Z")
    with pytest.raises(GraphError, match="output 'Z'"):
        g.verify()


def test_verify_rejects_edges_that_disagree_with_the_formula():
    g = small()
    g.nx.add_edge("q_1", "X", key=7, exponent=1)
    with pytest.raises(GraphError, match="multiply connections"):
        g.verify()


def test_text_form_round_trips():
    g = small()
    assert dump_graph(parse_graph(dump_graph(g))) == dump_graph(g)


def test_store_round_trips_the_paper_model(tmp_path, paper_path):
    g = form_model(load_mechanism(paper_path))
    ZeroOne().run(g)
    g.set_analytic("H_1_1", poly_from_factors([(Fraction(1, 3), [("SQ_2", 3)]), (Fraction(2), [])]))
    path = tmp_path / "model.sqlite"
    store.save(g, path)
    back = store.load(path)
    back.verify()
    assert dump_graph(back) == dump_graph(g)
    q = np.random.default_rng(0).uniform(-3, 3, (5, 6))
    from calcgraph.compiler.evaluate import Evaluator

    a, b = Evaluator(g).outputs_at(q), Evaluator(back).outputs_at(q)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    assert [p.name for p in tmp_path.iterdir()] == ["model.sqlite"]


@settings(max_examples=40, deadline=None)
@given(random_graphs())
def test_store_round_trips_random_graphs_with_symbols(tmp_path_factory, g):
    path = tmp_path_factory.mktemp("store") / "g.sqlite"
    store.save(g, path)
    back = store.load(path)
    back.verify()
    assert dump_graph(back) == dump_graph(g)
    assert_same_outputs(outputs_at(g), outputs_at(back))


def test_needs_is_the_one_walk():
    """CalculatingGraph.needs: the codes and all they are computed from; ``through`` follows only
    the variables it accepts (as select's subgraph follows only computed quantities); live() is
    what the outputs need."""
    from calcgraph.compiler.graph import VarType
    from calcgraph.compiler.textio import parse_graph

    g = parse_graph("q_1 = coordinate(1)\nS = sin(q_1)\nm = parameter(2)\nA = m*S\nB = A*A + S\n"
                    "C = 3*q_1\nH_1_1 = B + 1\nhG_1 = C\noutputs H_1_1, hG_1\n")
    assert g.needs(["B"]) == {"B", "A", "S", "m", "q_1"}
    assert g.needs(["H_1_1"], through=lambda c: g[c].type == VarType.FORMULA) == {"H_1_1", "B", "A"}
    assert g.live() == g.needs(["H_1_1", "hG_1"]) == {"H_1_1", "hG_1", "B", "A", "S", "m", "q_1", "C"}
    assert g.needs([]) == set()
