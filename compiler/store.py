"""The database of the model (section 3, Figure 8): the calculating graph in SQLite.

The tables follow the paper's EMOC model:

* ``variable(code, type, var_val, level)``: every variable (plus ``func``/``arg``/``coord`` for
  type-2 variables: ``func`` is q, qd, qdd, tau or sigma for an input, whose index is ``coord``,
  sin/cos of the angle ``arg``, or recip, the reciprocal of the variable ``arg``); ``var_val`` is an exact rational as text, or NULL for a parameter without a
  value (symbolic modelling).
* ``addends(code, ser_num, add_val, kind)``: the weak object *addends* of a variable, specialised
  by ``kind`` into *expadd* (the formulas) and *anaadd* (the analytical expressions).
* ``multiply(code, ser_num, factor, exponent)``: the connection of an *expadd* to its factors.
* ``anavar(code, ser_num, factor, exponent)``: the connection of an *anaadd* to its factors.
* ``outputs(position, code)`` and ``meta(key, value)``: the model's outputs in order, and what it
  is (``meta``'s values are JSON: the mechanism's name, its joints, θ's order as ``theta``, what a
  partial model keeps and dropped as ``only`` and ``dropped``, ...).
* ``stage(position, name, report)`` and ``meta``'s ``pipeline`` and ``notes``: how the model was
  made (:class:`History`): the report's row of every stage, the passes since forming, the notes.
* ``digest(tbl, rows, sha256)``: the row count and digest of every other table.

The file carries its schema version (SQLite's ``user_version``, :data:`SCHEMA_VERSION`); a file of
another version than :data:`READABLE` is refused with the version named. On load the digests are
checked (:func:`check_digests`), then the rows against each other (:func:`check_rows`,
:func:`check_levels`): a damaged file raises :class:`DamagedError` naming the table. A model is written to a temporary file in the
target's directory, synced, then renamed over the target, so that an interrupted save (even
``kill -9``) leaves the previous model intact.
"""

from __future__ import annotations

import hashlib
import json
import os
import sqlite3
import tempfile
from fractions import Fraction
from pathlib import Path
from typing import Any

import attrs

from .files import check_input
from .graph import Addend, CalculatingGraph, Func, VarType
from .poly import poly_from_factors

SCHEMA_VERSION = 3
"""The version of the schema below. Version 1 is the same schema as 2 without a version stamp
(calcgraph before symbolic modelling named its parameters m_i, J_i_xx, ...); version 2 has no
``stage`` and no ``digest`` table, and no reciprocal (``func`` recip) or joint force (``func``
tau) among its variables."""

READABLE = (2, 3)
"""The versions :func:`load` reads: a version-2 file loads without its history, and is checked
by its invariants alone (it has no digests)."""


class SchemaError(ValueError):
    """A model database of another schema version."""


class NotAModel(ValueError):
    """A file that is no model database at all (empty, or an SQLite file without its tables)."""


class DamagedError(ValueError):
    """A model database whose content is not what was saved: ``table`` names the table."""

    def __init__(self, table: str, message: str):
        self.table = table
        super().__init__(f"table {table}: {message}")


MODEL_TABLES = """
CREATE TABLE variable (code TEXT PRIMARY KEY, type INTEGER NOT NULL CHECK (type IN (0, 1, 2, 3)),
                       var_val TEXT, level INTEGER NOT NULL, func TEXT, arg TEXT, coord INTEGER);
CREATE TABLE addends (code TEXT NOT NULL REFERENCES variable(code), ser_num INTEGER NOT NULL,
                      add_val TEXT NOT NULL, kind TEXT NOT NULL CHECK (kind IN ('expadd', 'anaadd')),
                      PRIMARY KEY (code, kind, ser_num));
CREATE TABLE multiply (code TEXT NOT NULL, ser_num INTEGER NOT NULL,
                       factor TEXT NOT NULL REFERENCES variable(code), exponent INTEGER NOT NULL
                       CHECK (exponent IN (1, 2)), PRIMARY KEY (code, ser_num, factor));
CREATE TABLE anavar (code TEXT NOT NULL, ser_num INTEGER NOT NULL,
                     factor TEXT NOT NULL REFERENCES variable(code), exponent INTEGER NOT NULL,
                     PRIMARY KEY (code, ser_num, factor));
CREATE TABLE outputs (position INTEGER PRIMARY KEY, code TEXT NOT NULL REFERENCES variable(code));
CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
"""
"""The model's tables (versions 2 and 3): the paper's EMOC schema, the outputs and ``meta``."""

HISTORY_TABLES = """
CREATE TABLE stage (position INTEGER PRIMARY KEY, name TEXT NOT NULL, report TEXT NOT NULL);
"""
"""How the model was made (version 3): each stage's row of the report as JSON; the pipeline's
text and the notes are ``meta``'s ``pipeline`` and ``notes``."""

