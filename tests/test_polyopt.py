"""The optimiser behind products/monomials/factor (calcgraph.passes.polyopt): correctness (numeric and
exact), cost accounting, never worse than the naive sum of terms, determinism.

The data are calcgraph's own: the analytical expressions of the paper robot (and of the same robot
with other numbers) after the paper pipeline's expand, trig and cse stages."""
from __future__ import annotations

import importlib
import os
from fractions import Fraction

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

import polyopt_checks as C
from calcgraph.passes import polyopt as O
from mechanisms import random_mechanism

FILES = ["paper6", "paper6_other_numbers", "arm3"]
STAGE = 'zero-one,select{start="Q*,e*"},expand,trig,cse,factor,substitute,expand,trig,cse'
_CACHE: dict = {}


def _mechanism(name):
    from calcgraph.compiler.loading import load_mechanism
    from conftest import ROOT

    paper = load_mechanism(ROOT / "examples" / "paper_6dof.toml")
    if name == "paper6":
        return paper
    if name == "paper6_other_numbers":
        from test_paper_pipeline import other_numbers

        return other_numbers(paper, seed=5)
    return random_mechanism(41, 3)  # "arm3": a skew-axis chain of 3 joints


def load(name):
    """(outputs, variables) of a mechanism's analytical expressions, as the optimiser takes them."""
    if name not in _CACHE:
        from calcgraph.api import build

        g = build(_mechanism(name), STAGE).graph
        codes = sorted(c for c in g.analytic if c in g.live())
        variables = sorted({v for c in codes for v in g.analytic[c].variables()})
        outputs = {}
        for c in codes:
            p = g.analytic[c]
            idx = [variables.index(n) for n in p.ring.names if n in variables]
            names = [n for n in p.ring.names]
            outputs[c] = {}
            for mono, coef in p.terms():
                e = [0] * len(variables)
                for n, k in zip(names, mono):
                    if k:
                        e[variables.index(n)] = k
                outputs[c][tuple(e)] = coef
        _CACHE[name] = (outputs, variables)
    return _CACHE[name]


def independent_cost(program):
    """Re-implementation of the paper's counting rules from the brief."""
    mul = add = 0
    for target, addends in program:
        if len(addends) > 1:
            add += len(addends) - 1
        for coef, factors in addends:
            if not factors:
                continue                         # pure constant: free
            mul += len(factors) - 1              # binary products
            mul += sum(e == 2 for _, e in factors)   # X^2 = X*X
            mul += coef not in (1, -1)           # constant factor
            assert all(e in (1, 2) for _, e in factors)
    return mul, add


def check_program(prog, outputs, variables):
    C.verify(prog, outputs, variables)
    C.verify_exact(prog, outputs, variables)
    # well formed: each factor defined before use, each target once
    defined = set(variables)
    for a in prog:
        assert a.target not in defined
        for c, f in a.addends:
            assert isinstance(c, Fraction) and c != 0
            for n, e in f:
                assert n in defined and e in (1, 2)
        defined.add(a.target)
    assert set(outputs) <= defined
    assert O.cost(prog) == independent_cost(prog)


def naive_total(outputs, variables):
    m, a = O.cost(C.naive_program(outputs, variables))
    return m + a


@pytest.mark.parametrize("name", FILES)
@pytest.mark.parametrize("method", O.METHODS)
def test_files_all_methods(name, method):
    outputs, variables = load(name)
    prog = C.optimize(outputs, variables, method=method, effort=2)
    check_program(prog, outputs, variables)
    m, a = O.cost(prog)
    assert m + a <= naive_total(outputs, variables)


def test_paper6_target():
    outputs, variables = load("paper6")
    prog = C.optimize(outputs, variables)
    check_program(prog, outputs, variables)
    m, a = O.cost(prog)
    assert m <= 98 and a <= 83, (m, a)  # 2 more additions for the angle sums make <= 100/85


def test_pilot_and_polish_direct():
    outputs, variables = load("paper6")
    S = O.System.from_outputs(outputs, variables)
    O.dedupe_outputs(S)
    ref = S.copy()
    T = O.pilot_extract(S, width=2, steps=2)
    assert S.defs == ref.defs            # input untouched
    check_program(T.to_program(), outputs, variables)
    U = O.polish(T, iters=5, seed=1)
    check_program(U.to_program(), outputs, variables)
    assert sum(U.cost()) <= sum(T.cost())


