"""calcgraph as one installed package: named pipelines before files, the core parsing any
pipeline by itself, a user's own ``backends`` package beside it, deep nesting refused, and
pytest's summary line (issue 12, "Packaging")."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from calcgraph.api import resolve_pipeline
from calcgraph.cli import main
from calcgraph.compiler.errors import InputError
from calcgraph.compiler.pipeline import pipeline_text_from_toml

ROOT = Path(__file__).resolve().parent.parent


def test_a_file_named_like_a_spec_is_not_a_pipeline_file(tmp_path, monkeypatch):
    """A file ``cse`` (or ``paper``) in the working directory: the spec ``cse`` is the pass and
    ``paper`` the named pipeline; only a path or a .toml name reads a file."""
    monkeypatch.chdir(tmp_path)
    for name in ("cse", "paper", "zero-one,cse"):
        (tmp_path / name).write_text("not a pipeline\n")
    assert str(resolve_pipeline("cse")) == "cse"
    assert str(resolve_pipeline("zero-one,cse")) == "zero-one,cse"
    assert str(resolve_pipeline("paper")).startswith("zero-one,select")
    with pytest.raises(InputError, match="not valid TOML|missing key"):
        resolve_pipeline("./cse")
    (tmp_path / "mine.toml").write_text('pipeline = "zero-one,trig"\n')
    assert str(resolve_pipeline("mine.toml")) == "zero-one,trig"


def _python(code: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], cwd=cwd, capture_output=True, text=True, timeout=300)


def test_the_core_parses_any_pipeline_without_importing_the_passes(tmp_path):
    """``parse_pipeline("cse")`` in a fresh interpreter that imported only the core: the passes
    come from the entry point, not from an import someone else made first."""
    r = _python("import sys\nfrom calcgraph.compiler.pipeline import parse_pipeline\n"
                "assert 'calcgraph.passes' not in sys.modules\n"
                "print(parse_pipeline('zero-one,cse,monomials{effort=high}'))\n", tmp_path)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "zero-one,cse,monomials{effort=high}"


def test_a_backends_package_in_the_working_directory_does_not_break_calcgraph(tmp_path):
    """A user's own packages called backends, compiler and passes in the working directory (first
    on sys.path with ``python -m``) are not calcgraph's: emit still works."""
    for pkg in ("backends", "compiler", "passes"):
        (tmp_path / pkg).mkdir()
        (tmp_path / pkg / "__init__.py").write_text("raise ImportError('the user package')\n")
    (tmp_path / "out").mkdir()
    r = subprocess.run([sys.executable, "-m", "calcgraph", "emit", str(ROOT / "examples" / "paper_6dof.toml"), "--form", "closed",
                        "--pipeline", "zero-one", "--target", "c", "-o", "out"],
                       cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["industrial_6dof.c", "industrial_6dof.h"]


def test_deeply_nested_pipeline_files_exit_2(tmp_path, paper_path, capsys):
    """TOML arrays nested 500 deep in a pipeline file: exit 2 naming the file, no RecursionError."""
    deep = tmp_path / "deep.toml"
    deep.write_text("x = " + "[" * 600 + "]" * 600 + "\n")
    assert main(["build", str(paper_path), "--pipeline", str(deep)]) == 2
    err = capsys.readouterr().err
    assert str(deep) in err and "nested too deeply" in err and "Traceback" not in err
    with pytest.raises(InputError, match="nested too deeply"):
        pipeline_text_from_toml("[[pass]]\nname = 'cse'\nx = " + "[" * 600 + "]" * 600 + "\n", "p.toml")


def test_pytest_q_prints_its_summary(tmp_path):
    """README's ``python -m pytest -q`` with the project's configuration ends with "N passed"
    (an addopts -q once made it -qq, which prints no summary)."""
    (tmp_path / "test_one.py").write_text("def test_one():\n    assert True\n")
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-c",
                        str(ROOT / "pyproject.toml"), "--rootdir", str(tmp_path), str(tmp_path / "test_one.py")],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.strip().splitlines()[-1].startswith("1 passed")
