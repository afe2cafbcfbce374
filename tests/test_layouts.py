"""``emit --layout`` (issue 27): the packed and sparse layouts write what the dense one writes, once
scattered by the helpers NAME.h declares; the sparse layout stores no constant entry, and its
header lists them with their values. And ``emit`` without ``--form``: every function from the
candidate that gives it cheapest, the choice in the header."""

from __future__ import annotations

import ctypes
import re
from pathlib import Path

import numpy as np
import pytest

from calcgraph.api import build
from calcgraph.backends.c import emit_c_plan
from calcgraph.cli import main
from calcgraph.choice import Candidate, choose, describe
from calcgraph.targets import plan
from test_backends import compile_c

pytestmark = pytest.mark.filterwarnings("ignore")


def _p(a: np.ndarray):
    return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))


@pytest.fixture(scope="module")
def graphs(paper_path):
    return [build(paper_path, "zero-one,cse", form="closed").graph,
            build(paper_path, form="inertia").graph, build(paper_path, form="tau").graph]


@pytest.mark.parametrize("layout", ["packed", "sparse"])
def test_layouts_scatter_to_the_dense_arrays(graphs, layout, tmp_path):
    steps = plan(graphs, ["model", "inertia", "tau"])
    dense = compile_c(emit_c_plan(steps, "lay"), tmp_path / "dense")
    files = emit_c_plan(steps, "lay", layout=layout)
    other = compile_c(files, tmp_path / layout)
    header = files["lay.h"]
    n = 6
    rng = np.random.default_rng(4)
    sizes = {"H": n * n, "C": n ** 3, "hG": n}
    for _ in range(3):
        q, qd, qdd = (rng.uniform(-2, 2, n) for _ in range(3))
        want = {a: np.zeros(m) for a, m in sizes.items()}
        dense.lay_model(_p(q), _p(want["H"]), _p(want["C"]), _p(want["hG"]))
        got = {}
        for a in sizes:
            nnz = int(re.search(rf"#define LAY_MODEL_{a.upper()}_NNZ (\d+)", header).group(1))
            got[a] = np.full(max(nnz, 1), np.nan)
        other.lay_model(_p(q), _p(got["H"]), _p(got["C"]), _p(got["hG"]))
        for a, m in sizes.items():
            full = np.full(m, np.nan)
            getattr(other, f"lay_model_{a}_scatter")(_p(got[a]), _p(full))
            np.testing.assert_allclose(full, want[a], rtol=0, atol=1e-12, err_msg=f"{layout} {a}")
        h_dense, h_other = np.zeros(n * n), np.full(n * n, np.nan)
        dense.lay_inertia(_p(q), _p(h_dense))
        other.lay_inertia(_p(q), _p(h_other))
        full = np.full(n * n, np.nan)
        other.lay_inertia_H_scatter(_p(h_other), _p(full))
        np.testing.assert_allclose(full, h_dense, rtol=0, atol=1e-12)
    nnz_c = int(re.search(r"#define LAY_MODEL_C_NNZ (\d+)", header).group(1))
    assert nnz_c <= n * n * (n + 1) // 2  # one of each pair C^i_kl = C^i_lk
    if layout == "sparse":  # the paper robot's H_5_5 = 0.197625 and H_6_6 = 0.002 are constants
        assert "#define LAY_MODEL_H_NCONST" in header and "0.197625" in header and "0.002" in header
        assert "0.197625" not in files["lay.c"].split("void lay_model(")[1].split("\n}")[0]


def test_choice_takes_each_function_from_the_cheapest_candidate(paper_path):
    closed = build(paper_path, "zero-one,cse", form="closed").graph
    best = build(paper_path, "best", form="closed").graph
    tau = build(paper_path, form="tau").graph
    cands = [Candidate("closed", "zero-one,cse", closed, 0.1), Candidate("closed", "best", best, 1.0),
             Candidate("tau", "recursive", tau, 0.1), Candidate("closed-links", "scale", None, 0.0, "stopped")]
    steps, costs = choose(cands)
    chosen = {f: g for g, f in steps}
    assert chosen["model"] is best and chosen["tau"] is tau
    assert [label for label, _ in costs["model"]] == ["closed (best)", "closed (zero-one,cse)"]
    describe(steps, cands, costs)
    header = emit_c_plan(steps, "ch")["ch.h"]
    assert "(chosen: closed (best); the others: closed (zero-one,cse) " in header
    assert "not a candidate: closed-links (scale): stopped" in header


def test_emit_without_form_chooses(paper_path, tmp_path, capsys):
    assert main(["emit", str(paper_path), "--quick", "--target", "c", "-o", str(tmp_path)]) == 0
    header = (tmp_path / "industrial_6dof.h").read_text()
    for f in ("model", "tau", "inertia", "gravity", "coriolis", "fd", "minv"):
        assert f"void industrial_6dof_{f}(" in header
    assert "closed (auto)" not in header  # --quick: the recursive forms alone
    assert "(chosen: closed-links (recursive)" in header


def test_emit_without_form_solves_a_closed_chain_with_its_reactions(tmp_path):
    """A mechanism with loops: the forms of open trees only are no candidates, fd-constrained is,
    and its q'' and Sigma are emitted; the closed form still gives the model with B."""
    delta = Path(__file__).parent.parent / "examples" / "delta_robot.toml"
    assert main(["emit", str(delta), "--quick", "--quiet", "--target", "c", "-o", str(tmp_path)]) == 0
    header = (tmp_path / "delta_robot.h").read_text()
    assert "void delta_robot_fd_constrained(" in header and "void delta_robot_closure(" in header
    assert "minv" not in header and "closed-links" not in header and "fd-crba" not in header


@pytest.mark.parametrize("argv, message", [
    (["--quick", "--form", "tau"], "--quick: --quick chooses the forms by itself"),
    (["--budget", "soon"], "--budget: expected a duration such as 60s, 2m or 90"),
    (["--budget", "0s"], "--budget: expected a positive duration"),
    (["--form", "tau", "--budget", "10s"], "--budget: --budget is the time of the choice of forms"),
    (["--layout", "diagonal"], "invalid choice: 'diagonal'"),
])
def test_bad_emit_options(paper_path, tmp_path, capsys, argv, message):
    try:
        rc = main(["emit", str(paper_path), "--target", "c", "-o", str(tmp_path), *argv])
    except SystemExit as exc:
        rc = exc.code
    assert rc == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not list(tmp_path.iterdir())