DIGEST_TABLE = """
CREATE TABLE digest (tbl TEXT PRIMARY KEY, rows INTEGER NOT NULL, sha256 TEXT NOT NULL);
"""
"""The digest of every other table (version 3), checked on load (:func:`check_digests`)."""

SCHEMA = MODEL_TABLES + HISTORY_TABLES + DIGEST_TABLE

HISTORY_KEYS = ("pipeline", "notes")
"""Keys of ``meta`` that belong to the history, not to the graph's ``meta``."""


@attrs.frozen
class History:
    """How a stored model was made: the pipeline that ran (one line, from forming on), the
    report's rows (:meth:`compiler.instruments.Stage.as_dict`) and its notes."""

    pipeline: str = ""
    stages: tuple[dict[str, Any], ...] = ()
    notes: tuple[str, ...] = ()


def _q(x: Fraction | None) -> str | None:
    return None if x is None else f"{x.numerator}/{x.denominator}"


def _unq(s: str | None) -> Fraction | None:
    return None if s is None else Fraction(s)


def save(graph: CalculatingGraph, path: str | Path, history: History | None = None) -> None:
    """Store the graph (and how it was made) in a new SQLite file, written to a temporary file
    and renamed."""
    path = Path(path)
    graph.relevel()
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent or ".")
    os.close(fd)
    mask = os.umask(0)
    os.umask(mask)
    os.chmod(tmp, 0o666 & ~mask)  # mkstemp makes 0600; a written file gets the usual mode
    try:
        con = sqlite3.connect(tmp)
        con.execute("PRAGMA journal_mode=OFF")  # a new file renamed into place: no journal needed
        con.execute("PRAGMA synchronous=OFF")  # one fsync below, before the rename
        with con:
            con.executescript(SCHEMA)
            con.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")
            _write_graph(con, graph)
            _write_history(con, history or History())
            _write_digests(con)
        con.close()
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)  # the new model is on disk before it replaces the old one
        finally:
            os.close(fd)
        os.replace(tmp, path)
        _sync_directory(path.parent)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _write_graph(con: sqlite3.Connection, graph: CalculatingGraph) -> None:
    for var in graph.variables():
        con.execute("INSERT INTO variable VALUES (?,?,?,?,?,?,?)",
                    (var.code, int(var.type), _q(var.value), var.level,
                     var.func.value if var.func else None, var.arg, var.index))
        for ser, a in enumerate(var.formula, start=1):
            con.execute("INSERT INTO addends VALUES (?,?,?,'expadd')", (var.code, ser, _q(a.coef)))
            con.executemany("INSERT INTO multiply VALUES (?,?,?,?)",
                            [(var.code, ser, f, e) for f, e in a.factors])
    for code, poly in graph.analytic.items():
        names = poly.ring.names
        for ser, (mono, c) in enumerate(poly.terms(), start=1):
            con.execute("INSERT INTO addends VALUES (?,?,?,'anaadd')", (code, ser, _q(c)))
            con.executemany("INSERT INTO anavar VALUES (?,?,?,?)",
                            [(code, ser, names[i], e) for i, e in enumerate(mono) if e])
    con.executemany("INSERT INTO outputs VALUES (?,?)", list(enumerate(graph.outputs)))
    meta = {"name": graph.name, **graph.meta}
    if graph.selection is not None:
        meta["selection"] = {"starting_set": list(graph.selection.starting_set),
                             "members": sorted(graph.selection.members)}
    clash = sorted(set(meta) & set(HISTORY_KEYS))
    if clash:
        raise ValueError(f"the graph's meta has the key '{clash[0]}', which the store keeps for the history")
    con.executemany("INSERT INTO meta VALUES (?,?)", [(k, json.dumps(v)) for k, v in meta.items()])


def _write_history(con: sqlite3.Connection, history: History) -> None:
    con.executemany("INSERT INTO stage VALUES (?,?,?)",
                    [(i, str(s["name"]), json.dumps(s, sort_keys=True)) for i, s in enumerate(history.stages)])
    con.executemany("INSERT INTO meta VALUES (?,?)", [("pipeline", json.dumps(history.pipeline)),
                                                     ("notes", json.dumps(list(history.notes)))])


