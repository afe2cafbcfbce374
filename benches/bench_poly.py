"""Polynomial systems (issue 25): calcgraph's reduction against SymPy ``cse``, SymPy ``horner`` then
``cse``, SymEngine's ``cse`` and CasADi SX ``cse``, side by side in one run.

Every tool gets the same SymPy expressions and each result is counted by one rule, the paper's
(:func:`ops`): a binary multiplication counts 1, a coefficient other than ±1 one multiplication, a
power x^k its multiplications by repeated squaring (⌊log₂ k⌋ squarings and one product per further
binary digit; x² is 1), a sum of k terms k − 1 additions; negation and copies are free; sines and
cosines are counted apart. CasADi's instructions are counted by the same rule (its ``sq`` and
``twice`` are one multiplication each), and calcgraph's graph too, statement by statement as its
code targets print it (:func:`graph_counts`; calcgraph's own counting, printed beside it, agrees).

Each result is evaluated at random points in floating point and compared with SymPy's evaluation of
the original expressions (mpmath, 40 digits): the column ``err`` is the largest of
|value − SymPy's| / max |SymPy's| over the outputs, at each point.

Generation time is the tool's own work on the expressions: ``cse`` (and ``horner``) for SymPy and
SymEngine (the conversion to SymEngine apart), ``cse`` of the SX graph for CasADi (building the SX
from SymPy apart), and for calcgraph all of it: :func:`calcgraph.from_sympy` and the pipeline. Each
(system, tool) runs in a child process of its own, one after the other, under ``--timeout``.

The systems:

* ``res-M-N``: the resultant of two generic univariate polynomials of degrees M and N with symbolic
  coefficients a0..aM, b0..bN, the determinant of their Sylvester matrix, computed exactly by
  fraction-free Gaussian elimination (Bareiss) over python-flint's ``fmpz_mpoly`` and expanded
  (res(7,4) is one of the benchmarks of Kuipers, Plaat, Vermaseren and van den Herik, "Improving
  multivariate Horner schemes with Monte Carlo tree search", 2013);
* ``sparse-A``, ``sparse-B``: random sparse systems with shared structure: each output is a sum
  of products of two of a few shared random sparse blocks, times random monomials, plus random
  terms, expanded (seeded);
* ``paper-HCG``: the expanded H, C and h^G of the paper robot (examples/paper_6dof.toml), as
  calcgraph's own forming and ``expand`` give them: polynomials in the sines and cosines of the
  six joints (the 124 that are not zero);
* ``fg-12``: the Lagrange f and g series of the two-body problem to t^12 (celestial mechanics;
  J. M. A. Danby, Fundamentals of Celestial Mechanics, 2nd ed., 1988, §6.9), from the recursion
  F_{n+1} = D F_n − u G_n, G_{n+1} = D G_n + F_n (examples/systems/f_and_g.poly has the first
  terms), expanded.

    python benches/bench_poly.py                          # the README table
    python benches/bench_poly.py --systems res-3-3,fg-12 --tools sympy-cse,calcgraph-system
    python benches/bench_poly.py --write examples/systems --systems res-4-4   # as .poly files
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import random
import resource
import sys
import time
import traceback
from fractions import Fraction
from pathlib import Path
from typing import Any, Callable

import numpy as np
import sympy as sp

ROOT = Path(__file__).resolve().parent.parent

# ------------------------------------------------------------------------------------------------
# the systems: name -> (outputs {name: expr}, inputs [symbols], sampler(rng, n) -> points)


def resultant(m: int, n: int) -> tuple[dict[str, Any], list[sp.Symbol]]:
    """res(p, q) for p = a_m x^m + ... + a_0 and q = b_n x^n + ... + b_0, expanded."""
    import flint

    names = [f"a{i}" for i in range(m + 1)] + [f"b{j}" for j in range(n + 1)]
    ctx = flint.fmpz_mpoly_ctx.get(names, "lex")
    gens = ctx.gens()
    a, b = gens[:m + 1], gens[m + 1:]
    size = m + n
    zero = ctx.from_dict({})
    M = [[zero] * size for _ in range(size)]
    for i in range(n):  # the Sylvester matrix: n shifted rows of p, m of q
        for k in range(m + 1):
            M[i][i + k] = a[m - k]
    for i in range(m):
        for k in range(n + 1):
            M[n + i][i + k] = b[n - k]
    prev, sign = ctx.constant(1), 1
    for k in range(size - 1):  # Bareiss: every division is exact
        if M[k][k] == 0:
            r = next(r for r in range(k + 1, size) if M[r][k] != 0)
            M[k], M[r] = M[r], M[k]
            sign = -sign
        for i in range(k + 1, size):
            for j in range(k + 1, size):
                q, rem = divmod(M[k][k] * M[i][j] - M[i][k] * M[k][j], prev)
                assert rem == 0
                M[i][j] = q
        prev = M[k][k]
    det = sign * M[size - 1][size - 1]
    syms = sp.symbols(names)
    expr = sp.Add(*(int(c) * sp.Mul(*(s**int(e) for s, e in zip(syms, mono) if e)) for mono, c in det.terms()))
    return {"R": expr}, list(syms)


def sparse(seed: int, nvars: int, nblocks: int, nout: int, degree: int) -> tuple[dict[str, Any], list[sp.Symbol]]:
    """A random sparse system with shared structure: f_i = Σ_k c_k m_k B_a B_b + two terms, the
    blocks B_j random sparse polynomials shared by the outputs, expanded."""
    rng = random.Random(seed)
    xs = sp.symbols(f"x1:{nvars + 1}")

    def monomial(dmax: int):
        return sp.Mul(*(rng.choice(xs) for _ in range(rng.randint(0, dmax))))

    def coef():
        return rng.choice([-3, -2, -1, 1, 1, 2, 3, 5, sp.Rational(1, 2), sp.Rational(-3, 4)])

    blocks = [sp.Add(*(coef() * monomial(degree) for _ in range(rng.randint(3, 6)))) for _ in range(nblocks)]
    out = {}
    for i in range(nout):
        terms = [coef() * monomial(2) * rng.choice(blocks) * rng.choice(blocks) for _ in range(3)]
        terms += [coef() * monomial(degree + 1) for _ in range(2)]
        out[f"f{i + 1}"] = sp.expand(sp.Add(*terms))
    return out, list(xs)


def paper_hcg() -> tuple[dict[str, Any], list[sp.Symbol]]:
    """The expanded outputs of the paper robot's closed form, in sin q_i and cos q_i."""
    from calcgraph.api import build

    graph = build(ROOT / "examples" / "paper_6dof.toml", "zero-one,expand").graph
    qs = sp.symbols("q1:7")
    trig = {}
    for i, q in enumerate(qs, start=1):
        trig[f"SQ_{i}"], trig[f"CQ_{i}"] = sp.sin(q), sp.cos(q)
    out = {}
    for code in graph.outputs:
        poly = graph.analytic[code]
        if poly.is_zero():
            continue
        names = poly.ring.names
        out[code] = sp.Add(*(sp.Rational(c.numerator, c.denominator)
                             * sp.Mul(*(trig[names[i]]**e for i, e in enumerate(mono) if e))
                             for mono, c in poly.terms()))
    return out, list(qs)


