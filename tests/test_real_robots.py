"""Real robot files that Pinocchio accepts are accepted too (issue 16): a ``<mimic>`` on a fixed
joint is ignored, a non-physical inertia is a warning naming the link (an error under
``--strict``), and an all-zero tensor with round-off in it is accepted. Each robot's model matches
``pinocchio.buildModelFromUrdf`` of the same file.

ANYmal B, ANYmal C and Romeo are fixtures (BSD, see fixtures/README.md). Talos and iCub are read
from example-robot-data where it is installed (their licences keep them out of the repository);
without it those cases are skipped, and the synthetic files below test the same features.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from calcgraph.api import build
from calcgraph.cli import main
from calcgraph.compiler.errors import InputError, InputWarning
from calcgraph.compiler.evaluate import model_arrays
from calcgraph.compiler.loading import load_mechanism
from calcgraph.compiler.urdf import load_urdf
from reference import PinocchioReference, PinocchioUrdf

FIXTURES = Path(__file__).resolve().parent / "fixtures"


def _example_robot_data() -> Path | None:
    """example-robot-data's robots folder, where the package installs it (cmeel's prefix)."""
    import sys

    for base in sys.path:
        p = Path(base) / "cmeel.prefix" / "share" / "example-robot-data" / "robots"
        if p.is_dir():
            return p
    return None


ERD = _example_robot_data()


def _installed(relative: str) -> Path:
    if ERD is None or not (ERD / relative).is_file():
        pytest.skip(f"example-robot-data's {relative} is not installed")
    return ERD / relative


# robot id -> (path getter, the links whose inertia is warned about)
ROBOTS = {
    "anymal_b": (lambda: FIXTURES / "anymal_b.urdf", set()),
    "anymal_c": (lambda: FIXTURES / "anymal_c.urdf", set()),
    "romeo_small": (lambda: FIXTURES / "romeo_small.urdf", {"RShoulderYawLink", "RElbowYawLink"}),
    "romeo": (lambda: _installed("romeo_description/urdf/romeo.urdf"), set()),
    "talos_left_arm": (lambda: _installed("talos_data/robots/talos_left_arm.urdf"), set()),
    "talos_reduced": (lambda: _installed("talos_data/robots/talos_reduced.urdf"), set()),
    "icub": (lambda: _installed("icub_description/robots/icub.urdf"), set()),
}


def _load(path: Path):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        mech = load_urdf(path)
    return mech, [w.message for w in caught if issubclass(w.category, InputWarning)]


@pytest.mark.parametrize("robot", sorted(ROBOTS))
def test_robot_is_read_as_pinocchio_reads_it(robot):
    """The mechanism read from the file (fixed joints merged, frames composed, joints numbered)
    has Pinocchio's H, h^G and inverse dynamics at random states: cheap, so at many of them."""
    get, warned = ROBOTS[robot]
    path = get()
    mech, messages = _load(path)
    inertia = [m for m in messages if "inertia is not physical" in str(m)]
    assert {m.element.split("'")[1] for m in inertia} == warned
    for m in inertia:
        assert "principal moments" in str(m)
    for m in messages:  # romeo.urdf also has mimic fingers and axes of length 0.9999998
        assert m in inertia or "normalised, as Pinocchio does" in str(m) or "mimic relation" in str(m)
    theirs = PinocchioUrdf(path, mech.gravity)
    ours = PinocchioReference(mech)
    names = [j.name for j in mech.joints]
    assert names == theirs.names
    v_index = [theirs.model.joints[theirs.model.getJointId(n)].idx_v for n in names]
    rng = np.random.default_rng(3)
    import pinocchio as pin

    for _ in range(20):
        q, qd, qdd = (rng.uniform(-2, 2, mech.n) for _ in range(3))
        qp = theirs.config(q, names)
        vp, ap = np.zeros(theirs.model.nv), np.zeros(theirs.model.nv)
        vp[v_index], ap[v_index] = qd, qdd
        tau = pin.rnea(theirs.model, theirs.data, qp, vp, ap)[v_index]
        np.testing.assert_allclose(ours.rnea(q, qd, qdd), tau, rtol=0, atol=1e-8)


