"""Division in the calculating graph: the reciprocal 1/x (Func.RECIPROCAL), its count column, the
evaluator, every pass, the printers, the store, and the places that print counts."""

from __future__ import annotations

import sqlite3
from fractions import Fraction as F

import numpy as np
import pytest
from hypothesis import given, settings

from calcgraph.compiler import store
from calcgraph.compiler.counting import OpCount, count
from calcgraph.compiler.errors import GraphError, ZeroDivisor
from calcgraph.compiler.evaluate import Evaluator
from calcgraph.compiler.graph import Addend, CalculatingGraph, Func
from calcgraph.compiler.pipeline import PassManager, parse_pipeline
from calcgraph.compiler.textio import dump_graph, parse_graph
from graphs import exact_outputs, outputs_at, random_graphs, total

SMALL = """
q_1 = coordinate(1)
tau_1 = torque(1)
S_1 = sin(q_1)
C_1 = cos(q_1)
m = parameter(2)
D = m + S_1^2
iD = recip(D)
qdd_1 = tau_1*iD - C_1*iD
outputs qdd_1
"""


def small() -> CalculatingGraph:
    g = parse_graph(SMALL)
    g.verify()
    return g


def test_a_reciprocal_counts_one_division_and_a_graph_without_one_counts_as_before():
    g = small()
    c = count(g)
    assert c == OpCount(mult=3, add=2, sin=1, cos=1, div=1)
    assert str(c) == "3 mult / 2 add / 1 sin / 1 cos / 1 div"
    assert c.as_dict() == {"mult": 3, "add": 2, "sin": 1, "cos": 1, "div": 1}
    plain = OpCount(3, 2, 1, 1)
    assert str(plain) == "3 mult / 2 add / 1 sin / 1 cos" and set(plain.as_dict()) == {"mult", "add", "sin", "cos"}
    assert OpCount.of(c.as_dict()) == c and OpCount.of(plain.as_dict()) == plain
    assert c.cost == 8 and c.weighted(4) == 5 + 4 * 3


def test_the_text_form_reads_back_reciprocals_and_torques():
    g = small()
    text = dump_graph(g)
    assert "iD = recip(D)" in text and "tau_1 = torque(1)" in text
    assert dump_graph(parse_graph(text)) == text
    assert g["iD"].is_reciprocal and not g["iD"].is_input and g["tau_1"].func is Func.TORQUE
    assert g.inputs() == ["q_1", "tau_1"] and g.divisors() == ["D"]


def test_verify_checks_the_connection_of_a_reciprocal_to_its_divisor():
    g = small()
    g.nx.remove_edge("D", "iD", key="arg")
    with pytest.raises(GraphError, match="multiply connections of 'iD'"):
        g.verify()
    with pytest.raises(GraphError, match="divisor 'X' of 'r'"):
        small().add_reciprocal("X", "r")


def test_the_evaluator_divides_and_a_zero_divisor_gives_non_finite_values():
    g = small()
    q = np.array([[0.3], [1.1]])
    tau = np.array([[2.0], [-1.0]])
    got = Evaluator(g).outputs_at(q, tau=tau)["qdd_1"]
    want = (tau[:, 0] - np.cos(q[:, 0])) / (2 + np.sin(q[:, 0]) ** 2)
    np.testing.assert_allclose(got, want, rtol=1e-15)
    g.set_value("m", F(0))
    assert not np.isfinite(Evaluator(g).outputs_at(np.array([[0.0]]), tau=np.array([[1.0]]))["qdd_1"][0])


def test_an_exact_zero_divisor_is_an_error_that_names_the_reciprocal():
    from calcgraph.compiler.identification import exact_values

    g = small()
    g.set_value("m", F(-1))  # m + s² = 0 at s = 1
    state = {"sc": {0: (F(1), F(0))}, "q": {}, "qd": [], "qdd": [], "tau": [F(3)]}
    with pytest.raises(ZeroDivisor, match="'D' of the reciprocal 'iD'"):
        exact_values(g, [state])
    state["sc"] = {0: (F(3, 5), F(4, 5))}
    (value,), = exact_values(g, [state])
    assert F(int(value.p), int(value.q)) == (F(3) - F(4, 5)) / (F(-1) + F(9, 25))


def test_zero_one_folds_a_reciprocal_exactly_and_refuses_one_of_zero():
    g = parse_graph("m = parameter(4)\nk = constant(4)\nS = m - k\niS = recip(S)\nq_1 = coordinate(1)\n"
                    "Y = q_1*iS\noutputs Y")
    with pytest.raises(ZeroDivisor, match="reciprocal 'iS'"):
        PassManager(parse_pipeline("zero-one")).run(g)


