"""calcgraph study: rows in capped processes, the results database, resuming, executors, bad input."""

from __future__ import annotations

import hashlib
import json
import socket
import sqlite3
from pathlib import Path

import pytest

import calcgraph
from calcgraph.api import build
from calcgraph.cli import main
from calcgraph.compiler.random_mechanisms import random_mechanism_from_spec
from calcgraph.study.executors import DaskExecutor, LocalExecutor
from calcgraph.study.run import Progress, check_output, run_study
from calcgraph.study.show import pareto
from calcgraph.study.spec import load_study

TINY = """
name = "tiny"
[limits]
memory = "1GB"
seconds = 120
[[mechanism]]
random = {kind = "chain", n = 2, seed = 1}
[[mechanism]]
random = {kind = "tree", n = 3, seed = 2}
[[pipeline]]
spec = "zero-one"
[[pipeline]]
permute = "zero-one,trig"
max = 2
"""


def write(tmp_path: Path, text: str, name: str = "study.toml") -> Path:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def quiet() -> Progress:
    import io

    return Progress(io.StringIO(), tty=False)


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """The tiny study, run once on local processes (the tests below read its database)."""
    tmp = tmp_path_factory.mktemp("tiny")
    study = load_study(write(tmp, TINY))
    out = tmp / "out"
    check_output(out, study)
    counts = run_study(study, out, LocalExecutor(2), progress=quiet())
    return study, out, counts


def test_study_records_every_row_with_its_stages_version_and_spec(tiny_run):
    study, out, counts = tiny_run
    # 2 mechanisms x (zero-one, and 2 orderings of zero-one,trig): 6 rows, none skipped
    assert len(study.rows) == 6 and counts == {"run": 6, "failed": 0, "skipped": 0}
    con = sqlite3.connect(out / "results.db")
    con.row_factory = sqlite3.Row
    rows = {(r["mechanism"], r["spec"]): dict(r) for r in con.execute("SELECT * FROM row")}
    assert len(rows) == 6
    for (mech, spec), r in rows.items():
        assert r["status"] == "ok" and r["version"] == calcgraph.__version__ and r["verify"] == "off"
        assert r["seconds"] > 0 and r["wall"] >= r["seconds"] and r["peak_memory"] > 10**7
        assert r["memory_cap"] == 10**9 and r["seconds_cap"] == 120
        # the same build in this process gives the same counts, after each stage
        kind, n, seed = mech.split("-")[1], int(mech.split("-")[2][1:]), int(mech.split("-")[3][1:])
        direct = build(random_mechanism_from_spec({"kind": kind, "n": n, "seed": seed}), spec)
        stages = con.execute("SELECT name, n_mult, n_add, n_sin, n_cos FROM stage WHERE row_id = ? "
                             "ORDER BY idx", (r["id"],)).fetchall()
        assert [tuple(s) for s in stages] == [(s.name, s.count.mult, s.count.add, s.count.sin, s.count.cos)
                                              for s in direct.report.stages]
        assert r["cost"] == sum(stages[-1][1:])
    assert {spec for _, spec in rows} == {"zero-one", "zero-one,trig", "trig,zero-one"}


