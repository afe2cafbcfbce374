"""Symbolic modelling (section 2.2.1): symbols in mechanism files and from --symbolic, every pass
with parameters as variables of type 1 without values, evaluation with parameter values, and
agreement with the numeric model and with Pinocchio at random configurations and parameters."""

from __future__ import annotations

import json
import random
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from calcgraph.api import build
from calcgraph.cli import main
from calcgraph.compiler.errors import InputError
from calcgraph.compiler.evaluate import Evaluator, model_arrays
from calcgraph.compiler.graph import VarType
from calcgraph.compiler.mechanism import Symbol, make_symbolic, mechanism_from_dict, with_values
from calcgraph.compiler.loading import load_mechanism
from mechanisms import random_mechanism
from reference import PinocchioReference

FIXTURES = Path(__file__).resolve().parent / "fixtures"
PAPER_HOIST = ('zero-one,select{start="Q*,e*"},expand,trig,cse,products,monomials,substitute,'
               'expand,trig,hoist,cse,products,monomials')

TWO = """
name = "two"
gravity = [0.0, 0.0, "g"]

[[joint]]
name = "a"
axis = [0.0, 0.0, 1.0]
from_parent = [0.0, 0.0, 0.1]
to_joint = [0.0, "l1", 0.0]
mass = "m"
inertia = [0.1, 0.1, "Jz"]

[[joint]]
name = "b"
axis = [1.0, 0.0, 0.0]
from_parent = [0.0, -0.4, 0.0]
to_joint = [0.0, "l1", -0.4]
mass = "m"
inertia = [["Jb", "Jc", 0.0], ["Jc", 0.25, 0.0], [0.0, 0.0, 0.3]]
"""