def f_and_g(order: int) -> tuple[dict[str, Any], list[sp.Symbol]]:
    """The f and g series to t^order, from their recursion, expanded."""
    u, p, q, t = syms = sp.symbols("u p q t")

    def D(e):
        return sp.expand(-3 * u * p * sp.diff(e, u) + (q - 2 * p**2) * sp.diff(e, p) - p * (u + 2 * q) * sp.diff(e, q))

    F, G = [sp.Integer(1)], [sp.Integer(0)]
    for _ in range(order):
        F.append(D(F[-1]) - u * G[-1])
        G.append(D(G[-1]) + F[-2])
    f = sp.expand(sum(F[n] * t**n / sp.factorial(n) for n in range(order + 1)))
    g = sp.expand(sum(G[n] * t**n / sp.factorial(n) for n in range(order + 1)))
    return {"f": f, "g": g}, list(syms)


def uniform(lo: float, hi: float) -> Callable[[np.random.Generator, int, int], np.ndarray]:
    return lambda rng, n, k: rng.uniform(lo, hi, size=(n, k))


SYSTEMS: dict[str, tuple[Callable[[], tuple[dict[str, Any], list[sp.Symbol]]], Callable]] = {
    "res-3-3": (lambda: resultant(3, 3), uniform(-1, 1)),
    "res-4-4": (lambda: resultant(4, 4), uniform(-1, 1)),
    "res-5-4": (lambda: resultant(5, 4), uniform(-1, 1)),
    "res-5-5": (lambda: resultant(5, 5), uniform(-1, 1)),
    "res-7-4": (lambda: resultant(7, 4), uniform(-1, 1)),
    "sparse-A": (lambda: sparse(1, 8, 6, 12, 3), uniform(-1, 1)),
    "sparse-B": (lambda: sparse(2, 12, 10, 24, 4), uniform(-1, 1)),
    "paper-HCG": (paper_hcg, uniform(-np.pi, np.pi)),
    "fg-12": (lambda: f_and_g(12), uniform(-1, 1)),
}

