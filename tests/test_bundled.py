"""The bundled examples (issue 26, "a wheel ships no examples"): package data of the wheel, found
by name where no such file is, so that README's main job runs from an installed wheel as from a
clone (``.ci/run`` runs it from a directory outside the repository)."""

from __future__ import annotations

import tomllib
from pathlib import Path

import calcgraph
from calcgraph.bundled import examples, find, folder
from calcgraph.cli import main

ROOT = Path(__file__).resolve().parent.parent


def test_the_examples_are_package_data():
    """Every example file (mechanisms, URDFs with their licence, studies) is matched by the wheel's
    package-data patterns, and what a bundled study names is bundled too."""
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert config["package-dir"]["calcgraph.examples"] == "examples"
    assert "calcgraph.examples" in config["packages"]
    patterns = config["package-data"]["calcgraph.examples"]
    shipped = {p for pattern in patterns for p in (ROOT / "examples").glob(pattern)}
    wanted = {p for p in (ROOT / "examples").rglob("*") if p.is_file() and p.suffix in (".toml", ".urdf")}
    assert wanted <= shipped and (ROOT / "examples" / "robots" / "LICENSE-example-robot-data") in shipped
    for kind, path in examples().values():
        if kind == "study":
            for table in tomllib.loads(path.read_text())["mechanism"]:
                if "path" in table:
                    assert (path.parent / table["path"]).resolve() in {p.resolve() for p in shipped}


def test_the_examples_by_name(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["examples"]) == 0
    listed = capsys.readouterr().out.split()
    assert {"paper_6dof", "locomotion_8dof", "ur5", "solo12", "orderings"} <= set(listed)
    assert folder() == Path(calcgraph.__file__).resolve().parent.parent / "examples" or folder().is_dir()
    assert main(["build", "paper_6dof", "--pipeline", "paper"]) == 0
    assert "\nmonomials                   92      57    4    4" in capsys.readouterr().out
    assert calcgraph.load("ur5").name == calcgraph.load(folder() / "robots" / "ur5.urdf").name
    assert find("ur5.urdf") == find("ur5") == folder() / "robots" / "ur5.urdf"
    assert find("orderings", "study") == folder() / "studies" / "orderings.toml"
    assert find("orderings") == "orderings" and find("ur5", "study") == "ur5"  # each of its own kind
    assert find("ur5.toml") == "ur5.toml" and find("./ur5") == "./ur5"  # a path, or another suffix, is a path


def test_a_file_in_the_working_directory_comes_first(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "paper_6dof").write_text("not a mechanism [\n")
    assert main(["build", "paper_6dof"]) == 2
    assert "paper_6dof: not valid TOML" in capsys.readouterr().err
    assert main(["build", "no_such_robot"]) == 2
    assert "no_such_robot: no such file" in capsys.readouterr().err
