"""The generic-tool baseline: CasADi SX with ``simplify`` and ``cse`` beside calcgraph's count.

For each mechanism, H (upper triangle), C^i_kl (k >= l) and h^G are built in CasADi SX, CasADi's
``simplify`` is applied to every output and ``cse`` to all of them together, and the operations
of the resulting SX function (``casadi.Function`` instructions) are counted with the paper's rules:
OP_MUL and OP_SQ are 1 mult each (a constant factor other than ±1 is an OP_MUL), OP_TWICE (2x) is
1 mult, OP_ADD and OP_SUB 1 add each, OP_NEG, constants, inputs and outputs are free, OP_SIN and
OP_COS are counted apart. Any other operation is listed under "other".

Two ways to build the SX expressions (``--source``):

* ``derive`` (default): an independent derivation, as a user of a generic tool would write it:
  forward kinematics of the link frames and centres of mass, H = Σ m Jvᵀ Jv + Jwᵀ (Q J Qᵀ) Jw,
  h^G = −Σ m Jvᵀ g, and C^i_kl = ½(∂H_ik/∂q_l + ∂H_il/∂q_k − ∂H_kl/∂q_i) by ``casadi.gradient``
  of the upper-triangle entries of H (H is symmetric).
* ``graph``: calcgraph's formed calculating graph evaluated with SX symbols (every formula of
  eqs. (2)-(6), numbers as constants).

Either way the CasADi outputs are checked against calcgraph's model at random configurations
before anything is counted, so the baseline is the same model. calcgraph's column is the final
count of ``--pipeline`` on the same outputs, and its seconds are forming plus the pipeline.

Run from the repository root::

    python benches/bench_generic.py                       # the paper robot and the Panda
    python benches/bench_generic.py --pipeline best examples/paper_6dof.toml
    python benches/bench_generic.py tests/fixtures/ur5.urdf --source graph --pipeline zero-one
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import casadi as ca
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from calcgraph.api import build  # noqa: E402
from calcgraph.compiler.evaluate import model_arrays, parse_output  # noqa: E402
from calcgraph.compiler.forms import form_model  # noqa: E402
from calcgraph.compiler.graph import Func, VarType  # noqa: E402
from calcgraph.compiler.mechanism import BASE, Mechanism  # noqa: E402
from calcgraph.compiler.loading import load_mechanism  # noqa: E402

DEFAULT_MECHANISMS = [ROOT / "examples" / "paper_6dof.toml", ROOT / "tests" / "fixtures" / "panda_arm.urdf"]
MULT_OPS = {ca.OP_MUL, ca.OP_SQ, ca.OP_TWICE}
ADD_OPS = {ca.OP_ADD, ca.OP_SUB}
FREE_OPS = {ca.OP_NEG, ca.OP_CONST, ca.OP_INPUT, ca.OP_OUTPUT, ca.OP_PARAMETER}
OP_NAMES = {getattr(ca, n): n for n in dir(ca) if n.startswith("OP_")}


def _f(x) -> float:
    return float(x)


def _matrix(rows) -> ca.SX:
    return ca.SX(np.array([[_f(v) for v in row] for row in rows], dtype=float))


def _rodrigues(axis, q) -> ca.SX:
    """Rot(e, q) = e eᵀ (1 − cos q) + cos q · E + sin q · [e]×."""
    e = ca.SX(np.array([_f(v) for v in axis]))
    s, c = ca.sin(q), ca.cos(q)
    return ca.mtimes(e, e.T) * (1 - c) + c * ca.SX.eye(3) + s * ca.skew(e)


def derive(mech: Mechanism, q: ca.SX) -> tuple[list[ca.SX], list[tuple[str, tuple[int, ...]]]]:
    """H (i <= k), C^i_kl (k >= l) and h^G by forward kinematics and differentiation."""
    n = mech.n
    Q: list[ca.SX] = []
    com: list[ca.SX] = []
    for i, jt in enumerate(mech.joints):
        p = jt.parent
        Qp = ca.SX.eye(3) if p == BASE else Q[p]
        cp = ca.SX.zeros(3) if p == BASE else com[p]
        T = ca.mtimes(Qp, _matrix(jt.rotation))
        point = cp + ca.mtimes(Qp, ca.SX(np.array([_f(v) for v in jt.from_parent])))
        axis = ca.SX(np.array([_f(v) for v in jt.axis]))
        if jt.revolute:
            Qi = ca.mtimes(T, _rodrigues(jt.axis, q[i]))
        else:
            Qi = T
            point = point + ca.mtimes(T, axis) * q[i]
        Q.append(Qi)
        com.append(point - ca.mtimes(Qi, ca.SX(np.array([_f(v) for v in jt.to_joint]))))
    g = ca.SX(np.array([_f(v) for v in mech.gravity]))
    H = ca.SX.zeros(n, n)
    hG = ca.SX.zeros(n)
    for j, jt in enumerate(mech.joints):
        Jv = ca.jacobian(com[j], q)
        Jw = ca.SX.zeros(3, n)
        for i in mech.path(j):
            if mech.joints[i].revolute:
                p = mech.joints[i].parent
                Qp = ca.SX.eye(3) if p == BASE else Q[p]
                Jw[:, i] = ca.mtimes(ca.mtimes(Qp, _matrix(mech.joints[i].rotation)),
                                     ca.SX(np.array([_f(v) for v in mech.joints[i].axis])))
        Iw = ca.mtimes(ca.mtimes(Q[j], _matrix(jt.inertia)), Q[j].T)
        H += _f(jt.mass) * ca.mtimes(Jv.T, Jv) + ca.mtimes(ca.mtimes(Jw.T, Iw), Jw)
        hG -= _f(jt.mass) * ca.mtimes(Jv.T, g)
    upper = {(i, k): H[i, k] for i in range(n) for k in range(i, n)}
    grad = {ik: ca.gradient(e, q) for ik, e in upper.items()}

    def dH(a: int, b: int, c: int) -> ca.SX:  # ∂H_ab/∂q_c from the upper triangle (H symmetric)
        return grad[(min(a, b), max(a, b))][c]

    outs, names = [], []
    for ik, e in upper.items():
        outs.append(e)
        names.append(("H", ik))
    for i in range(n):
        for k in range(n):
            for l in range(k + 1):
                outs.append(0.5 * (dH(i, k, l) + dH(i, l, k) - dH(k, l, i)))
                names.append(("C", (i, k, l)))
    for i in range(n):
        outs.append(hG[i])
        names.append(("hG", (i,)))
    return outs, names


def from_graph(mech: Mechanism, q: ca.SX) -> tuple[list[ca.SX], list[tuple[str, tuple[int, ...]]]]:
    """The formed calculating graph, walked in level order with SX values."""
    graph = form_model(mech)
    vals: dict[str, ca.SX] = {}
    for code in graph.in_level_order(graph.live()):
        var = graph[code]
        if var.type in (VarType.CONSTANT, VarType.PARAMETER):
            vals[code] = ca.SX(float(var.value))
        elif var.func is Func.COORDINATE:
            vals[code] = q[var.index]
        elif var.func is Func.SIN:
            vals[code] = ca.sin(vals[var.arg])
        elif var.func is Func.COS:
            vals[code] = ca.cos(vals[var.arg])
        else:
            total = ca.SX(0)
            for a in var.formula:
                term = ca.SX(float(a.coef))
                for f, e in a.factors:
                    term = term * (vals[f] * vals[f] if e == 2 else vals[f])
                total = total + term
            vals[code] = total
    outs, names = [], []
    for code in graph.outputs:
        parsed = parse_output(code)
        if parsed is not None:
            outs.append(vals[code])
            names.append(parsed)
    return outs, names


def casadi_count(outs: list[ca.SX], q: ca.SX, simplify: bool = True) -> tuple[dict[str, int], ca.Function]:
    """Simplify each output, cse all of them, and count the SX function's instructions."""
    reduced = ca.cse([ca.simplify(e) for e in outs] if simplify else outs)
    f = ca.Function("model", [q], [ca.vertcat(*reduced)])
    return count_instructions(f), f


