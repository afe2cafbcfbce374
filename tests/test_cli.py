"""The command line: build, eval and print, and their errors."""

import json
import subprocess
import sys

import numpy as np
import pytest

from calcgraph.cli import main
from calcgraph.compiler.loading import load_mechanism
from reference import PinocchioReference


def test_build_text_table(paper_path, capsys):
    assert main(["build", str(paper_path)]) == 0
    out = capsys.readouterr().out
    assert "industrial-6dof" in out and "formed" in out and "zero-one" in out
    assert out.splitlines()[1].split() == ["stage", "mult", "add", "sin", "cos", "seconds"]


def test_eval_json_matches_pinocchio(paper_path, capsys):
    q = [0.3, -1.2, 0.7, 2.0, -0.4, 1.1]
    assert main(["eval", str(paper_path), "--q", ",".join(map(str, q)), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(doc) == {"H", "C", "hG"}
    H, C, hG = np.array(doc["H"]), np.array(doc["C"]), np.array(doc["hG"])
    assert H.shape == (6, 6) and C.shape == (6, 6, 6) and hG.shape == (6,)
    ref = PinocchioReference(load_mechanism(paper_path))
    np.testing.assert_allclose(H, ref.H(np.array(q)), atol=1e-9)
    np.testing.assert_allclose(C, ref.C(np.array(q)), atol=1e-9)
    np.testing.assert_allclose(hG, ref.hG(np.array(q)), atol=1e-9)
    assert np.array_equal(C, C.transpose(0, 2, 1))


@pytest.mark.parametrize("q", ["0.1,0.2", "0.1,0.2,0.3,0.4,0.5,x", "", "1,2,3,4,5,nan"])
def test_eval_malformed_q(paper_path, capsys, q):
    assert main(["eval", str(paper_path), "--q", q, "--json"]) == 2
    captured = capsys.readouterr()
    assert "--q" in captured.err and captured.out == ""


def test_print_to_a_file(paper_path, tmp_path):
    out = tmp_path / "model.txt"
    assert main(["print", str(paper_path), "-o", str(out)]) == 0
    text = out.read_text()
    assert "\nH_5_5 = " in text and "\nSQ_2 = sin(q_2)\n" in text and text.startswith("# industrial-6dof")
    assert [p.name for p in tmp_path.iterdir()] == ["model.txt"]


def test_print_to_a_missing_directory(paper_path, tmp_path, capsys):
    assert main(["print", str(paper_path), "-o", str(tmp_path / "no" / "model.txt")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_console_script_exits_2_without_traceback(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\n[[joint]]\nname = "a"\n')
    r = subprocess.run([sys.executable, "-m", "calcgraph", "build", str(bad)], capture_output=True, text=True)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and "joint 'a'" in r.stderr and "key 'axis'" in r.stderr
    r = subprocess.run([sys.executable, "-m", "calcgraph", "frobnicate"], capture_output=True, text=True)
    assert r.returncode == 2 and "Traceback" not in r.stderr


def test_build_saves_the_model_database(paper_path, tmp_path, capsys):
    """--save stores the final model in SQLite (compiler.store); it loads back with the same
    count and the same values."""
    from calcgraph.compiler import store
    from calcgraph.compiler.counting import count
    from calcgraph.compiler.evaluate import model_arrays

    db = tmp_path / "model.db"
    assert main(["build", str(paper_path), "--pipeline", "paper", "--report", "json", "--save", str(db)]) == 0
    final = json.loads(capsys.readouterr().out)["stages"][-1]
    g = store.load(db)
    c = count(g)
    assert (c.mult, c.add, c.sin, c.cos) == (final["mult"], final["add"], final["sin"], final["cos"])
    q = np.random.default_rng(1).uniform(-3, 3, (5, 6))
    ref = PinocchioReference(load_mechanism(paper_path))
    got = model_arrays(g, q)
    for t in range(5):
        np.testing.assert_allclose(got["H"][t], ref.H(q[t]), atol=1e-9)
    assert [p.name for p in tmp_path.iterdir()] == ["model.db"]  # no temporary left behind


@pytest.mark.parametrize("where", ["missing/model.db", "model.db/"])
def test_build_save_to_a_bad_place(paper_path, tmp_path, capsys, where):
    target = str(tmp_path / where)
    if where.endswith("/"):
        (tmp_path / "model.db").mkdir()
    assert main(["build", str(paper_path), "--save", target]) == 2
    err = capsys.readouterr().err
    assert "--save" in err and "Traceback" not in err
    leftovers = sorted(p.name for p in tmp_path.rglob("*"))
    assert leftovers == ([] if where.startswith("missing") else ["model.db"])


def test_passes_lists_every_pass_with_its_options(capsys):
    from calcgraph.compiler.pipeline import registered_passes

    assert main(["passes"]) == 0
    out = capsys.readouterr().out
    for name in registered_passes():
        assert f"\n{name}: " in "\n" + out
    assert "    max-terms (int, default 100000)" in out and "    start (str, default '*')" in out


@pytest.fixture()
def saved_model(paper_path, tmp_path):
    db = tmp_path / "paper.db"
    assert main(["build", str(paper_path), "--pipeline", "zero-one", "--save", str(db)]) == 0
    return db


def test_a_stored_model_is_input_everywhere(saved_model, paper_path, tmp_path, capsys):
    """eval, print, emit, build and compare take the .db of build --save: as it is without
    --pipeline, and a pipeline continues from it."""
    capsys.readouterr()
    q = "0.3,-1.2,0.7,2.0,-0.4,1.1"
    assert main(["eval", str(saved_model), "--q", q, "--json"]) == 0
    from_db = json.loads(capsys.readouterr().out)
    assert main(["eval", str(paper_path), "--q", q, "--json"]) == 0
    from_mech = json.loads(capsys.readouterr().out)
    for k in ("H", "C", "hG"):
        np.testing.assert_allclose(from_db[k], from_mech[k], rtol=1e-12, atol=1e-12)

    assert main(["build", str(saved_model), "--report", "json"]) == 0
    doc = json.loads(capsys.readouterr().out)  # the stages that made it, then "loaded"
    assert [s["name"] for s in doc["stages"]] == ["formed", "zero-one", "loaded"]
    assert doc["pipeline"] == "zero-one" and doc["form"] == "closed"
    assert main(["build", str(saved_model), "--pipeline", "trig,cse", "--report", "json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert [s["name"] for s in doc["stages"]] == ["formed", "zero-one", "loaded", "trig", "cse"]
    assert doc["pipeline"] == "zero-one,trig,cse"

    assert main(["print", str(saved_model)]) == 0
    assert capsys.readouterr().out.startswith("# industrial-6dof: 4261 mult / 2334 add")
    out = tmp_path / "code"
    out.mkdir()
    assert main(["emit", str(saved_model), "--target", "python", "-o", str(out)]) == 0
    assert (out / "industrial_6dof.py").is_file()
    assert main(["compare", str(saved_model), "--pipelines", "cse", "trig,cse", "--jobs", "1"]) == 0
    assert "industrial-6dof: 2 pipelines" in capsys.readouterr().out


@pytest.mark.parametrize("content", [None, b"not a database", b""], ids=["missing", "garbage", "empty"])
def test_a_bad_model_database_is_a_clear_error(tmp_path, capsys, content):
    db = tmp_path / "model.db"
    if content is not None:
        db.write_bytes(content)
    assert main(["build", str(db)]) == 2
    err = capsys.readouterr().err
    assert str(db) in err and "Traceback" not in err and ("database" in err)


def test_zero_one_keeps_unit_addends_apart():
    """X + X stays one addition: merging it into 2·X would trade it for a multiplication."""
    from calcgraph.compiler.counting import count
    from calcgraph.compiler.textio import parse_graph
    from calcgraph.compiler.pipeline import PassManager, parse_pipeline

    g = parse_graph("""
    q_1 = coordinate(1)
    S_1 = sin(q_1)
    K_1 = cos(q_1)
    Y = K_1*S_1 + K_1*S_1 - S_1 + S_1 + S_1
    Z = S_1 + S_1 + S_1 - S_1
    W = S_1 - S_1 + 3*S_1
    outputs Y, Z, W
    """)
    before = count(g)
    PassManager(parse_pipeline("zero-one"), []).run(g)
    after = count(g)
    assert after.mult <= before.mult and after.add <= before.add
    assert [(a.coef, a.factors) for a in g["Z"].formula] == [(1, (("S_1", 1),)), (1, (("S_1", 1),))]
    assert [(a.coef, a.factors) for a in g["W"].formula] == [(3, (("S_1", 1),))]
