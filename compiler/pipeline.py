"""Passes and pipelines.

A pass is a small frozen attrs class with a class-level kebab-case ``name``; its attrs fields are
its typed options. A pass is registered once, explicitly, under that name (:class:`Registry`;
calcgraph's own passes are listed in ``calcgraph.passes.PASSES``). ``run(graph)`` changes
the calculating graph in place and returns a :class:`PassResult` that says what it changed.

A pipeline is an ordered list of passes and groups, written as one line of text::

    zero-one,select{start="Q*,e*"},expand,trig,cse,products,monomials,substitute
    zero-one,fixpoint{max=5}(trig,cse),repeat{times=2}(products)

or as a TOML file (see :func:`pipeline_from_toml`). ``str(pipeline)`` prints it back as that text.
Passes never measure themselves: op counts, timing and verification are instruments
(:mod:`compiler.instruments`) that the :class:`PassManager` runs between passes.
"""

from __future__ import annotations

import itertools
import math
import random
import re
import time
import typing
from pathlib import Path
from typing import Any, ClassVar, Iterable, Sequence, Union

import attrs

from . import budget as _budget
from .budget import Budget, BudgetExceeded, Meter
from .counting import count
from .errors import InputError
from .graph import CalculatingGraph
from .files import read_text
from .tomlfile import parse_toml

_NAME = re.compile(r"^[a-z][a-z0-9]*(-[a-z0-9]+)*$")

MAX_DEPTH = 32
"""The deepest nesting of groups (``repeat{times=2}(fixpoint(...))``) a pipeline may have."""
MAX_TOKENS = 100_000
"""The most tokens (names, options, punctuation) a one-line pipeline spec may have."""
MAX_INT = 2**63 - 1
"""The largest integer option or group count: what a 64-bit integer holds."""
MAX_FLOAT = 1e300
"""The largest number option (a ratio, a growth): finite, with room to multiply it."""

ENTRY_POINT_GROUP = "calcgraph.passes"
"""Packages that provide passes name a sequence of pass classes in this entry-point group;
calcgraph's own is ``calcgraph.passes:PASSES``."""


@attrs.frozen
class PassResult:
    """What a pass changed: counts of variables created, changed and removed, and notes."""

    created: int = 0
    changed: int = 0
    removed: int = 0
    notes: tuple[str, ...] = ()

    @property
    def any(self) -> bool:
        return bool(self.created or self.changed or self.removed)


class Pass:
    """Base class of every pass. Subclasses are ``@attrs.frozen`` and set ``name``."""

    name: ClassVar[str] = ""
    raises_cost: ClassVar[bool] = False
    """Whether the pass may make the model dearer (``expand``): before it runs, the manager keeps
    a copy of the cheapest model so far, so that a spent budget can go back to it."""

    def run(self, graph: CalculatingGraph) -> PassResult:  # pragma: no cover - interface
        raise NotImplementedError

    # options ------------------------------------------------------------------------------------
    @classmethod
    def options(cls) -> list[attrs.Attribute]:
        return list(attrs.fields(cls)) if attrs.has(cls) else []

    def __str__(self) -> str:
        opts = []
        for f in self.options():
            value = getattr(self, f.name)
            if f.default is not attrs.NOTHING and value == f.default:
                continue
            opts.append(f"{f.name.replace('_', '-')}={_print_value(value)}")
        return self.name + ("{" + ",".join(opts) + "}" if opts else "")


class Registry:
    """The passes a pipeline may name, each registered once under its class's ``name``.

    The default registry loads, on first use, every pass class listed in the entry-point group
    :data:`ENTRY_POINT_GROUP`, so the core parses any pipeline without importing a pass package
    itself."""

    def __init__(self, load_entry_points: bool = True) -> None:
        self._passes: dict[str, type[Pass]] = {}
        self._pending = load_entry_points

    def register(self, cls: type[Pass]) -> type[Pass]:
        """Add a pass class (usable as a decorator). Its ``name`` must be kebab-case and new."""
        name = cls.__dict__.get("name")
        if not isinstance(name, str) or not _NAME.match(name):
            raise ValueError(f"pass class {cls.__qualname__} has no kebab-case name")
        old = self._passes.get(name)
        if old is not None and old is not cls:
            raise ValueError(f"two passes are named '{name}': {old.__qualname__} and {cls.__qualname__}")
        self._passes[name] = cls
        return cls

    def _load(self) -> None:
        if not self._pending:
            return
        self._pending = False
        from importlib.metadata import entry_points

        for ep in entry_points(group=ENTRY_POINT_GROUP):
            for cls in ep.load():
                self.register(cls)

    def get(self, name: str) -> type[Pass] | None:
        self._load()
        return self._passes.get(name)

    def all(self) -> dict[str, type[Pass]]:
        self._load()
        return dict(sorted(self._passes.items()))


