"""Checks of the optimiser's programs for the tests: evaluation, numeric and exact verification,
the naive baseline, and :func:`optimize` on named polynomials."""

from __future__ import annotations

import random
from typing import Iterable


from calcgraph.passes.polyopt.system import System, dedupe_outputs, Assignment
from calcgraph.passes.polyopt.driver import optimize_system


def evaluate(program: Iterable[Assignment], point: dict) -> dict:
    """Evaluate a program at ``point`` (variable name -> number).

    Works with floats, Fractions, complex numbers, ...  Returns a dict with
    the inputs and every target."""
    env = dict(point)
    for a in program:
        s = 0
        for c, f in a.addends:
            t = c
            for name, e in f:
                x = env[name]
                t = t * (x * x if e == 2 else x)
            s = s + t
        env[a.target] = s
    return env


def _poly_value(poly, variables, point):
    """(value, sum of |terms|) of a polynomial dict at a float point."""
    val = 0.0
    mag = 0.0
    xs = [point[v] for v in variables]
    for exps, c in poly.items():
        t = float(c)
        for x, e in zip(xs, exps):
            if e:
                t *= x ** e
        val += t
        mag += abs(t)
    return val, mag


def verify(program, outputs, variables, *, points=5, seed=12345, rtol=1e-12):
    """Check numerically (random points) that ``program`` computes
    ``outputs`` (name -> {exponent tuple: Fraction}).  The error is measured
    relative to the sum of the absolute values of the terms, so cancellation
    does not cause false alarms.  Raises AssertionError on mismatch."""
    rng = random.Random(seed)
    targets = {a.target for a in program}
    missing = set(outputs) - targets
    assert not missing, f"outputs not assigned: {sorted(missing)[:5]}"
    for _ in range(points):
        pt = {v: rng.uniform(-1.5, 1.5) for v in variables}
        env = evaluate(program, pt)
        for name, poly in outputs.items():
            ref, mag = _poly_value(poly, variables, pt)
            got = env[name]
            if abs(got - ref) > rtol * max(mag, 1e-300) + 1e-300:
                raise AssertionError(
                    f"{name}: program {got!r} != polynomial {ref!r}")
    return True


def verify_exact(program, outputs, variables):
    """Exact check: expand the program symbolically with flint and compare
    with the polynomials.  Raises AssertionError on mismatch."""
    import flint
    ctx = flint.fmpq_mpoly_ctx.get(tuple(variables) or ("_dummy",), "lex")
    gens = ctx.gens()
    env = {v: gens[i] for i, v in enumerate(variables)}
    zero = ctx.from_dict({})
    for a in program:
        s = zero
        for c, f in a.addends:
            t = ctx.constant(flint.fmpq(c.numerator, c.denominator))
            for name, e in f:
                t = t * env[name] ** e
            s = s + t
        env[a.target] = s
    for name, poly in outputs.items():
        ref = ctx.from_dict({tuple(k) if variables else (0,):
                             flint.fmpq(c.numerator, c.denominator)
                             for k, c in poly.items()})
        if env[name] != ref:
            raise AssertionError(f"{name}: exact mismatch")
    return True


def naive_program(outputs, variables, *, dedupe=True):
    """Expanded sum of terms (outputs equal up to sign computed once)."""
    S = System.from_outputs(outputs, variables)
    if dedupe:
        dedupe_outputs(S, up_to_scale=False)
    return S.to_program()


def optimize(outputs, variables, *, check=False, **options):
    """:func:`optimize_system` on named polynomials ``outputs``: name -> {exponent tuple aligned
    with ``variables``: coef}. Returns a list of :class:`Assignment`."""
    S = System.from_outputs(outputs, variables)
    prog, _ = optimize_system(S, **options)
    if check:
        verify(prog, outputs, variables)
    return prog
