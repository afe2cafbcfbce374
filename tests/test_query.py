"""Navigating the model (section 3): ``query needs|uses|levels``, ``eval --only`` (bottom-up
navigation of the needed variables alone) and ``build --only`` (the analytical expression of one
desired quantity, section 2.2.3), on a mechanism and on a stored model, text and JSON."""

from __future__ import annotations

import json

import numpy as np
import pytest

from calcgraph.api import build
from calcgraph.cli import main
from calcgraph.compiler.counting import count
from calcgraph.compiler.evaluate import Evaluator, model_arrays

Q = "0.1,-0.2,0.3,0.4,-0.5,0.6"


@pytest.fixture(scope="module")
def stored(tmp_path_factory, paper_path):
    db = tmp_path_factory.mktemp("query") / "paper.db"
    assert main(["build", str(paper_path), "--pipeline", "paper", "--save", str(db), "--report", "json"]) == 0
    return db, build(db).graph


def _json(capsys, argv):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_needs_lists_what_a_quantity_needs_level_by_level(stored, capsys):
    db, graph = stored
    doc = _json(capsys, ["query", str(db), "needs", "H_2_3", "--json"])
    need = graph.live(["H_2_3"])
    assert doc["variables"] == len(need) and doc["code"] == "H_2_3"
    listed = [c for row in doc["levels"] for c in row["variables"]]
    assert sorted(listed) == sorted(need)
    for row in doc["levels"]:
        assert all(graph.level(c) == row["level"] for c in row["variables"])
    assert doc["levels"][-1] == {"level": graph.level("H_2_3"), "variables": ["H_2_3"]}
    assert doc["cost"] == count(graph, need).as_dict()
    assert set(doc["basic"]) >= {"q_2", "q_3"} and "q_1" not in doc["basic"]  # H is free of q1
    assert main(["query", str(db), "needs", "H_2_3"]) == 0
    text = capsys.readouterr().out
    assert text.startswith("H_2_3 (level ") and f"needs {len(need)} variables" in text


def test_uses_lists_the_outputs_that_depend_on_a_variable(stored, capsys):
    db, graph = stored
    doc = _json(capsys, ["query", str(db), "uses", "SQ_2", "--json"])
    expected = [o for o in graph.outputs if "SQ_2" in graph.live([o])]
    assert doc["outputs"] == expected and 0 < len(expected) < len(graph.outputs)
    assert "H_2_2" in expected and "H_6_6" not in expected
    doc = _json(capsys, ["query", str(db), "uses", "H_6_6", "--json"])
    assert "H_6_6" in doc["outputs"]


def test_levels_is_a_histogram_of_the_levels(stored, capsys):
    db, graph = stored
    doc = _json(capsys, ["query", str(db), "levels", "--json"])
    live = graph.live()
    assert doc["variables"] == len(live) and doc["outputs"] == len(graph.outputs)
    assert sum(r["variables"] for r in doc["levels"]) == len(live)
    top = max(graph.level(c) for c in live)
    assert [r["level"] for r in doc["levels"]][-1] == top
    assert doc["levels"][0]["coordinate"] == sum(1 for c in live if graph[c].func is not None and graph.level(c) == 0)
    assert main(["query", str(db), "levels"]) == 0
    assert "coordinate" in capsys.readouterr().out


def test_query_on_a_mechanism_with_a_pipeline(paper_path, capsys):
    doc = _json(capsys, ["query", str(paper_path), "--pipeline", "zero-one", "needs", "hG_2", "--json"])
    assert doc["code"] == "hG_2" and doc["variables"] > 10


@pytest.mark.parametrize("argv,words", [
    (["needs", "ZZ"], "no variable 'ZZ' in the model"),
    (["needs"], "takes a variable code"),
    (["levels", "H_1_1"], "takes no variable code"),
    (["wants", "H_1_1"], "invalid choice"),
])
def test_bad_queries(stored, capsys, argv, words):
    db, _ = stored
    try:
        status = main(["query", str(db), *argv])
    except SystemExit as exc:  # argparse's own errors
        status = exc.code
    assert status == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and words in err and "Traceback" not in err


def test_eval_only_navigates_bottom_up(stored, capsys, paper_path):
    db, graph = stored
    doc = _json(capsys, ["eval", str(db), f"--q={Q}", "--only", "H_2_3,hG_2", "--json"])
    q = np.array([float(x) for x in Q.split(",")])
    full = model_arrays(graph, q)
    assert doc["values"]["H_2_3"] == pytest.approx(full["H"][0, 1, 2], rel=1e-14)
    assert doc["values"]["hG_2"] == pytest.approx(full["hG"][0, 1], rel=1e-14)
    assert doc["evaluated"] == len(graph.live(["H_2_3", "hG_2"])) < doc["variables"] == len(graph.live())
    assert Evaluator(graph, only=["H_2_3"]).order == graph.in_level_order(graph.live(["H_2_3"]))
    assert main(["eval", str(db), f"--q={Q}", "--only", "H_2_3"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("H_2_3 = ") and "evaluated" in out
    assert main(["eval", str(db), f"--q={Q}", "--only", "H_2_3,nope"]) == 2
    assert "no variable 'nope'" in capsys.readouterr().err


def test_build_only_forms_the_desired_quantity_alone(tmp_path, paper_path, capsys):
    db = tmp_path / "h44.db"
    doc = _json(capsys, ["build", str(paper_path), "--only", "H_4_4", "--pipeline", "paper",
                         "--save", str(db), "--report", "json"])
    whole = build(paper_path, "zero-one").report.final
    assert doc["stages"][1]["mult"] < whole.mult  # the formed quantity alone, after zero-one
    alone = build(db)
    assert alone.graph.outputs == ["H_4_4"]
    q = np.random.default_rng(0).uniform(-3, 3, size=(5, 6))
    ours = Evaluator(alone.graph).outputs_at(q)["H_4_4"]
    np.testing.assert_allclose(ours, model_arrays(build(paper_path).graph, q)["H"][:, 3, 3], rtol=1e-12)
    assert main(["build", str(paper_path), "--only", "q_1"]) == 2
    assert "basic quantity" in capsys.readouterr().err
    assert main(["build", str(paper_path), "--only", "H_9_9"]) == 2
    assert "no variable 'H_9_9'" in capsys.readouterr().err
    assert main(["build", str(paper_path), "--only", ","]) == 2
    assert "expected one or more variable codes" in capsys.readouterr().err
