"""The model printout (section 2.2.3): one expression per line in level order, Appendix style."""

from __future__ import annotations

from calcgraph.compiler.graph import CalculatingGraph
from calcgraph.compiler.counting import count

from .base import Printer, program


class TextPrinter(Printer):
    """``Y = K*X1*X2^2 + ...`` lines; sines and cosines as ``SQ_2 = sin(q_2)``."""

    square = "^2"

    def print_graph(self, graph: CalculatingGraph) -> str:
        total = count(graph)
        lines = [f"# {graph.name}: {total}", ""]
        for st in program(graph):
            if st.kind == "input":
                continue
            if st.kind == "value":
                lines.append(f"{st.code} = {self.number(st.value) if st.value is not None else '(symbol)'}")
            elif st.kind in ("sin", "cos"):
                lines.append(f"{st.code} = {st.kind}({self.symbol(st.arg)})")
            else:
                lines.append(f"{st.code} = {self.sum(self.ordered(st.addends))}")
        return "\n".join(lines) + "\n"


def print_text(graph: CalculatingGraph) -> str:
    return TextPrinter().print_graph(graph)