def test_study_show_gives_the_best_row_and_the_pareto_front(tiny_run, capsys):
    _, out, _ = tiny_run
    assert main(["study", "show", str(out), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["rows"] == 6 and s["errors"] == 0 and len(s["best"]) == 2
    con = sqlite3.connect(out / "results.db")
    for b in s["best"]:
        low = con.execute("SELECT MIN(cost) FROM row WHERE mechanism = ?", (b["mechanism"],)).fetchone()[0]
        assert b["cost"] == low and b["of"] == 3
    for p in s["pareto"]:
        costs = [r["cost"] for r in p["rows"]]
        secs = [r["seconds"] for r in p["rows"]]
        assert costs == sorted(costs, reverse=True) and secs == sorted(secs) and len(set(costs)) == len(costs)
    assert main(["study", "show", str(out)]) == 0
    text = capsys.readouterr().out
    assert "best row per mechanism and form" in text and "random-tree-n3-s2" in text


def test_a_verified_study_records_the_verification_of_each_row(tmp_path):
    study = load_study(write(tmp_path, TINY.replace('name = "tiny"', 'name = "v"\nverify = true')
                             .replace("max = 2", "max = 1")))
    run_study(study, tmp_path / "out", LocalExecutor(2), progress=quiet())
    con = sqlite3.connect(tmp_path / "out" / "results.db")
    assert con.execute("SELECT DISTINCT status, verify FROM row").fetchall() == [("ok", "passed")]
    # verify is part of a row's identity: the unverified rows are other rows
    assert not {r.id for r in study.rows} & {r.id for r in load_study(write(tmp_path, TINY, "t.toml")).rows}


def test_pareto_front_keeps_only_rows_no_other_beats_in_both():
    rows = [{"cost": c, "seconds": s, "pipeline": p} for c, s, p in
            [(10, 1.0, "a"), (8, 2.0, "b"), (9, 3.0, "c"), (5, 4.0, "d"), (5, 5.0, "e"), (12, 0.5, "f")]]
    assert [r["pipeline"] for r in pareto(rows)] == ["f", "a", "b", "d"]


class Counting(LocalExecutor):
    """A local executor that counts the rows it is given."""

    def __init__(self, *a):
        super().__init__(*a)
        self.given: list[str] = []

    def run(self, jobs, on_done):
        self.given += [key for key, _, _ in jobs]
        super().run(jobs, on_done)


def test_an_interrupted_study_resumes_without_redoing_finished_rows(tmp_path):
    study = load_study(write(tmp_path, TINY))
    out = tmp_path / "out"
    seen = []

    def interrupt(row, rec):
        seen.append(row.id)
        if len(seen) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_study(study, out, LocalExecutor(1), progress=quiet(), on_row=interrupt)
    con = sqlite3.connect(out / "results.db")
    kept = dict(con.execute("SELECT id, finished || wall FROM row").fetchall())
    assert set(kept) == set(seen) and len(kept) == 2
    con.close()

    again = Counting(2)
    counts = run_study(study, out, again, progress=quiet())
    assert sorted(again.given) == sorted(r.id for r in study.rows if r.id not in kept)
    assert counts == {"run": 4, "failed": 0, "skipped": 2}
    con = sqlite3.connect(out / "results.db")
    after = dict(con.execute("SELECT id, finished || wall FROM row").fetchall())
    assert len(after) == 6 and all(after[k] == v for k, v in kept.items())  # untouched

    third = Counting(2)
    assert run_study(study, out, third, progress=quiet()) == {"run": 0, "failed": 0, "skipped": 6}
    assert third.given == []


def test_rows_that_raise_run_out_of_memory_or_time_are_error_rows_and_the_rest_finish(tmp_path):
    study = load_study(write(tmp_path, f"""
name = "faults"
[[mechanism]]
path = "{Path(__file__).parent.parent / 'examples' / 'paper_6dof.toml'}"
[[pipeline]]
spec = "zero-one"
[[pipeline]]
spec = "zero-one,cse"
[[pipeline]]
spec = 'zero-one,select{{start="H*"}}'
[[pipeline]]
spec = "zero-one,expand,products"
limits = {{memory = "110MB"}}
[[pipeline]]
spec = "paper"
limits = {{seconds = 0.3}}
"""))
    out = tmp_path / "out"
    counts = run_study(study, out, LocalExecutor(2), progress=quiet())
    assert counts == {"run": 5, "failed": 3, "skipped": 0}
    con = sqlite3.connect(out / "results.db")
    rows = {r[0]: r[1:] for r in con.execute("SELECT pipeline, status, error_kind, error, memory_cap, seconds_cap FROM row")}
    assert rows["zero-one"][:2] == ("ok", None) and rows["zero-one,cse"][:2] == ("ok", None)
    assert rows['zero-one,select{start="H*"}'][:2] == ("error", "raised")
    assert "inside the subgraph" in rows['zero-one,select{start="H*"}'][2]
    assert rows["zero-one,expand,products"][:2] == ("error", "memory") and rows["zero-one,expand,products"][3] == 110 * 10**6
    assert rows["paper"][:2] == ("error", "timeout") and rows["paper"][4] == 0.3
    # an error row is finished too: a second run redoes nothing, --retry-errors redoes exactly them
    again = Counting(2)
    run_study(study, out, again, progress=quiet(), retry_errors=True)
    assert len(again.given) == 3


def test_a_dask_local_cluster_of_two_workers_runs_the_rows(tiny_run, tmp_path):
    study, local_out, _ = tiny_run
    out = tmp_path / "dask"
    ex = DaskExecutor(None, 2)
    try:
        assert len(ex.client.scheduler_info()["workers"]) == 2
        counts = run_study(study, out, ex, progress=quiet())
    finally:
        ex.close()
    assert counts["run"] == 6 and counts["failed"] == 0
    q = "SELECT id, cost, n_mult, n_add, executor FROM row ORDER BY id"
    dask_rows = sqlite3.connect(out / "results.db").execute(q).fetchall()
    local_rows = sqlite3.connect(local_out / "results.db").execute(q).fetchall()
    assert [r[:4] for r in dask_rows] == [r[:4] for r in local_rows]
    assert all(r[4] == "dask LocalCluster (2 workers)" for r in dask_rows)


def test_progress_is_plain_lines_in_a_log_and_a_bar_on_a_terminal(tiny_run):
    import io

    study, _, _ = tiny_run
    rec = {"status": "ok", "n_mult": 1, "n_add": 2, "n_sin": 0, "n_cos": 0, "seconds": 0.5}
    bad = {"status": "error", "error_kind": "timeout", "error": "killed"}
    log, tty = io.StringIO(), io.StringIO()
    for stream, is_tty in ((log, False), (tty, True)):
        p = Progress(stream, tty=is_tty)
        p.start(study, 2, 4, "local")
        p.row(study.rows[0], rec)
        p.row(study.rows[1], bad)
        p.finish()
    lines = log.getvalue().splitlines()
    assert lines[1].startswith("[5/6] ") and "(0 failed, " in lines[1] and "left)" in lines[1]
    assert lines[2].startswith("[6/6] ") and "error  timeout: killed (1 failed, 0s left)" in lines[2]
    assert "\r" not in log.getvalue()
    assert "\r[#########################.....] 5/6 rows, 0 failed" in tty.getvalue()
    assert "6/6 rows, 1 failed" in tty.getvalue()


# ------------------------------------------------------------------------------------------------
# bad input: exit 2, the file and key named, the results database untouched


@pytest.fixture()
def existing(tmp_path, tiny_run):
    """An output directory holding the tiny study's database, and its digest."""
    import shutil

    out = tmp_path / "out"
    out.mkdir()
    shutil.copy(tiny_run[1] / "results.db", out / "results.db")
    return out, digest(out / "results.db")


@pytest.mark.parametrize("text, where", [
    ("name = 'tiny'\n[[mechanism]\n", "not valid TOML"),
    (TINY + "colour = 'red'\n", "key 'colour': unknown key"),
    (TINY.replace('spec = "zero-one"', 'spec = "zero-one,frobnicate"'),
     "pipeline[1]: key 'spec': unknown pass 'frobnicate'"),
    (TINY.replace('spec = "zero-one"', 'spec = "nosuch.toml"'), "pipeline[1]: key 'spec'"),
    (TINY.replace('spec = "zero-one"', 'spec = "factor"\ngrid = {"factor.frobnicate" = [1]}'),
     "pipeline[1]: key 'grid.factor': unknown option 'frobnicate' of pass 'factor'"),
    (TINY.replace('spec = "zero-one"', 'spec = "factor"\ngrid = {"cse.scale" = [true]}'),
     "pipeline[1]: key 'grid.cse.scale': the pipeline factor has no pass 'cse'"),
    (TINY.replace('n = 2, seed = 1', 'n = 2, seed = "x"'), "key 'random.seed'"),
    (TINY.replace('memory = "1GB"', 'memory = "lots"'), "key 'limits.memory'"),
    (TINY.replace('random = {kind = "chain", n = 2, seed = 1}', 'path = "missing.toml"'), "mechanism[1]: key 'path'"),
    (TINY.replace("max = 2", "max = 0"), "pipeline[2]: key 'max'"),
    (TINY + "forms = ['rnea-of-doom']\n", "key 'forms'"),
])
def test_a_bad_study_file_exits_2_naming_file_and_key_and_leaves_the_database(tmp_path, existing, capsys,
                                                                              text, where):
    out, before = existing
    study = write(tmp_path, text, "bad.toml")
    assert main(["study", "run", str(study), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"calcgraph: error: {study}") and where in err and "Traceback" not in err, err
    assert err.count("\n") == 1
    assert digest(out / "results.db") == before


def test_an_unreachable_scheduler_exits_2_and_leaves_the_database(tmp_path, existing, capsys):
    out, before = existing
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    study = write(tmp_path, TINY)
    assert main(["study", "run", str(study), "-o", str(out), "--executor", f"dask://127.0.0.1:{port}",
                 "--connect-timeout", "1"]) == 2
    err = capsys.readouterr().err
    assert f"--executor: cannot reach the Dask scheduler at tcp://127.0.0.1:{port}" in err
    assert digest(out / "results.db") == before
    assert main(["study", "run", str(study), "-o", str(out), "--executor", "dask:/nowhere"]) == 2
    assert "--executor: expected local, dask or dask://HOST:PORT" in capsys.readouterr().err


def test_an_unwritable_output_exits_2_and_creates_nothing(tmp_path, existing, capsys):
    out, before = existing
    study = write(tmp_path, TINY)
    a_file = tmp_path / "plain.txt"
    a_file.write_text("x")
    assert main(["study", "run", str(study), "-o", str(a_file)]) == 2
    assert f"-o {a_file}: not a directory" in capsys.readouterr().err
    assert main(["study", "run", str(study), "-o", str(tmp_path / "no" / "such")]) == 2
    assert "neither it nor its parent directory exists" in capsys.readouterr().err
    assert not (tmp_path / "no").exists() and a_file.read_text() == "x"
    # a database of another study, or a file that is not one, is refused and left as it was
    other = write(tmp_path, TINY.replace('name = "tiny"', 'name = "other"'), "other.toml")
    assert main(["study", "run", str(other), "-o", str(out)]) == 2
    assert "holds the results of study 'tiny', not 'other'" in capsys.readouterr().err
    assert digest(out / "results.db") == before
    junk = tmp_path / "junk"
    junk.mkdir()
    (junk / "results.db").write_bytes(b"not sqlite at all" * 100)
    assert main(["study", "run", str(study), "-o", str(junk)]) == 2
    assert "not a calcgraph results database" in capsys.readouterr().err
    assert (junk / "results.db").read_bytes() == b"not sqlite at all" * 100
    assert main(["study", "show", str(tmp_path / "nothing-here")]) == 2
    assert "no results database" in capsys.readouterr().err


def test_study_paths_are_relative_to_the_study_file(tmp_path, root):
    import shutil

    (tmp_path / "robots").mkdir()
    shutil.copy(root / "examples" / "paper_6dof.toml", tmp_path / "robots" / "a.toml")
    shutil.copy(root / "tests" / "fixtures" / "ur5.urdf", tmp_path / "robots" / "b.urdf")
    (tmp_path / "studies").mkdir()
    study = load_study(write(tmp_path / "studies", """
name = "rel"
[[mechanism]]
glob = "../robots/*"
[[mechanism]]
path = "../robots/a.toml"
name = "again"
[[pipeline]]
spec = "zero-one"
[[pipeline]]
spec = "best"
grid = {"factor.effort" = ["fast", "high"]}
"""))
    assert sorted({r.source for r in study.rows}) == ["../robots/a.toml", "../robots/b.urdf"]
    # the same file twice is the same rows (one label kept); the grid sets effort on both factors
    assert len(study.rows) == 2 * 3
    specs = {r.pipeline: r.spec for r in study.rows}
    assert specs["best{factor.effort=high}"].count("factor{effort=high}") == 2
    assert specs["best{factor.effort=fast}"].count("factor{effort=fast}") == 2


# ------------------------------------------------------------------------------------------------
# pictures and the report


def test_study_plot_writes_png_and_svg_of_each_picture(tiny_run, tmp_path, capsys):
    _, out, _ = tiny_run
    pics = tmp_path / "pics"
    pics.mkdir()
    assert main(["study", "plot", str(out), "-o", str(pics)]) == 0
    names = sorted(p.name for p in pics.iterdir())
    assert names == ["cost_time.png", "cost_time.svg", "heatmap.png", "heatmap.svg", "stages.png", "stages.svg"]
    for p in pics.glob("*.png"):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 10_000
    heat = (pics / "heatmap.svg").read_text()
    assert "random-chain-n2-s1" in heat and "zero-one,trig" in heat  # robots across, pipelines down
    # chosen rows by id prefix; an unknown one is refused
    con = sqlite3.connect(out / "results.db")
    some = [r[0] for r in con.execute("SELECT id FROM row ORDER BY id LIMIT 2")]
    assert main(["study", "plot", str(out), "-o", str(pics), "--rows", ",".join(i[:8] for i in some)]) == 0
    capsys.readouterr()
    assert main(["study", "plot", str(out), "-o", str(pics), "--rows", "zzzz"]) == 2
    assert "--rows: key 'zzzz': matches no row" in capsys.readouterr().err


def test_study_plot_makes_its_output_directory(tiny_run, tmp_path, capsys):
    """``-o`` that does not exist yet is made (it had to exist, and was called "key '-o'")."""
    _, out, _ = tiny_run
    assert main(["study", "plot", str(out), "-o", str(tmp_path / "new")]) == 0
    capsys.readouterr()
    assert len(list((tmp_path / "new").glob("*.svg"))) == 3
    (tmp_path / "plain").write_text("x")
    for target, words in ((tmp_path / "plain", "is not a directory"),
                          (tmp_path / "no" / "such", "cannot make the directory: No such file or directory")):
        assert main(["study", "plot", str(out), "-o", str(target)]) == 2
        err = capsys.readouterr().err
        assert err == f"calcgraph: error: -o {target}: {words}\n"


def test_study_report_is_one_self_contained_page_that_chromium_shows_without_errors(tiny_run, tmp_path):
    import os
    import re

    import browser

    _, out, _ = tiny_run
    page = tmp_path / "report.html"
    assert main(["study", "report", str(out), "-o", str(page)]) == 0
    text = page.read_text()
    assert "<script" not in text
    assert not re.search(r'(src|href)="(?!data:)', text)  # nothing outside the page itself
    assert text.count('src="data:image/svg+xml;base64,') == 3
    assert "Best row per mechanism and form" in text and "Pareto front" in text
    if browser.chromium() is None:
        if os.environ.get("CI"):
            pytest.fail("CI installs chromium (.ci/run); it is missing")
        pytest.skip("no chromium here (.ci/run installs it)")
    shot = tmp_path / "report.png"
    seen = browser.load_page(page.as_uri(), shot)
    assert seen["errors"] == [] and seen["title"] == "calcgraph study tiny"
    assert seen["images"] == 3 and seen["broken_images"] == 0 and seen["height"] > 1500
    assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and shot.stat().st_size > 50_000
    # the checker sees what goes wrong on a page that is broken
    bad = tmp_path / "bad.html"
    bad.write_text('<!DOCTYPE html><title>b</title><img src="data:image/png;base64,AAAA">'
                   '<script>console.error("boom"); nosuch();</script>')
    seen = browser.load_page(bad.as_uri(), tmp_path / "bad.png")
    assert seen["broken_images"] == 1 and "console: boom" in seen["errors"]
    assert any("nosuch is not defined" in e for e in seen["errors"])


def test_strict_refuses_a_study_whose_mechanism_has_a_doubtful_inertia(tmp_path, capsys, root):
    text = (root / "examples" / "paper_6dof.toml").read_text().replace(
        "inertia = [0.1, 0.1, 0.2]", "inertia = [0.0, 0.0, 0.2]", 1)  # Table I's link 1, as printed
    (tmp_path / "table1.toml").write_text(text)
    study = write(tmp_path, 'name = "s"\n[[mechanism]]\npath = "table1.toml"\n[[pipeline]]\nspec = "zero-one"\n')
    assert main(["study", "run", str(study), "-o", str(tmp_path / "out"), "--strict"]) == 2
    err = capsys.readouterr().err
    assert f"{study}: mechanism[1]: key 'path'" in err and "inertia is not physical" in err
    assert not (tmp_path / "out").exists()


def test_a_study_builds_each_model_form_it_names(tmp_path):
    study = load_study(write(tmp_path, 'name = "f"\nforms = ["closed", "tau", "inertia"]\n[[mechanism]]\n'
                             'random = {kind = "chain", n = 2, seed = 1}\n[[pipeline]]\nspec = "zero-one"\n'))
    assert [r.form for r in study.rows] == ["closed", "tau", "inertia"]
    run_study(study, tmp_path / "out", LocalExecutor(2), progress=quiet())
    con = sqlite3.connect(tmp_path / "out" / "results.db")
    got = dict(con.execute("SELECT form, cost FROM row WHERE status = 'ok'").fetchall())
    mech = random_mechanism_from_spec({"kind": "chain", "n": 2, "seed": 1})
    for form in ("closed", "tau", "inertia"):
        c = build(mech, "zero-one", form=form).report.final
        assert got[form] == c.mult + c.add + c.sin + c.cos
    assert len(set(got.values())) == 3  # three different models
