"""The study file: which mechanisms, pipelines and model forms to build, under which caps.

A study is a TOML file; every path in it is relative to the study file::

    name = "orderings"                  # required; names the study in its results database
    forms = ["closed", "tau"]           # optional (default ["closed"]); see calcgraph.compiler.forms
    verify = false                      # optional: the Verify instrument between passes

    [limits]                            # optional: the caps of every row
    memory = "2GB"                      # resident memory of the row's process (default 2GB)
    seconds = 600                       # its wall time (default 600)

    [[mechanism]]
    path = "../paper_6dof.toml"         # a mechanism file, .toml or .urdf (or a system, .poly)
    [[mechanism]]
    glob = "robots/*.urdf"              # every matching file, in sorted order
    [[mechanism]]
    random = {kind = "tree", n = 8, seed = 1}   # also prismatic = 0.2, rotated = true
    name = "tree8"                      # optional label; limits = {seconds = 60} overrides [limits]

    [[pipeline]]
    spec = "paper"                      # a named pipeline, a pipeline file, or a one-line spec
    [[pipeline]]
    permute = "best"                    # orderings of its top-level passes and groups:
    max = 20                            # all when there are at most max, else the given
    seed = 0                            # order and a seeded sample (as compare --permute)
    [[pipeline]]
    spec = "best"
    grid = {"factor.effort" = ["fast", "high"], "trig.squares" = ["sin", "cos"]}
                                        # every combination, set on every pass of that name

Rows are every (mechanism, pipeline, form); a polynomial system (a ``.poly`` file, README
"Polynomial systems") is its own model, one row per pipeline, of the form ``system``. A row's identity is a digest of the mechanism's
content, the pipeline spec, the form and ``verify``: running the study again (or after an
interruption) builds only the rows that its results database does not hold. Caps come from
``[limits]``, overridden by a mechanism's ``limits``, overridden by a pipeline's.
"""

from __future__ import annotations

import fnmatch
import glob as globbing
import hashlib
import itertools
import json
import os
from pathlib import Path
from typing import Any, Mapping

import attrs

from calcgraph.compiler.errors import CalcgraphError, InputError
from calcgraph.compiler.pipeline import (MAX_ORDERINGS, Group, Pipeline, make_pass, orderings, parse_pipeline,
                                         pipeline_from_toml, pipeline_text_from_toml)
from calcgraph.compiler.files import max_input, read_text
from calcgraph.compiler.tomlfile import read_toml

from .. import rows as capped

TOP_KEYS = ("name", "description", "forms", "verify", "limits", "mechanism", "pipeline")
MECHANISM_KEYS = ("path", "glob", "from_root", "random", "name", "limits", "base")
PIPELINE_KEYS = ("spec", "permute", "max", "seed", "grid", "label", "limits")
LIMIT_KEYS = ("memory", "seconds")
SUFFIXES = (".toml", ".urdf", ".poly")
SYSTEM_FORM = "system"
"""The form of a polynomial system's rows (compiler.system.FORM)."""
MAX_ROWS = 100_000
MAX_PERMUTATIONS = MAX_ORDERINGS
MAX_GLOB_MATCHES = 1_000
"""The most paths one ``glob`` may match."""
MAX_GLOB_ENTRIES = 100_000
"""The most directory entries one ``glob`` may look at before it gives up."""


@attrs.frozen
class Row:
    """One build of a study."""

    id: str
    mechanism: str
    """The mechanism's label (its name, or the study's ``name`` for it)."""
    source: str
    """Where it comes from: a path relative to the study file, or the random table."""
    pipeline: str
    """The pipeline's label: its name, ``NAME~K`` for the K-th ordering, with a grid's options."""
    spec: str
    form: str
    limits: capped.Limits
    job: Mapping[str, Any] = attrs.field(eq=False, repr=False)
    """What :func:`calcgraph.rows.run_row` takes (the mechanism's text travels with it)."""


@attrs.frozen
class Study:
    name: str
    file: str
    rows: tuple[Row, ...]
    verify: bool = False
    forms: tuple[str, ...] = ("closed",)


