"""The model printout (section 2.2.3): one expression per line in level order, Appendix style."""

from __future__ import annotations

from calcgraph.compiler.graph import CalculatingGraph
from calcgraph.compiler.counting import count_parts

from .base import Printer, program


class TextPrinter(Printer):
    """``Y = K*X1*X2^2 + ...`` lines; sines and cosines as ``SQ_2 = sin(q_2)``."""

    square = "^2"

    def print_graph(self, graph: CalculatingGraph) -> str:
        per_configuration, per_parameter_set = count_parts(graph)
        head = f"# {graph.name}: {per_configuration}"
        if per_parameter_set.total:  # symbolic modelling: the constants block apart
            head += f" per configuration, and {per_parameter_set.mult} mult / {per_parameter_set.add} add once per parameter set"
        lines = [head, ""]
        for st in program(graph):
            if st.kind == "input":
                continue
            if st.kind == "value":
                lines.append(f"{st.code} = {self.number(st.value) if st.value is not None else '(symbol)'}")
            elif st.kind in ("sin", "cos"):
                lines.append(f"{st.code} = {st.kind}({self.symbol(st.arg)})")
            elif st.kind == "recip":
                lines.append(f"{st.code} = {self.reciprocal(st.arg)}")
            else:
                lines.append(f"{st.code} = {self.sum(self.ordered(st.addends))}")
        return "\n".join(lines) + "\n"


def print_text(graph: CalculatingGraph) -> str:
    return TextPrinter().print_graph(graph)