# ------------------------------------------------------------------------------------------------
# counting and evaluating, one rule for every tool


def pow_mults(k: int) -> int:
    """The multiplications of x^k by repeated squaring."""
    return (k.bit_length() - 1) + (bin(k).count("1") - 1) if k > 0 else 0


def ops(exprs: list[Any]) -> dict[str, int]:
    """mult, add, sin, cos of the expression trees ``exprs`` (each occurrence counted: the
    sharing a tool made is in its replacements), by the paper's rule."""
    c = {"mult": 0, "add": 0, "sin": 0, "cos": 0, "other": 0}
    stack = list(exprs)
    while stack:
        x = stack.pop()
        if x.is_Atom:
            continue
        if x.is_Add:
            c["add"] += len(x.args) - 1
            stack.extend(x.args)
        elif x.is_Mul:
            coef, rest = x.as_coeff_Mul()
            factors = sp.Mul.make_args(rest)
            c["mult"] += len(factors) - 1 + (0 if coef in (1, -1) else 1)
            stack.extend(factors)
        elif x.is_Pow:
            if not (x.exp.is_Integer and x.exp > 0):
                c["other"] += 1
            else:
                c["mult"] += pow_mults(int(x.exp))
            stack.append(x.base)
        elif isinstance(x, sp.sin):
            c["sin"] += 1
            stack.append(x.args[0])
        elif isinstance(x, sp.cos):
            c["cos"] += 1
            stack.append(x.args[0])
        else:
            c["other"] += 1
            stack.extend(x.args)
    return c


def fold(expr: Any, memo: dict[Any, Any], leaf: Callable[[Any], Any], node: Callable[[Any, list], Any]) -> Any:
    """A SymPy tree walked bottom-up without recursion: ``leaf(x)`` of a symbol or a number,
    ``node(x, values of its arguments)`` of the rest; each distinct sub-tree once (``memo``)."""
    stack = [(expr, False)]
    while stack:
        x, ready = stack.pop()
        if x in memo:
            continue
        if x.is_Symbol or x.is_Number:
            memo[x] = leaf(x)
        elif not ready:
            stack.append((x, True))
            stack.extend((a, False) for a in x.args)
        else:
            memo[x] = node(x, [memo[a] for a in x.args])
    return memo[expr]


def _apply(x: Any, args: list, sin: Callable, cos: Callable) -> Any:
    """The operation of the SymPy node ``x`` on the values of its arguments (a sum and a product
    as binary operations, in order)."""
    if x.is_Add or x.is_Mul:
        v = args[0]
        for a in args[1:]:
            v = v + a if x.is_Add else v * a
        return v
    if x.is_Pow:
        return args[0] ** int(x.exp)
    if isinstance(x, sp.sin):
        return sin(args[0])
    if isinstance(x, sp.cos):
        return cos(args[0])
    raise ValueError(f"cannot evaluate {type(x).__name__}")


def numeric(expr: Any, values: dict[Any, np.ndarray], memo: dict[Any, np.ndarray]) -> np.ndarray:
    """The value of a SymPy tree at arrays of its symbols' values."""
    return fold(expr, memo, lambda x: values[x] if x.is_Symbol else np.float64(float(x)),
                lambda x, args: _apply(x, args, np.sin, np.cos))


