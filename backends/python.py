"""The plain-Python target: a module ``NAME.py`` that computes with the standard :mod:`math`.

``model(q)`` returns ``(H, C, hG)`` as numpy arrays (C[i, k, l] = C^(i+1)_(k+1)(l+1)),
``inertia(q)`` returns H, ``tau(q, qd, qdd)`` returns P = H q̈ + q̇ᵀ C q̇ + h^G (eq. (1)) computed
from the graph's temporaries, and for a closed chain ``closure(q)`` returns B (n×6). Each function is
the shared walk of :func:`backends.base.program`: one assignment per variable, in level order.
"""

from __future__ import annotations

import builtins
import keyword
from typing import ClassVar

from calcgraph.compiler.counting import count
from calcgraph.compiler.graph import CalculatingGraph

from .base import needed
from ._code import CodePrinter, lines_of, origin

PYTHON_RESERVED = frozenset(keyword.kwlist) | frozenset(keyword.softkwlist) | frozenset(dir(builtins))


class PythonPrinter(CodePrinter):
    """Python: one assignment per temporary, ``sin``/``cos`` from :mod:`math`, the arrays built with
    numpy at the end."""

    reserved: ClassVar[frozenset[str]] = PYTHON_RESERVED | frozenset("np sin cos DOF q qd qdd".split())
    indent: ClassVar[str] = "    "
    sin_function: ClassVar[str] = "sin"
    cos_function: ClassVar[str] = "cos"
    imports: ClassVar[tuple[str, ...]] = ("from math import cos, sin", "", "import numpy as np")
    args: ClassVar[dict[str, str]] = {"model": "q", "inertia": "q", "closure": "q", "tau": "q, qd, qdd"}
    docs: ClassVar[dict[str, str]] = {
        "model": "H (n, n), C (n, n, n) with C[i, k, l] = C^i_kl, and h^G (n,) at the configuration q.",
        "inertia": "H (n, n) at the configuration q.",
        "closure": "B (n, 6) of the closed chain at the configuration q.",
        "tau": "P = H q'' + q'^T C q' + h^G (n,) at q, q' = qd and q'' = qdd.",
    }

    def function_names(self) -> set[str]:
        return {"model", "inertia", "tau", "closure"}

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
        lines = [f"def {function}({self.args[function]}):", f'{self.indent}"""{self.docs[function]}"""']
        lines += [self.indent + x for x in self.checks(function) + body]
        return "\n".join(lines) + "\n"

    def checks(self, function: str) -> list[str]:
        """Statements that refuse arguments of the wrong length (a ValueError naming the argument)."""
        out = []
        for a in self.args[function].split(", "):
            out += [f"if len({a}) != DOF:",
                    f'{self.indent}raise ValueError(f"{a} has {{len({a})}} values; the model has {{DOF}} coordinates")']
        return out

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

    def tau(self) -> str:
        statements, forces = self.forces()
        body = lines_of(statements)
        body += ["return np.array(["] + [self.indent + p + "," for p in forces[:-1]] + [self.indent + forces[-1] + "])"]
        return self.function("tau", body)

    def module(self) -> str:
        cost = count(self.graph, needed(self.graph, self.outputs_of(self.ARRAYS["model"])))
        head = [f'"""The closed-form dynamic model, {origin(self.graph)}.',
                "",
                "P = H q'' + q'^T C q' + h^G. " + ", ".join(f"{f}({self.args[f]})" for f in self.functions())
                + ".",
                f"model() costs {cost} (as compiler.counting counts).",
                '"""', "", *self.imports, "", f"DOF = {self.n}", "", "", ""]
        funcs = [self.tau() if f == "tau" else self.filler(f) for f in self.functions()]
        return "\n".join(head) + "\n\n".join(funcs)


def emit_python(graph: CalculatingGraph, name: str | None = None) -> dict[str, str]:
    """The Python target: {"NAME.py": ...}."""
    p = PythonPrinter(graph, name)
    return {f"{p.name}.py": p.module()}
