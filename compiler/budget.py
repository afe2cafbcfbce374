"""Budgets: how much wall-clock time, resident memory and how many terms a pipeline may spend.

A :class:`Budget` is a value (given by a pipeline file's ``[budget]`` table, the command line's
``--budget-seconds`` / ``--budget-memory`` / ``--budget-terms``, or :data:`DEFAULT`). The
:class:`~compiler.pipeline.PassManager` installs a :class:`Meter` for it while a pipeline runs, and
the passes poll it as they go:

* :func:`spent` at every point where an algorithm can stop with a valid result (cheap: it reads
  the clock, and the resident set size from ``/proc/self/statm`` at most every :data:`RSS_EVERY`
  seconds). Once it is True the algorithm stops there, the pass keeps the best graph it has and
  says so in a note (:func:`stop_note`), and the manager runs no further pass: time and memory,
  once spent, stay spent.
* :func:`check` where no valid result could be kept: it raises :class:`BudgetExceeded`, which
  ends the run (the CLI exits 2 naming the pass and the budget). So does a ``MemoryError``.
* :func:`watched` is the backstop for code that does not poll (forming the model) or that is
  stuck in one long step: a timer samples the clock and the resident set size ten times a
  second and interrupts the run with :class:`BudgetExceeded` once memory passes the ceiling
  (:data:`HARD_FACTOR` times it while a pass, which polls, runs), or time the deadline plus
  :data:`HARD_GRACE` seconds.
* :func:`fits` before building a structure whose size is known in advance (the expansions of
  ``expand``, the pair tables of the extraction): a pass that would pass the term limit builds
  something smaller instead (or nothing) and says so. The term limit bounds one structure of one
  pass, so the rest of the pipeline still runs.
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import signal
import threading
import time
from fractions import Fraction
from typing import Iterator

import attrs

from .errors import CalcgraphError, InputError
from .numbers import read_float

RSS_EVERY = 0.02
"""Seconds between two readings of the resident set size."""

PAIR_TERMS = 20
"""Terms a pair of terms of the two-term divisors' table counts for: an entry of that table holds
about 1 KB (1.35 million pairs of one 1,642-term expression took 1.28 GB), a polynomial term of
the expansions some tens of bytes."""

HARD_FACTOR = 1.25
"""While a pass runs, the watchdog (:func:`watched`) interrupts it once its resident memory passes
this multiple of the ceiling: the pass's own polls stop it at the ceiling with a valid graph, this
catches what they miss. Where nothing polls (forming the model, the instruments between passes),
no valid graph could be kept anyway, and the watchdog interrupts at the ceiling itself."""

HARD_GRACE = 10.0
"""Seconds past the deadline after which the watchdog interrupts a run."""

_UNITS = {"": 1, "b": 1, "k": 1 << 10, "kb": 1 << 10, "kib": 1 << 10, "m": 1 << 20, "mb": 1 << 20,
          "mib": 1 << 20, "g": 1 << 30, "gb": 1 << 30, "gib": 1 << 30}


MAX_BYTES = 1 << 60
"""The largest size any limit may give: 1 EiB (a size past it is refused, not rounded or overflowed)."""


def parse_memory(value: object, where: str = "--budget-memory") -> int:
    """Bytes from ``2GB``, ``500 MB``, ``1.5g`` or a plain number of bytes (binary units), at
    most :data:`MAX_BYTES`."""
    if isinstance(value, bool):
        raise InputError(f"expected a size such as 2GB or 500MB, got {value!r}", file=where)
    if isinstance(value, (int, float)):
        n = Fraction(value) if math.isfinite(value) else Fraction(-1 if math.isnan(value) else MAX_BYTES + 1)
    else:
        m = re.fullmatch(r"\s*([0-9]*\.?[0-9]+)\s*([A-Za-z]*)\s*", str(value))
        if not m or m.group(2).lower() not in _UNITS:
            raise InputError(f"expected a size such as 2GB or 500MB, got {_brief(value)}", file=where)
        n = Fraction(m.group(1)) * _UNITS[m.group(2).lower()]
    if not n > 0:
        raise InputError(f"expected a positive size, got {_brief(value)}", file=where)
    if n > MAX_BYTES:
        raise InputError(f"{_brief(value)} is more than any machine has (at most 1 EiB, 2**60 bytes)",
                         file=where)
    return int(n)


def _brief(value: object) -> str:
    """A value as a message quotes it: at most about 40 characters of it."""
    text = repr(value)
    return text if len(text) <= 40 else f"{text[:20]}...{text[-8:]} ({len(text)} characters)"


def parse_seconds(value: object, where: str, key: str | None = None, element: str | None = None) -> float:
    """A positive, finite number of seconds (at most :data:`MAX_SECONDS`), from a number or its text."""
    if isinstance(value, str):
        try:
            value = read_float(value)
        except ValueError:
            pass
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (0 < value <= MAX_SECONDS):
        raise InputError(f"expected a positive number of seconds (at most {MAX_SECONDS:g}), got {_brief(value)}",
                         file=where, element=element, key=key)
    return float(value)


MAX_SECONDS = 1e9
"""The longest time any limit may give (31 years): a number past it is refused."""

_TIME_UNITS = {"": 1.0, "s": 1.0, "sec": 1.0, "m": 60.0, "min": 60.0, "h": 3600.0}


def parse_duration(text: str, where: str) -> float:
    """A duration such as ``60s``, ``2m``, ``1.5min``, ``1h`` or ``90`` (seconds), as seconds: positive,
    finite and at most :data:`MAX_SECONDS`; anything else is an input error naming ``where``."""
    import re

    m = re.fullmatch(r"\s*([0-9]+(?:\.[0-9]*)?|\.[0-9]+)\s*([a-z]*)\s*", text or "")
    if m is None or m.group(2) not in _TIME_UNITS:
        raise InputError(f"expected a duration such as 60s, 2m or 90, got {_brief(text)}", file=where)
    seconds = float(m.group(1)) * _TIME_UNITS[m.group(2)]
    if not 0 < seconds <= MAX_SECONDS:
        raise InputError(f"expected a positive duration of at most {MAX_SECONDS:g} s, got {_brief(text)}",
                         file=where)
    return seconds


def format_memory(n: float) -> str:
    return f"{n / (1 << 30):.2f} GB" if n >= 1 << 30 else f"{n / (1 << 20):.0f} MB"


def resident_bytes() -> int:
    """The resident set size of this process now (0 where it cannot be read)."""
    try:
        with open("/proc/self/statm", "rb") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return 0


@attrs.frozen
class Budget:
    """Limits of one pipeline run; None is no limit.

    ``seconds``: wall-clock time of the passes; ``memory``: bytes of resident memory of the process;
    ``terms``: how many terms one pass may hold in one working structure: the expansions of
    ``expand``, and the pair tables of the two-term divisors of ``products`` and ``factor``, where
    a pair of terms counts :data:`PAIR_TERMS` terms."""

    seconds: float | None = None
    memory: int | None = None
    terms: int | None = None

    def merged(self, other: "Budget | None") -> "Budget":
        """This budget with every limit that ``other`` sets taken from ``other``."""
        if other is None:
            return self
        return Budget(other.seconds if other.seconds is not None else self.seconds,
                      other.memory if other.memory is not None else self.memory,
                      other.terms if other.terms is not None else self.terms)

    def __str__(self) -> str:
        parts = []
        if self.seconds is not None:
            parts.append(f"{self.seconds:g} s")
        if self.memory is not None:
            parts.append(format_memory(self.memory))
        if self.terms is not None:
            parts.append(f"{self.terms} terms")
        return ", ".join(parts) or "none"

    @classmethod
    def from_table(cls, table: object, file: str) -> "Budget":
        """A budget from a pipeline file's ``[budget]`` table: ``seconds``, ``memory`` (``"2GB"``
        or bytes) and ``terms``."""
        if not isinstance(table, dict):
            raise InputError("expected a table", file=file, key="budget")
        unknown = set(table) - {"seconds", "memory", "terms"}
        if unknown:
            raise InputError("unknown key", file=file, element="budget", key=sorted(unknown)[0])
        seconds = table.get("seconds")
        if seconds is not None:
            seconds = parse_seconds(seconds, file, "seconds", "budget")
        terms = table.get("terms")
        if terms is not None and (isinstance(terms, bool) or not isinstance(terms, int) or terms < 1):
            raise InputError("expected a positive integer", file=file, element="budget", key="terms")
        memory = table.get("memory")
        if memory is not None:
            try:
                memory = parse_memory(memory)
            except InputError as exc:
                raise InputError(exc.message, file=file, element="budget", key="memory") from None
        return cls(None if seconds is None else float(seconds), memory, terms)


DEFAULT = Budget(seconds=600.0, memory=3 << 30, terms=5_000_000)
"""What a run may spend when neither its pipeline file nor the command line says otherwise."""


class BudgetExceeded(CalcgraphError):
    """A pass reached a limit of the budget: ``kind`` is ``time`` or ``memory``."""

    def __init__(self, kind: str, limit: str, used: str, where: str = "forming the model"):
        self.kind, self.limit, self.used, self.where = kind, limit, used, where
        super().__init__(str(self))

    def __str__(self) -> str:
        return f"{self.where} exceeded the {self.kind} budget ({self.used} against a limit of {self.limit})"

    @property
    def note(self) -> str:
        """The note of a pass that stopped for it."""
        return (f"budget: stopped at the {self.kind} budget ({self.used} against {self.limit}); "
                "kept the graph as far as it got")


class Meter:
    """The running budget of one pipeline: the deadline, the memory ceiling, the term limit, and
    what runs now. Once the time or memory limit is hit, ``spent`` holds what was hit, and
    every later :meth:`poll` is True."""

    def __init__(self, budget: Budget, start: float | None = None):
        self.budget = budget
        self.start = time.monotonic() if start is None else start
        self.deadline = None if budget.seconds is None else self.start + budget.seconds
        self.where = "forming the model"
        """What runs now, for messages: forming, a pass (``pass 'expand'``), the instruments."""
        self.spent: BudgetExceeded | None = None
        self._next_rss = 0.0

    def poll(self) -> bool:
        """Whether the time or memory limit is reached (once reached, always)."""
        if self.spent is not None:
            return True
        now = time.monotonic()
        if self.deadline is not None and now > self.deadline:
            self.spent = BudgetExceeded("time", f"{self.budget.seconds:g} s",
                                        f"{now - self.start:.1f} s", self.where)
            return True
        if self.budget.memory is not None and now >= self._next_rss:
            self._next_rss = now + RSS_EVERY
            rss = resident_bytes()
            if rss > self.budget.memory:
                self.spent = BudgetExceeded("memory", format_memory(self.budget.memory),
                                            format_memory(rss), self.where)
                return True
        return False

    def check(self) -> None:
        """Raise :class:`BudgetExceeded` if the time or memory limit is reached (for code that has
        no point where it could stop with a valid graph)."""
        if self.poll():
            raise self._again()

    def fits(self, n: int) -> bool:
        """Whether a structure of ``n`` terms fits the term limit."""
        return self.budget.terms is None or n <= self.budget.terms

    def _again(self) -> BudgetExceeded:
        s = self.spent or BudgetExceeded("time", "?", "?")
        return BudgetExceeded(s.kind, s.limit, s.used, self.where)


_UNLIMITED = Meter(Budget())
_current: Meter = _UNLIMITED


def current() -> Meter:
    """The meter of the pipeline now running (an unlimited one outside a pipeline)."""
    return _current


def spent() -> bool:
    """Poll the running budget: whether its time or memory limit is reached. Algorithms call it at
    the points where they can stop with a valid result, and stop there when it is True."""
    return _current.poll()


def check() -> None:
    """Poll the running budget and raise :class:`BudgetExceeded` if time or memory is spent."""
    _current.check()


def fits(n: int) -> bool:
    """Whether a structure of ``n`` terms fits the running budget's term limit."""
    return _current.fits(n)


