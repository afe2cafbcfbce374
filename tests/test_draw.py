"""calcgraph graph --dot: the calculating graph of a small model, by level."""

import re
import shutil

import pytest

from calcgraph.api import build
from calcgraph.cli import main
from calcgraph.compiler.random_mechanisms import random_mechanism

RR = """
name = "rr"
[[joint]]
name = "q1"
axis = [0.0, 0.0, 1.0]
from_parent = [0.0, 0.0, 0.0]
to_joint = [-0.5, 0.0, 0.0]
mass = 1.0
inertia = [0.1, 0.1, 0.1]
[[joint]]
name = "q2"
axis = [0.0, 0.0, 1.0]
from_parent = [0.5, 0.0, 0.0]
to_joint = [-0.5, 0.0, 0.0]
mass = 1.0
inertia = [0.1, 0.1, 0.1]
"""


def parse_dot(text):
    """(level of each node, edges) from the dot text."""
    level, nodes, edges = None, {}, []
    for line in text.splitlines():
        m = re.match(r"\s*subgraph level_(\d+) ", line)
        if m:
            level = int(m.group(1))
            continue
        m = re.match(r'\s*"([^"]+)" -> "([^"]+)";$', line)
        if m:
            edges.append(m.groups())
            continue
        m = re.match(r'\s*"([^"]+)" \[label=', line)
        if m:
            nodes[m.group(1)] = level
    return nodes, edges


@pytest.mark.parametrize("pipeline", ["zero-one", "zero-one,expand,trig,cse,factor"])
def test_dot_ranks_every_needed_variable_by_its_level_and_draws_each_dependency(tmp_path, capsys, pipeline):
    path = tmp_path / "rr.toml"
    path.write_text(RR)
    assert main(["graph", str(path), "--dot", "--pipeline", pipeline]) == 0
    text = capsys.readouterr().out
    assert text.startswith('digraph "rr" {') and text.rstrip().endswith("}")
    nodes, edges = parse_dot(text)
    graph = build(str(path), pipeline).graph
    live = graph.live()
    assert set(nodes) == live
    assert all(nodes[c] == graph.level(c) for c in live)
    deps = {(d, c) for c in live for d in graph.dependencies(c)}
    drawn = {(a, b) for a, b in edges if not a.startswith("level ")}
    assert drawn == deps
    assert all(nodes[a] < nodes[b] for a, b in drawn)  # each edge runs down the levels
    for out in graph.outputs:
        assert re.search(rf'"{out}" \[label=[^\]]*penwidth=2.2', text)


def test_graph_refuses_a_model_too_large_to_draw_and_a_png_without_graphviz(tmp_path, capsys, paper_path):
    assert main(["graph", str(paper_path), "--dot"]) == 2
    assert f"{paper_path}: key '--max-nodes': the model has" in capsys.readouterr().err
    out = tmp_path / "g.dot"
    assert main(["graph", str(paper_path), "--pipeline", "best", "-o", str(out), "--max-nodes", "5000"]) == 0
    assert out.read_text().startswith("digraph")
    png = tmp_path / "g.png"
    code = main(["graph", str(paper_path), "--pipeline", "best", "--png", str(png), "--max-nodes", "5000"])
    if shutil.which("dot") is None:
        assert code == 2 and "Graphviz's dot is not installed" in capsys.readouterr().err
        assert not png.exists()
    else:
        assert code == 0 and png.read_bytes()[:4] == b"\x89PNG"


def test_dot_of_a_random_tree_keeps_levels_consistent():
    from calcgraph.draw import dot_text

    graph = build(random_mechanism(3, 3, tree=True), "zero-one,expand,trig,cse").graph
    nodes, edges = parse_dot(dot_text(graph, max_nodes=5000))
    assert nodes and all(nodes[a] < nodes[b] for a, b in edges if not a.startswith("level "))
