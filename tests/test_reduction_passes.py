"""Golden before/after tests and property tests for the reduction passes."""

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from calcgraph.compiler.errors import PassError
from calcgraph.compiler.pipeline import PassManager, parse_pipeline
from calcgraph.compiler.textio import parse_graph
from golden import golden_cases, run_golden
from graphs import assert_same_outputs, exact_outputs, outputs_at, random_graphs, total


@pytest.mark.parametrize("path", [p for name in ("select", "expand", "trig", "cse", "products", "monomials", "factor") for p in golden_cases(name)],
                         ids=lambda p: f"{p.parent.name}/{p.stem}")
def test_golden(path):
    run_golden(path, path.parent.name)


CONDITION_GRAPH = """
    q_1 = coordinate(1)
    S_1 = sin(q_1)
    T = S_1*S_1
    R = T + S_1
    Y = R*T
    outputs Y
"""
"""T is needed by R and by Y: a starting set with R alone breaks the paper's condition."""


def test_select_refuses_a_starting_set_needed_outside():
    g = parse_graph(CONDITION_GRAPH)
    with pytest.raises(PassError, match="'T' is inside the subgraph but 'Y' outside it needs it"):
        PassManager(parse_pipeline('select{start="R"}')).run(g)
    PassManager(parse_pipeline('select{start="R,T"}')).run(g)
    assert g.selection.starting_set == ("R", "T")


def test_select_of_a_starting_set_that_matches_nothing_is_the_empty_subgraph():
    """Not an error (zero-one folds every Q and e of a planar arm): the empty subgraph, a note."""
    g = parse_graph("q_1 = coordinate(1)\nS_1 = sin(q_1)\nY = 2*S_1\noutputs Y\n")
    result = parse_pipeline('select{start="Q*"}').items[0].run(g)
    assert g.selection is not None and g.selection.starting_set == () and not g.selection.members
    assert result.notes and "no quantity of the model matches 'Q*'" in result.notes[0]


def _needs_an_expanded_quantity(g, code):
    stack, seen = [code], set()
    while stack:
        c = stack.pop()
        if c in seen:
            continue
        seen.add(c)
        if c in g.analytic:
            return True
        stack.extend(g.dependencies(c))
    return False


def run(g, spec):
    PassManager(parse_pipeline(spec)).run(g)
    g.verify()


@settings(max_examples=60, deadline=None)
@given(random_graphs(max_formulas=10))
def test_expand_keeps_every_output(g):
    before = exact_outputs(g)
    run(g, "expand{max-terms=3000}")
    for out in g.outputs:  # expanded, or too big: then formulas down to expanded sub-quantities
        assert out in g.analytic or _needs_an_expanded_quantity(g, out)
    assert exact_outputs(g) == before


@pytest.mark.parametrize("simplifying", ["trig", "cse", "trig{sums=false}", "trig{squares=cos}", "products",
                                         "monomials", "products,monomials", "factor{effort=fast}",
                                         "trig,cse,factor", "monomials{algorithm=paper}",
                                         "products{algorithm=paper},monomials{algorithm=paper}"])
@settings(max_examples=40, deadline=None)
@given(g=random_graphs(max_formulas=10))
def test_simplifying_passes_keep_outputs_and_never_raise_the_count(simplifying, g):
    run(g, "zero-one,expand{max-terms=150}")
    before, cost = exact_outputs(g), total(g, trig_weight=4)
    run(g, simplifying)
    assert exact_outputs(g) == before
    assert total(g, trig_weight=4) <= cost


BUDGET_GRAPH = """
    q_1 = coordinate(1)
    q_2 = coordinate(2)
    S_1 = sin(q_1)
    C_2 = cos(q_2)
    A = S_1 + C_2 + 1
    B = A*A
    D = B*B + A
"""
"""D expands to 15 terms: too many for a budget of 8."""


def run_reported(g, spec: str):
    """Run ``spec`` on ``g`` and return the stage report (its notes say what the passes did)."""
    from calcgraph.compiler.instruments import StageReport

    rep = StageReport()
    PassManager(parse_pipeline(spec), [rep]).run(g)
    g.verify()
    return rep


