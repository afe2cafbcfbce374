"""casadi_kin_dyn's forward dynamics as generated C, for the native benchmark (benches/bench_native.py
``--casadi-kin-dyn PYTHON``): run with the Python of a virtual environment that has
``cmeel-casadi-kin-dyn`` (it depends on an older Pinocchio and CasADi 3.6: keep it apart, and put
its ``cmeel.prefix/lib/python3.X/site-packages`` first on PYTHONPATH).

    PYTHON casadi_kin_dyn_aba.py ROBOT.urdf OUT_DIR PREFIX

writes OUT_DIR/PREFIX.c and .h with ``PREFIX_fd(q, qd, tau) -> qdd`` (casadi_kin_dyn's ``aba()``,
Pinocchio's algorithm on SX, named "rnea" inside and renamed here, with ``cse``), and prints its
instruction counts as JSON."""

from __future__ import annotations

import json
import os
import sys

from casadi_kin_dyn import CasadiKinDyn  # first: it loads the libcasadi that its casadi needs

import casadi as ca  # noqa: E402


def main() -> int:
    urdf, out, prefix = sys.argv[1], sys.argv[2], sys.argv[3]
    with open(urdf, encoding="utf-8") as f:
        kd = CasadiKinDyn(f.read())
    aba = kd.aba()
    n = kd.nv()
    q, qd, tau = ca.SX.sym("q", n), ca.SX.sym("qd", n), ca.SX.sym("tau", n)
    fd = ca.Function(f"{prefix}_fd", [q, qd, tau], [ca.densify(aba(q, qd, tau))], ["q", "qd", "qdd"], ["fd"],
                     {"cse": True})
    gen = ca.CodeGenerator(f"{prefix}.c", {"with_header": True, "casadi_real": "double"})
    gen.add(fd)
    gen.generate(out + os.sep)
    counts = {"mult": 0, "add": 0, "sin": 0, "cos": 0, "other": 0}
    for k in range(fd.n_instructions()):
        op = fd.instruction_id(k)
        key = {ca.OP_MUL: "mult", ca.OP_SQ: "mult", ca.OP_ADD: "add", ca.OP_SUB: "add", ca.OP_SIN: "sin",
               ca.OP_COS: "cos"}.get(op)
        if key is not None:
            counts[key] += 1
        elif op in (ca.OP_DIV, ca.OP_INV):
            counts["other"] += 1
    print(json.dumps({"function": f"{prefix}_fd", "counts": counts, "instructions": fd.n_instructions(),
                      "casadi": ca.__version__}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
