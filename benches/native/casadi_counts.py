"""The operations of a CasADi SX Function by the paper's rules, for the scripts that run in
casadi_kin_dyn's own environment (casadi_kin_dyn_aba.py, casadi_kin_dyn_kkt.py), which cannot import
calcgraph: mult (OP_SQ too), add (and sub), sin, cos, and other (divisions and inverses, and with
``roots`` square roots)."""

from __future__ import annotations

import casadi as ca


def instruction_counts(fn, roots: bool = False) -> dict[str, int]:
    counts = {"mult": 0, "add": 0, "sin": 0, "cos": 0, "other": 0}
    for k in range(fn.n_instructions()):
        op = fn.instruction_id(k)
        key = {ca.OP_MUL: "mult", ca.OP_SQ: "mult", ca.OP_ADD: "add", ca.OP_SUB: "add", ca.OP_SIN: "sin",
               ca.OP_COS: "cos"}.get(op)
        if key is not None:
            counts[key] += 1
        elif op in (ca.OP_DIV, ca.OP_INV) or (roots and op == ca.OP_SQRT):
            counts["other"] += 1
    return counts
