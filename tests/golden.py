"""Golden before/after tests: tests/golden/<pass>/<case>.txt holds '# input' and '# output'
sections in the printed text form of compiler.textio."""

from __future__ import annotations

from pathlib import Path

from calcgraph.compiler.textio import dump_graph, parse_graph
from graphs import assert_same_outputs, outputs_at

GOLDEN = Path(__file__).resolve().parent / "golden"


def golden_cases(pass_name: str) -> list[Path]:
    return sorted((GOLDEN / pass_name).glob("*.txt"))


def read_case(path: Path) -> tuple[str, str]:
    text = path.read_text()
    head, _, rest = text.partition("# input\n")
    given, _, expected = rest.partition("# output\n")
    assert given and expected, f"{path} needs '# input' and '# output' sections"
    return given, expected


def case_pipeline(path: Path, default: str) -> str:
    """A case may name the pipeline it runs in a '# run: <spec>' line."""
    for line in path.read_text().splitlines():
        if line.startswith("# run:"):
            return line[len("# run:"):].strip()
    return default


def run_golden(path: Path, pipeline: str) -> None:
    """Run ``pipeline`` (or the case's own '# run:' spec) on the input and compare the text."""
    from calcgraph.compiler.pipeline import PassManager, parse_pipeline
    from calcgraph.compiler.instruments import Invariants

    given, expected = read_case(path)
    g = parse_graph(given, str(path))
    g.verify()
    before = outputs_at(g)
    PassManager(parse_pipeline(case_pipeline(path, pipeline)), [Invariants()]).run(g)
    assert dump_graph(g) == dump_graph(parse_graph(expected, str(path)))
    assert_same_outputs(before, outputs_at(g))
