"""URDF import: the fixtures agree with Pinocchio's own URDF parser, convert round-trips, and every
kind of bad URDF is a clear error (exit status 2) naming its element."""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from calcgraph.api import build
from calcgraph.cli import main
from calcgraph.convert import convert_text
from calcgraph.compiler.errors import InputError
from calcgraph.compiler.evaluate import model_arrays
from calcgraph.compiler.mechanism import BASE, JointType
from calcgraph.compiler.loading import load_mechanism
from calcgraph.compiler.numbers import IDENTITY
from calcgraph.compiler.urdf import MassPart, combine, load_urdf, rational_unit, read_urdf
from reference import PinocchioUrdf, assert_matches_pinocchio_urdf

FIXTURES = Path(__file__).resolve().parent / "fixtures"
ROBOTS = ["ur5.urdf", "panda_arm.urdf", "solo12.urdf"]


@pytest.mark.parametrize("robot", ROBOTS)
def test_fixture_matches_pinocchio(robot):
    path = FIXTURES / robot
    result = build(path, "zero-one")
    assert_matches_pinocchio_urdf(path, result.graph, result.mechanism)


@pytest.mark.parametrize("robot", ROBOTS)
def test_joints_are_numbered_as_pinocchio_numbers_them(robot):
    mech = load_urdf(FIXTURES / robot)
    assert [j.name for j in mech.joints] == PinocchioUrdf(FIXTURES / robot, mech.gravity).names


def test_fixture_shapes():
    ur5, panda, solo = (read_urdf(FIXTURES / r) for r in ROBOTS)
    assert ur5.mechanism.n == 6 and panda.mechanism.n == 7 and solo.mechanism.n == 12
    assert ur5.root == "world" and panda.root == "panda_link0" and solo.root == "base_link"
    # UR5: rotated joint origins (quarter turns, exact), the transmissions' <joint>s ignored
    lift = ur5.mechanism.joints[1]
    assert lift.rotation == ((0, 0, 1), (0, 1, 0), (-1, 0, 0))
    assert ur5.merged[5] == ("wrist_3_link", "ee_link", "tool0")
    # Panda: the hand (mass 0.73, turned by -pi/4 on a fixed joint) is merged into link 7
    assert panda.mechanism.joints[6].mass == Fraction("0.735522") + Fraction("0.73")
    assert panda.merged[6] == ("panda_link7", "panda_link8", "panda_hand", "panda_hand_tcp")
    # Solo 12: four legs on the base, the feet merged into the lower legs
    assert [j.parent for j in solo.mechanism.joints] == [BASE, 0, 1, BASE, 3, 4, BASE, 6, 7, BASE, 9, 10]
    assert solo.mechanism.joints[2].mass == Fraction("0.03070001") + Fraction("0.00693606")


# --------------------------------------------------------------------------------------------
# the conventions, on a small robot that has every feature


