"""The plain-Python target: a module ``NAME.py`` that computes with the standard :mod:`math`.

``model(q)`` returns ``(H, C, hG)`` as numpy arrays (C[i, k, l] = C^(i+1)_(k+1)(l+1)),
``inertia(q)`` returns H, ``gravity(q)`` h^G, ``tau(q, qd, qdd)`` P = H q̈ + q̇ᵀ C q̇ + h^G (from the
form tau, or by eq. (1) over the closed form's temporaries), ``coriolis(q, qd)`` the Coriolis matrix
(n×n), and for loops and contacts ``closure(q)`` returns B (n×r, r the length of Σ). Each function is the shared walk of
:func:`backends.base.program` over the graph of the form it comes from: one assignment per variable,
in level order.
"""

from __future__ import annotations

import builtins
import keyword
from typing import ClassVar

from calcgraph.compiler.errors import GraphError
from calcgraph.compiler.forms import form_of
from calcgraph.compiler.graph import CalculatingGraph

from ._code import FUNCTIONS, CodePrinter, lines_of, origin, system_lines

PYTHON_RESERVED = frozenset(keyword.kwlist) | frozenset(keyword.softkwlist) | frozenset(dir(builtins))


class PythonPrinter(CodePrinter):
    """Python: one assignment per temporary, ``sin``/``cos`` from :mod:`math`, the arrays built with
    numpy at the end."""

    reserved: ClassVar[frozenset[str]] = PYTHON_RESERVED | frozenset(
        "np sin cos DOF NQ NV NTHETA NK THETA_NAMES q qd qdd tau k theta params x".split())
    indent: ClassVar[str] = "    "
    sin_function: ClassVar[str] = "sin"
    cos_function: ClassVar[str] = "cos"
    imports: ClassVar[tuple[str, ...]] = ("from math import cos, sin", "", "import numpy as np")
    args: ClassVar[dict[str, str]] = {"model": "q", "inertia": "q", "gravity": "q", "closure": "q",
                                      "tau": "q, qd, qdd", "coriolis": "q, qd", "regressor": "q, qd, qdd",
                                      "base_regressor": "q, qd, qdd", "fd": "q, qd, tau", "minv": "q",
                                      "fd_constrained": "q, qd, tau", "eval": "x",
                                      "tau_derivatives": "q, qd, qdd", "fd_derivatives": "q, qd, tau",
                                      "gravity_derivatives": "q", "inertia_derivatives": "q",
                                      "coriolis_derivatives": "q, qd"}
    docs: ClassVar[dict[str, str]] = {
        "model": "H (n, n), C (n, n, n) with C[i, k, l] = C^i_kl, and h^G (n,) at the configuration q.",
        "inertia": "H (n, n) at the configuration q.",
        "gravity": "h^G (n,) at the configuration q.",
        "closure": "B (n, r) of the loops and contacts (r reactions) at the configuration q.",
        "tau": "P = H q'' + q'^T C q' + h^G (n,) at q, q' = qd and q'' = qdd.",
        "coriolis": "The Coriolis matrix (n, n) at q and q' = qd (its product with qd is q'^T C q').",
        "regressor": "The joint torque regressor Y (n, 10n) at q, q' = qd and q'' = qdd: tau = Y theta, theta "
                     "each link's m, mx, my, mz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz about its joint.",
        "base_regressor": "The base regressor Yb (n, b) at q, q' = qd and q'' = qdd: tau = Yb theta_b, "
                          "theta_b the base parameters (calcgraph base-params).",
        "fd": "Forward dynamics q'' (n,) at q, q' = qd and the joint forces tau: H q'' + q'^T C q' + h^G = tau. "
              "It divides by pivots: where one is 0 the result is infinite or NaN (ZeroDivisionError in this "
              "target).",
        "minv": "H^-1 (n, n) at the configuration q. It divides by pivots: where one is 0 the result is "
                "infinite or NaN (ZeroDivisionError in this target).",
        "fd_constrained": "Constrained forward dynamics: q'' (n,) and the reactions Sigma (r,) of the loops and "
                          "contacts at q, q' = qd and the joint forces tau (H q'' + h + B Sigma = tau, "
                          "J q'' + J' q' = 0). It divides by pivots: where the closures are redundant the "
                          "result is infinite or NaN (ZeroDivisionError in this target).",
        "eval": "The outputs (m,) of the polynomial system at its inputs x (DOF,), in the order of the module's "
                "docstring.",
        "tau_derivatives": "dtau/dq and dtau/dqd (n, n) at q, q' = qd and q'' = qdd: [i, k] the derivative of "
                           "tau_i (for a floating base, dq along the tangent space, as Pinocchio's).",
        "fd_derivatives": "dqdd/dq, dqdd/dqd (n, n) and dqdd/dtau = H^-1 (n, n) at q, q' = qd and the joint "
                          "forces tau (for a floating base, dq along the tangent space, as Pinocchio's). It "
                          "divides by pivots: where one is 0 the result is infinite or NaN (ZeroDivisionError "
                          "in this target).",
        "gravity_derivatives": "dh^G/dq (n, n) at the configuration q: [i, k] the derivative of h^G_i.",
        "inertia_derivatives": "dH/dq (n, n, n) at the configuration q: [i, j, k] the derivative of H_ij by q_k.",
        "coriolis_derivatives": "dCmat/dq and dCmat/dqd (n, n, n) of the Coriolis matrix at q and q' = qd: "
                                "[i, j, k] the derivative of Cmat_ij.",
    }

    def function_names(self) -> set[str]:
        return set(FUNCTIONS) | {"params"}

    def arguments(self, function: str) -> str:
        """The function's arguments: for a symbolic model every function but ``params(theta)``
        also takes the constants k (what ``params`` returned), after its other inputs."""
        if function == "params":
            return "theta"
        args = self.args[function]
        if self.block is None:
            return args
        parts = args.split(", ")
        cut = next((i for i, a in enumerate(parts) if "=" in a), len(parts))
        return ", ".join(parts[:cut] + ["k"] + parts[cut:])

    def doc(self, function: str) -> str:
        if function == "params":
            return ("The constants k (NK,) computed from the parameters theta (NTHETA,), in the order "
                    "of THETA_NAMES: once per parameter set.")
        doc = self.docs[function]
        if self.block is None:
            return doc
        return doc.rstrip() + f"\n\n{self.indent}k: the constants of a parameter set, params(theta).\n{self.indent}"

    LENGTHS: ClassVar[dict[str, str]] = {"theta": "NTHETA", "k": "NK", "qd": "NV", "qdd": "NV", "tau": "NV"}
    """The length of each argument that is not the configuration q (NQ)."""

    # ---------------------------------------------------------------- syntax
    def assign(self, ident: str, expr: str) -> str:
        return f"{ident} = {expr}"

    def coordinate(self, array: str, index: int) -> str:
        return f"float({array}[{index}])"

    def trig(self, arg: str, sin: str | None, cos: str | None) -> list[str]:
        out = []
        if sin is not None:
            out.append(self.assign(sin, f"{self.sin_function}({arg})"))
        if cos is not None:
            out.append(self.assign(cos, f"{self.cos_function}({arg})"))
        return out

    # ---------------------------------------------------------------- functions
    def function(self, function: str, body: list[str]) -> str:
        lines = [f"def {function}({self.arguments(function)}):", f'{self.indent}"""{self.doc(function)}"""']
        lines += [self.indent + x for x in self.checks(function) + body]
        return "\n".join(lines) + "\n"

    def checks(self, function: str) -> list[str]:
        """Statements that refuse arguments of the wrong length (a ValueError naming the argument)."""
        return [line for a in self.arguments(function).split(", ") for line in self.checks_of(a)]

    def checks_of(self, a: str) -> list[str]:
        """``if len(a) != SIZE: raise ValueError(...)`` for the argument ``a``."""
        size = self.LENGTHS.get(a, "NQ")
        what = {"NQ": "coordinates", "NV": "velocities", "NTHETA": "parameters (theta)",
                "NK": "constants (k = params(theta))"}[size]
        return [f"if len({a}) != {size}:",
                f'{self.indent}raise ValueError(f"{a} has {{len({a})}} values; the model has {{{size}}} {what}")']

    def array(self, array: str) -> list[str]:
        """``_H = np.array([...]).reshape(n, n)``, one line per last-axis row."""
        shape = self.shape(array)
        values = [self.entry(c) for _, c in self.entries(array)]
        row = shape[-1]
        rows = [", ".join(values[i:i + row]) for i in range(0, len(values), row)]
        reshape = f".reshape{shape}" if len(shape) > 1 else ""
        rows[-1] += "])" + reshape
        return [f"_{array} = np.array(["] + [self.indent + r + "," for r in rows[:-1]] + [self.indent + rows[-1]]

    def filler(self, function: str) -> str:
        arrays = self.ARRAYS[function]
        body = self.body(self.outputs_of(arrays))
        for a in arrays:
            body += self.array(a)
        body.append("return " + ", ".join(f"_{a}" for a in arrays))
        return self.function(function, body)

    def emit_function(self, function: str) -> str:
        """The definition of ``function``, as this graph gives it (:meth:`CodePrinter.how`)."""
        if function == "params":
            return self.params()
        return self.filler(function) if self.how(function) == "fill" else self.tau(function)

    def theta_lines(self) -> list[str]:
        """For a symbolic model: the sizes of θ and k, and θ's order."""
        if self.block is None:
            return []
        names = ", ".join(repr(c) for c in self.block.theta)
        return [f"NTHETA = {len(self.block.theta)}", f"NK = {len(self.block.k)}",
                "# the parameters theta of params(theta), in order",
                f"THETA_NAMES = ({names},)"]

    def params(self) -> str:
        """``params(theta)``: the constants k, once per parameter set."""
        assert self.block is not None
        body = lines_of(self.params_statements())
        ks = [self.symbol(c) for c in self.block.k]
        body.append("return np.array([" + ", ".join(ks) + "], dtype=float)")
        return PythonPrinter.function(self, "params", body)

    def tau(self, function: str = "tau") -> str:
        """``tau`` by eq. (1), or ``coriolis`` by the Christoffel contraction (n×n)."""
        statements, rows = self.forces(function)
        body = lines_of(statements)
        shape = ".reshape(DOF, DOF)" if function == "coriolis" else ""
        body += (["return np.array(["] + [self.indent + p + "," for p in rows[:-1]]
                 + [self.indent + rows[-1] + "])" + shape])
        return self.function(function, body)

    def module(self, plan: "list[tuple[PythonPrinter, str]] | None" = None) -> str:
        """The module of ``plan``'s functions, (printer, function) each (default: this graph's)."""
        plan = plan or [(self, f) for f in self.functions()]
        symbolic = {id(p): p for p, _ in plan if p.block is not None}
        if len(symbolic) > 1:
            raise GraphError("code of several symbolic forms at once: each has its own constants k; "
                             "emit one form at a time")
        sym = next(iter(symbolic.values()), None)

        def said(p: "PythonPrinter", f: str) -> str:
            if f == "params":
                return f"params() computes the constants k once per parameter set; it costs {p.cost(f)}."
            per = " per configuration" if p.block is not None else ""
            chosen = f" ({p.choice(f)})" if p.choice(f) else ""
            return (f"{f}() comes from the form {form_of(p.graph)} and costs {p.cost(f)}{per} (as "
                    f"compiler.counting counts){chosen}.")

        system = [line for p, f in plan if f == "eval" for line in system_lines(p.graph, "")]
        what = "polynomial system" if system else "dynamic model"
        head = [f'"""The {what}, {origin(self.graph)}.',
                "",
                ("" if system else "P = H q'' + q'^T C q' + h^G. ") + ", ".join(f"{f}({p.arguments(f)})"
                                                                            for p, f in plan) + ".",
                *system,
                *(said(p, f) for p, f in plan),
                '"""', "", *self.imports, "", f"DOF = {self.n}", f"NQ = {self.nq}", f"NV = {self.n}",
                *(sym.theta_lines() if sym else []), "", "", ""]
        funcs = [p.emit_function(f) for p, f in plan]
        return "\n".join(head) + "\n\n".join(funcs)


def printers_of(cls, plan: list[tuple[CalculatingGraph, str]], name: str | None = None, **kw) -> list:
    """(printer, function) for each (graph, function) of ``plan``, one printer per graph."""
    printers: dict[int, CodePrinter] = {}
    return [(printers.setdefault(id(g), cls(g, name, **kw)), f) for g, f in plan]


def emit_python(graph: CalculatingGraph, name: str | None = None) -> dict[str, str]:
    """The Python target of one graph's default functions: {"NAME.py": ...}."""
    return emit_python_plan([(graph, f) for f in PythonPrinter(graph, name).functions()], name)


def emit_python_plan(plan: list[tuple[CalculatingGraph, str]], name: str | None = None) -> dict[str, str]:
    """The Python target of ``plan``, (graph, function) each: {"NAME.py": ...}."""
    steps = printers_of(PythonPrinter, plan, name)
    p = steps[0][0]
    return {f"{p.name}.py": p.module(steps)}
