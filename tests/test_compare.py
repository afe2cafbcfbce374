"""calcgraph compare: pipelines side by side, sorted by final cost."""

import json

from calcgraph.cli import main
from calcgraph.compare import orderings
from calcgraph.compiler.pipeline import parse_pipeline


def test_compare_sorts_by_final_cost_and_reports_errors(paper_path, capsys):
    specs = ["zero-one", "zero-one,expand,trig,cse", 'zero-one,select{start="H*"}']
    assert main(["compare", str(paper_path), "--pipelines", *specs, "--json", "--jobs", "2"]) == 0
    rows = json.loads(capsys.readouterr().out)["rows"]
    assert [r["pipeline"] for r in rows] == [specs[1], specs[0], specs[2]]
    costs = [r["mult"] + r["add"] + r["sin"] + r["cos"] for r in rows[:2]]
    assert costs == sorted(costs) and costs[0] < costs[1]
    assert "is inside the subgraph" in rows[2]["error"]


def test_orderings_are_all_permutations_or_a_capped_sample():
    p = parse_pipeline("zero-one,expand,trig,cse")
    all_ = orderings(p, 100)
    assert len(all_) == 24 and len(set(all_)) == 24 and all_[0] == str(p)
    some = orderings(p, 5)
    assert len(some) == 5 and len(set(some)) == 5 and some[0] == str(p)


def test_compare_bad_pipeline_exits_2(paper_path, capsys):
    assert main(["compare", str(paper_path), "--pipelines", "zero-one,frobnicate"]) == 2
    assert "unknown pass 'frobnicate'" in capsys.readouterr().err


def test_compare_keeps_every_finished_row_when_rows_raise_run_out_of_memory_or_time(paper_path, capsys):
    """Each row runs in its own capped process: a row that raises, one over a tiny memory cap and
    one over a tiny time cap are error rows with their reasons; the finished rows are all there."""
    from calcgraph.compare import table_row
    from calcgraph.rows import Limits, run_capped

    ok = ["zero-one", "zero-one,cse"]
    raising = 'zero-one,select{start="H*"}'
    # the whole table under a time cap no row meets: every row is a timeout, none is lost
    assert main(["compare", str(paper_path), "--pipelines", *ok, raising, "--json", "--jobs", "2",
                 "--timeout", "0.05"]) == 0
    rows = json.loads(capsys.readouterr().out)["rows"]
    assert sorted(r["pipeline"] for r in rows) == sorted(ok + [raising])
    assert {r["error_kind"] for r in rows} == {"timeout"}
    assert all("over the time cap of 0.05 s" in r["error"] for r in rows)

    # a row that raises beside rows that finish
    assert main(["compare", str(paper_path), "--pipelines", *ok, raising, "--json", "--jobs", "2"]) == 0
    rows = {r["pipeline"]: r for r in json.loads(capsys.readouterr().out)["rows"]}
    assert rows[raising]["error_kind"] == "raised" and "inside the subgraph" in rows[raising]["error"]
    assert all(rows[s]["mult"] > 0 and "error" not in rows[s] for s in ok)

    # a row whose expansion grows past a tiny memory cap (the paper robot's complete products take GBs)
    row = table_row("hog", run_capped({"mechanism": {"path": str(paper_path)},
                                       "pipeline": "zero-one,expand,products"}, Limits(memory=110 * 10**6)))
    assert row["error_kind"] == "memory" and "110 MB" in row["error"], row
    assert row["peak_mb"] < 160  # the watchdog polls every 50 ms; RLIMIT_AS is the backstop


def test_compare_refuses_bad_caps(paper_path, capsys):
    assert main(["compare", str(paper_path), "--pipelines", "zero-one", "--memory", "lots"]) == 2
    assert "--memory" in capsys.readouterr().err
    assert main(["compare", str(paper_path), "--pipelines", "zero-one", "--timeout", "-1"]) == 2
    assert "--timeout" in capsys.readouterr().err
    for option, value in (("--max", "0"), ("--max", "-3"), ("--jobs", "-2")):
        assert main(["compare", str(paper_path), "--pipelines", "zero-one", "--permute", option, value]) == 2
        out, err = capsys.readouterr()
        assert option in err and value in err and out == ""


def test_a_row_process_that_dies_is_an_error_row_that_says_why():
    """A C library (GMP, flint) that cannot allocate under RLIMIT_AS aborts the process instead of
    raising: the row is a memory error, with the library's last words. Any other death is 'died'."""
    from calcgraph.rows import Limits, _died

    caps = Limits(memory=300 * 10**6)
    gmp = _died(-6, "some output\nGNU MP: Cannot reallocate memory (old_size=16 new_size=40)\n", 2 * 10**8, caps)
    assert gmp["error_kind"] == "memory" and "signal SIGABRT" in gmp["error"] and "GNU MP" in gmp["error"]
    other = _died(-11, "Fatal Python error: Segmentation fault\n", 10**8, caps)
    assert other["error_kind"] == "died" and "signal SIGSEGV" in other["error"]
    assert _died(3, "", 10**8, caps)["error"].startswith("the row's process died (exit status 3)")
