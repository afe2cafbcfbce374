"""Continuous joints (issue 26, item 9): Pinocchio gives one two coordinates (cos θ, sin θ),
calcgraph one angle; calcgraph.from_pinocchio_q / to_pinocchio_q and ``eval --pinocchio-q`` map
one to the other, checked on the Kinova and the PR2 of example-robot-data (and on a floating
base)."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pinocchio as pin
import pytest

import calcgraph
from calcgraph.cli import main
from calcgraph.compiler.errors import InputError, InputWarning
from calcgraph.compiler.evaluate import model_arrays
from calcgraph.compiler.forms import form_model
from calcgraph.compiler.loading import load_mechanism
from test_real_robots import FIXTURES, _installed

ROBOTS = {"kinova": "kinova_description/robots/kinova.urdf", "pr2": "pr2_description/urdf/pr2.urdf"}


def _load(path, base=None):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", InputWarning)
        return load_mechanism(path, base)


@pytest.mark.parametrize("robot", sorted(ROBOTS))
def test_pinocchio_configuration_of_continuous_joints(robot):
    path = _installed(ROBOTS[robot])
    mech = _load(path)
    model = pin.buildModelFromUrdf(str(path))
    data = model.createData()
    assert sum(jt.continuous for jt in mech.joints) == model.nq - model.nv > 0
    rng = np.random.default_rng(2)
    for _ in range(3):
        q_pin = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
        v, a = rng.normal(size=model.nv), rng.normal(size=model.nv)
        q = calcgraph.from_pinocchio_q(mech, q_pin)
        assert q.shape == (mech.nq,)
        np.testing.assert_allclose(calcgraph.to_pinocchio_q(mech, q), q_pin, atol=1e-12)
        tau = model_arrays(form_model(mech, "tau"), q[None], qd=v[None], qdd=a[None])["tau"][0]
        ref = pin.rnea(model, data, q_pin, v, a)
        assert np.max(np.abs(tau - ref)) <= 1e-9 * max(1.0, np.max(np.abs(ref)))


def test_eval_takes_pinocchio_q(capsys):
    path = _installed(ROBOTS["kinova"])
    mech = _load(path)
    model = pin.buildModelFromUrdf(str(path))
    q_pin = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
    text = ",".join(repr(float(x)) for x in q_pin)
    assert main(["eval", str(path), "--form", "gravity", "--pinocchio-q", f"--q={text}", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)["hG"]
    ref = pin.computeGeneralizedGravity(model, model.createData(), q_pin)
    np.testing.assert_allclose(out, ref, atol=1e-9)
    assert main(["eval", str(path), "--form", "gravity", "--pinocchio-q", "--q=" + ",".join(["0"] * mech.nq)]) == 2
    err = capsys.readouterr().err
    assert f"expected {model.nq} comma-separated numbers" in err and err.count("\n") == 1
    zero = ["1"] * model.nq
    j = next(model.joints[k].idx_q for k in range(1, model.njoints) if model.joints[k].nq == 2)
    zero[j] = zero[j + 1] = "0"
    assert main(["eval", str(path), "--form", "gravity", "--pinocchio-q", "--q=" + ",".join(zero)]) == 2
    assert "(cos θ, sin θ) = (0, 0) is no angle" in capsys.readouterr().err


def test_floating_base_and_fixed_robots_map_to_themselves():
    mech = _load(FIXTURES / "solo12.urdf", "floating")
    q = np.random.default_rng(0).normal(size=(4, mech.nq))
    np.testing.assert_array_equal(calcgraph.from_pinocchio_q(mech, q), q)
    with pytest.raises(InputError, match="has 19 entries, not 18"):
        calcgraph.from_pinocchio_q(mech, q[:, :18])


def test_continuous_survives_conversion(tmp_path):
    path = _installed(ROBOTS["kinova"])
    out = tmp_path / "kinova.toml"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", InputWarning)
        assert main(["convert", str(path), "-o", str(out)]) == 0
    assert 'type = "continuous"' in out.read_text()
    assert [jt.continuous for jt in load_mechanism(out).joints] == [jt.continuous for jt in _load(path).joints]