def _tables(con: sqlite3.Connection) -> list[str]:
    return [r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type = 'table' ORDER BY name")]


def table_digest(con: sqlite3.Connection, table: str) -> tuple[int, str]:
    """The number of rows of ``table`` and the SHA-256 of its rows in the order of all their
    columns (each row as JSON), so that a deleted, added, duplicated or changed row changes it."""
    columns = len(con.execute(f'SELECT * FROM "{table}" LIMIT 0').description)
    order = ", ".join(str(i) for i in range(1, columns + 1))
    h = hashlib.sha256()
    rows = 0
    for row in con.execute(f'SELECT * FROM "{table}" ORDER BY {order}'):
        h.update(json.dumps(row, separators=(",", ":")).encode())
        h.update(b"\n")
        rows += 1
    return rows, h.hexdigest()


def _write_digests(con: sqlite3.Connection) -> None:
    con.executemany("INSERT INTO digest VALUES (?,?,?)",
                    [(t, *table_digest(con, t)) for t in _tables(con) if t != "digest"])


def check_digests(con: sqlite3.Connection) -> None:
    """Raise :class:`DamagedError` naming the first table whose rows do not match the digest
    stored with them (or that is missing, or that no digest covers)."""
    tables = set(_tables(con))
    if "digest" not in tables:
        raise DamagedError("digest", "missing (a model database of version 3 has one)")
    stored = {t: (n, d) for t, n, d in con.execute("SELECT tbl, rows, sha256 FROM digest")}
    for table in sorted(tables - {"digest"} | set(stored)):
        if table not in stored:
            raise DamagedError(table, "no digest covers it (a table added after the save)")
        if table not in tables:
            raise DamagedError(table, "missing")
        n, digest = table_digest(con, table)
        if (n, digest) != stored[table]:
            raise DamagedError(table, f"{n} rows, where the save wrote {stored[table][0]}" if n != stored[table][0]
                               else "its rows are not those the save wrote")


def _sync_directory(directory: Path) -> None:
    """Make a rename in ``directory`` durable (where the platform allows it)."""
    try:
        fd = os.open(directory if str(directory) else ".", os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def schema_version(con: sqlite3.Connection) -> int:
    """The schema version of an open model database (1 for a file without a stamp)."""
    version = int(con.execute("PRAGMA user_version").fetchone()[0])
    return version or 1


def load(path: str | Path) -> CalculatingGraph:
    """Read a graph stored by :func:`save` (see :func:`read`)."""
    return read(path)[0]


def read(path: str | Path) -> tuple[CalculatingGraph, History]:
    """The graph stored by :func:`save` and how it was made, checked: a file of another schema
    version raises :class:`SchemaError` naming both versions; a file whose content is not what
    was saved (a row deleted, added or changed: :func:`check_digests`, and in every version
    :func:`check_rows`) raises :class:`DamagedError` naming the table."""
    if check_input(path, "a model database").st_size == 0:
        raise NotAModel("an empty file, not a model database")
    con = sqlite3.connect(f"file:{Path(path)}?mode=ro", uri=True)
    try:
        version = schema_version(con)
        tables = _tables(con)
        if "variable" not in tables:
            raise NotAModel("an SQLite database without the tables of a model (it has no table variable)")
        if version not in READABLE:
            relation = "older" if version < SCHEMA_VERSION else "newer"
            advice = ("form and save the model again with this calcgraph (calcgraph build ... --save)"
                      if relation == "older" else "read it with the calcgraph that wrote it, or a newer one")
            raise SchemaError(f"schema version {version} is {relation} than this calcgraph's "
                              f"({SCHEMA_VERSION}); {advice}")
        if version >= 3 or "digest" in tables:  # a stamp changed to 2 does not skip the digests
            check_digests(con)
        check_rows(con)
        graph = _read_graph(con)
        history = _read_history(con) if version >= 3 else History()
        check_levels(con, graph)
        return graph, history
    finally:
        con.close()


def check_rows(con: sqlite3.Connection) -> None:
    """Raise :class:`DamagedError` where one table's rows refer to what another lacks: an addend
    of no formula variable, a factor of no addend, a factor or output that is no variable, a gap
    in the serial numbers of a variable's addends or in the outputs' positions."""
    def first(sql: str) -> tuple | None:
        return con.execute(sql).fetchone()

    checks = (
        ("addends", "SELECT a.code, a.ser_num FROM addends a LEFT JOIN variable v ON v.code = a.code "
                    "WHERE v.code IS NULL OR (a.kind = 'expadd' AND v.type != 3)",
         "the addend {1} of '{0}', which is no variable computed by a formula"),
        ("multiply", "SELECT m.code, m.ser_num FROM multiply m LEFT JOIN addends a ON a.code = m.code "
                     "AND a.ser_num = m.ser_num AND a.kind = 'expadd' WHERE a.code IS NULL",
         "a factor of the addend {1} of '{0}', which table addends does not have"),
        ("anavar", "SELECT m.code, m.ser_num FROM anavar m LEFT JOIN addends a ON a.code = m.code "
                   "AND a.ser_num = m.ser_num AND a.kind = 'anaadd' WHERE a.code IS NULL",
         "a factor of the analytical addend {1} of '{0}', which table addends does not have"),
        ("multiply", "SELECT m.factor, m.code FROM multiply m LEFT JOIN variable v ON v.code = m.factor "
                     "WHERE v.code IS NULL", "the factor '{0}' of '{1}' is no variable"),
        ("anavar", "SELECT m.factor, m.code FROM anavar m LEFT JOIN variable v ON v.code = m.factor "
                   "WHERE v.code IS NULL", "the factor '{0}' of '{1}' is no variable"),
        ("outputs", "SELECT o.code, o.position FROM outputs o LEFT JOIN variable v ON v.code = o.code "
                    "WHERE v.code IS NULL", "the output '{0}' is no variable"),
        ("addends", "SELECT code, kind FROM addends GROUP BY code, kind "
                    "HAVING MIN(ser_num) != 1 OR MAX(ser_num) != COUNT(*)",
         "the addends ({1}) of '{0}' are not numbered 1, 2, ... without a gap"),
        ("outputs", "SELECT COUNT(*), MAX(position) FROM outputs "
                    "HAVING COUNT(*) > 0 AND (MIN(position) != 0 OR MAX(position) != COUNT(*) - 1)",
         "the positions of the outputs are not 0, 1, ... without a gap"),
    )
    for table, sql, message in checks:
        row = first(sql)
        if row is not None:
            raise DamagedError(table, message.format(*row))


def check_levels(con: sqlite3.Connection, graph: CalculatingGraph) -> None:
    """Raise :class:`DamagedError` if a stored level is not the level the stored formulas give."""
    for code, level in con.execute("SELECT code, level FROM variable"):
        if code in graph and graph.level(code) != level:
            raise DamagedError("variable", f"the level of '{code}' is {level}, but its formula gives "
                                           f"{graph.level(code)}")


def _read_graph(con: sqlite3.Connection) -> CalculatingGraph:
    from .graph import Selection

    meta = {k: json.loads(v) for k, v in con.execute("SELECT key, value FROM meta")}
    for key in HISTORY_KEYS:
        meta.pop(key, None)
    g = CalculatingGraph(meta.pop("name", ""))
    selection = meta.pop("selection", None)
    g.meta.update(meta)
    rows = con.execute("SELECT code, type, var_val, func, arg, coord FROM variable ORDER BY level, code").fetchall()
    formulas: dict[str, dict[int, tuple[Fraction, list[tuple[str, int]]]]] = {}
    for code, ser, val in con.execute("SELECT code, ser_num, add_val FROM addends WHERE kind='expadd'"):
        formulas.setdefault(code, {})[ser] = (Fraction(val), [])
    for code, ser, factor, exp in con.execute("SELECT code, ser_num, factor, exponent FROM multiply"):
        formulas[code][ser][1].append((factor, exp))
    ana: dict[str, dict[int, tuple[Fraction, list[tuple[str, int]]]]] = {}
    for code, ser, val in con.execute("SELECT code, ser_num, add_val FROM addends WHERE kind='anaadd'"):
        ana.setdefault(code, {})[ser] = (Fraction(val), [])
    for code, ser, factor, exp in con.execute("SELECT code, ser_num, factor, exponent FROM anavar"):
        ana[code][ser][1].append((factor, exp))
    for code, t, val, func, arg, coord in rows:
        if t == VarType.FORMULA:
            g.add_formula(code, [])
        elif func is not None and Func(func).is_input:
            g.add_input(code, func, coord)
        elif func in (Func.SIN.value, Func.COS.value, Func.RECIPROCAL.value):
            continue  # after its angle (divisor) exists
        elif t == VarType.PARAMETER:
            g.add_parameter(code, _unq(val))
        else:
            g.add_constant(code, _unq(val))
    for code, t, val, func, arg, coord in rows:  # in level order: a divisor before its reciprocal
        if func in (Func.SIN.value, Func.COS.value):
            g.add_trig(func, arg, code)
        elif func == Func.RECIPROCAL.value:
            g.add_reciprocal(arg, code)
    for code, adds in formulas.items():
        g.set_formula(code, [Addend(c, f) for _, (c, f) in sorted(adds.items())])
    for code, adds in ana.items():
        g.set_analytic(code, poly_from_factors(adds.values()))
    g.outputs = [c for _, c in con.execute("SELECT position, code FROM outputs ORDER BY position")]
    if selection:
        g.selection = Selection(tuple(selection["starting_set"]), frozenset(selection["members"]))
    g.relevel()
    return g


def _read_history(con: sqlite3.Connection) -> History:
    meta = dict(con.execute("SELECT key, value FROM meta WHERE key IN (?, ?)", HISTORY_KEYS).fetchall())
    stages = tuple(json.loads(r) for (r,) in con.execute("SELECT report FROM stage ORDER BY position"))
    return History(json.loads(meta.get("pipeline", '""')), stages, tuple(json.loads(meta.get("notes", "[]"))))