@attrs.frozen
class _Mechanism:
    label: str
    source: str
    payload: Mapping[str, Any]
    digest: str
    limits: Mapping[str, Any]
    system: bool = False


@attrs.frozen
class _Pipeline:
    label: str
    spec: str
    limits: Mapping[str, Any]


def _where(file: str, element: str | None = None):
    def error(message: str, key: str | None = None) -> InputError:
        return InputError(message, file=file, element=element, key=key)
    return error


def load_study(path: str | Path) -> Study:
    """Read and check a study file; every row it names is checked too (its mechanism loads, its
    pipeline parses), so that a bad study stops before anything runs."""
    path = Path(path)
    file = str(path)
    data = read_toml(path, "a study file")
    return study_from_dict(data, file, path.resolve().parent)


def study_from_dict(data: Mapping[str, Any], file: str, base: Path) -> Study:
    err = _where(file)
    for key in data:
        if key not in TOP_KEYS:
            raise err(f"unknown key (known: {', '.join(TOP_KEYS)})", key)
    name = data.get("name")
    if not isinstance(name, str) or not name.strip():
        raise err("missing key" if name is None else f"expected a non-empty string, got {name!r}", "name")
    verify = data.get("verify", False)
    if not isinstance(verify, bool):
        raise err(f"expected true or false, got {verify!r}", "verify")
    forms = _forms(data.get("forms", ["closed"]), err)
    defaults = _limits(data.get("limits", {}), file, "limits")
    mechs = _tables(data, "mechanism", file)
    pipes = _tables(data, "pipeline", file)
    mechanisms = [m for i, t in enumerate(mechs, 1) for m in _mechanism(t, file, f"mechanism[{i}]", base)]
    pipelines = [p for i, t in enumerate(pipes, 1) for p in _pipeline(t, file, f"pipeline[{i}]", base)]
    _unique_labels(mechanisms)
    rows: dict[str, Row] = {}
    for m, p, form in itertools.product(mechanisms, pipelines, forms):
        if m.system:
            form = SYSTEM_FORM
        limits = capped.Limits(**{**defaults, **m.limits, **p.limits})
        ident = hashlib.sha256(json.dumps({"mechanism": m.digest, "spec": p.spec, "form": form,
                                           "verify": verify}, sort_keys=True).encode()).hexdigest()[:16]
        if ident in rows:  # the same build named twice (an ordering that is the given order) runs once
            continue
        job = {"mechanism": dict(m.payload), "pipeline": p.spec, "form": None if m.system else form,
               "verify": verify, "max_input": max_input()}
        rows[ident] = Row(ident, m.label, m.source, p.label, p.spec, form, limits, job)
        if len(rows) > MAX_ROWS:
            raise err(f"names more than {MAX_ROWS} rows")
    return Study(name.strip(), file, tuple(rows.values()), verify, forms)


def _tables(data: Mapping[str, Any], key: str, file: str) -> list[Mapping[str, Any]]:
    tables = data.get(key)
    if tables is None:
        raise InputError(f"missing: a study names at least one [[{key}]]", file=file, key=key)
    if not isinstance(tables, list) or not tables or not all(isinstance(t, dict) for t in tables):
        raise InputError(f"expected one or more [[{key}]] tables", file=file, key=key)
    return tables


def _forms(value: Any, err) -> tuple[str, ...]:
    from calcgraph.compiler.forms import FORMS

    if not isinstance(value, list) or not value or not all(isinstance(f, str) for f in value):
        raise err(f"expected a list of model form names, got {value!r}", "forms")
    for f in value:
        if f not in FORMS:
            raise err(f"unknown model form '{f}' (known: {', '.join(FORMS)})", "forms")
    return tuple(dict.fromkeys(value))


def _limits(value: Any, file: str, element: str) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise InputError(f"expected a table {{memory, seconds}}, got {value!r}", file=file, key=element)
    out: dict[str, Any] = {}
    for key, v in value.items():
        if key not in LIMIT_KEYS:
            raise InputError(f"unknown key (known: {', '.join(LIMIT_KEYS)})", file=file, key=f"{element}.{key}")
        if key == "memory":
            out["memory"] = capped.parse_size(v, file, f"{element}.memory")
        else:
            out["seconds"] = capped.parse_seconds(v, file, f"{element}.seconds")
    return out


