"""What README.md shows a newcomer works as shown: the C example compiles with its compile line
and prints the model's numbers."""

from __future__ import annotations

import re
import shlex
import subprocess
from pathlib import Path

import numpy as np
import pytest

from builds import built
from calcgraph.cli import main
from calcgraph.compiler.evaluate import model_arrays

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text(encoding="utf-8")


def blocks(language: str) -> list[str]:
    return re.findall(rf"^```{language}\n(.*?)^```$", README, re.S | re.M)


def test_c_example_compiles_and_prints_the_model(tmp_path, capsys):
    """The ``main.c`` of README's "Generated code", emitted, compiled and run with README's own
    commands (from the repository's root, as README says), prints H_11, C^1_12, h^G_2 and P_2 of
    the paper robot as the evaluator computes them."""
    program = next(b for b in blocks("c") if "int main" in b)
    commands = next(b for b in blocks("sh") if "main.c" in b).strip().splitlines()
    emit, gcc, run = commands
    assert emit.startswith("calcgraph emit ") and gcc.startswith("gcc ") and "-lm" in gcc and run == "./main"
    (tmp_path / "main.c").write_text(program)
    (tmp_path / "out").mkdir()
    argv = shlex.split(emit)[1:]
    argv[1] = str(ROOT / argv[1])  # the mechanism, relative to the repository
    argv[-1] = str(tmp_path / argv[-1])
    assert main(argv) == 0
    capsys.readouterr()
    r = subprocess.run(shlex.split(gcc), cwd=tmp_path, capture_output=True, text=True)
    assert r.returncode == 0 and not r.stderr, r.stderr
    out = subprocess.run(["./main"], cwd=tmp_path, capture_output=True, text=True, check=True).stdout
    got = dict(re.findall(r"(\S+) = (-?\d+\.\d+)", out))
    q = np.array([[0.1, -0.2, 0.3, 0.4, -0.5, 0.6]])
    assert re.search(r"q\[n\] = \{0\.1, -0\.2, 0\.3, 0\.4, -0\.5, 0\.6\}", program)
    ref = model_arrays(built("examples/paper_6dof.toml", "paper").graph, q)
    qd = np.full(6, 0.5)
    tau = np.einsum("ikl,k,l->i", ref["C"][0], qd, qd) + ref["hG"][0]
    expected = {"H_11": ref["H"][0, 0, 0], "C^1_12": ref["C"][0, 0, 0, 1], "hG_2": ref["hG"][0, 1],
                "tau_2": tau[1]}
    assert set(got) == set(expected)
    for k, v in expected.items():
        assert float(got[k]) == pytest.approx(v, abs=1e-6), k
