"""The results database of a study: ``DIR/results.db``, one SQLite file per study.

Schema (version 2; a version-1 database, which has no ``n_div``, gains the columns when it is
opened to add rows, and reads as one whose rows divide nothing)::

    meta(key TEXT PRIMARY KEY, value TEXT)
        schema = "1", study = the study's name, file = the study file, created = ISO time
    row(id TEXT PRIMARY KEY,              -- digest of mechanism content, spec, form, verify
        mechanism TEXT, source TEXT,      -- the mechanism's label and where it came from
        pipeline TEXT, spec TEXT,         -- the pipeline's label and the one-line spec that ran
        form TEXT,                        -- the model form (closed, ...)
        status TEXT,                      -- 'ok' or 'error'
        error_kind TEXT, error TEXT,      -- raised | memory | timeout | died | verify | lost
        n_mult INTEGER, n_add INTEGER, n_sin INTEGER, n_cos INTEGER,   -- the final model's count
        cost INTEGER,                     -- n_mult + n_add + n_sin + n_cos + n_div
        seconds REAL,                     -- generation time: forming and every pass
        wall REAL,                        -- the row process's wall time, start included
        peak_memory INTEGER,              -- the row process's peak resident memory, bytes
        verify TEXT,                      -- 'passed', 'failed' or 'off'
        version TEXT,                     -- the calcgraph version that built the row
        memory_cap INTEGER, seconds_cap REAL,   -- the row's caps
        executor TEXT, finished TEXT,     -- where it ran ('local', 'dask ...'), ISO time
        n_div INTEGER)                    -- the final model's divisions
    stage(row_id TEXT REFERENCES row(id), idx INTEGER,   -- 0 = as formed, then one per pass
          name TEXT, n_mult INTEGER, n_add INTEGER, n_sin INTEGER, n_cos INTEGER,
          seconds REAL, sub_mult INTEGER, sub_add INTEGER,   -- the selected subgraph's count
          n_div INTEGER, PRIMARY KEY (row_id, idx))

Each finished row is committed on its own, so an interrupted study keeps every row it finished.
"""

from __future__ import annotations

import datetime
import sqlite3
from pathlib import Path
from typing import Any, Iterator

from calcgraph.compiler.errors import InputError
from calcgraph.compiler.files import check_input

SCHEMA_VERSION = "2"
READABLE = ("1", "2")
"""The schema versions this calcgraph reads (version 1 before divisions: no ``n_div``)."""
FILENAME = "results.db"

_SCHEMA = """
CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE row (
    id TEXT PRIMARY KEY, mechanism TEXT NOT NULL, source TEXT NOT NULL,
    pipeline TEXT NOT NULL, spec TEXT NOT NULL, form TEXT NOT NULL,
    status TEXT NOT NULL CHECK (status IN ('ok', 'error')), error_kind TEXT, error TEXT,
    n_mult INTEGER, n_add INTEGER, n_sin INTEGER, n_cos INTEGER, cost INTEGER,
    seconds REAL, wall REAL, peak_memory INTEGER, verify TEXT NOT NULL, version TEXT NOT NULL,
    memory_cap INTEGER NOT NULL, seconds_cap REAL NOT NULL, executor TEXT, finished TEXT NOT NULL,
    n_div INTEGER);
CREATE TABLE stage (
    row_id TEXT NOT NULL REFERENCES row(id) ON DELETE CASCADE, idx INTEGER NOT NULL,
    name TEXT NOT NULL, n_mult INTEGER NOT NULL, n_add INTEGER NOT NULL, n_sin INTEGER NOT NULL,
    n_cos INTEGER NOT NULL, seconds REAL NOT NULL, sub_mult INTEGER, sub_add INTEGER, n_div INTEGER,
    PRIMARY KEY (row_id, idx));
"""

ROW_COLUMNS = ("id", "mechanism", "source", "pipeline", "spec", "form", "status", "error_kind", "error",
               "n_mult", "n_add", "n_sin", "n_cos", "cost", "seconds", "wall", "peak_memory", "verify",
               "version", "memory_cap", "seconds_cap", "executor", "finished", "n_div")


def _connect(path: Path) -> sqlite3.Connection:
    con = sqlite3.connect(path, timeout=30)
    con.row_factory = sqlite3.Row
    con.execute("PRAGMA foreign_keys = ON")
    return con


