"""The database of the model (section 3): its schema version, symbols and hoisted constants
round-tripping, and a save that a ``kill -9`` cannot half-do."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time

import numpy as np
import pytest

from calcgraph.api import build
from calcgraph.backends.text import print_text
from calcgraph.cli import main
from calcgraph.compiler import store
from calcgraph.compiler.evaluate import model_arrays
from calcgraph.compiler.mechanism import make_symbolic
from mechanisms import random_mechanism

HOIST = "zero-one,expand,trig,hoist,cse"


def _set_version(path, version):
    con = sqlite3.connect(path)
    con.execute(f"PRAGMA user_version = {version}")
    con.commit()
    con.close()


def test_the_schema_version_is_stored_and_checked(tmp_path, paper_path, capsys):
    db = tmp_path / "m.db"
    assert main(["build", str(paper_path), "--save", str(db)]) == 0
    capsys.readouterr()
    con = sqlite3.connect(db)
    assert store.schema_version(con) == store.SCHEMA_VERSION
    con.close()
    for version, words in ((0, "schema version 1 is older"), (1, "schema version 1 is older"),
                           (store.SCHEMA_VERSION + 1, f"schema version {store.SCHEMA_VERSION + 1} is newer")):
        _set_version(db, version)
        for argv in (["build", str(db)], ["eval", str(db), "--q=0,0,0,0,0,0"], ["query", str(db), "levels"]):
            assert main(argv) == 2
            err = capsys.readouterr().err
            assert err.count("\n") == 1 and str(db) in err and words in err
            assert f"this calcgraph's ({store.SCHEMA_VERSION})" in err


def test_symbols_and_hoisted_constants_round_trip(tmp_path):
    result = build(make_symbolic(random_mechanism(8, 3, tree=True), "all"), HOIST)
    graph = result.graph
    assert any(c.startswith("K_") and c in graph.analytic for c in graph.live())
    db = tmp_path / "sym.db"
    store.save(graph, db)
    back = store.load(db)
    assert print_text(back) == print_text(graph)
    assert back.meta["theta"] == graph.meta["theta"] == list(result.mechanism.symbols())
    free = {v.code for v in back.variables() if v.type == 1 and v.value is None}
    assert free == {v.code for v in graph.variables() if v.type == 1 and v.value is None}
    values = {n: 0.5 + 0.01 * i for i, n in enumerate(graph.meta["theta"])}
    q = np.random.default_rng(1).uniform(-3, 3, size=(4, 3))
    a, b = model_arrays(graph, q, values), model_arrays(back, q, values)
    for key in ("H", "C", "hG"):
        np.testing.assert_array_equal(a[key], b[key])
    assert build(db).report.stages[0].per_parameter_set == result.report.stages[-1].per_parameter_set


CHILD = r"""
import json, os, signal, sys, time
# Python leaves SIGINT ignored if its parent did (a job started with `nohup ... &`): restore the
# default, so that the Ctrl-C the tests send reaches calcgraph whatever started pytest
signal.signal(signal.SIGINT, signal.default_int_handler)
from calcgraph.compiler import store
where = sys.argv[1]
if where == "transaction":  # pause inside the write, after the first rows
    real = store.json.dumps
    def slow(*a, **k):
        print("writing", flush=True)
        time.sleep(60)
        return real(*a, **k)
    store.json.dumps = slow
else:  # pause once everything is written and synced, before the rename
    real_replace = os.replace
    def slow_replace(*a, **k):
        print("writing", flush=True)
        time.sleep(60)
        return real_replace(*a, **k)
    os.replace = slow_replace
from calcgraph.cli import main
sys.exit(main(sys.argv[2:]))
"""


@pytest.mark.parametrize("where", ["transaction", "rename"])
def test_kill_9_during_save_leaves_the_previous_model(tmp_path, paper_path, where):
    db = tmp_path / "model.db"
    assert main(["build", str(paper_path), "--pipeline", "zero-one", "--save", str(db)]) == 0
    before = print_text(store.load(db))
    argv = ["build", str(paper_path), "--pipeline", "zero-one,cse", "--save", str(db)]
    proc = subprocess.Popen([sys.executable, "-c", CHILD, where, *argv], stdout=subprocess.PIPE,
                            stderr=subprocess.DEVNULL, text=True)
    try:
        assert proc.stdout.readline().strip() == "writing"
        time.sleep(0.2)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    assert print_text(store.load(db)) == before  # the previous model, intact
    leftovers = [p.name for p in tmp_path.iterdir() if p.name != "model.db"]
    assert all(p.endswith(".tmp") for p in leftovers), leftovers  # no -journal: the temp has none
    assert main(argv) == 0  # and the next save works
    assert print_text(store.load(db)) != before