def count_instructions(f: ca.Function) -> dict[str, int]:
    """The operations of an SX function by the paper's rules (the module's docstring)."""
    counts = {"mult": 0, "add": 0, "sin": 0, "cos": 0, "other": 0}
    others: dict[str, int] = {}
    for k in range(f.n_instructions()):
        op = f.instruction_id(k)
        if op in MULT_OPS:
            counts["mult"] += 1
        elif op in ADD_OPS:
            counts["add"] += 1
        elif op == ca.OP_SIN:
            counts["sin"] += 1
        elif op == ca.OP_COS:
            counts["cos"] += 1
        elif op not in FREE_OPS:
            counts["other"] += 1
            others[OP_NAMES.get(op, str(op))] = others.get(OP_NAMES.get(op, str(op)), 0) + 1
    if others:
        print(f"  other CasADi operations: {others}", file=sys.stderr)
    return counts


def check_same_model(mech: Mechanism, f: ca.Function, names, samples: int = 5) -> float:
    """The largest difference between the CasADi outputs and calcgraph's formed model."""
    Q = np.random.default_rng(11).uniform(-np.pi, np.pi, size=(samples, mech.n))
    ref = model_arrays(form_model(mech), Q)
    worst = 0.0
    for t in range(samples):
        got = np.array(f(Q[t])).ravel()
        for value, (kind, idx) in zip(got, names):
            worst = max(worst, abs(value - ref[kind][(t, *idx)]))
    return worst