FEATURES = """<?xml version="1.0"?>
<robot name="features">
  <link name="root">
    <inertial><mass value="3"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
  </link>
  <joint name="zz_first" type="revolute">
    <parent link="root"/><child link="a"/>
    <origin xyz="0.1 -0.2 0.3" rpy="0.3 -0.2 0.5"/>
    <axis xyz="0 1 0"/>
    <limit effort="1" velocity="1" lower="-3" upper="3"/>
  </joint>
  <link name="a">
    <inertial>
      <origin xyz="0.05 0.02 -0.1" rpy="0.1 0.7 -0.4"/>
      <mass value="1.5"/>
      <inertia ixx="0.02" ixy="0.001" ixz="-0.002" iyy="0.03" iyz="0.0015" izz="0.025"/>
    </inertial>
  </link>
  <joint name="mm_plate" type="fixed">
    <parent link="a"/><child link="a_plate"/>
    <origin xyz="0 0.15 0.05" rpy="0 0 0.7"/>
  </joint>
  <link name="a_plate">
    <inertial>
      <origin xyz="0.01 0 0.02" rpy="0.2 0 0"/>
      <mass value="0.4"/>
      <inertia ixx="0.004" ixy="0" ixz="0" iyy="0.005" iyz="0" izz="0.006"/>
    </inertial>
  </link>
  <joint name="bb" type="revolute">
    <parent link="a_plate"/><child link="b"/>
    <origin xyz="0.2 0 0" rpy="1.5707963267948966 0 0.3"/>
    <axis xyz="0.57735026919 0.57735026919 0.57735026919"/>
    <limit effort="1" velocity="1" lower="-3" upper="3"/>
  </joint>
  <link name="b">
    <inertial>
      <origin xyz="0.1 0 0"/>
      <mass value="0.8"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.012" iyz="0" izz="0.009"/>
    </inertial>
  </link>
  <joint name="aa_cont" type="continuous">
    <parent link="root"/><child link="c"/>
    <origin xyz="-0.3 0 0.1"/>
    <axis xyz="0 0 -1"/>
  </joint>
  <link name="c">
    <inertial>
      <origin xyz="0 0.1 0"/>
      <mass value="2"/>
      <inertia ixx="0.05" ixy="0.002" ixz="0" iyy="0.04" iyz="0" izz="0.06"/>
    </inertial>
  </link>
  <joint name="dd" type="prismatic">
    <parent link="c"/><child link="d"/>
    <origin xyz="0 0.2 0" rpy="0 -1.5707963267948966 0"/>
    <axis xyz="0 0.6 0.8"/>
    <limit effort="1" velocity="1" lower="-1" upper="1"/>
  </joint>
  <link name="d">
    <inertial>
      <origin xyz="0.03 0 0.05"/>
      <mass value="0.7"/>
      <inertia ixx="0.003" ixy="0" ixz="0" iyy="0.004" iyz="0" izz="0.002"/>
    </inertial>
  </link>
  <joint name="ee" type="revolute">
    <parent link="b"/><child link="nomass"/>
    <origin xyz="0 0 0.1"/>
    <axis xyz="1 0 0"/>
    <limit effort="1" velocity="1" lower="-3" upper="3"/>
  </joint>
  <link name="nomass"/>
  <joint name="ff" type="revolute">
    <parent link="nomass"/><child link="tip"/>
    <origin xyz="0 0.1 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="1" velocity="1" lower="-3" upper="3"/>
  </joint>
  <link name="tip">
    <inertial>
      <mass value="0.3"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/>
    </inertial>
  </link>
  <transmission name="t1">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="zz_first"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <joint name="not_a_joint"/>
  </transmission>
</robot>
"""


@pytest.fixture()
def features(tmp_path) -> Path:
    p = tmp_path / "features.urdf"
    p.write_text(FEATURES)
    return p


def test_every_feature_matches_pinocchio(features):
    """Branching in non-alphabetical document order, a continuous joint (nq = 2 in Pinocchio), a
    prismatic joint, rotated inertial frames with full tensors, a rotated fixed joint between two
    movable ones, a nearly unit axis, a massless link and a transmission."""
    result = build(features, "zero-one")
    mech = result.mechanism
    assert [j.name for j in mech.joints] == ["aa_cont", "dd", "zz_first", "bb", "ee", "ff"]
    assert [j.name for j in mech.joints] == PinocchioUrdf(features, mech.gravity).names
    assert [j.type for j in mech.joints].count(JointType.PRISMATIC) == 1
    assert read_urdf(features).continuous == {"aa_cont"}
    assert_matches_pinocchio_urdf(features, result.graph, mech, samples=20)


def test_nearly_unit_axis_becomes_exactly_unit(features):
    axis = load_urdf(features).joints[3].axis
    assert sum(a * a for a in axis) == 1
    assert all(isinstance(a, Fraction) for a in axis)
    assert np.allclose([float(a) for a in axis], np.ones(3) / np.sqrt(3), atol=1e-15)
    assert rational_unit((0.0, 0.6, 0.8))[0] == 0  # exact zeros stay zero


def test_fixed_joint_merges_with_the_parallel_axis_shift(tmp_path):
    """Two point masses of 1 kg at x = ±0.5 (one on a fixed joint, turned a quarter) make one body
    at x = 0 with I = diag(0, 0.5, 0.5), exactly."""
    p = tmp_path / "split.urdf"
    point = '<inertial><origin xyz="{x} 0 0"/><mass value="1"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>'
    p.write_text(f"""<robot name="split">
      <link name="base"/>
      <joint name="j" type="revolute"><parent link="base"/><child link="l"/><axis xyz="0 0 1"/>
        <limit effort="1" velocity="1" lower="-1" upper="1"/></joint>
      <link name="l">{point.format(x="-0.5")}</link>
      <joint name="glue" type="fixed"><parent link="l"/><child link="l2"/>
        <origin xyz="0.5 0 0" rpy="0 0 1.5707963267948966"/></joint>
      <link name="l2">{point.format(x="0")}</link>
    </robot>""")
    (jt,) = load_urdf(p).joints
    h = Fraction(1, 2)
    assert jt.mass == 2 and jt.to_joint == (0, 0, 0)
    assert jt.inertia == ((0, 0, 0), (0, h, 0), (0, 0, h))


