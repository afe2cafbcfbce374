"""Calculation of the model quantities (section 2.2.3): bottom-up navigation through the levels.

The evaluator walks the live variables in level order and computes each from the values already
computed, for a whole batch of states at once (numpy arrays of shape (N,)). A variable that holds an
analytical expression is computed from it. The inputs are the arrays of the model's kinds of input
(:data:`compiler.graph.INPUTS`): the coordinates q, and where the model needs them the velocities
q̇ (``qd``), the accelerations q̈ (``qdd``), the joint forces τ (``tau``) and the closing reaction
Σ (``sigma``). A reciprocal 1/x of x = 0 is infinite (or NaN), as IEEE division gives it, and so
is everything computed from it; exactly, over the rationals, a zero divisor is an error that
names the reciprocal (:func:`compiler.identification.exact_values`; ``zero-one`` folds a
reciprocal of a known number exactly).
"""

from __future__ import annotations

import re
from typing import Iterable, Mapping, Sequence

import numpy as np

from .errors import InputError
from .graph import CalculatingGraph, Func, VarType

_OUTPUT = re.compile(r"^(H|Cmat|Cq|C|hG|tau|c|B|At|A|Bu|Bt|qdd|Minv|sigma)((?:_\d+)+)$")

NAMES = {Func.COORDINATE: "q", Func.VELOCITY: "qd", Func.ACCELERATION: "qdd", Func.TORQUE: "tau",
         Func.REACTION: "sigma"}
"""The keyword of each kind of input (its :class:`~compiler.graph.Func` value)."""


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


def input_size(graph: CalculatingGraph, func: Func) -> int:
    """The length of the array of inputs of kind ``func``: nq for q, nv for the velocities and
    accelerations (the degrees of freedom, for a fixed base), or the length of Σ (every loop's and
    contact's reactions, :func:`reactions`)."""
    if func is Func.REACTION:
        return reactions(graph)
    return graph.nq if func is Func.COORDINATE else graph.nv


def reactions(graph: CalculatingGraph) -> int:
    """The length of Σ, B's columns: ``meta["reactions"]`` (6 for a model stored before several
    loops, which closed one chain)."""
    return int(graph.meta.get("reactions", 6))  # type: ignore[call-overload]


QUATERNION_TOLERANCE = 1e-6
"""How far the norm of a floating base's quaternion may be from 1 before it is warned about."""


def check_configuration(graph: CalculatingGraph, q: np.ndarray, where: str = "--q") -> None:
    """For a floating base, the quaternion q_4..q_7 of each row of ``q``: zero is an input error; a
    norm off 1 (beyond :data:`QUATERNION_TOLERANCE`) a warning, since the model then uses it as
    written, as Pinocchio does (R = 1 + 2w[v]× + 2[v]×² is a rotation for a unit quaternion only)."""
    if not graph.meta.get("floating"):
        return
    import warnings

    from .errors import InputWarning

    norms = np.linalg.norm(np.atleast_2d(np.asarray(q, dtype=float))[:, 3:7], axis=1)
    if np.any(norms == 0):
        raise InputError("the quaternion q_4..q_7 is 0; the base's orientation needs a unit quaternion "
                         "(x, y, z, w)", file=where)
    off = float(np.max(np.abs(norms - 1)))
    if off > QUATERNION_TOLERANCE:
        warnings.warn(InputWarning(f"the quaternion q_4..q_7 has norm {float(norms[np.argmax(np.abs(norms - 1))]):.9g}, "
                                   "not 1: the model uses it as written, as Pinocchio does", file=where),
                      stacklevel=2)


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
        self.kinds = graph.input_kinds(live)
        """The kinds of input that the outputs need."""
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
            elif var.is_input:
                self.steps.append((code, "input", (var.func.value, var.index)))
            elif var.func is Func.SIN:
                self.steps.append((code, "sin", var.arg))
            elif var.func is Func.COS:
                self.steps.append((code, "cos", var.arg))
            elif var.is_reciprocal:
                self.steps.append((code, "recip", var.arg))
            else:
                addends = [(float(a.coef), a.factors) for a in var.formula]
                self.steps.append((code, "formula", addends))

    def _inputs(self, q: np.ndarray, given: Mapping[str, np.ndarray | None]) -> dict[str, np.ndarray]:
        q = np.atleast_2d(np.asarray(q, dtype=float))
        arrays = {"q": q}
        for func in self.kinds:
            name = NAMES[func]
            if name == "q":
                continue
            value = given.get(name)
            if value is None:
                raise InputError(f"the model needs {name} (its outputs depend on it)", key=name)
            value = np.atleast_2d(np.asarray(value, dtype=float))
            if value.shape[0] == 1 and q.shape[0] > 1:
                value = np.broadcast_to(value, (q.shape[0], value.shape[1]))
            if value.shape[1] != input_size(self.graph, func):
                raise InputError(f"{name} has {value.shape[1]} entries, the model takes "
                                 f"{input_size(self.graph, func)}", key=name)
            if value.shape[0] != q.shape[0]:
                raise InputError(f"{value.shape[0]} rows of {name} for {q.shape[0]} of q", key=name)
            arrays[name] = value
        return arrays

    def values(self, q: np.ndarray, **inputs: np.ndarray | None) -> dict[str, np.ndarray]:
        """Every live variable's value at the states ``q`` (shape (n,) or (N, n)) and, where the
        model needs them, ``qd``, ``qdd``, ``tau`` (same shapes) and ``sigma`` ((r,) or (N, r), r the
        length of Σ)."""
        arrays = self._inputs(q, inputs)
        n_cfg = arrays["q"].shape[0]
        zeros = np.zeros(n_cfg)
        vals: dict[str, np.ndarray] = {}
        with np.errstate(divide="ignore", invalid="ignore"):  # 1/0: inf, and inf - inf: NaN, as the code gives them
            self._walk(vals, arrays, n_cfg, zeros)
        return vals

    def _walk(self, vals: dict[str, np.ndarray], arrays: dict[str, np.ndarray], n_cfg: int, zeros: np.ndarray) -> None:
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
            elif kind == "input":
                name, index = data
                arr = arrays.get(name)
                vals[code] = arr[:, index] if arr is not None else zeros
            elif kind == "sin":
                vals[code] = np.sin(vals[data])
            elif kind == "recip":
                vals[code] = 1.0 / vals[data]
            else:
                vals[code] = np.cos(vals[data])

    def outputs_at(self, q: np.ndarray, **inputs: np.ndarray | None) -> dict[str, np.ndarray]:
        vals = self.values(q, **inputs)
        return {c: vals[c] for c in self.outputs}


