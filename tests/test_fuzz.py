"""Robustness: randomly broken mechanism files and URDF files either load and form a model, or are
refused with a calcgraph error (exit status 2 on the command line), never another exception.

The mutations are seeded, so a failure names a reproducible case: wrong types and shapes, huge,
tiny and non-finite numbers, missing and unknown keys, deleted elements, truncated XML."""

from __future__ import annotations

import copy
import random
import tomllib
import xml.etree.ElementTree as ET

import pytest

from calcgraph.compiler.errors import CalcgraphError, InputError
from calcgraph.compiler.forms import form_model
from calcgraph.compiler.mechanism import mechanism_from_dict
from calcgraph.compiler.urdf import load_urdf
from conftest import ROOT

VALUES = [None, 0, -1, 1, 0.5, -0.5, 1e308, 1e16, 10**400, float("inf"), float("nan"), "x", "", "base",
          "q1", "l_knee", True, [], [0], [0, 0], [0, 0, 0], [1, 0, 0], [0, 0, 1], [1e-300, 0, 0],
          [[1, 0, 0], [0, 1, 0], [0, 0, 1]], [[1, 0], [0, 1]], {"a": 1}, [[1, 2, 3], [2, 1, 3], [3, 3, 1]],
          "1.5", [True, 0, 0], [float("nan"), 0, 0], [[0, 1, 0], [1, 0, 0], [0, 0, 1]]]

# fuzzed inertias are often not physical: a warning, which is not what these tests are about
pytestmark = pytest.mark.filterwarnings("ignore::calcgraph.compiler.errors.InputWarning")


def mutate_tables(data: dict, rng: random.Random) -> dict:
    d = copy.deepcopy(data)
    for _ in range(rng.randint(1, 3)):
        tables = [d] + [t for k in ("joint", "loop") if isinstance(d.get(k), list) for t in d[k]]
        t = rng.choice(tables)
        if not isinstance(t, dict) or not t:
            continue
        key = rng.choice(list(t))
        r = rng.random()
        if r < 0.15:
            del t[key]
        elif r < 0.25:
            t[f"extra_{rng.randint(0, 3)}"] = rng.choice(VALUES)
        elif r < 0.45 and isinstance(t[key], list) and t[key]:
            t[key][rng.randrange(len(t[key]))] = rng.choice(VALUES)
        else:
            t[key] = rng.choice(VALUES)
    return d


@pytest.mark.parametrize("example", ["paper_6dof.toml", "locomotion_8dof.toml"])
def test_broken_mechanism_files_are_refused_cleanly(example):
    data = tomllib.loads((ROOT / "examples" / example).read_text())
    rng = random.Random(example)
    refused = 0
    for case in range(250):
        broken = mutate_tables(data, rng)
        try:
            form_model(mechanism_from_dict(broken, "<fuzz>"))
        except InputError as exc:
            refused += 1
            assert exc.file == "<fuzz>", (case, exc)
        except Exception as exc:  # pragma: no cover - the failure is the report
            pytest.fail(f"case {case} of {example}: {type(exc).__name__}: {exc}")
    assert refused > 100  # the mutations do break most files


URDF_VALUES = ["", "0", "1", "-1", "nan", "inf", "1e308", "1e400", "x", "0 0", "0 0 0", "1 0 0", "0 0 1",
               "0 0 0 0", "1e-30 0 0", "revolute", "fixed", "prismatic", "continuous", "floating",
               "base_link", " 1  2  3 ", "0,0,1", "-0"]


@pytest.mark.parametrize("robot", ["ur5.urdf", "solo12.urdf"])
def test_broken_urdf_files_are_refused_cleanly(robot, tmp_path):
    src = (ROOT / "tests" / "fixtures" / robot).read_text()
    rng = random.Random(robot)
    path = tmp_path / robot
    refused = 0
    for case in range(40):
        root = ET.fromstring(src)
        elems = list(root.iter())
        for _ in range(rng.randint(1, 3)):
            e = rng.choice(elems)
            r = rng.random()
            if r < 0.2 and e is not root:
                for parent in root.iter():
                    if e in list(parent):
                        parent.remove(e)
                        break
            elif e.attrib:
                k = rng.choice(list(e.attrib))
                if r < 0.85:
                    e.attrib[k] = rng.choice(URDF_VALUES)
                else:
                    del e.attrib[k]
        text = ET.tostring(root, encoding="unicode")
        if rng.random() < 0.1:
            text = text[: rng.randrange(len(text))]
        path.write_text(text)
        try:
            form_model(load_urdf(path))
        except CalcgraphError as exc:
            refused += 1
            assert str(path) in str(exc), (case, exc)
        except Exception as exc:  # pragma: no cover - the failure is the report
            pytest.fail(f"case {case} of {robot}: {type(exc).__name__}: {exc}")
    assert refused > 10


@pytest.mark.parametrize("value", [1e16, -10**400, "1e999"])
def test_a_number_out_of_range_names_its_key(value):
    data = tomllib.loads((ROOT / "examples" / "paper_6dof.toml").read_text())
    data["joint"][2]["mass"] = value
    with pytest.raises(InputError) as err:
        mechanism_from_dict(data, "robot.toml")
    assert err.value.key == "mass" and "q3" in str(err.value.element) and "too large" in str(err.value)
