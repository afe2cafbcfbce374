"""The house rules of the package's imports (README, "Layout"), read from the source with ``ast``:

- no import circle anywhere in calcgraph (its top-level modules, compiler, passes, backends),
  imports inside functions counted, ``if TYPE_CHECKING:`` blocks not;
- no private name (a leading underscore) imported from another module, nor read through another
  module (``mod._name``), and a private module (``backends/_code.py``) imported only from its own
  package;
- the layers: compiler imports neither passes nor backends nor calcgraph's top-level modules;
  passes and backends import only compiler (and themselves).
"""

from __future__ import annotations

import ast
from pathlib import Path

import attrs
import networkx as nx
import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = {"calcgraph": "calcgraph", "calcgraph.compiler": "compiler", "calcgraph.passes": "passes",
            "calcgraph.backends": "backends"}
"""Each installed package and its folder in the repository (pyproject.toml's package-dir)."""


@attrs.frozen
class Use:
    """One import (or attribute read) of ``target`` in ``module``, at ``line``; ``name`` is the
    name taken from it, if any."""

    module: str
    target: str
    line: int
    name: str | None = None


def modules() -> dict[str, Path]:
    """Every module of the package, by its dotted name."""
    found: dict[str, Path] = {}
    for package, folder in PACKAGES.items():
        for path in sorted((ROOT / folder).rglob("*.py")):
            parts = list(path.relative_to(ROOT / folder).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            if package == "calcgraph" and parts and f"calcgraph.{parts[0]}" in PACKAGES:
                continue
            found[".".join([package, *parts])] = path
    return found


def _type_checking(node: ast.AST) -> bool:
    return isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test)


def _walk(tree: ast.AST):
    """Every node of ``tree`` outside ``if TYPE_CHECKING:`` blocks."""
    stack = [tree]
    while stack:
        node = stack.pop()
        yield node
        for child in ast.iter_child_nodes(node):
            if _type_checking(child):
                stack.extend(child.orelse)
            else:
                stack.append(child)


def uses(mods: dict[str, Path]) -> list[Use]:
    """Every import of a module of the package, and every ``alias._name`` read through a module
    imported under ``alias``."""
    out: list[Use] = []
    for name, path in mods.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        aliases: dict[str, str] = {}
        for node in _walk(tree):
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")[: len(package.split(".")) - node.level + 1]
                    source = ".".join(base + ([node.module] if node.module else []))
                else:
                    source = node.module or ""
                for a in node.names:
                    full = f"{source}.{a.name}"
                    if full in mods:  # a module: from . import budget
                        out.append(Use(name, full, node.lineno))
                        aliases[a.asname or a.name] = full
                    elif source in mods:
                        out.append(Use(name, source, node.lineno, a.name))
            elif isinstance(node, ast.Import):
                for a in node.names:
                    if a.name in mods:
                        out.append(Use(name, a.name, node.lineno))
                        if a.asname:
                            aliases[a.asname] = a.name
        for node in _walk(tree):
            if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                    and node.value.id in aliases and _private(node.attr)):
                out.append(Use(name, aliases[node.value.id], node.lineno, node.attr))
    return [u for u in out if u.target != u.module]


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


@pytest.fixture(scope="module")
def found() -> tuple[dict[str, Path], list[Use]]:
    mods = modules()
    return mods, uses(mods)


def _where(mods: dict[str, Path], u: Use) -> str:
    return f"{mods[u.module].relative_to(ROOT)}:{u.line}"


def test_the_reader_sees_the_package(found):
    """The walk above finds the modules and their imports (a test that reads nothing passes)."""
    mods, used = found
    assert {"calcgraph.cli", "calcgraph.compiler.graph", "calcgraph.passes.cse", "calcgraph.backends.c"} <= set(mods)
    assert Use("calcgraph.compiler.pipeline", "calcgraph.compiler.graph", 0, "CalculatingGraph") in {
        attrs.evolve(u, line=0) for u in used}
    assert len(used) > 300


def test_no_import_circle(found):
    mods, used = found
    graph = nx.DiGraph((u.module, u.target) for u in used)
    circles = sorted(sorted(c) for c in nx.strongly_connected_components(graph) if len(c) > 1)
    lines = []
    for c in circles:
        edges = [f"  {u.module} -> {u.target} ({_where(mods, u)})" for u in used
                 if u.module in c and u.target in c]
        lines.append(f"circle {', '.join(c)}:\n" + "\n".join(sorted(set(edges))))
    assert not circles, "\n".join(lines)


def test_no_private_name_is_used_across_modules(found):
    """A helper that two modules need is a public name of a lower module both import."""
    mods, used = found
    bad = [f"{_where(mods, u)}: {u.module} uses {u.target}.{u.name}" for u in used
           if u.name is not None and _private(u.name)]
    assert not bad, "\n".join(bad)


def test_a_private_module_is_imported_only_from_its_own_package(found):
    mods, used = found
    bad = []
    for u in used:
        last = u.target.rpartition(".")[2]
        owner = u.target.rpartition(".")[0]
        if _private(last) and not (u.module == owner or u.module.startswith(owner + ".")):
            bad.append(f"{_where(mods, u)}: {u.module} imports {u.target}")
    assert not bad, "\n".join(sorted(set(bad)))


def _layer(module: str) -> str:
    for package in ("calcgraph.compiler", "calcgraph.passes", "calcgraph.backends"):
        if module == package or module.startswith(package + "."):
            return package.split(".")[1]
    return "calcgraph"


ALLOWED = {"compiler": {"compiler"}, "passes": {"compiler", "passes"}, "backends": {"compiler", "backends"},
           "calcgraph": {"compiler", "passes", "backends", "calcgraph"}}
"""What each layer may import (STYLE.md, "Layers")."""


def test_the_layers(found):
    mods, used = found
    bad = [f"{_where(mods, u)}: {u.module} ({_layer(u.module)}) imports {u.target}" for u in used
           if _layer(u.target) not in ALLOWED[_layer(u.module)]]
    assert not bad, "\n".join(bad)