REGISTRY = Registry()
"""The default registry (calcgraph's passes and any installed package's)."""


def register(cls: type[Pass]) -> type[Pass]:
    """Register a pass class in the default registry."""
    return REGISTRY.register(cls)


def registered_passes() -> dict[str, type[Pass]]:
    return REGISTRY.all()


def _print_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    s = str(v)
    if re.fullmatch(r"[A-Za-z_][A-Za-z0-9_.\-]*", s) and s not in ("true", "false"):
        return s
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def make_pass(name: str, options: dict[str, Any], where: str = "pipeline") -> Pass:
    """Instantiate the registered pass ``name`` with typed ``options``."""
    cls = REGISTRY.get(name)
    if cls is None:
        raise InputError(f"unknown pass '{name}' (known: {', '.join(REGISTRY.all())})", file=where)
    fields = {f.name: f for f in cls.options()}
    hints = typing.get_type_hints(cls) if fields else {}
    kwargs = {}
    for key, value in options.items():
        attr = key.replace("-", "_")
        if attr not in fields:
            known = ", ".join(f.replace("_", "-") for f in fields) or "none"
            raise InputError(f"unknown option '{key}' of pass '{name}' (options: {known})", file=where)
        kwargs[attr] = _coerce(value, hints.get(attr, str), name, key, where)
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as exc:
        raise InputError(f"bad options for pass '{name}': {exc}", file=where) from None


def _coerce(value: Any, hint: Any, pname: str, key: str, where: str) -> Any:
    def bad(expected: str) -> InputError:
        return InputError(f"option '{key}' of pass '{pname}' expects {expected}, got {value!r}", file=where)

    if hint is bool:
        if isinstance(value, bool):
            return value
        raise bad("true or false")
    # a pass's numeric options are counts, limits, costs and seeds: never negative, always finite
    if hint is int:
        if isinstance(value, int) and not isinstance(value, bool) and 0 <= value <= MAX_INT:
            return value
        raise bad(f"an integer ≥ 0 (at most {MAX_INT})")
    if hint is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool) and value >= 0 and value <= MAX_FLOAT:
            return float(value)
        raise bad(f"a finite number ≥ 0 (at most {MAX_FLOAT:g})")
    if hint is str:
        if isinstance(value, str):
            return value
        raise bad("a string")
    if typing.get_origin(hint) is typing.Literal:
        choices = typing.get_args(hint)
        if any(value == c and type(value) is type(c) for c in choices):
            return value
        raise bad("one of " + ", ".join(map(_print_value, choices)))
    raise TypeError(f"option '{key}' of pass '{pname}' has the type {hint!r}, which a pipeline cannot "
                    "give: options are bool, int, float, str or a Literal of them")


# ------------------------------------------------------------------------------------------------
# pipelines


@attrs.frozen
class Group:
    """Passes run again and again: ``repeat{times=N}(...)`` N times, or ``fixpoint{max=N}(...)``
    until a round no longer lowers the count (mult + add + sin + cos + div) of the model, or changes
    nothing (at most N rounds)."""

    kind: str
    count: int
    items: tuple["Item", ...]

    def __str__(self) -> str:
        opt = "times" if self.kind == "repeat" else "max"
        return f"{self.kind}{{{opt}={self.count}}}({','.join(map(str, self.items))})"


Item = Union[Pass, Group]


@attrs.frozen
class Pipeline:
    """An ordered list of passes and groups, the budget its file gives (None: the default,
    :data:`compiler.budget.DEFAULT`), and the model form its file says it is made for (None:
    any; a mechanism built without a form given gets that one)."""

    items: tuple[Item, ...]
    budget: Budget | None = None
    form: str | None = None

    def __str__(self) -> str:
        return ",".join(map(str, self.items))

    def passes(self) -> list[Pass]:
        """Every pass, groups flattened once."""
        out: list[Pass] = []

        def walk(items: Iterable[Item]) -> None:
            for it in items:
                if isinstance(it, Group):
                    walk(it.items)
                else:
                    out.append(it)

        walk(self.items)
        return out


_TOKEN = re.compile(r'\s*(?:(?P<str>"(?:[^"\\]|\\.)*")|(?P<num>[-+]?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?)(?![A-Za-z_*])'
                    r'|(?P<word>[A-Za-z_*?\[\]][A-Za-z0-9_.*?\[\]\-]*)|(?P<punct>[{}(),=]))')


