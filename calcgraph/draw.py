"""``calcgraph graph MECH --dot``: the calculating graph of a small model as Graphviz dot text, its
variables ranked by level (the paper's level: 0 for the basic quantities, one more than the highest
of what a variable is computed from), an edge from each variable to those computed from it.

Only what the outputs need in the model as it stands is drawn. ``--png FILE`` renders it with
Graphviz's ``dot`` where that is installed.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
from pathlib import Path

from calcgraph.compiler.counting import variable_count
from calcgraph.compiler.errors import InputError
from calcgraph.compiler.graph import CalculatingGraph, VarType

from .io import atomic_write
from .options import MECHANISM_HELP

DEFAULT_MAX_NODES = 400

_STYLE = {
    VarType.CONSTANT: 'shape=plaintext, fontcolor="#555555"',
    VarType.PARAMETER: 'shape=box, style="rounded,filled", fillcolor="#fff4d6"',
    VarType.COORDINATE: 'shape=box, style=filled, fillcolor="#d8e8ff"',
    VarType.FORMULA: 'shape=ellipse',
}


def _quote(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'


def dot_text(graph: CalculatingGraph, max_nodes: int = DEFAULT_MAX_NODES, where: str = "graph") -> str:
    """The dot text of ``graph``: one ``rank=same`` cluster per level, outputs drawn bold, sines
    and cosines as diamonds, each formula labelled with its cost (mult/add)."""
    live = graph.live()
    if len(live) > max_nodes:
        raise InputError(f"the model has {len(live)} variables, more than {max_nodes} to draw; reduce it "
                         "(--pipeline) or raise --max-nodes", file=where, key="--max-nodes")
    outputs = set(graph.outputs)
    by_level: dict[int, list[str]] = {}
    for code in live:
        by_level.setdefault(graph.level(code), []).append(code)
    lines = [f"digraph {_quote(graph.name or 'model')} {{",
             "  rankdir=TB; newrank=true; node [fontsize=10, height=0.3]; edge [color=\"#777777\", arrowsize=0.5];"]
    for level in sorted(by_level):
        lines.append(f"  subgraph level_{level} {{ rank=same;")
        lines.append(f'    "level {level}" [shape=plaintext, fontcolor="#999999"];')
        for code in sorted(by_level[level]):
            var = graph[code]
            style = _STYLE[var.type]
            label = code
            if var.type is VarType.CONSTANT and var.value is not None:
                label = f"{code} = {var.value}"
            elif var.is_trig:
                style = 'shape=diamond, style=filled, fillcolor="#e6f5e6"'
            elif var.is_reciprocal:
                style = 'shape=diamond, style=filled, fillcolor="#f5e6e6"'
                label = f"{code} = 1/{var.arg}"
            elif var.type is VarType.FORMULA and not var.formula and code not in graph.analytic:
                label = f"{code} = 0"
            elif var.type is VarType.FORMULA:
                c = variable_count(graph, code)
                label = f"{code}\n{c.mult}×, {c.add}+"
            if code in outputs:
                style += ", penwidth=2.2"
            lines.append(f"    {_quote(code)} [label={_quote(label)}, {style}];")
        lines.append("  }")
    levels = sorted(by_level)
    for a, b in zip(levels, levels[1:]):  # keeps the level labels in order down the page
        lines.append(f'  "level {a}" -> "level {b}" [style=invis];')
    for code in sorted(live):
        for dep in sorted(graph.dependencies(code)):
            if dep in live:
                lines.append(f"  {_quote(dep)} -> {_quote(code)};")
    lines.append("}")
    return "\n".join(lines) + "\n"


def render_png(dot: str, path: Path) -> None:
    exe = shutil.which("dot")
    if exe is None:
        raise InputError("Graphviz's dot is not installed (apt-get install graphviz); use --dot for the text",
                         file=str(path), option="--png")
    proc = subprocess.run([exe, "-Tpng"], input=dot.encode(), capture_output=True, timeout=300)
    if proc.returncode != 0:
        raise InputError(f"dot failed: {proc.stderr.decode(errors='replace').strip()[:300]}", file=str(path),
                         option="--png")
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        tmp.write_bytes(proc.stdout)
        tmp.replace(path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise InputError(f"cannot write: {exc.strerror}", file=str(path), option="--png") from None


def cmd_graph(args: argparse.Namespace) -> int:
    from .api import build

    if args.max_nodes < 1:
        raise InputError(f"expected a positive number, got {args.max_nodes}", file="--max-nodes")
    if args.png and not shutil.which("dot"):  # refuse before the build
        render_png("", Path(args.png))
    result = build(args.mechanism, args.pipeline, symbolic=args.symbolic, base=args.base,
                   constraints=args.constraints)
    dot = dot_text(result.graph, args.max_nodes, where=str(args.mechanism))
    if args.png:
        render_png(dot, Path(args.png))
    if args.output:
        atomic_write(Path(args.output), dot)
    elif args.dot or not args.png:
        sys.stdout.write(dot)
    return 0


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``graph`` on the CLI's subparsers."""
    g = sub.add_parser("graph", help="draw the calculating graph of a small model (Graphviz dot), by level")
    g.add_argument("mechanism", help=MECHANISM_HELP)
    g.add_argument("--pipeline", help="a named pipeline, a pipeline TOML file, or a one-line spec "
                   "(default: zero-one)")
    g.add_argument("--dot", action="store_true", help="print the dot text (the default without --png)")
    g.add_argument("-o", "--output", help="write the dot text to this file instead of stdout")
    g.add_argument("--png", metavar="FILE.png", help="render it with Graphviz's dot, where installed")
    g.add_argument("--max-nodes", type=int, default=DEFAULT_MAX_NODES,
                   help=f"refuse a model of more variables than this (default {DEFAULT_MAX_NODES})")
    g.set_defaults(func=cmd_graph)
