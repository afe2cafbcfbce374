"""A damaged model database is detected, naming the table (issue 26, #10: every 7th row of
``multiply`` deleted gave H_11 = 20.89 instead of 9.654, exit 0); an old one (schema 2) still
loads; and a stored model remembers its form, pipeline and the report of every stage."""

from __future__ import annotations

import shutil
import sqlite3

import numpy as np
import pytest

import calcgraph
from calcgraph.cli import main
from calcgraph.compiler import store
from calcgraph.compiler.evaluate import model_arrays

Q = np.array([[0.1, 0.2, 0.3, 0.4, 0.5, 0.6]])


@pytest.fixture(scope="module")
def paper_db(tmp_path_factory, paper_path):
    db = tmp_path_factory.mktemp("store") / "paper.db"
    assert main(["build", str(paper_path), "--pipeline", "paper", "--save", str(db)]) == 0
    return db


def _variant(paper_db, tmp_path, name: str, *sql: str):
    path = tmp_path / name
    shutil.copy(paper_db, path)
    con = sqlite3.connect(path)
    for statement in sql:
        con.execute(statement)
    con.commit()
    con.close()
    return path


AS_VERSION_2 = ("DROP TABLE stage", "DROP TABLE digest", "DELETE FROM meta WHERE key IN ('pipeline', 'notes')",
                "PRAGMA user_version = 2")
"""A version-2 database: the same model tables, without the history and the digests (what a
calcgraph before schema 3 wrote)."""


@pytest.mark.parametrize("name, sql, table", [
    ("every-7th-factor", ["DELETE FROM multiply WHERE rowid % 7 = 0"], "multiply"),
    ("one-factor", ["DELETE FROM multiply WHERE rowid = 3"], "multiply"),
    ("duplicated-output", ["INSERT INTO outputs SELECT (SELECT MAX(position) + 1 FROM outputs), code FROM outputs "
                           "WHERE position = 0"], "outputs"),
    ("duplicated-addend", ["INSERT INTO addends SELECT code, 99, add_val, kind FROM addends WHERE rowid = 5"],
     "addends"),
    ("altered-coefficient", ["UPDATE addends SET add_val = '3/1' WHERE rowid = 5"], "addends"),
    ("altered-exponent", ["UPDATE multiply SET exponent = 3 - exponent WHERE rowid = 2"], "multiply"),
    ("altered-level", ["UPDATE variable SET level = level + 1 WHERE rowid = 9"], "variable"),
    ("altered-stage", ["UPDATE stage SET report = replace(report, '92', '91')"], "stage"),
    ("altered-meta", ["UPDATE meta SET value = '\"another\"' WHERE key = 'mechanism'"], "meta"),
    ("a-table-dropped", ["DROP TABLE anavar"], "anavar"),
    ("a-table-added", ["CREATE TABLE extra (x)"], "extra"),
    ("the-digests-dropped", ["DROP TABLE digest"], "digest"),
    ("the-stamp-changed-to-2", ["PRAGMA user_version = 2", "DELETE FROM multiply WHERE rowid = 3"], "multiply"),
])
def test_a_damaged_database_is_refused_naming_the_table(paper_db, tmp_path, capsys, name, sql, table):
    db = _variant(paper_db, tmp_path, f"{name}.db", *sql)
    for argv in (["eval", str(db), "--q=0.1,0.2,0.3,0.4,0.5,0.6"], ["build", str(db)], ["query", str(db), "levels"]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "Traceback" not in err
        assert f"{db}: a damaged model database: table {table}:" in err, err
    with pytest.raises(store.DamagedError) as info:
        store.load(db)
    assert info.value.table == table


def test_the_digest_covers_every_table(paper_db):
    con = sqlite3.connect(paper_db)
    tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
    covered = {r[0] for r in con.execute("SELECT tbl FROM digest")}
    con.close()
    assert covered == tables - {"digest"} and {"variable", "addends", "multiply", "anavar", "outputs", "meta",
                                               "stage"} <= covered


def test_a_version_2_database_loads_and_is_checked_by_its_invariants(paper_db, tmp_path, capsys):
    old = _variant(paper_db, tmp_path, "v2.db", *AS_VERSION_2)
    graph = store.load(old)
    np.testing.assert_array_equal(model_arrays(graph, Q)["H"], model_arrays(store.load(paper_db), Q)["H"])
    again = calcgraph.open(old)
    assert [s.name for s in again.report.stages] == ["loaded"] and str(again.pipeline) == ""
    # without digests, what the rows say of each other still finds most damage
    for name, sql, words in (
            ("v2-factors", "DELETE FROM multiply WHERE rowid % 7 = 0", "table variable: the level of"),
            ("v2-addend", "DELETE FROM addends WHERE rowid = 10 AND kind = 'expadd'", "table multiply: a factor of"),
            ("v2-output", "UPDATE outputs SET code = 'nothing' WHERE position = 3", "table outputs: the output 'nothing'"),
            ("v2-variable", "DELETE FROM variable WHERE code = 'SQ_2'", "is no variable")):
        db = _variant(paper_db, tmp_path, f"{name}.db", *AS_VERSION_2, sql)
        assert main(["eval", str(db), "--q=0.1,0.2,0.3,0.4,0.5,0.6"]) == 2
        err = capsys.readouterr().err
        assert f"{db}: a damaged model database:" in err and words in err, err


def test_the_stored_model_remembers_how_it_was_made(paper_db, paper_path, tmp_path, capsys):
    """``calcgraph.open`` gives the form, the pipeline and the report of every stage (it used to
    give an empty pipeline and one stage, "loaded")."""
    built = calcgraph.build(paper_path, "paper")
    model = calcgraph.open(paper_db)
    assert model.form == "closed" and str(model.pipeline) == str(built.pipeline)
    names = [s.name for s in model.report.stages]
    assert names == [s.name for s in built.report.stages] + ["loaded"]
    for a, b in zip(model.report.stages, built.report.stages):
        assert (a.count, a.subgraph) == (b.count, b.subgraph)
    assert model.report.final.as_dict() == {"mult": 92, "add": 57, "sin": 4, "cos": 4}
    assert model.report.notes == built.report.notes
    # a pipeline run on it continues the history, which the next save keeps
    more = tmp_path / "more.db"
    assert main(["build", str(paper_db), "--pipeline", "cse", "--save", str(more), "--report", "json"]) == 0
    capsys.readouterr()
    again = calcgraph.open(more)
    assert str(again.pipeline) == str(built.pipeline) + ",cse"
    assert [s.name for s in again.report.stages] == names + ["cse", "loaded"]
    print(calcgraph.report(again))
    table = capsys.readouterr().out
    assert table.startswith(f"industrial-6dof: pipeline {built.pipeline},cse\n") and "\nloaded " in table