def test_combine_is_the_parallel_axis_theorem():
    a = MassPart(Fraction(2), (Fraction(1), Fraction(0), Fraction(0)), IDENTITY)
    b = MassPart(Fraction(2), (Fraction(-1), Fraction(0), Fraction(0)), IDENTITY)
    c = combine([a, b])
    assert c.mass == 4 and c.com == (0, 0, 0)
    assert c.inertia == ((2, 0, 0), (0, 6, 0), (0, 0, 6))
    assert combine([]).mass == 0


# --------------------------------------------------------------------------------------------
# convert


@pytest.mark.parametrize("robot", ROBOTS)
def test_convert_round_trips(robot, tmp_path):
    urdf = FIXTURES / robot
    out = tmp_path / "robot.toml"
    assert main(["convert", str(urdf), "-o", str(out)]) == 0
    assert [p.name for p in tmp_path.iterdir()] == ["robot.toml"]
    a, b = build(urdf, "zero-one"), build(out, "zero-one")
    if "40 significant digits" not in out.read_text():
        assert a.mechanism == b.mechanism  # every number exact
    assert [s.count for s in a.report.stages] == [s.count for s in b.report.stages]
    Q = np.random.default_rng(3).uniform(-np.pi, np.pi, size=(10, a.mechanism.n))
    x, y = model_arrays(a.graph, Q), model_arrays(b.graph, Q)
    for key in ("H", "C", "hG"):
        np.testing.assert_allclose(x[key], y[key], rtol=0, atol=1e-12)


def test_convert_says_where_it_is_not_exact():
    assert "40 significant digits" not in convert_text(FIXTURES / "ur5.urdf")  # massless merges
    # Solo: a foot merged into a lower leg moves the CoM to (m1 c1 + m2 c2) / (m1 + m2); Panda:
    # the hand is turned by -pi/4. Neither result terminates as a decimal.
    for robot in ("solo12.urdf", "panda_arm.urdf"):
        assert "numbers do not terminate as decimals" in convert_text(FIXTURES / robot)


def test_convert_composed_rotation(features, tmp_path):
    text = convert_text(features)
    assert "The rotations of bb are written as float rpy angles" in text
    out = tmp_path / "f.toml"
    out.write_text(text)
    a, b = load_mechanism(features), load_mechanism(out)
    np.testing.assert_allclose(np.array(b.joints[3].rotation, dtype=float),
                               np.array(a.joints[3].rotation, dtype=float), atol=1e-14)
    assert b.joints[1].rotation == a.joints[1].rotation  # a single quarter-turn rpy: exact


def test_convert_to_stdout(capsys):
    assert main(["convert", str(FIXTURES / "ur5.urdf")]) == 0
    out = capsys.readouterr().out
    assert out.count("[[joint]]") == 6 and 'rpy = [0.0, 1.57079632679, 0.0]' not in out
    assert "rpy = [0, 1.57079632679, 0]" in out


@pytest.mark.parametrize("output,message", [("no/such/dir/r.toml", "does not exist"),
                                            ("r.urdf", "another suffix")])
def test_convert_bad_output(tmp_path, capsys, output, message):
    assert main(["convert", str(FIXTURES / "ur5.urdf"), "-o", str(tmp_path / output)]) == 2
    assert message in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------------------------
# the CLI takes URDF wherever it takes a mechanism file