class _Parser:
    def __init__(self, text: str, where: str):
        self.text = text
        self.where = where
        self.toks: list[tuple[str, str, int]] = []
        self.depth = 0
        pos = 0
        while pos < len(text):
            if text[pos:].strip() == "":
                break
            m = _TOKEN.match(text, pos)
            if not m or m.end() == pos:
                raise self.error(f"unexpected character {text[pos:].lstrip()[:1]!r}", pos)
            kind = m.lastgroup or ""
            self.toks.append((kind, m.group(kind), m.start(kind)))
            if len(self.toks) > MAX_TOKENS:
                raise InputError(f"a pipeline spec of more than {MAX_TOKENS} names, options and signs",
                                 file=self.where)
            pos = m.end()
        self.i = 0

    def error(self, msg: str, pos: int | None = None) -> InputError:
        if pos is None:
            pos = self.toks[self.i][2] if self.i < len(self.toks) else len(self.text)
        where = (f"in '{self.text}'" if len(self.text) <= 200 else
                 f"near '...{self.text[max(0, pos - 40):pos + 40]}...' ({len(self.text)} characters)")
        return InputError(f"malformed pipeline spec at column {pos + 1}: {msg} {where}", file=self.where)

    def peek(self) -> tuple[str, str, int] | None:
        return self.toks[self.i] if self.i < len(self.toks) else None

    def take(self, value: str | None = None, kind: str | None = None) -> tuple[str, str, int]:
        t = self.peek()
        if t is None:
            raise self.error(f"expected {value or kind}, found the end")
        if (value is not None and t[1] != value) or (kind is not None and t[0] != kind):
            raise self.error(f"expected {value or kind}, found '{t[1]}'")
        self.i += 1
        return t

    def pipeline(self, closing: str | None = None) -> tuple[Item, ...]:
        items = [self.item()]
        while self.peek() is not None and self.peek()[1] == ",":
            self.take(",")
            items.append(self.item())
        t = self.peek()
        if closing is None and t is not None:
            raise self.error(f"unexpected '{t[1]}'")
        return tuple(items)

    def options(self) -> dict[str, Any]:
        opts: dict[str, Any] = {}
        if self.peek() is None or self.peek()[1] != "{":
            return opts
        self.take("{")
        if self.peek() is not None and self.peek()[1] == "}":
            self.take("}")
            return opts
        while True:
            key = self.take(kind="word")[1]
            self.take("=")
            kind, val, pos = self.take()
            if kind == "str":
                value: Any = re.sub(r"\\(.)", r"\1", val[1:-1])
            elif kind == "num":
                value = float(val) if any(ch in val for ch in ".eE") else int(val)
            elif kind == "word":
                value = {"true": True, "false": False}.get(val, val)
            else:
                raise self.error(f"expected a value for option '{key}'", pos)
            if key in opts:
                raise self.error(f"option '{key}' given twice", pos)
            opts[key] = value
            t = self.take()
            if t[1] == "}":
                return opts
            if t[1] != ",":
                raise self.error(f"expected ',' or '}}', found '{t[1]}'", t[2])

    def item(self) -> Item:
        kind, name, pos = self.take(kind="word")
        opts = self.options()
        if name in ("repeat", "fixpoint"):
            key = "times" if name == "repeat" else "max"
            extra = set(opts) - {key}
            if extra:
                raise self.error(f"unknown option '{sorted(extra)[0]}' of group '{name}' (expected '{key}')", pos)
            count = opts.get(key, 10 if name == "fixpoint" else None)
            if not isinstance(count, int) or isinstance(count, bool) or not 1 <= count <= MAX_INT:
                raise self.error(f"group '{name}' needs {key}=N with N a positive integer (at most {MAX_INT})", pos)
            if self.depth >= MAX_DEPTH:
                raise self.error(f"groups nested more than {MAX_DEPTH} deep", pos)
            self.take("(")
            self.depth += 1
            items = self.pipeline(closing=")")
            self.depth -= 1
            self.take(")")
            return Group(name, count, items)
        if not _NAME.match(name):
            raise self.error(f"'{name}' is not a pass name", pos)
        return make_pass(name, opts, self.where)


def parse_pipeline(text: str, where: str = "pipeline") -> Pipeline:
    """Parse a one-line pipeline spec."""
    if not text.strip():
        raise InputError("empty pipeline spec", file=where)
    return Pipeline(_Parser(text, where).pipeline())


