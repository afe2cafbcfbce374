"""The NumPy target's own sine and cosine (``_sincos``, the C target's table-and-Taylor method in
array operations) and the model through it, including configurations whose angles take its
np.sin/np.cos fallback."""

from __future__ import annotations

import numpy as np
import pytest

from calcgraph.backends.numpy_batch import emit_numpy
from calcgraph.api import build
from calcgraph.compiler.counting import count
from calcgraph.compiler.evaluate import model_arrays
from calcgraph.compiler.loading import load_mechanism
from conftest import ROOT
from mechanisms import random_mechanism
from test_backends import import_target


@pytest.fixture(scope="module")
def paper_batch(tmp_path_factory):
    graph = build(load_mechanism(ROOT / "examples" / "paper_6dof.toml"), "zero-one").graph
    return graph, import_target(emit_numpy(graph, chunk=64), tmp_path_factory.mktemp("nb"))


def test_sincos_agrees_with_numpy(paper_batch):
    _, nb = paper_batch
    rng = np.random.default_rng(7)
    x = np.concatenate([rng.uniform(-1e5, 1e5, 200_000), rng.uniform(-7, 7, 200_000),
                        np.arange(-64, 65) * (np.pi / 32), [0.0, -0.0, 99999.99, -99999.99]])
    s, c = nb._sincos(x)
    assert np.abs(s - np.sin(x)).max() <= 2.3e-16
    assert np.abs(c - np.cos(x)).max() <= 2.3e-16


def test_sincos_falls_back_beyond_its_range(paper_batch):
    _, nb = paper_batch
    x = np.array([0.25, 1e5, -2.5e5, 1e12, 3.0, np.inf, -np.inf, np.nan])
    with np.errstate(invalid="ignore"):
        s, c = nb._sincos(x)
        want_s, want_c = np.sin(x), np.cos(x)
    np.testing.assert_array_equal(np.isnan(s), np.isnan(want_s))
    ok = ~np.isnan(want_s)
    assert np.abs(s[ok] - want_s[ok]).max() <= 2.3e-16 and np.abs(c[ok] - want_c[ok]).max() <= 2.3e-16
    np.testing.assert_array_equal(x[:5], [0.25, 1e5, -2.5e5, 1e12, 3.0])  # the input is untouched


def test_model_uses_one_sincos_per_angle(paper_batch):
    graph, nb = paper_batch
    import inspect

    text = inspect.getsource(nb.model)
    assert "np.sin(" not in text and "np.cos(" not in text
    cost = count(graph)
    assert cost.sin == cost.cos == 6  # every angle's sine and cosine: one _sincos each
    assert text.count("_sincos(") == 6


@pytest.mark.parametrize("mech", [random_mechanism(5, 5, tree=True, prismatic=0.3, rotated=True)],
                         ids=["random-tree"])
def test_model_matches_the_evaluator_near_and_far(mech, tmp_path):
    """Blocks that mix ordinary angles with angles beyond 1e5 (the fallback) in the same rows."""
    graph = build(mech, "zero-one").graph
    nb = import_target(emit_numpy(graph, chunk=4), tmp_path)
    rng = np.random.default_rng(3)
    Q = rng.uniform(-np.pi, np.pi, (11, mech.n))
    Q[2, 0] = 2.5e5
    Q[7, :] = -1.5e5
    ref = model_arrays(graph, Q)
    H, C, hG = nb.model(Q)
    for k, got in (("H", H), ("C", C), ("hG", hG)):
        scale = max(1.0, np.abs(ref[k]).max())
        assert np.abs(got - ref[k]).max() <= 1e-10 * scale, k


def test_model_takes_any_layout_of_Q(paper_batch):
    """Q is read in place: a strided view, Fortran order or a list of lists give the same result."""
    graph, nb = paper_batch
    rng = np.random.default_rng(11)
    wide = rng.uniform(-np.pi, np.pi, (130, 12))
    Q = np.ascontiguousarray(wide[:, ::2])
    want = nb.model(Q)
    for variant in (wide[:, ::2], np.asfortranarray(Q), Q.tolist()):
        for a, b in zip(nb.model(variant), want):
            np.testing.assert_array_equal(a, b)
    ref = model_arrays(graph, Q)
    assert np.abs(want[0] - ref["H"]).max() <= 1e-10 * max(1.0, np.abs(ref["H"]).max())
