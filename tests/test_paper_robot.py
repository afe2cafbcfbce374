"""The paper's 6-DOF robot (section 4.1): fixed values, the Appendix, and the starting counts."""

import json

import numpy as np
import pytest

from calcgraph.cli import main
from calcgraph.compiler.evaluate import model_arrays
from calcgraph.compiler.forms import form_model
from calcgraph.compiler.loading import load_mechanism
from calcgraph.compiler.pipeline import PassManager, parse_pipeline
from appendix import appendix_outputs, table_i_coordinates


@pytest.fixture(scope="module")
def model(paper_path):
    g = form_model(load_mechanism(paper_path))
    PassManager(parse_pipeline("zero-one")).run(g)
    return g


def test_fixed_values_hold_at_any_q(model):
    Q = np.random.default_rng(1).uniform(-np.pi, np.pi, (200, 6))
    arr = model_arrays(model, Q)
    np.testing.assert_allclose(arr["H"][:, 4, 4], 0.197625, rtol=0, atol=1e-12)
    np.testing.assert_allclose(arr["H"][:, 5, 5], 0.002, rtol=0, atol=1e-12)
    np.testing.assert_allclose(arr["hG"][:, 0], 0.0, rtol=0, atol=1e-12)


def test_H_depends_neither_on_q1_nor_on_q6(model):
    rng = np.random.default_rng(2)
    Q = rng.uniform(-np.pi, np.pi, (50, 6))
    moved = Q.copy()
    moved[:, 0] = rng.uniform(-np.pi, np.pi, 50)
    moved[:, 5] = rng.uniform(-np.pi, np.pi, 50)
    np.testing.assert_allclose(model_arrays(model, Q)["H"], model_arrays(model, moved)["H"], atol=1e-12)


def test_agrees_with_the_appendix(model):
    """Through ERRATA.md's coordinate change, every surviving Appendix entry agrees to 1e-5."""
    rng = np.random.default_rng(3)
    checked = 0
    for _ in range(30):
        qa = rng.uniform(-np.pi, np.pi, 6)
        arr = model_arrays(model, table_i_coordinates(qa))
        entries = appendix_outputs(qa)
        for (kind, idx), value in entries.items():
            sign = -1.0 if sum(1 for i in idx if i == 1) % 2 else 1.0
            ours = arr[kind][0][tuple(i - 1 for i in idx)]
            assert ours == pytest.approx(sign * value, abs=1e-5), (kind, idx)
        checked = len(entries)
    # 85 entries survive the scan (ERRATA.md); the five that need lost lines are left out
    assert checked >= 85


def test_build_prints_the_starting_counts(paper_path, capsys):
    assert main(["build", str(paper_path), "--report", "json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["mechanism"] == "industrial-6dof"
    assert doc["pipeline"] == "zero-one"
    names = [s["name"] for s in doc["stages"]]
    assert names == ["formed", "zero-one"]
    formed, final = doc["stages"]
    assert set(final) == {"name", "mult", "add", "sin", "cos", "seconds"}
    assert 0 < final["mult"] < formed["mult"] and 0 < final["add"] < formed["add"]
    assert final["sin"] == final["cos"] == 6
