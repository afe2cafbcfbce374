"""Mechanism files: exact loading and a clear error for every kind of bad input."""

from fractions import Fraction

import pytest

from calcgraph.cli import main
from calcgraph.compiler.errors import InputError
from calcgraph.compiler.mechanism import BASE, JointType, mechanism_from_dict
from calcgraph.compiler.loading import load_mechanism

GOOD = """
name = "two"
gravity = [0.0, 0.0, -9.81]

[[joint]]
name = "a"
type = "revolute"
parent = "base"
axis = [0.0, 0.0, 1.0]
from_parent = [0.0, 0.0, 0.1]
to_joint = [0.0, 0.0, 0.4]
mass = 1.5
inertia = [0.1, 0.1, 0.2]

[[joint]]
name = "b"
axis = [0.6, 0.8, 0.0]
from_parent = [0.0, -0.4, 0.0]
to_joint = [0.0, 0.0, -0.4]
mass = 5.0
inertia = [[0.25, 0.01, 0.0], [0.01, 0.25, 0.0], [0.0, 0.0, 0.3]]
"""


def test_loads_exact_decimals(tmp_path):
    p = tmp_path / "m.toml"
    p.write_text(GOOD)
    m = load_mechanism(p)
    assert m.name == "two" and m.n == 2
    assert m.gravity[2] == Fraction("-9.81")
    a, b = m.joints
    assert a.parent == BASE and b.parent == 0  # default: the previous joint
    assert b.type is JointType.REVOLUTE  # default type
    assert b.axis == (Fraction(3, 5), Fraction(4, 5), 0)
    assert a.to_joint[2] == Fraction(2, 5) and isinstance(a.to_joint[2], Fraction)
    assert a.inertia[2][2] == Fraction(1, 5) and a.inertia[0][1] == 0
    assert b.inertia[0][1] == Fraction(1, 100)


def test_paper_example_is_table_one(paper_path):
    m = load_mechanism(paper_path)
    assert [j.axis for j in m.joints] == [(0, 0, 1), (1, 0, 0), (1, 0, 0), (1, 0, 0), (0, 0, 1), (0, 1, 0)]
    assert [j.mass for j in m.joints] == [0, 5, 5, 1, 1, 2]
    assert m.joints[3].to_joint == (0, Fraction("0.075"), 0)
    assert m.joints[5].inertia[1][1] == Fraction("0.002")