def check(path: Path, name: str | None = None) -> None:
    """Refuse, without changing it, a file that is not a calcgraph results database, or (with
    ``name``) one that holds another study."""
    check_input(path, "a results database")  # a regular file within the input limit
    try:
        con = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
        try:
            meta = dict(con.execute("SELECT key, value FROM meta").fetchall())
            con.execute("SELECT id FROM row LIMIT 1").fetchall()
        finally:
            con.close()
    except sqlite3.Error as exc:
        raise InputError(f"not a calcgraph results database ({exc})", file=str(path)) from None
    if meta.get("schema") not in READABLE:
        raise InputError(f"results database of schema {meta.get('schema')!r}, this calcgraph reads "
                         f"{' and '.join(map(repr, READABLE))}", file=str(path))
    if name is not None and meta.get("study") != name:
        raise InputError(f"holds the results of study '{meta.get('study')}', not '{name}'; "
                         "give another output directory", file=str(path))


class ResultsDB:
    """The rows of one study. Open an existing database with :func:`open_results`."""

    def __init__(self, path: Path, con: sqlite3.Connection):
        self.path = path
        self._con = con

    @classmethod
    def create_or_open(cls, path: Path, name: str, file: str) -> "ResultsDB":
        """The database of study ``name`` at ``path``, created if it is not there (the caller has
        checked an existing one with :func:`check`)."""
        new = not path.exists()
        try:
            con = _connect(path)
            if new:
                with con:
                    con.executescript(_SCHEMA)
                    now = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
                    con.executemany("INSERT INTO meta VALUES (?, ?)", [
                        ("schema", SCHEMA_VERSION), ("study", name), ("file", file), ("created", now)])
            elif dict(con.execute("SELECT key, value FROM meta").fetchall()).get("schema") == "1":
                with con:  # version 1 had no divisions: its rows divide nothing
                    con.execute("ALTER TABLE row ADD COLUMN n_div INTEGER")
                    con.execute("ALTER TABLE stage ADD COLUMN n_div INTEGER")
                    con.execute("UPDATE meta SET value = ? WHERE key = 'schema'", (SCHEMA_VERSION,))
        except sqlite3.Error as exc:
            if new:
                path.unlink(missing_ok=True)
            raise InputError(f"cannot write the results database: {exc}", file=str(path)) from None
        return cls(path, con)

    def close(self) -> None:
        self._con.close()

    def __enter__(self) -> "ResultsDB":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ writing
    def add(self, row: dict[str, Any], stages: list[dict[str, Any]]) -> None:
        """Store one finished row (replacing an earlier one with its id) and its stages, committed."""
        with self._con:
            self._con.execute("DELETE FROM row WHERE id = ?", (row["id"],))
            self._con.execute(f"INSERT INTO row ({', '.join(ROW_COLUMNS)}) VALUES "
                              f"({', '.join('?' * len(ROW_COLUMNS))})", [row.get(c) for c in ROW_COLUMNS])
            self._con.executemany(
                "INSERT INTO stage VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                [(row["id"], i, s["name"], s["mult"], s["add"], s["sin"], s["cos"], s["seconds"],
                  (s.get("subgraph") or {}).get("mult"), (s.get("subgraph") or {}).get("add"), s.get("div", 0))
                 for i, s in enumerate(stages)])

    # ------------------------------------------------------------------ reading
    def meta(self) -> dict[str, str]:
        return dict(self._con.execute("SELECT key, value FROM meta").fetchall())

    def ids(self, status: str | None = None) -> set[str]:
        q, args = "SELECT id FROM row", ()
        if status:
            q, args = q + " WHERE status = ?", (status,)
        return {r[0] for r in self._con.execute(q, args)}

    def rows(self) -> list[dict[str, Any]]:
        return [dict(r) for r in self._con.execute("SELECT * FROM row ORDER BY mechanism, form, pipeline")]

    def stages(self, row_id: str) -> list[dict[str, Any]]:
        return [dict(r) for r in self._con.execute("SELECT * FROM stage WHERE row_id = ? ORDER BY idx",
                                                   (row_id,))]

    def all_stages(self) -> Iterator[dict[str, Any]]:
        for r in self._con.execute("SELECT * FROM stage ORDER BY row_id, idx"):
            yield dict(r)


def open_results(directory: str | Path) -> ResultsDB:
    """The results database of the study whose output directory is ``directory``, read-only."""
    path = Path(directory) / FILENAME
    if not path.is_file():
        raise InputError(f"no results database ({FILENAME}) here; run calcgraph study run first",
                         file=str(directory))
    check(path)
    con = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
    con.row_factory = sqlite3.Row
    return ResultsDB(path, con)