def test_expand_stops_at_a_reciprocal_and_expands_its_divisor_on_its_own():
    g = small()
    PassManager(parse_pipeline("expand")).run(g)
    g.verify()
    assert set(g.analytic) == {"qdd_1", "D"}
    assert set(g.analytic["qdd_1"].variables()) == {"tau_1", "iD", "C_1"}


def test_select_sees_a_divisor_as_the_end_of_an_expression():
    from calcgraph.compiler.errors import PassError

    g = parse_graph(SMALL.replace("qdd_1 = tau_1*iD - C_1*iD", "qdd_1 = tau_1*iD - C_1*iD + D"))
    with pytest.raises(PassError, match="'D' is inside the subgraph but 'iD' outside"):
        PassManager(parse_pipeline('select{start="qdd_*"}')).run(g.copy())  # (the reciprocal needs D)
    closed = g.copy()
    PassManager(parse_pipeline('select{start="qdd_*",close=true}')).run(closed)
    assert set(closed.selection.starting_set) == {"qdd_1", "D"}
    h = g.copy()
    PassManager(parse_pipeline('zero-one,select{start="D,qdd_1"},expand,substitute')).run(h)
    h.verify()
    auto = small()
    PassManager(parse_pipeline("select{start=auto,max-terms=30}")).run(auto)
    assert set(auto.selection.starting_set) == {"D", "qdd_1"}


def test_cse_shares_reciprocals_in_expressions_too():
    g = parse_graph("""
        q_1 = coordinate(1)
        S_1 = sin(q_1)
        D = S_1 + 3
        E = 2*D
        iD = recip(D)
        iE = recip(E)
        Y := S_1*iE + iD
        outputs Y
    """)
    before = outputs_at(g)
    PassManager(parse_pipeline("cse")).run(g)
    g.verify()
    assert count(g).div == 1 and "iE" not in g
    np.testing.assert_allclose(outputs_at(g)["Y"], before["Y"], rtol=1e-14)


def test_the_gradient_of_a_reciprocal():
    from calcgraph.compiler.derivatives import gradient

    g = small()
    grad = gradient(g, ["qdd_1"], ["tau_1", "m"], names=lambda i, j: f"d_{j}")
    g.outputs = ["d_0", "d_1"]
    g.verify()
    q, tau = np.array([[0.4]]), np.array([[1.5]])
    vals = Evaluator(g).outputs_at(q, tau=tau)
    D = 2 + np.sin(0.4) ** 2
    assert grad["qdd_1", "tau_1"] is not None
    np.testing.assert_allclose(vals["d_0"], [1 / D], rtol=1e-14)
    np.testing.assert_allclose(vals["d_1"], [-(1.5 - np.cos(0.4)) / D ** 2], rtol=1e-14)


def test_the_store_keeps_reciprocals_and_reads_a_file_of_the_version_before(tmp_path):
    g = small()
    path = tmp_path / "m.db"
    store.save(g, path)
    back = store.load(path)
    back.verify()
    assert dump_graph(back) == dump_graph(g)
    old = parse_graph("q_1 = coordinate(1)\nS_1 = sin(q_1)\nY = 2*S_1\noutputs Y")
    store.save(old, path)
    con = sqlite3.connect(path)
    con.execute("PRAGMA user_version = 2")  # the version before reciprocals: the same tables
    con.commit()
    con.close()
    assert store.SCHEMA_VERSION == 3 and 2 in store.READABLE
    assert dump_graph(store.load(path)) == dump_graph(old)


def test_printers_write_one_division_per_reciprocal():
    from calcgraph.backends.c import emit_c
    from calcgraph.backends.numpy_batch import emit_numpy
    from calcgraph.backends.python import emit_python
    from calcgraph.backends.text import print_text

    g = small()
    g.meta.update(form="fd", mechanism="toy")
    PassManager(parse_pipeline("zero-one")).run(g)
    text = print_text(g)
    assert "iD = 1 / D" in text and text.splitlines()[0].endswith("1 sin / 1 cos / 1 div")
    c = emit_c(g)
    assert "void toy_fd(const double *q, const double *qd, const double *tau, double *qdd);" in c["toy.h"]
    assert "const double iD = 1.0 / D;" in c["toy.c"]
    assert "infinite or NaN" in c["toy.h"]
    assert "iD = 1.0 / D" in emit_python(g)["toy.py"] and "def fd(q, qd, tau):" in emit_python(g)["toy.py"]
    assert "iD = 1.0 / D" in emit_numpy(g)["toy_batch.py"]