def test_expand_budget_falls_back_to_a_subgraph():
    g = parse_graph(BUDGET_GRAPH + "outputs D")
    before = outputs_at(g)
    rep = run_reported(g, "expand{max-terms=8}")
    assert "D" not in g.analytic and "B" in g.analytic  # D (15 terms) stays a formula over B
    assert any("falling back" in n for n in rep.notes)
    assert_same_outputs(before, outputs_at(g))


def test_expand_fallback_expands_down_to_the_named_quantities():
    g = parse_graph(BUDGET_GRAPH + "E = A + S_1\noutputs D, E")
    before = exact_outputs(g)
    rep = run_reported(g, 'expand{max-terms=8,fallback="A"}')
    # D is too big: every output is expanded down to A instead (D = A^4 + A, E = A + S_1)
    assert set(g.analytic) == {"D", "E"}
    assert g.analytic["D"].variables() == ["A"] and set(g.analytic["E"].variables()) == {"A", "S_1"}
    assert any("expanded down to A instead" in n for n in rep.notes)
    assert exact_outputs(g) == before


def test_pruning_drops_starting_set_quantities_nothing_needs():
    g = parse_graph("""
        q_1 = coordinate(1)
        S_1 = sin(q_1)
        R = S_1*S_1
        T = R + S_1
        Y = T*T
        outputs Y
    """)
    run(g, 'select{start="R,T"},expand')  # T is expanded: R is no longer needed
    assert g.selection.starting_set == ("R", "T")
    assert "R" in g.prune()
    g.verify()
    assert g.selection.starting_set == ("T",) and "R" not in g.selection.members


def test_select_close_adds_what_the_condition_needs():
    g = parse_graph(CONDITION_GRAPH)
    rep = run_reported(g, 'select{start="R",close=true}')
    assert g.selection.starting_set == ("R", "T")
    assert any("joined the starting set (e.g. T)" in n for n in rep.notes)


def test_substitute_keeps_the_model_when_the_subgraph_got_dearer():
    """Expanding a product of sums makes it dearer; with nothing to reduce it, substitute goes back."""
    g = parse_graph("""
        q_1 = coordinate(1)
        q_2 = coordinate(2)
        S_1 = sin(q_1)
        C_2 = cos(q_2)
        A = S_1 + C_2 + 2
        B = C_2 + 3*S_1 + 5
        Y = A*B
        outputs Y
    """)
    before = exact_outputs(g)
    from calcgraph.compiler.counting import count
    from calcgraph.compiler.textio import dump_graph

    text, cost = dump_graph(g), count(g)
    rep = run_reported(g, 'select{start="Y"},expand,substitute')
    assert count(g) == cost and dump_graph(g) == text and g.selection is None
    assert any("made the model dearer" in n for n in rep.notes)
    assert exact_outputs(g) == before


def test_factor_works_in_bounded_groups():
    """Many expressions: the optimiser sees groups of at most max-terms terms, and the result is
    still exact."""
    lines = ["q_1 = coordinate(1)", "q_2 = coordinate(2)", "S_1 = sin(q_1)", "C_2 = cos(q_2)"]
    for k in range(12):
        lines.append(f"A_{k} = S_1 + {k + 1}*C_2 + 1")
        lines.append(f"Y_{k} = A_{k}*A_{k}*S_1")
    lines.append("outputs " + ", ".join(f"Y_{k}" for k in range(12)))
    g = parse_graph("\n".join(lines))
    before = exact_outputs(g)
    rep = run_reported(g, "expand,factor{max-terms=20,max-expression=5}")
    assert not g.analytic
    assert any("groups of at most 20 terms" in n for n in rep.notes)
    assert exact_outputs(g) == before


def test_expand_max_growth_expands_nothing_when_the_expansion_grows_too_much():
    """D = (S_1 + C_2 + 1)^4 as formulas costs 2 mult + 4 add; its 15-term expansion far more."""
    g = parse_graph(BUDGET_GRAPH + "    outputs D\n")
    before = exact_outputs(g)
    rep = run_reported(g, "expand{max-growth=2}")
    assert not g.analytic
    assert any("nothing expanded" in n for n in rep.notes)
    assert exact_outputs(g) == before
    run(g, "expand{max-growth=100}")
    assert "D" in g.analytic