_SHAPES = {"H": ("n", "n"), "C": ("n", "n", "n"), "hG": ("n",), "tau": ("n",), "c": ("n",),
           "Cmat": ("n", "n"), "B": ("n", "r"), "A": (3, 6), "At": (3, 6), "Bu": (3, "u"), "Bt": (3, "u"),
           "Cq": (3, 3), "qdd": ("n",), "Minv": ("n", "n"), "sigma": ("r",)}
_SYMMETRIC = {"H": (1, 0), "C": (0, 2, 1), "Minv": (1, 0)}
"""The kinds whose outputs hold one of two symmetric halves: the index permutation of the other."""


def declared_arrays(graph: CalculatingGraph) -> dict[str, tuple[tuple[int, ...], list[str | None]]]:
    """The arrays a form declares in ``meta["arrays"]`` (name → {"shape": [...], "entries": [...]}):
    name → (shape, the row-major entries, each an output's code or None for 0). An array some of
    whose entries are no longer outputs (``build --only``) is left out."""
    out: dict[str, tuple[tuple[int, ...], list[str | None]]] = {}
    outputs = set(graph.outputs)
    for name, spec in dict(graph.meta.get("arrays") or {}).items():  # type: ignore[call-overload]
        entries = [None if c is None else str(c) for c in spec["entries"]]
        if all(c is None or c in outputs for c in entries):
            out[str(name)] = (tuple(int(x) for x in spec["shape"]), entries)
    return out


def model_arrays(graph: CalculatingGraph, q: np.ndarray, params: Mapping[str, float] | None = None,
                 evaluator: Evaluator | None = None, **inputs: np.ndarray | None) -> dict[str, np.ndarray]:
    """The model's outputs as arrays at the states ``q`` (and ``qd``, ``qdd``, ``tau``, ``sigma``
    where the model needs them): first the arrays the graph declares (:func:`declared_arrays`, such as the
    regressor's Y and Yb), then one per kind of output the graph has, in the order the outputs
    first give each kind:

    * H (N,n,n, symmetric), C (N,n,n,n; C[:,i,k,l] = C^(i+1)_(k+1)(l+1), both halves), hG (N,n),
      n being nv (the degrees of freedom; n + 6 for a floating base);
    * tau (N,n), c (N,n) = q̇ᵀ C q̇, Cmat (N,n,n), the Coriolis matrix (Cmat q̇ = c);
    * qdd (N,n), the forward dynamics q̈(q, q̇, τ) (and sigma (N,r), the reactions Σ of the loops
      and contacts), Minv (N,n,n, symmetric), H⁻¹;
    * for loops and contacts B (N,n,r) of eq. (11), r the length of Σ, and for one 6d loop the
      matrices of eq. (8) (see :mod:`compiler.forms.closing`): A and At (Ã) (N,3,6), Bu (B) and
      Bt (B̃) (N,3,n-6), Cq (C) (N,3,3).
    """
    n = graph.nv
    ev = evaluator or Evaluator(graph, params)
    q2 = np.atleast_2d(np.asarray(q, dtype=float))
    vals = ev.outputs_at(q2, **inputs)
    N = q2.shape[0]
    size = {"n": n, "u": n - 6, "r": reactions(graph)}
    out: dict[str, np.ndarray] = {}
    zero = np.zeros(N)
    listed: set[str] = set()
    for name, (shape, entries) in declared_arrays(graph).items():
        out[name] = np.stack([zero if c is None else vals[c] for c in entries], axis=-1).reshape(N, *shape)
        listed.update(c for c in entries if c is not None)
    for code, v in vals.items():
        parsed = None if code in listed else parse_output(code)  # (a system's output c_7 is its own)
        if parsed is None:
            continue
        kind, idx = parsed
        if kind not in out:
            out[kind] = np.zeros((N, *(size.get(d, d) for d in _SHAPES[kind])))  # type: ignore[misc]
        out[kind][(slice(None), *idx)] = v
        if kind in _SYMMETRIC:
            other = tuple(idx[k] for k in _SYMMETRIC[kind])
            out[kind][(slice(None), *other)] = v
    return out