def _write(tmp_path, text, name="m.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_strings_name_symbols_and_the_same_name_is_one_parameter(tmp_path):
    mech = load_mechanism(_write(tmp_path, TWO))
    a, b = mech.joints
    assert a.mass == b.mass == Symbol("m") and a.to_joint[1] == Symbol("l1")
    assert b.inertia[0][1] is b.inertia[1][0] or b.inertia[0][1] == b.inertia[1][0] == Symbol("Jc")
    assert mech.gravity[2] == Symbol("g") and mech.gravity[0] == 0
    assert mech.symbols() == ("g", "m", "Jz", "l1", "Jb", "Jc")
    assert "joint 'b': key 'inertia'" in b.inertia[0][0].origin
    graph = build(mech).graph
    assert graph.meta["theta"] == list(mech.symbols())
    params = {v.code for v in graph.variables() if v.type == VarType.PARAMETER}
    assert {"m", "l1", "g", "Jz", "Jb", "Jc"} <= params  # one variable for the two masses
    assert all(graph[c].value is None for c in ("m", "l1", "g"))


BAD_SYMBOLS = [
    ('mass = "m"', 'mass = "2m"', "joint 'a'", "mass", "not an identifier"),
    ('mass = "m"', 'mass = "H_1_1"', "joint 'a'", "mass", "shape of calcgraph's own codes"),
    ('mass = "m"', 'mass = "q_1"', "joint 'a'", "mass", "shape of calcgraph's own codes"),
    ('mass = "m"', 'mass = "m_2"', "joint 'a'", "mass", "only 'm_1' may have it"),
    ('"Jc", 0.25', '"Jd", 0.25', "joint 'b'", "inertia", "not symmetric"),
]


@pytest.mark.parametrize("old,new,element,key,words", BAD_SYMBOLS, ids=[b[2] + b[4] for b in BAD_SYMBOLS])
def test_bad_symbols_are_clear_errors(tmp_path, capsys, old, new, element, key, words):
    p = _write(tmp_path, TWO.replace(old, new, 1))
    with pytest.raises(InputError) as info:
        load_mechanism(p)
    assert info.value.element == element and info.value.key == key and words in str(info.value)
    assert main(["build", str(p)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and words in err and "Traceback" not in err


def test_a_symbol_named_like_another_numbers_code_is_refused(tmp_path):
    """``J_2_xx`` is the conventional code of link 2's J_xx: written as link 1's mass it would be
    that parameter, which here is the number 0.25 (not symmetric... no: a number), so it is
    refused; where link 2's J_xx is the same symbol, it is the same parameter."""
    text = TWO.replace('mass = "m"', 'mass = "J_2_yy"', 1)
    with pytest.raises(InputError, match="conventional code of another parameter, which is the number 0.25"):
        load_mechanism(_write(tmp_path, text))
    text = TWO.replace('mass = "m"', 'mass = "J_2_yy"', 1).replace('["Jc", 0.25, 0.0]', '["Jc", "J_2_yy", 0.0]')
    assert load_mechanism(_write(tmp_path, text)).symbols().count("J_2_yy") == 1


def test_physicality_and_sign_are_checked_where_numeric(tmp_path):
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # [0.1, 0.1, "Jz"]: not checked; [0.1, 0.1, 0.5] would warn
        load_mechanism(_write(tmp_path, TWO))
    with pytest.raises(InputError, match="must not be negative"):
        load_mechanism(_write(tmp_path, TWO.replace('mass = "m"', "mass = -1.0", 1)))


def test_symbolic_naming_convention(paper_path):
    mech = load_mechanism(paper_path)
    inertial = make_symbolic(mech)
    assert inertial.joints[1].mass == Symbol("m_2") and inertial.joints[0].mass == 0
    assert inertial.joints[5].inertia[1][1] == Symbol("J_6_yy") and inertial.joints[5].inertia[0][1] == 0
    assert inertial.joints[3].to_joint == mech.joints[3].to_joint  # lengths stay numbers
    assert len(inertial.symbols()) == 23
    every = make_symbolic(mech, "all")
    assert every.joints[3].to_joint[1] == Symbol("r_4_y") and every.joints[3].from_parent[2] == Symbol("p_4_z")
    assert every.gravity[2] == Symbol("g_z") and every.joints[0].from_parent == (0, 0, 0)
    assert len(every.symbols()) == 35
    assert with_values(every, {n: 1 for n in every.symbols()}).symbols() == ()
    assert with_values(inertial, dict(_values_of(mech, inertial))) == mech


def _values_of(numeric, symbolic):
    """The symbols' values in the numeric mechanism they were made from."""
    for (code, x), (_, s) in zip(numeric.numbers(), symbolic.numbers()):
        if isinstance(s, Symbol):
            yield s.name, x


def _random_values(names, seed):
    rng = random.Random(seed)
    return {n: Fraction(rng.randint(500, 1500), 1000) for n in names}


def _check_against_numeric_and_pinocchio(mech_numeric, symbolic_graph, symbolic_mech, seed, samples=8):
    """At random parameter values θ and configurations q, the symbolic model given θ equals the
    numeric model formed with θ, and Pinocchio's model with θ."""
    values = _random_values(symbolic_mech.symbols(), seed)
    numeric = with_values(symbolic_mech, values)
    Q = np.random.default_rng(seed).uniform(-np.pi, np.pi, size=(samples, mech_numeric.n))
    ours = model_arrays(symbolic_graph, Q, {k: float(v) for k, v in values.items()})
    theirs = model_arrays(build(numeric).graph, Q)
    ref = PinocchioReference(numeric)
    for key in ("H", "C", "hG"):
        np.testing.assert_allclose(ours[key], theirs[key], rtol=1e-10, atol=1e-10)
    for t, q in enumerate(Q):
        np.testing.assert_allclose(ours["H"][t], ref.H(q), rtol=0, atol=1e-9)
        np.testing.assert_allclose(ours["hG"][t], ref.hG(q), rtol=0, atol=1e-9)
        np.testing.assert_allclose(ours["C"][t], ref.C(q), rtol=0, atol=1e-9)


@pytest.mark.parametrize("which", ["inertial", "all"])
def test_paper_robot_symbolic_through_the_paper_pipeline(paper_path, which):
    """Every pass of the paper's route plus hoist, verified at random configurations and random
    parameter values (the Verify instrument draws both), then checked against the numeric model
    and Pinocchio at other random parameter values."""
    mech = load_mechanism(paper_path)
    result = build(mech, PAPER_HOIST, verify=True, symbolic=which)
    stages = result.report.stages
    assert all(s.per_parameter_set is not None for s in stages)
    hoisted = stages[[s.name for s in stages].index("hoist")]
    assert hoisted.per_parameter_set.mult > 0  # the constants block
    final = result.report.final
    assert final.sin <= 5 and final.cos <= 5
    # the prescribed zeros are folded: no parameter of a zero number (J_2_xy) or of a number that
    # only multiplies zeros (J_1_xx) is left; the symbols that matter are
    assert "J_2_xy" not in result.graph and "J_1_xx" not in result.graph.live()
    assert {"m_2", "J_6_zz"} <= set(result.graph.live())
    for seed in (1, 2):
        _check_against_numeric_and_pinocchio(mech, result.graph, make_symbolic(mech, which), seed)


@pytest.mark.parametrize("seed,tree,prismatic,which,pipeline", [
    (3, False, 0.0, "inertial", "zero-one,expand,trig,hoist,cse,products,monomials"),
    (3, False, 0.0, "all", "zero-one,hoist,cse"),
    (4, True, 0.4, "all", "zero-one,expand,trig,hoist,cse,products,monomials"),
    (6, True, 0.3, "all", "zero-one,hoist,cse,factor,hoist"),
])
def test_random_mechanisms_symbolic(seed, tree, prismatic, which, pipeline):
    mech = random_mechanism(seed, 3, tree=tree, prismatic=prismatic)
    sym = make_symbolic(mech, which)
    result = build(sym, pipeline, verify=True)
    _check_against_numeric_and_pinocchio(mech, result.graph, sym, seed)


def test_urdf_symbolic_given_the_files_numbers_is_the_files_model():
    path = FIXTURES / "ur5.urdf"
    numeric = build(path)
    symbolic = build(path, "zero-one,hoist,cse", symbolic="inertial")
    sym_mech = symbolic.mechanism
    assert sym_mech.symbols()[0] == "m_1" and "J_6_zz" in sym_mech.symbols()
    values = {k: float(v) for k, v in _values_of(numeric.mechanism, sym_mech)}
    Q = np.random.default_rng(5).uniform(-np.pi, np.pi, size=(6, 6))
    a, b = model_arrays(symbolic.graph, Q, values), model_arrays(numeric.graph, Q)
    for key in ("H", "C", "hG"):
        np.testing.assert_allclose(a[key], b[key], rtol=1e-10, atol=1e-10)


def test_hoist_changes_nothing_in_a_numeric_model(paper_path):
    from calcgraph.backends.text import print_text

    a = build(paper_path, "zero-one,expand,trig")
    b = build(paper_path, "zero-one,expand,trig,hoist")
    assert print_text(a.graph) == print_text(b.graph)
    assert b.report.stages[-1].per_parameter_set is None


def test_hoist_groups_by_configuration_and_shares_constants_up_to_sign():
    from calcgraph.compiler.textio import parse_graph
    from calcgraph.passes.hoist import Hoist

    g = parse_graph("""
        q_1 = coordinate(1)
        SQ_1 = sin(q_1)
        CQ_1 = cos(q_1)
        m = parameter(?)
        l = parameter(?)
        Y = m*l*SQ_1 + 2*m*SQ_1 + 3*CQ_1 + m*CQ_1
        Z = -m*l*CQ_1 - 2*m*CQ_1 + l
        outputs Y, Z
    """)
    before = Evaluator(g, {"m": 1.3, "l": 0.7}).outputs_at(np.array([[0.4]]))
    result = Hoist().run(g)
    g.verify()
    assert result.created == 2  # m*l + 2*m (for SQ_1 in Y, and -CQ_1 in Z) and m + 3 (CQ_1 in Y)
    ks = sorted(c for c in g if c.startswith("K_"))
    assert sorted(g.analytic[k].to_dict().__len__() for k in ks) == [2, 2]
    y = {a.factors: a.coef for a in g["Y"].formula}
    z = {a.factors: a.coef for a in g["Z"].formula}
    assert len(y) == 2 and all(abs(c) == 1 for c in y.values())  # K·SQ_1 + K'·CQ_1
    shared = [f for f in y if f in {((k, 1), ("SQ_1", 1)) for k in ks}][0][0][0]
    assert z[tuple(sorted(((shared, 1), ("CQ_1", 1))))] == -1  # the same constant, with a sign
    assert z[(("l", 1),)] == 1  # a lone parameter stays
    after = Evaluator(g, {"m": 1.3, "l": 0.7}).outputs_at(np.array([[0.4]]))
    for c in before:
        np.testing.assert_allclose(after[c], before[c], rtol=1e-12)


# --------------------------------------------------------------------------------------------
# the command line


def test_build_symbolic_reports_both_parts(paper_path, capsys):
    assert main(["build", str(paper_path), "--symbolic", "--pipeline", PAPER_HOIST, "--report", "json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    last = doc["stages"][-1]
    assert last["name"] == "monomials" and "per_parameter_set" in last
    assert main(["build", str(paper_path), "--symbolic", "--pipeline", "zero-one"]) == 0
    out = capsys.readouterr().out
    assert "per θ mult" in out and "once per parameter set" in out
    assert main(["build", str(paper_path), "--pipeline", "zero-one"]) == 0
    assert "per θ" not in capsys.readouterr().out  # a numeric model's report is as it was


def test_eval_with_parameter_values(tmp_path, paper_path, capsys):
    mech = load_mechanism(paper_path)
    sym = make_symbolic(mech)
    values = dict(_values_of(mech, sym))
    params = tmp_path / "theta.toml"
    params.write_text("".join(f"{k} = {float(v)!r}\n" for k, v in values.items() if k != "m_2"))
    q = "0.1,-0.2,0.3,0.4,-0.5,0.6"
    assert main(["eval", str(paper_path), f"--q={q}", "--json"]) == 0
    numeric = json.loads(capsys.readouterr().out)
    argv = ["eval", str(paper_path), "--symbolic", f"--q={q}", "--params", str(params), "--param", "m_2=5", "--json"]
    assert main(argv) == 0
    symbolic = json.loads(capsys.readouterr().out)
    for key in ("H", "C", "hG"):
        np.testing.assert_allclose(symbolic[key], numeric[key], rtol=1e-12, atol=1e-12)
    assert main(argv[:-3] + ["--param", "m_2=6", "--json"]) == 0  # --param overrides the file
    assert json.loads(capsys.readouterr().out)["H"] != symbolic["H"]


def test_eval_names_every_missing_parameter(paper_path, capsys):
    assert main(["eval", str(paper_path), "--symbolic", "--q=0,0,0,0,0,0", "--param", "m_2=5"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "20 parameters have no value" in err  # of the 23, J_1_xx and J_1_yy never enter
    for name in ("m_3", "J_6_zz", "J_1_zz", "m_6"):
        assert name in err
    assert "m_2" not in err.split("no value")[1]


@pytest.mark.parametrize("args,words", [
    (["--param", "m2=5"], "'m2' is not a parameter of the model"),
    (["--param", "m_2"], "expected NAME=VALUE"),
    (["--param", "m_2=heavy"], "'heavy' is not a number"),
    (["--param", "m_2=inf"], "not a finite number"),
    (["--params", "nope.toml"], "no such file"),
])
def test_eval_bad_parameter_values(tmp_path, paper_path, capsys, args, words, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["eval", str(paper_path), "--symbolic", "--q=0,0,0,0,0,0", *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and words in err and "Traceback" not in err


def test_eval_bad_parameter_file(tmp_path, paper_path, capsys):
    for text, words in (("m_2 = [1]\n", "expected a number"), ("m_2 = \n", "not valid TOML"),
                        ("zz = 1\n", "'zz' is not a parameter")):
        p = _write(tmp_path, text, "theta.toml")
        assert main(["eval", str(paper_path), "--symbolic", "--q=0,0,0,0,0,0", "--params", str(p)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and words in err and str(p) in err


def test_symbolic_on_a_stored_model_is_refused(tmp_path, paper_path, capsys):
    db = tmp_path / "m.db"
    assert main(["build", str(paper_path), "--save", str(db)]) == 0
    capsys.readouterr()
    assert main(["build", str(db), "--symbolic"]) == 2
    assert "--symbolic applies to a mechanism file" in capsys.readouterr().err


def test_convert_symbolic_round_trips(tmp_path, capsys):
    out = tmp_path / "ur5.toml"
    assert main(["convert", str(FIXTURES / "ur5.urdf"), "--symbolic=all", "-o", str(out)]) == 0
    text = out.read_text()
    assert 'mass = "m_1"' in text and '"r_2_x"' in text or '"r_2_y"' in text or '"r_2_z"' in text
    again = load_mechanism(out)
    assert again.symbols() == make_symbolic(load_mechanism(FIXTURES / "ur5.urdf"), "all").symbols()


def test_compare_symbolic(paper_path, capsys):
    assert main(["compare", str(paper_path), "--symbolic", "--pipelines", "zero-one,hoist",
                 "--jobs", "1", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["rows"]
    assert all("error" not in r for r in rows), rows


def test_mechanism_from_dict_symbols_in_python():
    mech = mechanism_from_dict({"name": "x", "joint": [{"name": "a", "axis": [0, 0, 1], "from_parent": [0, 0, 0],
                                                        "to_joint": [0, 0, "l"], "mass": "m", "inertia": [1, 1, 1]}]})
    assert mech.symbols() == ("m", "l")


@pytest.mark.parametrize("form", ["tau", "inertia", "gravity", "coriolis"])
def test_every_form_takes_symbols(paper_path, form):
    """The recursive forms with every non-zero inertial parameter, length and gravity a symbol:
    verified through zero-one, hoist and cse at random states and parameter values, then equal,
    given θ, to the numeric model of the same form formed with θ."""
    mech = random_mechanism(9, 4, tree=True, prismatic=0.3)
    sym = make_symbolic(mech, "all")
    result = build(sym, "zero-one,hoist,cse", form=form, verify=True)
    values = _random_values(sym.symbols(), 9)
    numeric = build(with_values(sym, values), "zero-one", form=form)
    rng = np.random.default_rng(9)
    states = {k: rng.uniform(-2, 2, size=(5, mech.n)) for k in ("q", "qd", "qdd")}
    ours = Evaluator(result.graph, {k: float(v) for k, v in values.items()})
    theirs = Evaluator(numeric.graph)
    inputs = {k: v for k, v in states.items() if k != "q"}
    a = ours.outputs_at(states["q"], **{k: inputs[k] for k in ("qd", "qdd") if k in inputs})
    b = theirs.outputs_at(states["q"], **{k: inputs[k] for k in ("qd", "qdd") if k in inputs})
    assert set(a) == set(b)
    for code in a:
        np.testing.assert_allclose(a[code], b[code], rtol=1e-10, atol=1e-10, err_msg=code)