@pytest.fixture(scope="module", params=sorted(ROBOTS))
def formed(request):
    path = ROBOTS[request.param][0]()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", InputWarning)
        return path, build(path, "zero-one")


def test_closed_form_matches_pinocchio(formed):
    """H, C and h^G of the formed model (zero-one) against Pinocchio's own URDF parser, at a few
    configurations (the large trees take seconds to form, not to check)."""
    path, result = formed
    mech = result.mechanism
    ref = PinocchioUrdf(path, mech.gravity)
    names = [j.name for j in mech.joints]
    Q = np.random.default_rng(11).uniform(-np.pi, np.pi, size=(3 if mech.n > 12 else 10, mech.n))
    arrays = model_arrays(result.graph, Q)
    for t, q in enumerate(Q):
        theirs = ref.arrays(q, names)
        for key in ("H", "C", "hG"):
            np.testing.assert_allclose(arrays[key][t], theirs[key], rtol=0, atol=1e-8,
                                       err_msg=f"{path.name}: {key}")


def test_strict_refuses_the_warned_robot(tmp_path, capsys):
    path = FIXTURES / "romeo_small.urdf"
    out = tmp_path / "romeo.toml"
    assert main(["convert", str(path), "-o", str(out)]) == 0
    err = capsys.readouterr().err
    assert err.count("calcgraph: warning:") == 2 and "RShoulderYawLink" in err and "Traceback" not in err
    assert out.exists()
    out.unlink()
    assert main(["convert", str(path), "-o", str(out), "--strict"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("calcgraph: error: ") and err.count("\n") == 1
    assert "link 'RShoulderYawLink'" in err and "0.00656531" in err
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------------------------
# the same features in small files


def _robot(links: str, joints: str) -> str:
    return f'<?xml version="1.0"?>\n<robot name="r">\n{links}\n{joints}\n</robot>\n'


def _link(name: str, inertia: str = 'ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"',
          mass: str = "1") -> str:
    return (f'<link name="{name}"><inertial><origin xyz="0 0 0.1"/><mass value="{mass}"/>'
            f'<inertia {inertia}/></inertial></link>')


def _joint(name: str, parent: str, child: str, kind: str = "revolute", extra: str = "") -> str:
    axis = '<axis xyz="0 1 0"/>' if kind != "fixed" else ""
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="0 0 0.2"/>{axis}{extra}</joint>')


def test_mimic_on_a_fixed_joint_is_ignored(tmp_path):
    p = tmp_path / "gripper.urdf"
    p.write_text(_robot(_link("base") + _link("l1") + _link("finger"),
                        _joint("j1", "base", "l1")
                        + _joint("f", "l1", "finger", "fixed", '<mimic joint="j1" multiplier="-1"/>')))
    mech = load_urdf(p)
    assert mech.n == 1 and mech.joints[0].mass == 2  # the finger is merged into l1
    p.write_text(p.read_text().replace('type="fixed"', 'type="revolute"').replace(
        '<mimic', '<axis xyz="1 0 0"/><mimic'))
    mech, messages = _load(p)  # on a movable joint: Pinocchio's default, a coordinate of its own
    assert mech.n == 2 and [m.element for m in messages] == ["joint 'f' <mimic>"]
    assert "mimic relation to joint 'j1' is ignored" in str(messages[0])
    with warnings.catch_warnings():
        warnings.simplefilter("error", InputWarning)  # what --strict does
        with pytest.raises(InputError) as info:
            load_urdf(p)
    assert info.value.element == "joint 'f' <mimic>"


def test_an_axis_is_normalised_as_pinocchio_does(tmp_path, capsys):
    """romeo.urdf writes axes of length 0.9999998; Pinocchio normalises them, and so does
    calcgraph, to an exactly unit rational axis, with a warning (exit 2 under --strict)."""
    import pinocchio as pin

    p = tmp_path / "axis.urdf"
    limits = '<limit lower="-1" upper="1" effort="1" velocity="1"/>'  # urdfdom wants them
    p.write_text(_robot(_link("base") + _link("l1") + _link("l2"),
                        _joint("j1", "base", "l1", extra=limits) + _joint("j2", "l1", "l2", extra=limits).replace(
                            'xyz="0 1 0"', 'xyz="0.121869 -0.992546 -4.37114e-08"')))
    mech, messages = _load(p)
    axis = mech.joints[1].axis
    assert sum(a * a for a in axis) == 1  # exactly
    assert [m.element for m in messages] == ["joint 'j2' <axis>"] and messages[0].key == "xyz"
    model = pin.buildModelFromUrdf(str(p))
    np.testing.assert_allclose([float(a) for a in axis],
                               model.joints[2].extract().axis, rtol=0, atol=1e-12)
    assert main(["build", str(p), "--strict"]) == 2
    assert "axis has length 0.999999807638" in capsys.readouterr().err


ZERO_TENSOR = 'ixx="0" ixy="0" ixz="2.40741e-35" iyy="0" iyz="0" izz="0"'  # iCub's head
BAD_TENSOR = 'ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.5"'


def test_an_all_zero_tensor_with_round_off_is_accepted(tmp_path):
    p = tmp_path / "zero.urdf"
    p.write_text(_robot(_link("base") + _link("head", ZERO_TENSOR), _joint("j1", "base", "head")))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        mech = load_urdf(p)
    assert mech.joints[0].inertia[0][2] > 0


def test_a_non_physical_inertia_is_a_warning_and_strict_an_error(tmp_path, capsys):
    p = tmp_path / "bad.urdf"
    p.write_text(_robot(_link("base") + _link("l1", BAD_TENSOR), _joint("j1", "base", "l1")))
    with pytest.warns(InputWarning) as record:
        load_urdf(p)
    (w,) = record
    assert w.message.element == "link 'l1' <inertial> <inertia>"
    assert "0.1, 0.1, 0.5 break the triangle inequality" in str(w.message)
    assert main(["build", str(p)]) == 0
    captured = capsys.readouterr()
    assert captured.err.count("\n") == 1 and captured.err.startswith("calcgraph: warning: ")
    assert "zero-one" in captured.out  # the build went on
    for command in (["build"], ["eval", "--q", "0"], ["print"]):
        assert main([*command[:1], str(p), *command[1:], "--strict"]) == 2
        err = capsys.readouterr().err
        assert err.startswith("calcgraph: error: ") and "link 'l1'" in err and "Traceback" not in err


def test_the_root_links_inertia_is_not_checked(tmp_path):
    """ANYmal B's placeholder on the fixed root link cannot affect the model: no warning."""
    p = tmp_path / "root.urdf"
    p.write_text(_robot(_link("base", BAD_TENSOR) + _link("plate", BAD_TENSOR) + _link("l1"),
                        _joint("fix", "base", "plate", "fixed") + _joint("j1", "plate", "l1")))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load_urdf(p)


TABLE_ONE_LINK_1 = ("inertia = [0.1, 0.1, 0.2]", "inertia = [0.0, 0.0, 0.2]")


def test_table_one_link_1_is_accepted_with_a_warning_and_gives_the_same_model(tmp_path, paper_path, capsys):
    """Table I's link 1 moments (0, 0, 0.2) break J1 + J2 >= J3: a warning, and since link 1 only
    turns about z, the model is exactly that of examples/paper_6dof.toml's (0.1, 0.1, 0.2)."""
    from calcgraph.backends.text import print_text

    text = paper_path.read_text()
    assert TABLE_ONE_LINK_1[0] in text
    table = tmp_path / "table_one.toml"
    table.write_text(text.replace(*TABLE_ONE_LINK_1, 1))
    with pytest.warns(InputWarning, match=r"joint 'q1': key 'inertia': .*0, 0, 0\.2 break"):
        mech = load_mechanism(table)
    example = build(paper_path, "zero-one")
    assert print_text(build(mech, "zero-one").graph) == print_text(example.graph)
    assert main(["build", str(table), "--strict"]) == 2
    assert "joint 'q1'" in capsys.readouterr().err


def test_a_tensor_of_zeros_is_accepted_in_toml(tmp_path, paper_path):
    table = tmp_path / "zeros.toml"
    table.write_text(paper_path.read_text().replace(TABLE_ONE_LINK_1[0], "inertia = [0, 0, 0]", 1))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load_mechanism(table)