def test_naive_baseline_matches_the_notes():
    """APPENDIX-NOTES.md: the reduced expanded polynomials cost 442 mult (the paper's "simplified
    expressions" row); outputs equal up to sign are computed once."""
    outputs, variables = load("paper6")
    mult, add = O.cost(C.naive_program(outputs, variables))
    assert abs(mult - 442) <= 5 and add <= 160


def test_system_cost_matches_program_cost():
    outputs, variables = load("paper6")
    S = O.System.from_outputs(outputs, variables)
    O.dedupe_outputs(S)
    O.fast_extract(S)
    assert S.cost() == O.cost(S.to_program())
    O.cleanup(S)
    assert S.cost() == O.cost(S.to_program())
    check_program(S.to_program(), outputs, variables)


def test_separate_passes_compose():
    outputs, variables = load("arm3")
    for passes in ([O.divide_products], [O.extract_monomials],
                   [O.divide_products, O.extract_monomials],
                   [O.extract_monomials, O.fast_extract],
                   [O.fast_extract, O.extract_monomials]):
        S = O.System.from_outputs(outputs, variables)
        O.dedupe_outputs(S)
        for p in passes:
            p(S)
        O.cleanup(S)
        check_program(S.to_program(), outputs, variables)


def test_deterministic():
    outputs, variables = load("paper6_other_numbers")
    # 8 runs: the 8th uses seeded random tie-breaking; polish is seeded too
    p1 = C.optimize(outputs, variables, seed=3, effort=8)
    p2 = C.optimize(outputs, variables, seed=3, effort=8)
    assert p1 == p2


def test_edge_cases():
    variables = ["x", "y"]
    outputs = {
        "zero": {},
        "const": {(0, 0): Fraction(3, 2)},
        "a": {(1, 0): Fraction(2), (0, 1): Fraction(2)},
        "b": {(1, 0): Fraction(-1), (0, 1): Fraction(-1)},
        "c": {(1, 0): Fraction(5, 3), (0, 1): Fraction(5, 3)},
        "high": {(5, 0): Fraction(1), (3, 2): Fraction(-7)},
        "_t0": {(1, 1): Fraction(1)},
    }
    for method in O.METHODS:
        prog = C.optimize(outputs, variables, method=method)
        check_program(prog, outputs, variables)
    # zero and constant outputs cost nothing
    prog = C.optimize(outputs, variables)
    by = {a.target: a for a in prog}
    assert O.cost([by["zero"]]) == (0, 0)
    assert O.cost([by["const"]]) == (0, 0)


def test_split_doubles():
    prog = [O.Assignment("y", ((Fraction(2), (("x", 1),)),))]
    assert O.cost(O.split_doubles(prog)) == (0, 1)
    assert O.cost(O.split_doubles(prog, wm=1, wa=2)) == (1, 0)


def test_synthetic_scale():
    from synthetic_polys import make_synthetic
    outputs, variables = make_synthetic(120, seed=1)
    prog = C.optimize(outputs, variables, effort="fast")
    check_program(prog, outputs, variables)
    m, a = O.cost(prog)
    assert m + a < 0.5 * naive_total(outputs, variables)


# ---------------------------------------------------------------- hypothesis

coef = st.sampled_from([1, -1, 2, -2, 3]).map(Fraction) | st.fractions(
    min_value=-5, max_value=5, max_denominator=12).filter(lambda c: c != 0)


@st.composite
def poly_sets(draw):
    nv = draw(st.integers(1, 4))
    variables = [f"v{i}" for i in range(nv)]
    exps = st.tuples(*[st.integers(0, 3)] * nv)
    n_out = draw(st.integers(1, 6))
    outputs = {}
    base = [draw(st.dictionaries(exps, coef, max_size=6)) for _ in range(2)]
    for i in range(n_out):
        kind = draw(st.integers(0, 3))
        if kind == 0 and base[0]:
            k = draw(coef)       # scaled copy of a shared polynomial
            p = {m: c * k for m, c in base[0].items()}
        elif kind == 1 and base[0] and base[1]:
            p = {}               # product of shared polynomials
            for m1, c1 in base[0].items():
                for m2, c2 in base[1].items():
                    m = tuple(a + b for a, b in zip(m1, m2))
                    p[m] = p.get(m, 0) + c1 * c2
        else:
            p = draw(st.dictionaries(exps, coef, max_size=8))
        outputs[f"o{i}"] = {m: c for m, c in p.items() if c}
    return outputs, variables


