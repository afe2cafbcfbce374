"""Random calculating graphs (hypothesis strategies) and helpers for pass tests."""

from __future__ import annotations

from fractions import Fraction as F

import numpy as np
from hypothesis import strategies as st

from calcgraph.compiler.counting import count
from calcgraph.compiler.evaluate import Evaluator
from calcgraph.compiler.graph import Addend, CalculatingGraph, Func

COEFS = [F(1), F(-1), F(2), F(-3), F(1, 2), F(-3, 4), F(5, 7)]
VALUES = [F(0), F(1), F(-1), F(2), F(1, 3), F(-5, 2)]


@st.composite
def random_graphs(draw, max_formulas: int = 14, symbols: bool = True, reciprocals: bool = False) -> CalculatingGraph:
    """A random graph of polynomial formulas over sines, cosines, coordinates and parameters
    (some with the values 0 and ±1, some symbols). With ``reciprocals``, some formulas are followed
    by the reciprocal of a divisor that is never 0: K + Y² with K > 0 a number or a parameter with
    a positive value, Y an earlier formula (or of a parameter of a nonzero value, or of a copy of
    a formula up to a constant factor, so that zero-one folds it and cse shares it)."""
    g = CalculatingGraph("random")
    ncoord = draw(st.integers(1, 3))
    pool: list[str] = []
    for i in range(1, ncoord + 1):
        g.add_coordinate(f"q_{i}", i - 1)
        g.add_trig(Func.SIN, f"q_{i}", f"S_{i}")
        g.add_trig(Func.COS, f"q_{i}", f"K_{i}")
        pool += [f"S_{i}", f"K_{i}"]
    for p in range(draw(st.integers(0, 4))):
        value = draw(st.sampled_from(VALUES + ([None] if symbols else [])))
        g.add_parameter(f"p_{p}", value)
        pool.append(f"p_{p}")
    formulas = []
    for k in range(draw(st.integers(1, max_formulas))):
        addends = []
        for _ in range(draw(st.integers(1, 4))):
            names = draw(st.lists(st.sampled_from(pool), max_size=3, unique=True))
            factors = [(n, draw(st.integers(1, 2))) for n in names]
            addends.append(Addend(draw(st.sampled_from(COEFS)), factors))
        code = f"Y_{k}"
        g.add_formula(code, addends)
        pool.append(code)
        formulas.append(code)
        if reciprocals and draw(st.booleans()):
            kind = draw(st.sampled_from(["square", "square", "parameter", "scaled"]))
            divisor = f"X_{k}"
            if kind == "parameter":
                g.add_parameter(divisor, draw(st.sampled_from([F(2), F(-1, 3), F(5, 4)])))
            elif kind == "scaled" and any(c.startswith("X_") and g[c].type == 3 for c in pool):
                other = draw(st.sampled_from([c for c in pool if c.startswith("X_") and g[c].type == 3]))
                g.add_formula(divisor, [Addend(draw(st.sampled_from([F(1), F(-1), F(3, 2)])), [(other, 1)])])
            else:
                g.add_formula(divisor, [Addend(draw(st.sampled_from([F(1), F(3, 2), F(4)]))), Addend(1, [(code, 2)])])
            g.add_reciprocal(divisor, f"iX_{k}")
            pool += [divisor, f"iX_{k}"]
    outs = draw(st.lists(st.sampled_from(formulas), min_size=1, max_size=min(5, len(formulas)), unique=True))
    g.outputs = outs
    g.meta["dof"] = ncoord
    g.relevel()
    return g


def symbol_values(g: CalculatingGraph) -> dict[str, float]:
    """Values for the parameters without one, fixed by their codes."""
    return {v.code: 0.5 + (sum(map(ord, v.code)) % 89) / 97 for v in g.variables()
            if v.type == 1 and v.value is None}


def outputs_at(g: CalculatingGraph, samples: int = 8, seed: int = 0) -> dict[str, np.ndarray]:
    n = int(g.meta["dof"])
    q = np.random.default_rng(seed).uniform(-np.pi, np.pi, (samples, n))
    return Evaluator(g, symbol_values(g)).outputs_at(q)


def assert_same_outputs(before: dict[str, np.ndarray], after: dict[str, np.ndarray], rtol: float = 1e-9) -> None:
    assert set(before) == set(after)
    for code in before:
        np.testing.assert_allclose(after[code], before[code], rtol=rtol, atol=1e-9, err_msg=code)


def total(g: CalculatingGraph, trig_weight: int = 1) -> int:
    """mult + add + trig_weight·(sin + cos + div) of the model."""
    c = count(g)
    return c.mult + c.add + trig_weight * (c.sin + c.cos + c.div)


def _angle(g: CalculatingGraph, code: str) -> dict[int, int]:
    var = g[code]
    if var.func is Func.COORDINATE:
        return {var.index: 1}
    acc: dict[int, int] = {}
    for a in var.formula:
        (f, _), = a.factors
        for i, k in _angle(g, f).items():
            acc[i] = acc.get(i, 0) + int(a.coef) * k
    return acc


def exact_outputs(g: CalculatingGraph, samples: int = 4, seed: int = 0) -> list[dict[str, F]]:
    """Every output, exactly, at rational points of the unit circle (sin and cos of each
    coordinate rational with s² + c² = 1 exactly; sines and cosines of angle sums by the exact
    addition formula). Identities then hold exactly, so passes can be checked for equality."""
    import random

    rng = random.Random(seed)
    n = int(g.meta["dof"])
    order = g.in_level_order(g.live())
    params = {c: F(v).limit_denominator(1000) for c, v in symbol_values(g).items()}
    results = []
    for _ in range(samples):
        t = [F(rng.randint(-9, 9), rng.randint(1, 9)) for _ in range(n)]
        unit = [((1 - x * x) / (1 + x * x), 2 * x / (1 + x * x)) for x in t]  # (cos, sin)
        vals: dict[str, F] = {}
        for code in order:
            var = g[code]
            if code in g.analytic:
                poly = g.analytic[code]
                names = poly.ring.names
                total_ = F(0)
                for mono, c in poly.terms():
                    term = c
                    for i, e in enumerate(mono):
                        if e:
                            term *= vals[names[i]] ** e
                    total_ += term
                vals[code] = total_
            elif var.func is Func.COORDINATE:
                vals[code] = t[var.index]
            elif var.is_reciprocal:
                vals[code] = 1 / vals[var.arg]
            elif var.is_trig:
                re, im = F(1), F(0)
                for i, k in _angle(g, var.arg).items():
                    c, s = unit[i]
                    for _ in range(abs(k)):
                        re, im = re * c - im * s * (1 if k > 0 else -1), im * c + re * s * (1 if k > 0 else -1)
                vals[code] = im if var.func is Func.SIN else re
            elif var.type in (0, 1):
                vals[code] = var.value if var.value is not None else params[code]
            else:
                acc = F(0)
                for a in var.formula:
                    term = a.coef
                    for f, e in a.factors:
                        term *= vals[f] ** e
                    acc += term
                vals[code] = acc
        results.append({c: vals[c] for c in g.outputs})
    return results