def run_program(replacements: list[tuple[Any, Any]], exprs: list[Any], inputs: list[Any],
                points: np.ndarray) -> np.ndarray:
    """A cse result (replacements in order, then the outputs) at ``points``: (N, outputs)."""
    values = {s: points[:, i] for i, s in enumerate(inputs)}
    memo: dict[Any, np.ndarray] = {}
    for sym, e in replacements:
        values[sym] = np.broadcast_to(numeric(e, values, memo), (len(points),))
        memo = {}
    return np.stack([np.broadcast_to(numeric(e, values, {}), (len(points),)) for e in exprs], axis=1)


def reference(exprs: list[Any], inputs: list[Any], points: np.ndarray) -> np.ndarray:
    """SymPy's values of the original expressions, with mpmath at 40 digits."""
    import mpmath

    mpmath.mp.dps = 40
    fs = [sp.lambdify(inputs, e, modules="mpmath") for e in exprs]
    return np.array([[float(f(*(mpmath.mpf(float(v)) for v in pt))) for f in fs] for pt in points])


# ------------------------------------------------------------------------------------------------
# the tools: each returns (counts, seconds, values at the points)


def tool_sympy_cse(exprs, inputs, points):
    t = time.perf_counter()
    reps, red = sp.cse(exprs)
    seconds = time.perf_counter() - t
    return ops([e for _, e in reps] + list(red)), seconds, run_program(reps, red, inputs, points)


def tool_sympy_horner_cse(exprs, inputs, points):
    t = time.perf_counter()
    horner = [sp.horner(e, *inputs_of(e)) if e.free_symbols else e for e in exprs]
    reps, red = sp.cse(horner)
    seconds = time.perf_counter() - t
    return ops([e for _, e in reps] + list(red)), seconds, run_program(reps, red, inputs, points)


def inputs_of(expr):
    """The generators of ``expr`` as a polynomial (what ``horner`` nests by, in this order): its
    symbols by name, or the sines and cosines of them."""
    trig = sorted(expr.atoms(sp.sin, sp.cos), key=str)
    return trig + sorted((s for s in expr.free_symbols if not any(s in t.free_symbols for t in trig)), key=str) \
        if trig else sorted(expr.free_symbols, key=str)


def tool_symengine_cse(exprs, inputs, points):
    import symengine as se

    converted = [se.sympify(e) for e in exprs]
    t = time.perf_counter()
    reps, red = se.cse(converted)
    seconds = time.perf_counter() - t
    reps = [(sp.sympify(a), sp.sympify(b)) for a, b in reps]
    red = [sp.sympify(e) for e in red]
    return ops([e for _, e in reps] + red), seconds, run_program(reps, red, inputs, points)


def to_sx(exprs, inputs):
    """SymPy trees as CasADi SX (a sum and a product as binary operations, in order)."""
    import casadi as ca

    sym = {s: ca.SX.sym(str(s)) for s in inputs}
    memo: dict[Any, Any] = {}
    out = [fold(e, memo, lambda x: sym[x] if x.is_Symbol else ca.SX(float(x)),
                lambda x, args: _apply(x, args, ca.sin, ca.cos)) for e in exprs]
    return [sym[s] for s in inputs], out


def tool_casadi_cse(exprs, inputs, points):
    import casadi as ca
    from bench_generic import count_instructions  # the same rule for CasADi's instructions

    xs, out = to_sx(exprs, inputs)
    t = time.perf_counter()
    reduced = ca.cse(ca.vertcat(*out))
    seconds = time.perf_counter() - t
    f = ca.Function("f", [ca.vertcat(*xs)], [reduced])
    values = np.array(f(points.T)).T if len(out) else np.zeros((len(points), 0))
    return count_instructions(f), seconds, values.reshape(len(points), len(out))


def graph_counts(graph) -> dict[str, int]:
    """mult, add, sin, cos of calcgraph's reduced graph by :func:`ops`'s rule, walked as the code
    targets print it (one statement per variable; a power x^k of an analytical expression by
    repeated squaring)."""
    from calcgraph.backends.base import program

    c = {"mult": 0, "add": 0, "sin": 0, "cos": 0, "other": 0}
    for st in program(graph):
        if st.kind in ("sin", "cos"):
            c[st.kind] += 1
        elif st.kind == "formula":
            c["add"] += max(len(st.addends) - 1, 0)
            for a in st.addends:
                if a.factors:
                    c["mult"] += (sum(pow_mults(e) for _, e in a.factors) + len(a.factors) - 1
                                  + (0 if a.coef in (1, -1) else 1))
    return c