def _edit(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


BAD = [
    # (description, edit(old, new), the file, element and key the message must name)
    ("missing key", ('mass = 1.5\n', ''), "joint 'a'", "mass"),
    ("unknown key", ('mass = 1.5\n', 'mass = 1.5\ncolour = "red"\n'), "joint 'a'", "colour"),
    ("unknown top-level key", ('name = "two"\n', 'name = "two"\nunits = "SI"\n'), None, "units"),
    ("vector length", ('to_joint = [0.0, 0.0, 0.4]', 'to_joint = [0.0, 0.4]'), "joint 'a'", "to_joint"),
    ("not a vector", ('from_parent = [0.0, 0.0, 0.1]', 'from_parent = "up"'), "joint 'a'", "from_parent"),
    ("not a number", ('mass = 5.0', 'mass = [5.0]'), "joint 'b'", "mass"),
    ("not an identifier", ('mass = 5.0', 'mass = "5 kg"'), "joint 'b'", "mass"),
    ("non-unit axis", ('axis = [0.6, 0.8, 0.0]', 'axis = [0.6, 0.7, 0.0]'), "joint 'b'", "axis"),
    ("negative mass", ('mass = 5.0', 'mass = -5.0'), "joint 'b'", "mass"),
    ("not symmetric", ('[0.01, 0.25, 0.0]', '[0.02, 0.25, 0.0]'), "joint 'b'", "inertia"),
    ("inertia rows", ("[0.0, 0.0, 0.3]]", "[0.0, 0.0]]"), "joint 'b'", "inertia"),
    ("unknown parent", ('name = "b"\n', 'name = "b"\nparent = "z"\n'), "joint 'b'", "parent"),
    ("later parent", ('parent = "base"', 'parent = "b"'), "joint 'a'", "parent"),
    ("duplicate name", ('name = "b"', 'name = "a"'), "joint 'a'", "name"),
    ("unknown type", ('type = "revolute"', 'type = "spherical"'), "joint 'a'", "type"),
    ("no joints", (GOOD[GOOD.index("[[joint]]"):], ''), None, "joint"),
    ("missing name", ('name = "two"\n', ''), None, "name"),
]


@pytest.mark.parametrize("desc,edit,element,key", BAD, ids=[b[0] for b in BAD])
def test_bad_mechanism_is_a_clear_error(tmp_path, capsys, desc, edit, element, key):
    p = tmp_path / "bad.toml"
    p.write_text(_edit(GOOD, *edit))
    with pytest.raises(InputError) as info:
        load_mechanism(p)
    assert info.value.key == key
    assert info.value.element == element
    out = tmp_path / "printout.txt"
    assert main(["print", str(p), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert str(p) in err and f"key '{key}'" in err
    if element:
        assert element in err
    assert not out.exists()
    assert list(tmp_path.iterdir()) == [p]  # no partial or temporary output


def test_not_toml(tmp_path, capsys):
    p = tmp_path / "bad.toml"
    p.write_text("name = [unclosed\n")
    assert main(["build", str(p)]) == 2
    err = capsys.readouterr().err
    assert str(p) in err and "not valid TOML" in err


def test_missing_file(tmp_path, capsys):
    assert main(["build", str(tmp_path / "nope.toml")]) == 2
    assert "no such file" in capsys.readouterr().err


def test_booleans_are_not_numbers():
    with pytest.raises(InputError) as info:
        mechanism_from_dict({"name": "x", "joint": [{"name": "a", "axis": [0, 0, 1], "from_parent": [0, 0, 0],
                                                    "to_joint": [0, 0, 0], "mass": True, "inertia": [1, 1, 1]}]})
    assert info.value.key == "mass"


def test_joint_and_mechanism_built_in_python_convert_their_numbers_exactly():
    """A float is the decimal its repr shows (0.1 is 1/10, not 3602879701896397/2**55), as when
    the same number is read from a file; the model formed from it is then the file's model."""
    from calcgraph.compiler.mechanism import Joint, LoopClosure, Mechanism

    j = Joint("a", "revolute", BASE, [0.0, 0.6, 0.8], [0.1, 0.0, 0.0], (0, 0, 0.4), 0.1,
              [[0.1, 0.0, 0.0], [0.0, 0.2, 0.0], [0.0, 0.0, 0.3]])
    assert j.mass == Fraction(1, 10) and type(j.mass) is Fraction
    assert j.axis == (0, Fraction(3, 5), Fraction(4, 5)) and j.from_parent[0] == Fraction(1, 10)
    assert j.inertia[2][2] == Fraction(3, 10) and isinstance(j.inertia, tuple)
    assert j.type is JointType.REVOLUTE and all(type(x) is Fraction for r in j.rotation for x in r)
    m = Mechanism("m", [j], gravity=[0.0, 0.0, -9.81])
    assert m.gravity[2] == Fraction("-9.81") and m.joints == (j,)
    loop = LoopClosure(0, BASE, [0.1, 0, 0], [[1, 0, 0], [0, 1, 0], [0, 0, 1]], (0.0, 0.2, 0.0),
                       [[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]])
    assert loop.point[0] == Fraction(1, 10) and loop.other_point[1] == Fraction(1, 5)
    with pytest.raises(ValueError):
        Joint("b", "revolute", BASE, [0, 0, 1], [0, 0], [0, 0, 0], 1, [[1, 0, 0]] * 3)
    with pytest.raises(ValueError):
        Joint("b", "revolute", BASE, [0, 0, 1], [0, 0, 0], [0, 0, 0], float("nan"), [[1, 0, 0]] * 3)


def test_the_python_joint_forms_the_files_model(tmp_path):
    from calcgraph.api import build
    from calcgraph.backends.text import print_text
    from calcgraph.compiler.mechanism import Joint, Mechanism

    p = tmp_path / "m.toml"
    p.write_text(GOOD)
    from_file = load_mechanism(p)
    floats = Mechanism("two", [Joint(j.name, j.type, j.parent, [float(x) for x in j.axis],
                                     [float(x) for x in j.from_parent], [float(x) for x in j.to_joint],
                                     float(j.mass), [[float(x) for x in r] for r in j.inertia])
                               for j in from_file.joints], [0.0, 0.0, -9.81])
    assert floats == from_file
    assert print_text(build(floats).graph) == print_text(build(from_file).graph)


def test_a_quoted_decimal_is_a_number(tmp_path):
    p = tmp_path / "m.toml"
    p.write_text(_edit(GOOD, "mass = 1.5", 'mass = "1.5"'))
    assert load_mechanism(p).joints[0].mass == Fraction(3, 2)


@pytest.mark.parametrize("depth", [500, 1000, 100_000])
@pytest.mark.parametrize("where", ["mass = 5.0", 'name = "two"'])
def test_deep_nesting_is_refused(tmp_path, capsys, depth, where):
    """Arrays or inline tables nested hundreds of levels deep: exit 2 and one line, not a
    RecursionError traceback (tomllib parses them recursively)."""
    p = tmp_path / "deep.toml"
    nested = "[" * depth + "]" * depth if where.startswith("mass") else "{a=" * depth + "1" + "}" * depth
    key = where.split(" = ")[0]
    p.write_text(_edit(GOOD, where, f"{where}\nextra_{key} = {nested}" if key == "name" else f"mass = {nested}"))
    assert main(["build", str(p)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err and str(p) in err
    assert "nested too deeply" in err or "expected a number" in err