def _check_keys(table: Mapping[str, Any], known: tuple[str, ...], err) -> None:
    for key in table:
        if key not in known:
            raise err(f"unknown key (known: {', '.join(known)})", key)


def _mechanism(t: Mapping[str, Any], file: str, element: str, base: Path) -> list[_Mechanism]:
    from calcgraph.compiler.loading import load_mechanism
    from calcgraph.compiler.mechanism import BASES
    from calcgraph.compiler.random_mechanisms import check_random_spec, random_mechanism_from_spec
    from calcgraph.compiler.system_file import is_system_file, load_system

    err = _where(file, element)
    _check_keys(t, MECHANISM_KEYS, err)
    given = [k for k in ("path", "glob", "random") if k in t]
    if len(given) != 1:
        raise err("give exactly one of path, glob and random" + (f" (got {', '.join(given)})" if given else ""),
                  given[1] if len(given) > 1 else "path")
    label = t.get("name")
    if label is not None and (not isinstance(label, str) or not label.strip()):
        raise err(f"expected a non-empty string, got {label!r}", "name")
    limits = _limits(t.get("limits", {}), file, f"{element}.limits")
    kind = t.get("base")
    if kind is not None and kind not in BASES:
        raise err(f"expected 'fixed' or 'floating', got {kind!r}", "base")
    key = given[0]
    if key == "random" and kind is not None:
        raise err("a random mechanism's base is fixed; base applies to path and glob", "base")
    if key == "random":
        spec = check_random_spec(t["random"], f"{file}: {element}")
        try:
            mech = random_mechanism_from_spec(spec)
        except CalcgraphError as exc:
            raise err(str(exc), "random") from None
        payload = {"random": spec}
        digest = hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()
        source = "random " + ", ".join(f"{k}={v}" for k, v in spec.items())
        return [_Mechanism(label or mech.name, source, payload, digest, limits)]
    pattern = t[key]
    if not isinstance(pattern, str) or not pattern:
        raise err(f"expected a path, got {pattern!r}", key)
    from_root = t.get("from_root", False)
    if not isinstance(from_root, bool):
        raise err(f"expected true or false, got {from_root!r}", "from_root")
    if "from_root" in t and key != "glob":
        raise err("'from_root' belongs to a glob", "from_root")
    if key == "glob":
        found = [p for p in bounded_glob(base, pattern, err, from_root=from_root)
                 if p.suffix.lower() in SUFFIXES and p.is_file()]
        if not found:
            raise err(f"matches no .toml, .urdf or .poly file (relative to {base})", key)
        if label is not None and len(found) > 1:
            raise err("a name labels one mechanism; this glob matches several", "name")
    else:
        found = [base / pattern]
        if found[0].suffix.lower() not in SUFFIXES:
            raise err("a mechanism file is .toml or .urdf (a system .poly)", key)
        if not found[0].exists():
            raise err(f"no such file (relative to {base})", key)
    out = []
    for p in found:
        system = is_system_file(p)
        if system and kind is not None:
            raise err("a polynomial system has no base", "base")
        try:
            name = load_system(p).name if system else load_mechanism(p, kind).name
        except CalcgraphError as exc:
            raise err(str(exc), key) from None
        text = read_text(p, "a mechanism file")
        payload = {"text": text, "file": p.name}
        if kind is not None:
            payload["base"] = kind
        key_text = p.suffix.lower() + "\0" + (f"base={kind}\0" if kind is not None else "") + text
        digest = hashlib.sha256(key_text.encode()).hexdigest()
        out.append(_Mechanism(label or name, _relative(p, base), payload, digest, limits, system))
    return out