GROWING_GRAPH = """
    q_1 = coordinate(1)
    q_2 = coordinate(2)
    q_3 = coordinate(3)
    S_1 = sin(q_1)
    C_2 = cos(q_2)
    S_3 = sin(q_3)
    A = 2*S_1 + 3*C_2
    B = 5*C_2 + 7*S_3
    D = 3*S_3 + 11*S_1
    X = A*B*D
    Y = X + S_1
    outputs Y
"""
"""The subgraph of X costs 8 mult + 3 add as formulas; expanded, X has 8 terms of degree 3, which
the monomial extraction forms in 24 mult + add, 2.18 times that."""


def test_factor_max_ratio_stops_a_subgraph_that_grew_too_much_and_substitute_restores_it():
    g = parse_graph(GROWING_GRAPH)
    before, cost = exact_outputs(g), total(g, trig_weight=4)
    rep = run_reported(g, 'select{start="X"},expand,factor{max-ratio=1.5}')
    note = next(n for n in rep.notes if "formed by monomial extraction" in n)
    assert "more than max-ratio=1.5" in note and "without the two-term divisors" in note
    assert not g.analytic and exact_outputs(g) == before  # formed (by monomials), exactly equal
    rep = run_reported(g, "substitute")
    assert any("made the model dearer" in n for n in rep.notes)
    assert total(g, trig_weight=4) == cost and exact_outputs(g) == before


def test_factor_max_ratio_forms_in_full_a_subgraph_within_the_ratio():
    g, plain = parse_graph(GROWING_GRAPH), parse_graph(GROWING_GRAPH)
    before = exact_outputs(g)
    rep = run_reported(g, 'select{start="X"},expand,factor{max-ratio=100}')
    assert any("formed in full" in n for n in rep.notes)
    run(plain, 'select{start="X"},expand,factor')
    assert total(g) == total(plain) and exact_outputs(g) == before


# ------------------------------------------------------------------- select{start=auto}
def test_select_auto_takes_the_frontier_of_what_fits():
    """A (3 terms) and B = A² (6) fit in 8 terms, D = B² + A (15) does not: both A and B are
    needed by D, so both are the starting set; with 20 terms D fits and is the starting set."""
    g = parse_graph(BUDGET_GRAPH + "outputs D")
    rep = run_reported(g, "select{start=auto,max-terms=8}")
    assert g.selection.starting_set == ("A", "B")
    assert any("2 quantities whose expansions fit in 8 terms" in n for n in rep.notes)
    g = parse_graph(BUDGET_GRAPH + "outputs D")
    run_reported(g, "select{start=auto,max-terms=20}")
    assert g.selection.starting_set == ("D",)


def test_select_auto_with_nothing_that_fits_is_the_empty_subgraph():
    g = parse_graph(BUDGET_GRAPH + "outputs D")
    rep = run_reported(g, "select{start=auto,max-terms=2},expand,substitute")
    assert not g.analytic and any("no quantity's expansion fits in 2 terms" in n for n in rep.notes)


def test_select_auto_counts_a_constant_as_fitting():
    """W = C² + S² is the number 1 once expanded; it is needed by the big Y, so it is in the
    starting set with the rotation entries it needs (else the condition would break)."""
    g = parse_graph("""
        q_1 = coordinate(1)
        S_1 = sin(q_1)
        C_1 = cos(q_1)
        W = C_1*C_1 + S_1*S_1
        A = S_1 + C_1 + 1
        B = A*A
        Y = B*B*W + A*W
        outputs Y
    """)
    run_reported(g, "select{start=auto,max-terms=8}")
    assert "W" in g.selection.starting_set


@settings(max_examples=60, deadline=None)
@given(g=random_graphs(max_formulas=12), terms=st.sampled_from([1, 3, 10, 40, 300]))
def test_select_auto_keeps_the_condition_and_the_outputs(g, terms):
    """On any graph and budget the automatic starting set meets the paper's condition (select
    would refuse it otherwise), and a stage on it keeps every output exactly."""
    before = exact_outputs(g)
    run(g, f"zero-one,select{{start=auto,max-terms={terms}}},expand,trig,cse,factor,substitute")
    assert exact_outputs(g) == before


def test_select_refuses_a_term_budget_with_a_starting_set_by_name():
    g = parse_graph(BUDGET_GRAPH + "outputs D")
    with pytest.raises(PassError, match="max-terms is an option of start=auto"):
        run(g, 'select{start="A",max-terms=5}')