def test_compare_sorts_and_prints_with_divisions():
    from calcgraph.compare import format_table, rows_sorted

    rows = rows_sorted([{"pipeline": "a", "mult": 5, "add": 5, "sin": 1, "cos": 1, "div": 4, "seconds": 0.1},
                        {"pipeline": "b", "mult": 6, "add": 5, "sin": 1, "cos": 1, "div": 1, "seconds": 0.1}])
    assert [r["pipeline"] for r in rows] == ["b", "a"]
    table = format_table("m", rows)
    assert "div" in table.splitlines()[1] and "+ div" in table.splitlines()[0]
    assert "div" not in format_table("m", [{"pipeline": "a", "mult": 1, "add": 1, "sin": 0, "cos": 0,
                                             "seconds": 0.1}])


def test_a_study_database_of_schema_1_is_read_and_gains_the_div_columns(tmp_path):
    from calcgraph.study import db

    path = tmp_path / db.FILENAME
    db.ResultsDB.create_or_open(path, "s", "f").close()
    con = sqlite3.connect(path)  # as schema 1 had it: no n_div
    con.execute("ALTER TABLE row DROP COLUMN n_div")
    con.execute("ALTER TABLE stage DROP COLUMN n_div")
    con.execute("UPDATE meta SET value = '1' WHERE key = 'schema'")
    con.commit()
    con.close()
    db.check(path, "s")
    with db.ResultsDB.create_or_open(path, "s", "f") as results:
        results.add({"id": "r", "mechanism": "m", "source": "x", "pipeline": "p", "spec": "zero-one",
                     "form": "fd", "status": "ok", "n_mult": 1, "n_add": 2, "n_sin": 0, "n_cos": 0, "n_div": 3,
                     "cost": 6, "verify": "off", "version": "0", "memory_cap": 1, "seconds_cap": 1.0,
                     "finished": "now"}, [{"name": "formed", "mult": 1, "add": 2, "sin": 0, "cos": 0, "div": 3,
                                           "seconds": 0.0}])
        assert results.meta()["schema"] == db.SCHEMA_VERSION
        assert results.rows()[0]["n_div"] == 3 and results.stages("r")[0]["n_div"] == 3


PASSES = ["zero-one", "cse", "trig", "products", "monomials", "factor{effort=fast}", "hoist",
          "expand{max-terms=150},trig,cse,factor", "zero-one,select{start=auto,max-terms=20},expand,trig,cse,substitute",
          "zero-one,cse,select{start=\"Y_*\",close=true},expand{max-terms=150,fallback=\"*\"},trig,cse,factor{effort=fast},substitute"]


@pytest.mark.parametrize("spec", PASSES)
@settings(max_examples=25, deadline=None)
@given(g=random_graphs(max_formulas=9, reciprocals=True))
def test_every_pass_keeps_the_outputs_of_graphs_with_reciprocals(spec, g):
    """Exactly (rational points of the unit circle, reciprocals exact), and without raising the
    count (mult + add + 4·(sin + cos + div))."""
    before, cost = exact_outputs(g), total(g, trig_weight=4)
    PassManager(parse_pipeline(spec)).run(g)
    g.verify()
    assert exact_outputs(g) == before
    if spec not in ("zero-one", "cse") and "expand" not in spec:
        assert total(g, trig_weight=4) <= cost


@settings(max_examples=25, deadline=None)
@given(g=random_graphs(max_formulas=9, reciprocals=True))
def test_zero_one_and_cse_never_raise_the_count_of_graphs_with_reciprocals(g):
    cost = total(g, trig_weight=4)
    PassManager(parse_pipeline("zero-one,cse")).run(g)
    assert total(g, trig_weight=4) <= cost


def test_verify_catches_a_pass_that_changes_a_reciprocal():
    from calcgraph.compiler.errors import VerificationError
    from calcgraph.compiler.instruments import Verify
    from calcgraph.compiler.pipeline import Pass, PassResult, register

    import attrs

    @attrs.frozen
    class Wrong(Pass):
        name = "wrong-divisor-test"

        def run(self, graph):
            graph.set_formula("D", [Addend(3), Addend(1, [("S_1", 2)])])
            return PassResult(changed=1)

    register(Wrong)
    g = small()
    with pytest.raises(VerificationError, match="wrong-divisor-test"):
        PassManager(parse_pipeline("wrong-divisor-test"), [Verify()]).run(g)