def bounded_glob(base: Path, pattern: str, err, *, from_root: bool = False) -> list[Path]:
    """The paths that ``pattern`` (relative to ``base``, or absolute) matches, sorted, as
    ``glob.glob(..., recursive=True)`` finds them (``*``, ``?``, ``[...]`` within a name, ``**`` any
    number of directories; a name starting with a dot only where the pattern says so), with
    bounds: at most :data:`MAX_GLOB_MATCHES` paths and :data:`MAX_GLOB_ENTRIES` directory entries
    looked at, and no walk from the root of the file system unless ``from_root`` (``**`` follows
    no symbolic link to a directory). ``err(message, key)`` makes the error of a bound passed."""
    parts = Path(base, pattern).parts
    literal = 0
    while literal < len(parts) and not globbing.has_magic(parts[literal]):
        literal += 1
    start = Path(*parts[:literal]) if literal else Path(".")
    rest = parts[literal:]
    if not rest:
        return [start] if os.path.lexists(start) else []
    if not from_root and Path(os.path.realpath(start)) == Path(os.path.realpath(start)).parent:
        raise err(f"the pattern walks the file system from its root ({start}); give a path below it, "
                  "or from_root = true to walk it anyway", "glob")
    max_matches, max_entries = MAX_GLOB_MATCHES, MAX_GLOB_ENTRIES
    found: set[Path] = set()
    seen = 0
    stack = [(start, 0)]
    while stack:
        directory, i = stack.pop()
        if i == len(rest):
            found.add(directory)
            if len(found) > max_matches:
                raise err(f"matches more than {max_matches} paths; narrow it", "glob")
            continue
        part = rest[i]
        if not globbing.has_magic(part):
            if os.path.lexists(directory / part):
                stack.append((directory / part, i + 1))
            continue
        if part == "**":
            stack.append((directory, i + 1))  # no directory at all
        try:
            with os.scandir(directory) as entries:
                for entry in entries:
                    seen += 1
                    if seen > max_entries:
                        raise err(f"looked at more than {max_entries} directory entries without finishing; "
                                  "narrow it", "glob")
                    if entry.name.startswith(".") and not part.startswith("."):
                        continue
                    if part == "**":
                        if entry.is_dir(follow_symlinks=False):
                            stack.append((Path(entry.path), i))
                        elif i + 1 == len(rest):  # a trailing ** matches the files too
                            stack.append((Path(entry.path), i + 1))
                    elif fnmatch.fnmatch(entry.name, part):
                        stack.append((Path(entry.path), i + 1))
        except (NotADirectoryError, FileNotFoundError, PermissionError):
            continue
    return sorted(found)


def _relative(p: Path, base: Path) -> str:
    return os.path.relpath(p, base)


def _unique_labels(mechanisms: list[_Mechanism]) -> None:
    """Two sources with one name (two files of robot 'arm') get their sources in their labels."""
    seen: dict[str, set[str]] = {}
    for m in mechanisms:
        seen.setdefault(m.label, set()).add(m.digest)
    for i, m in enumerate(mechanisms):
        if len(seen[m.label]) > 1:
            mechanisms[i] = attrs.evolve(m, label=f"{m.label} ({m.source})")


def resolve_in(text: str, base: Path, where: str) -> tuple[Pipeline, str | None]:
    """A pipeline from a name, a file relative to ``base``, or a one-line spec, and its name (the
    named pipeline's, or the file's stem; None for a spec)."""
    from calcgraph.api import looks_like_file, named_pipelines

    named = named_pipelines()
    if text in named:
        return pipeline_text_from_toml(named[text], f"pipeline '{text}'"), text
    if looks_like_file(text):
        path = base / text
        if not path.is_file():
            raise InputError(f"no such pipeline file (relative to {base})", file=where)
        return pipeline_from_toml(path), Path(text).stem
    return parse_pipeline(text, where=where), None


