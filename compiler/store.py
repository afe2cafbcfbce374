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
  is (``meta``'s values are JSON: the mechanism's name, its joints, θ's order as ``theta``, ...).

The file carries its schema version (SQLite's ``user_version``, :data:`SCHEMA_VERSION`); a file of
another version is refused with the version named. A model is written to a temporary file in the
target's directory, synced, then renamed over the target, so that an interrupted save (even
``kill -9``) leaves the previous model intact.
"""

from __future__ import annotations

import json
import os
import sqlite3
import tempfile
from fractions import Fraction
from pathlib import Path

from .graph import Addend, CalculatingGraph, Func, VarType
from .poly import poly_from_factors

SCHEMA_VERSION = 3
"""The version of the schema below. Version 1 is the same schema without a version stamp
(calcgraph before symbolic modelling named its parameters m_i, J_i_xx, ...); version 2 the same
tables before reciprocals (``func`` recip) and joint forces (``func`` tau) came."""
READABLE = (2, 3)
"""The versions :func:`load` reads: a version-2 file holds no reciprocal, and reads as it did."""


class SchemaError(ValueError):
    """A model database of another schema version."""


SCHEMA = """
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


def _q(x: Fraction | None) -> str | None:
    return None if x is None else f"{x.numerator}/{x.denominator}"


def _unq(s: str | None) -> Fraction | None:
    return None if s is None else Fraction(s)


def save(graph: CalculatingGraph, path: str | Path) -> None:
    """Store the graph in a new SQLite file (written to a temporary file, then renamed)."""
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
            con.executemany("INSERT INTO meta VALUES (?,?)", [(k, json.dumps(v)) for k, v in meta.items()])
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
    """Read a graph stored by :func:`save`. A file of another schema version raises
    :class:`SchemaError` naming both versions."""
    from .graph import Selection

    con = sqlite3.connect(f"file:{Path(path)}?mode=ro", uri=True)
    try:
        version = schema_version(con)
        if version not in READABLE:
            relation = "older" if version < SCHEMA_VERSION else "newer"
            advice = ("form and save the model again with this calcgraph (calcgraph build ... --save)"
                      if relation == "older" else "read it with the calcgraph that wrote it, or a newer one")
            raise SchemaError(f"schema version {version} is {relation} than this calcgraph's "
                              f"({SCHEMA_VERSION}); {advice}")
        meta = {k: json.loads(v) for k, v in con.execute("SELECT key, value FROM meta")}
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
        typ = {}
        for code, t, val, func, arg, coord in rows:
            typ[code] = t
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
    finally:
        con.close()