def pipeline_from_toml(path: str | Path) -> Pipeline:
    """Read a pipeline file. It holds either ``pipeline = "<one-line spec>"`` or a list of
    ``[[pass]]`` tables: ``name`` plus the pass's options, or a group with ``repeat = N`` or
    ``fixpoint = N`` and its own ``[[pass.pass]]`` list."""
    path = Path(path)
    return pipeline_text_from_toml(read_text(path, "a pipeline file"), str(path))


def pipeline_text_from_toml(text: str, file: str) -> Pipeline:
    """A pipeline from the text of a pipeline file (see :func:`pipeline_from_toml`); ``file``
    names it in errors."""
    data = parse_toml(text, file)
    unknown = set(data) - {"pipeline", "pass", "description", "name", "budget", "form"}
    if unknown:
        raise InputError("unknown key", file=file, key=sorted(unknown)[0])
    budget = Budget.from_table(data["budget"], file) if "budget" in data else None
    form = data.get("form")
    if form is not None:
        from .forms import FORMS

        if not isinstance(form, str) or form not in FORMS:
            raise InputError(f"expected the name of a model form ({', '.join(FORMS)}), got {form!r}",
                             file=file, key="form")
    if "pipeline" in data and "pass" in data:
        raise InputError("give either 'pipeline' or [[pass]] tables, not both", file=file, key="pipeline")
    if "pipeline" in data:
        if not isinstance(data["pipeline"], str):
            raise InputError("expected a one-line pipeline spec", file=file, key="pipeline")
        return attrs.evolve(parse_pipeline(data["pipeline"], file), budget=budget, form=form)
    if "pass" not in data:
        raise InputError("missing key: a pipeline file needs 'pipeline' or [[pass]] tables", file=file, key="pass")
    return Pipeline(_toml_items(data["pass"], file, "pass"), budget, form)


def _toml_items(tables: Any, file: str, where: str, depth: int = 0) -> tuple[Item, ...]:
    if not isinstance(tables, list) or not tables or not all(isinstance(t, dict) for t in tables):
        raise InputError("expected one or more tables", file=file, key=where)
    if depth > MAX_DEPTH:
        raise InputError(f"groups nested more than {MAX_DEPTH} deep", file=file, key=where)
    items: list[Item] = []
    for n, t in enumerate(tables, start=1):
        element = f"{where} #{n}"
        if "repeat" in t or "fixpoint" in t:
            kind = "repeat" if "repeat" in t else "fixpoint"
            extra = set(t) - {kind, "pass"}
            if extra:
                raise InputError("unknown key in a group", file=file, element=element, key=sorted(extra)[0])
            count = t[kind]
            if not isinstance(count, int) or isinstance(count, bool) or not 1 <= count <= MAX_INT:
                raise InputError(f"expected a positive integer (at most {MAX_INT})", file=file, element=element,
                                 key=kind)
            items.append(Group(kind, count, _toml_items(t.get("pass"), file, f"{element}.pass", depth + 1)))
            continue
        if "name" not in t:
            raise InputError("missing key", file=file, element=element, key="name")
        opts = {k: v for k, v in t.items() if k != "name"}
        try:
            items.append(make_pass(t["name"], opts, file))
        except InputError as exc:
            raise InputError(exc.message, file=file, element=element, key=exc.key) from None
    return tuple(items)


MAX_ORDERINGS = 10_000
"""The most orderings :func:`orderings` gives (``compare --max``, a study's ``max``)."""


def orderings(pipeline: Pipeline, limit: int, seed: int = 0) -> list[str]:
    """Orderings of the pipeline's top-level passes and groups: all of them when there are at
    most ``limit``, else the given order plus a seeded random sample (``limit`` at most
    :data:`MAX_ORDERINGS`)."""
    if not 1 <= limit <= MAX_ORDERINGS:
        raise InputError(f"expected from 1 to {MAX_ORDERINGS} orderings, got {str(limit)[:20]}", file="--max")
    items = list(pipeline.items)
    n = len(items)
    if math.factorial(n) <= limit:
        perms = list(itertools.permutations(range(n)))
    else:
        rng = random.Random(seed)
        seen = {tuple(range(n))}
        perms = [tuple(range(n))]
        while len(perms) < limit:
            p = tuple(rng.sample(range(n), n))
            if p not in seen:
                seen.add(p)
                perms.append(p)
    return [",".join(str(items[i]) for i in p) for p in perms]


# ------------------------------------------------------------------------------------------------
# running


def _cost(graph: CalculatingGraph) -> int:
    return count(graph).cost