@settings(max_examples=int(os.environ.get("HYP_N", 40)), deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(poly_sets(), st.sampled_from(O.METHODS), st.integers(0, 3))
def test_random_polynomial_sets(data, method, seed):
    outputs, variables = data
    prog = C.optimize(outputs, variables, method=method, seed=seed, effort=2)
    check_program(prog, outputs, variables)
    m, a = O.cost(prog)
    assert m + a <= naive_total(outputs, variables)


def _live_pairs(fx):
    """The double-cube table of an extraction in progress, without its dead pairs: key -> {pair:
    (coefficient, co-factor, coefficient key, cost)}."""
    from calcgraph.passes.polyopt.fast_extract import _D

    for key in [k for k in fx.occ if k[0] == _D]:
        fx._purge(key)
    return {k: {ok: v[:4] for ok, v in tab.items()} for k, tab in fx.occ.items() if k[0] == _D}


@pytest.mark.parametrize("kinds, sweep", [("DLK", 10_000), ("D", 10_000), ("DLK", 0)])
def test_fast_extract_pair_table_stays_what_rebuilding_it_gives(kinds, sweep, monkeypatch):
    """The pairs of removed terms stay in the table, dead, until their divisor is looked at (or
    until most pairs are dead: a sweep drops them all): after every step of a run, the live pairs
    are exactly those of a table built afresh from the expressions as they stand, and the table
    counts its dead pairs right. Sweeping or not, the program is the same."""
    from synthetic_polys import make_synthetic
    fe = importlib.import_module("calcgraph.passes.polyopt.fast_extract")  # (the package exports a function of that name)

    monkeypatch.setattr(fe.FastExtractor, "SWEEP_MIN", sweep)
    FastExtractor = fe.FastExtractor
    outputs, variables = make_synthetic(30, seed=2)
    fx = FastExtractor(O.System.from_outputs(outputs, variables), add_bias=2, kinds=kinds)
    for step in range(40):
        fx._refresh()
        key = fx._pop()
        if key is None:
            break
        fx._apply(key)
        if step % 8 == 0:
            S = fx.S.copy()
            S.frozen = set(fx.S.frozen) | (set(S.defs) - set(fx.exprs))
            assert _live_pairs(fx) == _live_pairs(FastExtractor(S, add_bias=2, kinds=kinds))
            assert fx.ndead == 0 and fx.npairs == sum(len(t) for k, t in fx.occ.items() if k[0] == fe._D)
    assert step > 8
    swept = fe.fast_extract(O.System.from_outputs(outputs, variables), add_bias=2, kinds=kinds)
    monkeypatch.setattr(fe.FastExtractor, "SWEEP_MIN", 10 ** 9)
    kept = fe.fast_extract(O.System.from_outputs(outputs, variables), add_bias=2, kinds=kinds)
    assert swept.to_program() == kept.to_program()


@settings(max_examples=int(os.environ.get("HYP_N", 30)), deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(poly_sets(), st.integers(2, 6))
def test_split_parts_are_small_and_keep_the_values(data, limit):
    """factor{split=N}: every definition of the split System has at most N terms (a part too large
    is a definition of its own), the System computes the same polynomials, and the extraction
    after it too."""
    outputs, variables = data
    S = O.System.from_outputs(outputs, variables)
    O.split_large(S, limit)
    for v in S.live():
        assert len(S.defs[v]) <= limit
    check_program(S.to_program(), outputs, variables)
    prog, _ = O.optimize_system(S, effort="fast")
    check_program(prog, outputs, variables)


def test_split_of_a_resultant_is_a_horner_scheme():
    """The resultant of two quadratics split into parts of at most 3 terms: exact, and cheaper
    than its 7 terms as written even before the extraction."""
    names = ["a0", "a1", "a2", "b0", "b1", "b2"]
    terms = {(2, 0, 0, 0, 0, 2): 1, (1, 1, 0, 0, 1, 1): -1, (1, 0, 1, 0, 2, 0): 1, (1, 0, 1, 1, 0, 1): -2,
             (0, 2, 0, 0, 0, 2): 0, (0, 2, 0, 1, 0, 1): 1, (0, 1, 1, 1, 1, 0): -1, (0, 0, 2, 2, 0, 0): 1}
    outputs = {"R": {m: Fraction(c) for m, c in terms.items() if c}}
    S = O.System.from_outputs(outputs, names)
    naive = sum(O.cost(S.to_program()))
    assert O.split_large(S, 3) == 1
    check_program(S.to_program(), outputs, names)
    assert sum(O.cost(S.to_program())) < naive