def _pipeline(t: Mapping[str, Any], file: str, element: str, base: Path) -> list[_Pipeline]:
    err = _where(file, element)
    _check_keys(t, PIPELINE_KEYS, err)
    given = [k for k in ("spec", "permute") if k in t]
    if len(given) != 1:
        raise err("give exactly one of spec and permute" + (" (got both)" if len(given) > 1 else ""),
                  "permute" if given else "spec")
    key = given[0]
    text = t[key]
    if not isinstance(text, str) or not text.strip():
        raise err(f"expected a pipeline name, file or spec, got {text!r}", key)
    for k in ("max", "seed"):
        if k in t and key != "permute":
            raise err(f"'{k}' belongs to a permute table", k)
    label = t.get("label")
    if label is not None and (not isinstance(label, str) or not label.strip()):
        raise err(f"expected a non-empty string, got {label!r}", "label")
    limits = _limits(t.get("limits", {}), file, f"{element}.limits")
    pipeline, name = resolve_in(text, base, f"{file}: {element}: key '{key}'")
    name = label or name  # None: a spec, whose rows are labelled by the spec that runs
    if key == "permute":
        limit, seed = t.get("max", 24), t.get("seed", 0)
        for k, v in (("max", limit), ("seed", seed)):
            if isinstance(v, bool) or not isinstance(v, int) or v < (1 if k == "max" else 0):
                raise err(f"expected a{' positive' if k == 'max' else ' non-negative'} integer, got {v!r}", k)
        if limit > MAX_PERMUTATIONS:
            raise err(f"at most {MAX_PERMUTATIONS} orderings, got {limit}", "max")
        bases = [(f"{name}~{i}" if name else s, parse_pipeline(s, where=f"{file}: {element}"))
                 for i, s in enumerate(orderings(pipeline, limit, seed))]
    else:
        bases = [(name or str(pipeline), pipeline)]
    grid = _grid(t.get("grid"), err)
    out = []
    for lab, pipe in bases:
        for combo in grid:
            spec = str(_with_options(pipe, combo, err)) if combo else str(pipe)
            suffix = "{" + ",".join(f"{k}={_show(v)}" for k, v in combo) + "}" if combo else ""
            out.append(_Pipeline(lab + suffix, spec, limits))
    return out


def _show(v: Any) -> str:
    return str(v).lower() if isinstance(v, bool) else str(v)


def _grid(value: Any, err) -> list[tuple[tuple[str, Any], ...]]:
    if value is None:
        return [()]
    if not isinstance(value, dict) or not value:
        raise err(f"expected a table {{\"pass.option\" = [values]}}, got {value!r}", "grid")
    axes = []
    for key, values in value.items():
        if key.count(".") != 1 or not all(key.split(".")):
            raise err("expected PASS.OPTION, such as factor.effort", f"grid.{key}")
        if not isinstance(values, list) or not values:
            raise err(f"expected a non-empty list of values, got {values!r}", f"grid.{key}")
        axes.append([(key, v) for v in values])
    combos = list(itertools.product(*axes))
    if len(combos) > MAX_PERMUTATIONS:
        raise err(f"names {len(combos)} combinations, more than {MAX_PERMUTATIONS}", "grid")
    return combos


def _with_options(pipeline: Pipeline, combo: tuple[tuple[str, Any], ...], err) -> Pipeline:
    """The pipeline with each ``pass.option = value`` of ``combo`` set on every pass of that name
    (validated as a spec's options are)."""
    used: set[str] = set()

    def opts(p: Any) -> dict[str, Any]:
        return {f.name.replace("_", "-"): getattr(p, f.name) for f in p.options()
                if f.default is attrs.NOTHING or getattr(p, f.name) != f.default}

    def walk(items: tuple) -> tuple:
        out = []
        for it in items:
            if isinstance(it, Group):
                out.append(attrs.evolve(it, items=walk(it.items)))
                continue
            mine = {k.split(".")[1]: v for k, v in combo if k.split(".")[0] == it.name}
            if mine:
                used.update(f"{it.name}.{k}" for k in mine)
                try:
                    it = make_pass(it.name, {**opts(it), **mine}, where="grid")
                except InputError as exc:
                    raise err(exc.message, f"grid.{it.name}") from None
            out.append(it)
        return tuple(out)

    new = Pipeline(walk(pipeline.items))
    for k, _ in combo:
        if k not in used:
            raise err(f"the pipeline {pipeline} has no pass '{k.split('.')[0]}'", f"grid.{k}")
    return new
