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
