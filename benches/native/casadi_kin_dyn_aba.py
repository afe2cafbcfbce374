"""casadi_kin_dyn's dynamics as generated C, for the native benchmark (benches/bench_native.py
``--casadi-kin-dyn PYTHON``): run with the Python of a virtual environment that has
``cmeel-casadi-kin-dyn`` (it depends on an older Pinocchio and CasADi 3.6: keep it apart, and put
its ``cmeel.prefix/lib/python3.X/site-packages`` first on PYTHONPATH).

    PYTHON casadi_kin_dyn_aba.py ROBOT.urdf OUT_DIR PREFIX [QUANTITY,...] [floating]

writes OUT_DIR/PREFIX.c and .h with, for each quantity (default ``fd``), ``PREFIX_QUANTITY(q, qd,
qdd) -> out`` with ``cse``:

* ``fd``: casadi_kin_dyn's ``aba()`` (Pinocchio's algorithm on SX, named "rnea" inside, renamed
  here), τ the third input;
* ``dtau``: the Jacobian of its ``rnea()``, ∂τ/∂q then ∂τ/∂q̇ (row-major), what a CasADi user
  generates for the derivatives;
* ``dfd``: the Jacobian of its ``aba()``, ∂q̈/∂q, ∂q̈/∂q̇, ∂q̈/∂τ.

With ``floating`` the root joint is its FREE_FLYER, and ∂/∂q is along the tangent space, as
Pinocchio's: the Jacobian in δ of the dynamics at ``integrate(q, δ)``, at δ = 0. It prints the
functions' names and instruction counts as JSON."""

from __future__ import annotations

import json
import os
import sys

from casadi_kin_dyn import CasadiKinDyn  # first: it loads the libcasadi that its casadi needs

import casadi as ca  # noqa: E402

from casadi_counts import instruction_counts  # noqa: E402


def main() -> int:
    urdf, out, prefix = sys.argv[1], sys.argv[2], sys.argv[3]
    quantities = sys.argv[4].split(",") if len(sys.argv) > 4 else ["fd"]
    floating = len(sys.argv) > 5 and sys.argv[5] == "floating"
    with open(urdf, encoding="utf-8") as f:
        text = f.read()
    kd = CasadiKinDyn(text, CasadiKinDyn.JointType.FREE_FLYER) if floating else CasadiKinDyn(text)
    aba, rnea = kd.aba(), kd.rnea()
    nq, n = kd.nq(), kd.nv()
    q, qd, qdd = ca.SX.sym("q", nq), ca.SX.sym("qd", n), ca.SX.sym("qdd", n)
    delta = ca.SX.sym("delta", n)
    moved = kd.integrate()(q, delta) if floating else q + delta

    def dq(f) -> ca.SX:  # the Jacobian along the tangent space, at δ = 0
        J = ca.jacobian(f(moved), delta)
        return ca.substitute(J, delta, ca.DM.zeros(n))

    def flat(*Ms) -> ca.SX:
        return ca.vertcat(*[ca.reshape(M.T, -1, 1) for M in Ms])  # row-major

    exprs = {}
    for what in quantities:
        if what == "fd":
            exprs[what] = aba(q, qd, qdd)
        elif what == "dtau":
            exprs[what] = flat(dq(lambda x: rnea(x, qd, qdd)), ca.jacobian(rnea(q, qd, qdd), qd))
        elif what == "dfd":
            acc = aba(q, qd, qdd)
            exprs[what] = flat(dq(lambda x: aba(x, qd, qdd)), ca.jacobian(acc, qd), ca.jacobian(acc, qdd))
        else:
            raise SystemExit(f"casadi_kin_dyn_aba.py: unknown quantity {what!r}")
    gen = ca.CodeGenerator(f"{prefix}.c", {"with_header": True, "casadi_real": "double"})
    doc = {"casadi": ca.__version__, "functions": {}, "counts": {}, "instructions": {}}
    for what, expr in exprs.items():
        fn = ca.Function(f"{prefix}_{what}", [q, qd, qdd], [ca.densify(expr)], ["q", "qd", "qdd"], [what],
                         {"cse": True})
        gen.add(fn)
        doc["functions"][what] = fn.name()
        doc["counts"][what] = instruction_counts(fn)
        doc["instructions"][what] = fn.n_instructions()
    gen.generate(out + os.sep)
    print(json.dumps(doc))
    return 0


if __name__ == "__main__":
    sys.exit(main())