def run(path: Path, source: str, pipeline: str, simplify: bool = True) -> dict[str, object]:
    mech = load_mechanism(path)
    t0 = time.perf_counter()
    q = ca.SX.sym("q", mech.n)
    outs, names = (derive if source == "derive" else from_graph)(mech, q)
    counts, f = casadi_count(outs, q, simplify)
    casadi_seconds = time.perf_counter() - t0
    worst = check_same_model(mech, f, names)
    if worst > 1e-8:
        raise SystemExit(f"{path}: the CasADi model differs from calcgraph's by {worst:g}")
    t0 = time.perf_counter()
    result = build(mech, pipeline)
    ours = result.report.final
    return {"mechanism": mech.name, "outputs": len(outs), "casadi": counts,
            "casadi_seconds": casadi_seconds, "pipeline": str(result.pipeline), "ours": ours,
            "ours_seconds": time.perf_counter() - t0, "worst": worst}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("mechanisms", nargs="*", type=Path, default=DEFAULT_MECHANISMS)
    p.add_argument("--source", choices=("derive", "graph"), default="derive",
                   help="how the CasADi expressions are built (default: derive)")
    p.add_argument("--pipeline", default="large",
                   help="calcgraph pipeline for the comparison column (default: large, the one that "
                        "also fits the Panda; zero-one gives the starting graph)")
    p.add_argument("--no-simplify", action="store_true", help="cse only, without CasADi's simplify")
    args = p.parse_args(argv)
    steps = "cse" if args.no_simplify else "simplify + cse"
    print(f"CasADi {ca.__version__}, source {args.source}: {steps}, counted on the SX "
          f"function; calcgraph pipeline {args.pipeline}")
    head = (f"{'mechanism':<16} {'outputs':>7} | {'casadi mult':>11} {'add':>6} {'sin':>4} {'cos':>4} "
            f"{'other':>5} {'seconds':>8} | {'calcgraph mult':>14} {'add':>6} {'sin':>4} {'cos':>4} "
            f"{'seconds':>8} | {'ratio':>5}")
    print(head)
    for path in args.mechanisms:
        r = run(path, args.source, args.pipeline, not args.no_simplify)
        c, o = r["casadi"], r["ours"]
        ratio = (o.mult + o.add) / max(1, c["mult"] + c["add"])  # type: ignore[union-attr]
        print(f"{r['mechanism']:<16} {r['outputs']:>7} | {c['mult']:>11} {c['add']:>6} {c['sin']:>4} "
              f"{c['cos']:>4} {c['other']:>5} {r['casadi_seconds']:>8.2f} | {o.mult:>14} {o.add:>6} "  # type: ignore[union-attr]
              f"{o.sin:>4} {o.cos:>4} {r['ours_seconds']:>8.2f} | {ratio:>5.2f}")  # type: ignore[union-attr]
    print("ratio = calcgraph (mult + add) / CasADi (mult + add); CasADi outputs agree with "
          "calcgraph's model at 5 random configurations (checked before counting).")
    return 0


if __name__ == "__main__":
    sys.exit(main())
