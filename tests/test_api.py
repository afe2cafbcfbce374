"""The public API from ``calcgraph`` itself: README's example runs as shown, and each call does
what the CLI does."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

import calcgraph
from calcgraph.compiler.errors import InputError
from calcgraph.compiler.evaluate import model_arrays

ROOT = Path(__file__).resolve().parent.parent


def test_readme_example_runs(tmp_path, monkeypatch, capsys):
    """The ``python`` block of README's "The library", run in a directory of its own (with the
    example mechanism where the block looks for it), does what its comments say."""
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    section = readme[readme.index("## The library"):readme.index("## Model forms")]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    assert len(code.strip().splitlines()) <= 12
    (tmp_path / "examples").mkdir()
    (tmp_path / "examples" / "paper_6dof.toml").write_bytes((ROOT / "examples" / "paper_6dof.toml").read_bytes())
    monkeypatch.chdir(tmp_path)
    scope: dict = {}
    exec(compile(code, "README.md", "exec"), scope)
    out = capsys.readouterr().out
    assert "92      57    4    4" in out and "(6, 6) (6, 6, 6) (6,)" in out
    assert sorted(scope["files"]) == ["industrial_6dof.c", "industrial_6dof.h", "industrial_6dof.py"]
    assert (tmp_path / "paper.db").is_file()
    again, model = scope["again"], scope["model"]
    q = np.array([0.1, -0.2, 0.3, 0.4, -0.5, 0.6])
    ref = model_arrays(model.graph, q[None])
    for k in ("H", "C", "hG"):
        np.testing.assert_allclose(scope["arrays"][k], ref[k][0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(calcgraph.evaluate(again, q)[k], ref[k][0], rtol=0, atol=1e-12)
    assert [s.name for s in again.report.stages] == [s.name for s in model.report.stages] + ["loaded"]
    assert str(again.pipeline) == str(model.pipeline) and again.form == model.form == "closed"


def test_api_calls(paper_path, tmp_path):
    model = calcgraph.build(calcgraph.load(paper_path), "zero-one")
    Q = np.random.default_rng(4).uniform(-3, 3, (5, 6))
    batch = calcgraph.evaluate(model, Q)
    assert batch["H"].shape == (5, 6, 6) and batch["C"].shape == (5, 6, 6, 6)
    single = calcgraph.evaluate(model.graph, Q[2])
    np.testing.assert_array_equal(single["hG"], batch["hG"][2])
    with pytest.raises(InputError, match="the model has 6 coordinates"):
        calcgraph.evaluate(model, [0.1] * 5)
    paths = calcgraph.emit(model, "text", tmp_path)
    assert [p.name for p in paths] == ["industrial_6dof.txt"]
    with pytest.raises(InputError, match="unknown target 'fortran'"):
        calcgraph.emit(model, "fortran")
    assert calcgraph.report(model, "json").startswith("{") and "zero-one" in calcgraph.report(model)
    with pytest.raises(InputError, match="a stored model is a .db file"):
        calcgraph.open(paper_path)
    (tmp_path / "link.db").symlink_to(tmp_path / "elsewhere.db")
    with pytest.raises(InputError, match="symbolic link"):
        calcgraph.save(model, tmp_path / "link.db")
    assert not (tmp_path / "elsewhere.db").exists()
    assert "open" not in calcgraph.__all__  # a star import does not hide the builtin open