def terms_note(n: int, what: str) -> str:
    """The note of a pass that did not build ``what`` of ``n`` terms."""
    return f"budget: {what} would hold {n} terms, more than the term budget of {_current.budget.terms}"


def stop_note() -> tuple[str, ...]:
    """The note of a pass that stopped because the budget is spent (none if it is not)."""
    s = _current.spent
    return (s.note,) if s is not None else ()


@contextlib.contextmanager
def installed(meter: Meter) -> Iterator[Meter]:
    """Make ``meter`` the running budget while the block runs."""
    global _current
    previous, _current = _current, meter
    try:
        yield meter
    finally:
        _current = previous


@contextlib.contextmanager
def watched(meter: Meter, every: float = 0.05) -> Iterator[Meter]:
    """Run the block with ``meter`` installed and a watchdog: every ``every`` seconds a timer
    signal checks the clock and the resident set size, and raises :class:`BudgetExceeded` (naming
    the pass running, or forming) where the hard limits are passed. The graph is then not kept:
    the run ends (exit 2). Only in the main thread (elsewhere the meter alone is installed)."""
    b = meter.budget
    if threading.current_thread() is not threading.main_thread() or (b.memory is None and b.seconds is None):
        with installed(meter):
            yield meter
        return
    hard_deadline = None if meter.deadline is None else meter.deadline + HARD_GRACE

    def alarm(signum: int, frame: object) -> None:
        if hard_deadline is not None and time.monotonic() > hard_deadline:
            raise BudgetExceeded("time", f"{b.seconds:g} s", f"{time.monotonic() - meter.start:.1f} s",
                                 meter.where)
        if b.memory is not None:
            rss = resident_bytes()
            if rss > b.memory * (HARD_FACTOR if meter.where.startswith("pass ") else 1.0):
                raise BudgetExceeded("memory", format_memory(b.memory or 0), format_memory(rss),
                                     meter.where)

    previous = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, every, every)
    try:
        with installed(meter):
            yield meter
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0, 0)
        signal.signal(signal.SIGALRM, previous)
