"""Running a study: the rows its results database lacks, on an executor, each finished row
committed as it arrives; progress on stderr."""

from __future__ import annotations

import datetime
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Callable, TextIO

from calcgraph import __version__
from calcgraph.compiler.errors import InputError

from . import db as results
from .spec import Row, Study


def check_output(directory: Path, study: Study) -> Path:
    """The results database's path in ``directory``, checked before anything runs: the directory
    is (or can be made) a writable directory, and a database already there holds this study.
    Nothing is created or changed here."""
    target = directory / results.FILENAME
    if directory.exists() and not directory.is_dir():
        raise InputError("not a directory", file=str(directory), option="-o")
    probe = directory if directory.is_dir() else directory.parent
    if not probe.is_dir():
        raise InputError("neither it nor its parent directory exists", file=str(directory), option="-o")
    try:
        with tempfile.NamedTemporaryFile(dir=probe, prefix=".calcgraph-probe-"):
            pass
    except OSError as exc:
        raise InputError(f"cannot write here: {exc.strerror}", file=str(probe), option="-o") from None
    if target.exists():
        if not target.is_file():
            raise InputError("not a regular file", file=str(target))
        results.check(target, study.name)
    return target


def record(row: Row, out: dict[str, Any], executor: str, verify: bool) -> tuple[dict[str, Any], list]:
    """The database row and stages of a finished row, from what its process returned."""
    ok = out.get("status") == "ok"
    final = out.get("final") or {}
    rec: dict[str, Any] = {
        "id": row.id, "mechanism": row.mechanism, "source": row.source, "pipeline": row.pipeline,
        "spec": row.spec, "form": row.form, "status": "ok" if ok else "error",
        "error_kind": None if ok else out.get("error_kind", "died"),
        "error": None if ok else out.get("error", "no reason given"),
        "n_mult": final.get("mult"), "n_add": final.get("add"), "n_sin": final.get("sin"),
        "n_cos": final.get("cos"), "n_div": final.get("div", 0) if ok else None,
        "cost": sum(final.get(k, 0) for k in ("mult", "add", "sin", "cos", "div")) if ok else None,
        "seconds": out.get("seconds"), "wall": out.get("wall"), "peak_memory": out.get("peak_memory"),
        "verify": out.get("verify") or ("not run" if verify else "off"),
        "version": out.get("version", __version__),
        "memory_cap": row.limits.memory, "seconds_cap": row.limits.seconds, "executor": executor,
        "finished": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
    }
    return rec, list(out.get("stages") or [])


def _duration(s: float) -> str:
    s = int(round(s))
    if s >= 3600:
        return f"{s // 3600}h{s % 3600 // 60:02d}m"
    if s >= 60:
        return f"{s // 60}m{s % 60:02d}s"
    return f"{s}s"


class Progress:
    """Rows done, rows failed and the time left: a bar redrawn in place on a terminal, one plain
    line per row in a log."""

    def __init__(self, stream: TextIO | None = None, tty: bool | None = None, width: int = 30):
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty() if tty is None else tty
        self.width = width

    def start(self, study: Study, pending: int, done: int, executor: str) -> None:
        self.total, self.pending, self.before = len(study.rows), pending, done
        self.done = self.failed = 0
        self.t0 = time.monotonic()
        self._line(f"study '{study.name}': {self.total} rows, {done} already in the results database, "
                   f"{pending} to run on {executor}")

    def _left(self) -> str:
        if not self.done:
            return "time left unknown"
        rate = (time.monotonic() - self.t0) / self.done
        return f"{_duration(rate * (self.pending - self.done))} left"

    def row(self, row: Row, rec: dict[str, Any]) -> None:
        self.done += 1
        self.failed += rec["status"] != "ok"
        n = self.before + self.done
        if rec["status"] == "ok":
            div = f"/{rec['n_div']} div" if rec.get("n_div") else ""
            what = (f"ok     {rec['n_mult']}/{rec['n_add']}/{rec['n_sin']}/{rec['n_cos']}{div} "
                    f"in {rec['seconds']:.2f} s")
        else:
            what = f"error  {rec['error_kind']}: {str(rec['error'])[:160]}"
        line = f"[{n}/{self.total}] {row.mechanism} | {row.pipeline} | {row.form}: {what}"
        if self.tty:  # an error row keeps its line above the bar
            self._line(line) if rec["status"] != "ok" else self._bar()
        else:
            self._line(f"{line} ({self.failed} failed, {self._left()})")

    def _bar(self) -> None:
        n = self.before + self.done
        filled = int(self.width * n / max(self.total, 1))
        bar = "#" * filled + "." * (self.width - filled)
        self.stream.write(f"\r[{bar}] {n}/{self.total} rows, {self.failed} failed, {self._left()}\x1b[K")
        self.stream.flush()

    def _line(self, text: str) -> None:
        if self.tty:
            self.stream.write("\r\x1b[K")
        self.stream.write(text + "\n")
        self.stream.flush()
        if self.tty and getattr(self, "done", 0) and not getattr(self, "tty_bar_done", False):
            self._bar()

    def finish(self) -> None:
        self.tty_bar_done = True
        self._line(f"done: {self.done} rows run, {self.failed} failed, in "
                   f"{_duration(time.monotonic() - self.t0)}")


def run_study(study: Study, directory: str | Path, executor: Any, *, retry_errors: bool = False,
              progress: Progress | None = None,
              on_row: Callable[[Row, dict[str, Any]], None] | None = None) -> dict[str, int]:
    """Run the rows of ``study`` that ``DIR/results.db`` lacks (and, with ``retry_errors``, its error
    rows again) on ``executor``, committing each as it finishes. Returns counts of rows run, failed
    and skipped. ``check_output`` must have passed for ``directory``."""
    directory = Path(directory)
    target = directory / results.FILENAME
    directory.mkdir(exist_ok=True)
    progress = progress or Progress()
    with results.ResultsDB.create_or_open(target, study.name, os.path.abspath(study.file)) as db:
        have = db.ids() - (db.ids("error") if retry_errors else set())
        pending = [r for r in study.rows if r.id not in have]
        by_id = {r.id: r for r in pending}
        progress.start(study, len(pending), len(study.rows) - len(pending), executor.name)
        failed = 0

        def done(key: str, out: dict[str, Any]) -> None:
            nonlocal failed
            row = by_id[key]
            rec, stages = record(row, out, executor.name, study.verify)
            db.add(rec, stages)
            failed += rec["status"] != "ok"
            progress.row(row, rec)
            if on_row is not None:
                on_row(row, rec)

        if pending:
            executor.run([(r.id, r.job, r.limits) for r in pending], done)
        progress.finish()
    return {"run": len(pending), "failed": failed, "skipped": len(study.rows) - len(pending)}
