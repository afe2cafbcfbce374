"""Calculation of the model quantities (section 2.2.3): bottom-up navigation through the levels.

The evaluator walks the live variables in level order and computes each from the values already
computed, for a whole batch of configurations at once (numpy arrays of shape (N,)). A variable that
holds an analytical expression is computed from it.
"""

from __future__ import annotations

import re
from typing import Iterable, Mapping, Sequence

import numpy as np

from .errors import InputError
from .graph import CalculatingGraph, Func, VarType

_OUTPUT = re.compile(r"^(H|C|hG|B|A|At|Bu|Bt|Cq)((?:_\d+)+)$")


def parse_output(code: str) -> tuple[str, tuple[int, ...]] | None:
    """``H_1_2`` → ("H", (0, 1)): the output's matrix and its 0-based indices, or None."""
    m = _OUTPUT.match(code)
    if not m:
        return None
    return m.group(1), tuple(int(x) - 1 for x in m.group(2)[1:].split("_"))


def free_parameters(graph: CalculatingGraph, codes: Iterable[str] | None = None) -> list[str]:
    """The parameters without a value (symbols) among ``codes`` (default: what the outputs need),
    in the order of θ (``meta["theta"]``) and then by code."""
    codes = graph.live() if codes is None else set(codes)
    free = {c for c in codes if graph[c].type == VarType.PARAMETER and graph[c].value is None}
    theta = [c for c in graph.meta.get("theta", ()) if c in free]  # type: ignore[union-attr]
    return theta + sorted(free - set(theta))


class Evaluator:
    """Numeric evaluation of a calculating graph's outputs.

    ``params`` gives values to parameters that have none (symbolic modelling) and may override the
    others. With ``only`` (variable codes), those variables are the outputs, and only what they
    need is evaluated: ``len(order)`` variables.
    """

    def __init__(self, graph: CalculatingGraph, params: Mapping[str, float] | None = None,
                 only: Sequence[str] | None = None):
        self.graph = graph
        self.params = dict(params or {})
        live = graph.live(only)  # bottom-up navigation computes these alone (section 2.2.3)
        missing = [c for c in free_parameters(graph, live) if c not in self.params]
        if missing:
            raise InputError(f"{len(missing)} parameter{'s have' if len(missing) > 1 else ' has'} "
                             f"no value: {', '.join(missing)}; give "
                             f"{'them values' if len(missing) > 1 else 'it a value'} to evaluate "
                             "(eval --param NAME=VALUE or --params FILE.toml)")
        self.order = graph.in_level_order(live)
        self.outputs = list(graph.outputs if only is None else only)
        self.steps = []
        for code in self.order:
            var = graph[code]
            if code in graph.analytic:
                self.steps.append((code, "poly", graph.analytic[code]))
            elif var.type in (VarType.CONSTANT, VarType.PARAMETER):
                if code in self.params:
                    value = float(self.params[code])
                else:
                    value = float(var.value)
                self.steps.append((code, "value", value))
            elif var.func is Func.COORDINATE:
                self.steps.append((code, "q", var.index))
            elif var.func is Func.SIN:
                self.steps.append((code, "sin", var.arg))
            elif var.func is Func.COS:
                self.steps.append((code, "cos", var.arg))
            else:
                addends = [(float(a.coef), a.factors) for a in var.formula]
                self.steps.append((code, "formula", addends))

    def values(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """Every live variable's value at the configurations ``q`` (shape (n,) or (N, n))."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        n_cfg = q.shape[0]
        zeros = np.zeros(n_cfg)
        vals: dict[str, np.ndarray] = {}
        for code, kind, data in self.steps:
            if kind == "formula":
                total = zeros
                for coef, factors in data:
                    t = np.full(n_cfg, coef)
                    for f, e in factors:
                        v = vals[f]
                        t = t * (v * v if e == 2 else v)
                    total = total + t
                vals[code] = total
            elif kind == "poly":
                vals[code] = np.broadcast_to(np.asarray(data.evaluate(vals), dtype=float), (n_cfg,))
            elif kind == "value":
                vals[code] = np.full(n_cfg, data)
            elif kind == "q":
                vals[code] = q[:, data]
            elif kind == "sin":
                vals[code] = np.sin(vals[data])
            else:
                vals[code] = np.cos(vals[data])
        return vals

    def outputs_at(self, q: np.ndarray) -> dict[str, np.ndarray]:
        vals = self.values(q)
        return {c: vals[c] for c in self.outputs}


def model_arrays(graph: CalculatingGraph, q: np.ndarray, params: Mapping[str, float] | None = None,
                 evaluator: Evaluator | None = None) -> dict[str, np.ndarray]:
    """H (N,n,n, symmetric), C (N,n,n,n; C[:,i,k,l] = C^(i+1)_(k+1)(l+1), both halves), hG (N,n)
    and, for closed chains, B (N,n,6) of eq. (11) and the matrices of eq. (8) (see
    :mod:`compiler.closing`): A and At (Ã) (N,3,6), Bu (B) and Bt (B̃) (N,3,n-6), Cq (C) (N,3,3), at
    the configurations ``q``."""
    n = int(graph.meta["dof"])  # type: ignore[arg-type]
    ev = evaluator or Evaluator(graph, params)
    q2 = np.atleast_2d(np.asarray(q, dtype=float))
    vals = ev.outputs_at(q2)
    N = q2.shape[0]
    out: dict[str, np.ndarray] = {"H": np.zeros((N, n, n)), "C": np.zeros((N, n, n, n)), "hG": np.zeros((N, n))}
    for code, v in vals.items():
        parsed = parse_output(code)
        if parsed is None:
            continue
        kind, idx = parsed
        if kind == "H":
            i, k = idx
            out["H"][:, i, k] = v
            out["H"][:, k, i] = v
        elif kind == "C":
            i, k, l = idx
            out["C"][:, i, k, l] = v
            out["C"][:, i, l, k] = v
        elif kind == "hG":
            out["hG"][:, idx[0]] = v
        else:
            if kind not in out:
                cols = {"B": 6, "A": 6, "At": 6, "Bu": n - 6, "Bt": n - 6, "Cq": 3}[kind]
                out[kind] = np.zeros((N, n if kind == "B" else 3, cols))
            out[kind][:, idx[0], idx[1]] = v
    return out
