"""A partial model says so (issue 26, #9): a model built with ``--only`` records what it keeps
and what it dropped, in its meta and in its database, and eval, print, emit and query refuse what
needs a dropped quantity (the emitted ``tau()`` of a model that kept only H_4_4 returned
``[0, 0, 0, 0.203, 0, 0]``; ``eval`` printed every other entry of H and h^G as 0.0)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import calcgraph
from calcgraph.cli import main
from calcgraph.compiler import store
from calcgraph.compiler.errors import InputError

Q = "0.1,0.2,0.3,0.4,0.5,0.6"
H = [f"H_{i}_{k}" for i in range(1, 7) for k in range(i, 7)]


@pytest.fixture(scope="module")
def partial(tmp_path_factory, paper_path):
    """The reproducer's model (H_4_4 alone) and one that keeps all of H, both saved."""
    d = tmp_path_factory.mktemp("partial")
    assert main(["build", str(paper_path), "--only", "H_4_4", "--save", str(d / "o.db")]) == 0
    assert main(["build", str(paper_path), "--only", ",".join(H), "--pipeline", "zero-one,cse",
                 "--save", str(d / "h.db")]) == 0
    return d


def _err(capsys, *words: str) -> str:
    out, err = capsys.readouterr()
    assert err.count("\n") == 1 and "Traceback" not in err, err
    for w in words:
        assert w in err, (w, err)
    return err


def test_the_model_records_what_it_keeps(partial):
    graph = store.load(partial / "o.db")
    assert graph.meta["only"] == ["H_4_4"] == graph.outputs
    assert len(graph.meta["dropped"]) == 152 and "H_1_1" in graph.meta["dropped"] and "hG_2" in graph.meta["dropped"]


def test_emit_refuses_the_functions_that_need_a_dropped_quantity(partial, tmp_path, capsys):
    o = str(partial / "o.db")
    assert main(["emit", o, "--target", "python", "-o", str(tmp_path)]) == 2
    _err(capsys, o, "'model' needs H_1_1, H_1_2, H_1_3 and 149 more", "dropped from the model",
         "keeps H_4_4 alone (152 outputs dropped)")
    for function in ("tau", "inertia", "gravity", "coriolis"):
        assert main(["emit", o, "--target", "c", "--functions", function, "-o", str(tmp_path)]) == 2
        _err(capsys, "--functions", f"'{function}' needs", "dropped from the model")
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(InputError, match="'model' needs H_1_1"):
        calcgraph.emit(calcgraph.open(o), "python")
    # the text target prints the model as it is, and says that it is partial
    assert main(["emit", o, "--target", "text", "-o", str(tmp_path)]) == 0
    capsys.readouterr()
    text = (tmp_path / "industrial_6dof.txt").read_text().splitlines()
    assert text[1] == "# a partial model: built with --only, it keeps H_4_4 alone (152 outputs dropped)"


def test_a_model_that_keeps_all_of_h_emits_what_needs_only_h(partial, paper_path, tmp_path, capsys):
    h = str(partial / "h.db")
    assert main(["emit", h, "--target", "python", "-o", str(tmp_path)]) == 0  # the default: inertia alone
    capsys.readouterr()
    code = (tmp_path / "industrial_6dof.py").read_text()
    assert "def inertia(" in code and "def tau(" not in code and "def model(" not in code
    scope: dict = {}
    exec(compile(code, "industrial_6dof.py", "exec"), scope)
    whole = calcgraph.evaluate(calcgraph.build(paper_path, "zero-one"), [float(x) for x in Q.split(",")])
    np.testing.assert_allclose(np.asarray(scope["inertia"]([float(x) for x in Q.split(",")])).reshape(6, 6),
                               whole["H"], rtol=1e-12, atol=1e-12)
    assert main(["emit", h, "--target", "c", "--functions", "inertia,tau", "-o", str(tmp_path)]) == 2
    _err(capsys, "'tau' needs C_1_1_1", "dropped from the model", "keeps H_1_1, H_1_2, H_1_3 and 18 more alone")


def test_eval_shows_no_dropped_entry_as_zero(partial, paper_path, capsys):
    o = str(partial / "o.db")
    assert main(["eval", o, "--q", Q]) == 2
    _err(capsys, o, "evaluating H needs H_1_1", "evaluate what it keeps with --only H_4_4")
    with pytest.raises(InputError, match="evaluating H needs H_1_1"):
        calcgraph.evaluate(calcgraph.open(o), [0.1] * 6)
    assert main(["eval", o, "--q", Q, "--only", "H_4_4", "--json"]) == 0
    value = json.loads(capsys.readouterr().out)["values"]["H_4_4"]
    assert main(["eval", str(paper_path), "--q", Q, "--json"]) == 0
    whole = json.loads(capsys.readouterr().out)
    assert value == pytest.approx(whole["H"][3][3], rel=1e-12)
    assert main(["eval", o, "--q", Q, "--only", "H_4_4,H_1_1"]) == 2
    _err(capsys, "--only", "H_1_1 was dropped from the model", "keeps H_4_4 alone")
    # all of H kept: H is whole, and C and h^G, dropped entirely, are not shown at all
    assert main(["eval", str(partial / "h.db"), "--q", Q, "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert list(doc) == ["H"] and np.allclose(doc["H"], whole["H"], rtol=1e-12, atol=1e-12)


def test_print_and_query_say_the_model_is_partial(partial, capsys):
    o = str(partial / "o.db")
    assert main(["print", o]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[1].startswith("# a partial model: built with --only, it keeps H_4_4 alone")
    assert not any(line.startswith(("H_1_1 ", "hG_")) for line in lines)
    assert main(["query", o, "needs", "H_2_2"]) == 2
    _err(capsys, "H_2_2 was dropped from the model")
    assert main(["query", o, "levels"]) == 0
    assert capsys.readouterr().out.rstrip().endswith("(a partial model: built with --only, it keeps H_4_4 alone "
                                                     "(152 outputs dropped))")
    assert main(["query", o, "uses", "q_2", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["partial"] == {"keeps": ["H_4_4"], "dropped": 152}


def test_build_from_a_partial_model_keeps_its_record(partial, tmp_path, capsys):
    o = str(partial / "o.db")
    assert main(["build", o, "--only", "H_1_1"]) == 2
    _err(capsys, "--only", "H_1_1 was dropped from the model")
    again = tmp_path / "again.db"
    assert main(["build", o, "--pipeline", "cse", "--save", str(again)]) == 0
    capsys.readouterr()
    assert store.load(again).meta["dropped"] == store.load(o).meta["dropped"]
