"""benches/bench_constrained.py's own files, without compiling or timing: Pinocchio's model and
constraints as constrained_impl.cpp reads them, the states, and the adapter of calcgraph's C."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benches"))

import bench_constrained as bc  # noqa: E402
from calcgraph.compiler.loading import load_mechanism  # noqa: E402
from constraints import ConstraintReference  # noqa: E402


def test_model_file_has_the_joints_and_a_contact_per_closure(tmp_path):
    mech = load_mechanism(*bc.ROBOTS["solo12"])
    ref = ConstraintReference(mech)
    bc.write_model(ref, tmp_path / "m.txt")
    lines = [x.split() for x in (tmp_path / "m.txt").read_text().splitlines() if not x.startswith("#")]
    assert lines[0][0] == "gravity"
    joints = [x for x in lines[1:] if x[0] != "contact3d"]
    assert [x[1] for x in joints] == ["FF"] + ["RU"] * 12 and all(len(x) == 2 + 3 + 9 + 3 + 1 + 3 + 9 for x in joints)
    contacts = [x for x in lines if x[0] == "contact3d"]
    assert len(contacts) == 4 and all(len(x) == 1 + 2 * 13 and x[14] == "0" for x in contacts)  # on the universe


def test_states_keep_the_closures(tmp_path):
    mech = load_mechanism(*bc.ROBOTS["delta"])
    ref = ConstraintReference(mech)
    bc.write_states(mech, ref, tmp_path / "s.bin")
    raw = (tmp_path / "s.bin").read_bytes()
    count, nq, nv = np.frombuffer(raw[:12], dtype=np.int32)
    x = np.frombuffer(raw[12:], dtype=np.float64).reshape(count, nq + 2 * nv)
    assert count == bc.STATES and (nq, nv) == (mech.nq, mech.nv)
    for t in range(0, count, 17):
        assert np.abs(ref.jacobian(x[t, :nq]) @ x[t, nq:nq + nv]).max() < 1e-10


def test_adapter_calls_the_function_with_both_arrays(tmp_path):
    header = tmp_path / "delta_robot.h"
    text = bc.calcgraph_adapter(header, 12)
    assert "delta_robot_fd_constrained(q, qd, tau, out, out + 12);" in text
    assert '{"fdc", "calcgraph", "delta_robot_fd_constrained", cg}' in text