class PassManager:
    """Runs a pipeline on a graph, calling the instruments before and after every pass, within a
    budget (:mod:`compiler.budget`): ``budget`` if given, else the pipeline's, else the default;
    ``budget`` may set only some limits, the others coming from the pipeline's or the default.

    Once a pass has stopped at the time or memory limit (keeping a valid graph and saying so), no
    further pass runs, and instruments with a ``note(text)`` hook hear which were skipped. A
    :class:`~compiler.budget.BudgetExceeded` that a pass does not catch, or a ``MemoryError``,
    ends the run with a :class:`~compiler.budget.BudgetExceeded` naming the pass."""

    def __init__(self, pipeline: Pipeline, instruments: Sequence[Any] = (), budget: Budget | None = None):
        self.pipeline = pipeline
        self.instruments = list(instruments)
        self.budget = _budget.DEFAULT.merged(pipeline.budget).merged(budget)
        self._last = "forming"
        self.meter: Meter | None = None
        self._skipped: list[str] = []
        self._best: tuple[int, str, CalculatingGraph] | None = None

    def run(self, graph: CalculatingGraph, meter: Meter | None = None) -> CalculatingGraph:
        """Run the pipeline on ``graph`` in place, within ``meter`` (a new meter of the budget if
        None: the clock starts now)."""
        for ins in self.instruments:
            hook = getattr(ins, "enter_pipeline", None)
            if hook:
                hook(graph, self.pipeline)
        self.meter = meter if meter is not None else Meter(self.budget)
        self._skipped = []
        self._best = None
        self._last = "forming"
        with _budget.installed(self.meter):
            self._run_items(self.pipeline.items, graph)
        if self._skipped:
            self._note(f"budget: spent ({self.meter.spent}); not run: {', '.join(self._skipped)}")
        if self.meter.spent is not None and self._best is not None:
            now = _cost(graph)
            if self._best[0] < now:
                graph.restore(self._best[2])
                for ins in self.instruments:
                    hook = getattr(ins, "restored", None)
                    if hook:
                        hook(graph, self._best[1])
                self._note(f"budget: went back to the cheapest model seen, as it was after "
                           f"{self._best[1]} ({self._best[0]} operations against {now})")
        self._best = None
        for ins in self.instruments:
            hook = getattr(ins, "exit_pipeline", None)
            if hook:
                hook(graph)
        return graph

    def _note(self, text: str) -> None:
        for ins in self.instruments:
            hook = getattr(ins, "note", None)
            if hook:
                hook(text)

    def _run_items(self, items: Sequence[Item], graph: CalculatingGraph) -> bool:
        changed = False
        for it in items:
            if self.meter is not None and self.meter.spent is not None:
                self._skipped.append(str(it))
                continue
            if isinstance(it, Group):
                before = _cost(graph)
                for rounds in range(1, it.count + 1):
                    c = self._run_items(it.items, graph)
                    changed |= c
                    if self.meter is not None and self.meter.spent:
                        break
                    if it.kind == "fixpoint":
                        now = _cost(graph)
                        if not c or now >= before:
                            self._note(f"{it}: {rounds} round{'s' * (rounds > 1)}, the count "
                                       f"{'no longer changed' if not c else 'stopped falling'}")
                            break
                        before = now
            else:
                changed |= self.run_pass(it, graph).any
        return changed

    def run_pass(self, p: Pass, graph: CalculatingGraph) -> PassResult:
        for ins in self.instruments:
            hook = getattr(ins, "before_pass", None)
            if hook:
                hook(p, graph)
        meter = self.meter if self.meter is not None else _budget.current()
        if p.raises_cost and self.meter is not None:
            c = _cost(graph)
            if self._best is None or c < self._best[0]:
                self._best = (c, self._last, graph.copy())
        meter.where = f"pass '{p}'"
        t0 = time.perf_counter()
        try:
            result = p.run(graph)
        except BudgetExceeded as exc:
            raise BudgetExceeded(exc.kind, exc.limit, exc.used, f"pass '{p}'") from None
        except MemoryError:
            limit = _budget.format_memory(meter.budget.memory) if meter.budget.memory else "none"
            raise BudgetExceeded("memory", limit, "out of memory", f"pass '{p}'") from None
        finally:
            meter.where = f"the instruments after pass '{p}'"
        seconds = time.perf_counter() - t0
        self._last = f"'{p}'"
        if result is None:
            result = PassResult()
        for ins in self.instruments:
            hook = getattr(ins, "after_pass", None)
            if hook:
                hook(p, graph, result, seconds)
        return result