def calcgraph_tool(pipeline: str):
    def tool(exprs, inputs, points, names=None):
        import calcgraph
        from calcgraph.compiler.counting import count

        t = time.perf_counter()
        system = calcgraph.from_sympy(dict(zip(names, exprs)), inputs=inputs)
        model = calcgraph.build(system, pipeline)
        seconds = time.perf_counter() - t
        counts = graph_counts(model.graph)
        own = count(model.graph)
        counts["own"] = [own.mult, own.add]
        values = calcgraph.evaluate(model, points)["out"]
        return counts, seconds, values
    return tool


TOOLS: dict[str, Callable] = {
    "sympy-cse": tool_sympy_cse,
    "sympy-horner-cse": tool_sympy_horner_cse,
    "symengine-cse": tool_symengine_cse,
    "casadi-cse": tool_casadi_cse,
    "calcgraph-best": calcgraph_tool("best"),
    "calcgraph-system": calcgraph_tool("system"),
}
OTHERS = ("sympy-horner-cse", "symengine-cse", "casadi-cse")
"""The tools other than SymPy cse that calcgraph's target compares with (its best)."""
CALCGRAPH = "calcgraph-system"
"""calcgraph's pipeline for systems, which the targets are measured on."""

# ------------------------------------------------------------------------------------------------
# running


def _child(conn, tool: str, exprs, inputs, names, points, ref, memory: int) -> None:
    try:
        resource.setrlimit(resource.RLIMIT_AS, (memory, memory))
        fn = TOOLS[tool]
        kw = {"names": names} if tool.startswith("calcgraph") else {}
        counts, seconds, values = fn(exprs, inputs, points, **kw)
        scale = np.maximum(np.abs(ref).max(axis=1), 1e-300)
        err = float(np.max(np.abs(values - ref).max(axis=1) / scale)) if ref.size else 0.0
        conn.send({"ok": True, **counts, "seconds": seconds, "err": err})
    except BaseException as exc:  # noqa: BLE001 - a row that fails is a row with its reason
        conn.send({"ok": False, "error": f"{type(exc).__name__}: {str(exc)[:200]}",
                   "where": traceback.format_exc().strip().splitlines()[-3][:200]})
    finally:
        conn.close()


def run_one(tool, exprs, inputs, names, points, ref, timeout: float, memory: int) -> dict[str, Any]:
    ctx = mp.get_context("fork")
    parent, child = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_child, args=(child, tool, exprs, inputs, names, points, ref, memory))
    t = time.perf_counter()
    proc.start()
    child.close()
    row = None
    if parent.poll(timeout):
        try:
            row = parent.recv()
        except EOFError:
            row = None
    proc.join(1)
    if proc.is_alive():
        proc.kill()
        proc.join()
        return {"ok": False, "error": f"timeout after {timeout:g} s"}
    if row is None:
        return {"ok": False, "error": f"died (exit {proc.exitcode}) after {time.perf_counter() - t:.0f} s"}
    return row


def poly_text(exprs: dict[str, Any], inputs: list[Any], title: str) -> str:
    """The system as a .poly file (SymPy's printing is the format's syntax)."""
    lines = [f"# {title}", "input " + ", ".join(map(str, inputs)), ""]
    lines += [f"{k} = {v}" for k, v in exprs.items()]
    lines += ["", "output " + ", ".join(exprs), ""]
    return "\n".join(lines)


def table(results: dict[str, dict[str, dict[str, Any]]], tools: list[str]) -> str:
    head = f"{'system':<10} {'terms':>6} " + " ".join(f"{t:>17}" for t in tools)
    lines = [head, f"{'':<10} {'':>6} " + " ".join(f"{'mult+add (s)':>17}" for _ in tools)]
    for name, row in results.items():
        cells = []
        for t in tools:
            r = row.get(t)
            if r is None:
                cells.append(f"{'':>17}")
            elif not r["ok"]:
                cells.append(f"{'failed':>17}")
            else:
                cells.append(f"{r['mult'] + r['add']:>8} ({r['seconds']:>6.2f})")
        lines.append(f"{name:<10} {row['_terms']:>6} " + " ".join(cells))
    return "\n".join(lines)