def test_cli_takes_urdf_wherever_it_takes_a_mechanism(capsys, tmp_path):
    path = FIXTURES / "ur5.urdf"
    assert main(["build", str(path)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("ur5: pipeline zero-one") and "formed" in out
    assert main(["eval", str(path), "--q", "0.1,0.2,0.3,0.4,0.5,0.6", "--json"]) == 0
    assert '"H"' in capsys.readouterr().out
    assert main(["print", str(path), "-o", str(tmp_path / "ur5.txt")]) == 0
    assert "\nH_1_1 = " in (tmp_path / "ur5.txt").read_text()
    (tmp_path / "code").mkdir()
    assert main(["emit", str(path), "--target", "python", "-o", str(tmp_path / "code")]) == 0
    assert list((tmp_path / "code").iterdir())


# --------------------------------------------------------------------------------------------
# bad URDFs


DEFAULT_LINKS = '<link name="base"/><link name="l1"/>'


def _robot(joints: str, links: str = DEFAULT_LINKS) -> str:
    return f'<?xml version="1.0"?><robot name="bad">{links}{joints}</robot>'


def _revolute(name="j1", parent="base", child="l1", extra="", origin=""):
    return (f'<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
            f'{origin}<axis xyz="0 0 1"/>{extra}</joint>')


BAD = [
    # (id, text, element the message names (None: a whole-file error), key, words in the message)
    ("not-xml", '<robot name="x"><link name="a"></robot>', None, None, "not valid XML"),
    ("not-a-robot", "<sdf/>", "<sdf>", None, "expected <robot>"),
    ("missing-parent-link", _revolute(parent="nowhere"), "joint 'j1' <parent>", "link",
     "parent link 'nowhere' is not defined"),
    ("missing-child-link", _revolute(child="nowhere"), "joint 'j1' <child>", "link", "is not defined"),
    ("two-parents", _revolute() + _revolute("j2", "l1", "l2") + _revolute("j3", "l2", "l1"),
     "joint 'j3' <child>", "link", "already the child"),
    ("cycle-without-root", _revolute("j1", "l1", "l2") + _revolute("j2", "l2", "l1"),
     "joint 'j1'", None, "form a cycle"),
    ("cycle-off-the-root", _revolute() + _revolute("j2", "l2", "l3") + _revolute("j3", "l3", "l2"),
     "joint 'j2'", None, "form a cycle"),
    ("unknown-joint-type", _revolute().replace('"revolute"', '"ball"'), "joint 'j1'", "type",
     "unknown joint type 'ball'"),
    ("malformed-number", _revolute(origin='<origin xyz="0 0 0.1.5"/>'), "joint 'j1' <origin>", "xyz",
     "malformed number '0.1.5'"),
    ("xacro-leftover", _revolute(origin='<origin rpy="0 ${pi/2} 0"/>'), "joint 'j1' <origin>", "rpy",
     "malformed number"),
    ("wrong-count", _revolute(origin='<origin xyz="0 0"/>'), "joint 'j1' <origin>", "xyz",
     "expected 3 numbers"),
    ("floating", _revolute().replace('"revolute"', '"floating"'), "joint 'j1'", "type",
     "a floating joint is not supported"),
    ("planar", _revolute().replace('"revolute"', '"planar"'), "joint 'j1'", "type",
     "planar joints are not supported"),
    ("zero-axis", _revolute().replace('xyz="0 0 1"', 'xyz="0 0 0"'), "joint 'j1' <axis>", "xyz",
     "must not be zero"),
    ("two-roots", _revolute(), "link 'l9'", None, "more than one root"),
    ("no-movable-joint", _revolute().replace('"revolute"', '"fixed"'), "<robot>", None,
     "no movable joint"),
    ("duplicate-joint", _revolute() + _revolute(child="l2"), "joint 'j1'", "name", "duplicate"),
    ("missing-type", _revolute().replace(' type="revolute"', ""), "joint 'j1'", "type", "missing"),
    ("negative-mass", _revolute(), "link 'l1' <inertial> <mass>", "value", "must not be negative"),
    ("inertia-number", _revolute(), "link 'l1' <inertial> <inertia>", "iyy", "malformed number"),
]
LINKS = {
    "two-parents": '<link name="base"/><link name="l1"/><link name="l2"/>',
    "cycle-without-root": '<link name="l1"/><link name="l2"/>',
    "cycle-off-the-root": '<link name="base"/><link name="l1"/><link name="l2"/><link name="l3"/>',
    "two-roots": '<link name="base"/><link name="l1"/><link name="l9"/>',
    "duplicate-joint": '<link name="base"/><link name="l1"/><link name="l2"/>',
    "negative-mass": '<link name="base"/><link name="l1"><inertial><mass value="-1"/>'
                     '<inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>',
    "inertia-number": '<link name="base"/><link name="l1"><inertial><mass value="1"/>'
                      '<inertia ixx="1" ixy="0" ixz="0" iyy="one" iyz="0" izz="1"/></inertial></link>',
}


@pytest.mark.parametrize("case", BAD, ids=[b[0] for b in BAD])
def test_bad_urdf_is_a_clear_error(tmp_path, capsys, case):
    name, joints, element, key, words = case
    p = tmp_path / "bad.urdf"
    whole_file = joints.startswith(("<robot", "<sdf"))
    p.write_text(joints if whole_file else _robot(joints, LINKS.get(name, DEFAULT_LINKS)))
    with pytest.raises(InputError) as info:
        load_urdf(p)
    assert info.value.element == element and info.value.key == key
    out = tmp_path / "out.toml"
    for argv in (["build", str(p)], ["convert", str(p), "-o", str(out)]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "Traceback" not in err
        assert str(p) in err and words in err
        if element:
            assert element in err
    assert list(tmp_path.iterdir()) == [p]


def test_missing_urdf_file(tmp_path, capsys):
    assert main(["build", str(tmp_path / "nope.urdf")]) == 2
    assert "no such file" in capsys.readouterr().err