def ratios(results: dict[str, dict[str, dict[str, Any]]], tools: list[str]) -> str:
    """calcgraph against the targets: its mult+add over SymPy cse's and over the best other tool's,
    its time over SymPy cse's, and the agreement."""
    lines = [f"{'system':<10} {'cg/cse':>7} {'cg/best other':>14} {'(best other)':>18} {'time/cse':>9} "
             f"{'cg s':>7} {'worst err':>10}"]
    for name, row in results.items():
        cg, cse = row.get(CALCGRAPH), row.get("sympy-cse")
        if not (cg and cg["ok"] and cse and cse["ok"]):
            lines.append(f"{name:<10} (calcgraph or sympy cse failed)")
            continue
        others = {t: row[t]["mult"] + row[t]["add"] for t in OTHERS if t in row and row[t]["ok"]}
        best = min(others, key=others.get) if others else None
        total = cg["mult"] + cg["add"]
        errs = [r["err"] for t, r in row.items() if not t.startswith("_") and r["ok"]]
        lines.append(f"{name:<10} {total / (cse['mult'] + cse['add']):>7.3f} "
                     f"{(total / others[best]) if best else float('nan'):>14.3f} {best or '-':>18} "
                     f"{cg['seconds'] / max(cse['seconds'], 1e-9):>9.2f} {cg['seconds']:>7.2f} {max(errs):>10.1e}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--systems", default=",".join(SYSTEMS), help="comma list (default: all)")
    ap.add_argument("--tools", default=",".join(TOOLS), help="comma list (default: all)")
    ap.add_argument("--points", type=int, default=8, help="random points per system (default 8)")
    ap.add_argument("--timeout", type=float, default=600.0, help="seconds per (system, tool) (default 600)")
    ap.add_argument("--memory", type=float, default=3.0, help="GB of address space per child (default 3)")
    ap.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    ap.add_argument("--write", metavar="DIR", help="write each system as DIR/NAME.poly and stop")
    args = ap.parse_args(argv)
    systems = [s.strip() for s in args.systems.split(",") if s.strip()]
    tools = [t.strip() for t in args.tools.split(",") if t.strip()]
    for s in systems:
        if s not in SYSTEMS:
            ap.error(f"unknown system {s!r} (known: {', '.join(SYSTEMS)})")
    for t in tools:
        if t not in TOOLS:
            ap.error(f"unknown tool {t!r} (known: {', '.join(TOOLS)})")
    results: dict[str, dict[str, Any]] = {}
    print(f"load average at the start: {os.getloadavg()[0]:.1f} ({os.cpu_count()} cores)", file=sys.stderr)
    for name in systems:
        make, sampler = SYSTEMS[name]
        exprs, inputs = make()
        if args.write:
            path = Path(args.write) / (name.replace("-", "_") + ".poly")
            path.write_text(poly_text(exprs, inputs, f"{name}: written by benches/bench_poly.py --write"))
            print(path)
            continue
        names, values = list(exprs), list(exprs.values())
        terms = sum(len(sp.Add.make_args(e)) for e in values)
        points = sampler(np.random.default_rng(0), args.points, len(inputs))
        ref = reference(values, inputs, points)
        results[name] = {"_terms": terms}
        for tool in tools:
            row = run_one(tool, values, inputs, names, points, ref, args.timeout, int(args.memory * 2**30))
            results[name][tool] = row
            what = (f"{row['mult']}/{row['add']} mult/add, {row['sin']}/{row['cos']} sin/cos, "
                    f"{row['seconds']:.2f} s, err {row['err']:.1e}"
                    + (f", own count {row['own'][0]}/{row['own'][1]}" if "own" in row else "")
                    + (f", {row['other']} other ops" if row.get("other") else "")
                    if row["ok"] else row["error"])
            print(f"{name} | {tool}: {what}", file=sys.stderr, flush=True)
    if args.write:
        return 0
    print(table(results, tools))
    print()
    print(ratios(results, tools))
    print(f"\nload average at the end: {os.getloadavg()[0]:.1f} ({os.cpu_count()} cores)")
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
