"""Polynomial systems (issue 25): the system file and calcgraph.from_sympy give one starting model,
every pipeline keeps its values (against SymPy's exact evaluation), the code targets agree, and
every bad input is refused with the file, the line and the column (exit 2, no traceback)."""

from __future__ import annotations

import random
import subprocess
import sys
from fractions import Fraction

import numpy as np
import pytest
import sympy as sp

import calcgraph
from calcgraph.backends.text import print_text
from calcgraph.cli import main
from calcgraph.compiler.counting import count
from calcgraph.compiler.errors import InputError
from calcgraph.compiler.evaluate import Evaluator
from calcgraph.compiler.system_file import SourceError, parse_system
from conftest import ROOT

SYSTEMS = ROOT / "examples" / "systems"

DEMO = """\
# a system with every feature of the format
input x, y, z
parameter a = 3/4, b = -1.25e-1
f = (a*x + 2)^5 * (y - z) + sin(x + y)*cos(y - x) + g^2     # g is defined below
g = x^3*y^6 - 2*x*y/3 + 1.5e-1 +
    (x - y)^2*(x + 1)
h = sin(-x) + cos(2*x - 3*y) + b*z^7
output f, g, h
"""


def sympy_demo():
    x, y, z = sp.symbols("x y z")
    a, b = sp.Rational(3, 4), sp.Rational(-1, 8)
    g = x**3 * y**6 - sp.Rational(2, 3) * x * y + sp.Rational(3, 20) + (x - y)**2 * (x + 1)
    f = (a * x + 2)**5 * (y - z) + sp.sin(x + y) * sp.cos(y - x) + g**2
    h = sp.sin(-x) + sp.cos(2 * x - 3 * y) + b * z**7
    return (x, y, z), {"f": f, "g": g, "h": h}


def exact_values(exprs, symbols, points):
    """SymPy's values at rational points, to 30 digits."""
    out = []
    for pt in points:
        sub = {s: sp.Rational(Fraction(v).limit_denominator(10**6)) for s, v in zip(symbols, pt)}
        out.append([float(sp.N(e.xreplace(sub), 30)) for e in exprs])
    return np.array(out), np.array([[float(Fraction(v).limit_denominator(10**6)) for v in pt] for pt in points])


def test_the_file_and_sympy_give_one_starting_model():
    (x, y, z), exprs = sympy_demo()
    from_file = parse_system(DEMO, "demo.poly", "demo")
    from_api = calcgraph.from_sympy(exprs, inputs=[x, y, z], name="demo")
    # the same model up to the order SymPy keeps the terms of a sum in: printed, they are one
    text = "input x, y, z\n" + "".join(f"{k} = {v}\n" for k, v in exprs.items()) + "output f, g, h\n"
    assert print_text(parse_system(text, "t.poly", "demo")) == print_text(from_api)
    assert count(from_file).total <= count(from_api).total + 8  # (g^2 written once in the file)
    assert from_api.meta["inputs"] == ["x", "y", "z"] and from_api.meta["dof"] == 3
    assert from_api.meta["arrays"]["out"]["entries"] == ["f", "g", "h"]


@pytest.mark.parametrize("pipeline", ["zero-one", "best", "paper", "auto", "system"])
def test_every_pipeline_keeps_the_values_of_sympy(pipeline):
    symbols, exprs = sympy_demo()
    rng = np.random.default_rng(1)
    ref, pts = exact_values(list(exprs.values()), symbols, rng.uniform(-1.2, 1.2, size=(6, 3)))
    model = calcgraph.build(parse_system(DEMO, "demo.poly", "demo"), pipeline, verify=True)
    got = calcgraph.evaluate(model, pts)["out"]
    assert np.allclose(got, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())
    if pipeline == "system":  # it keeps a stage only if it pays (best has no such guard)
        assert model.report.final.total <= model.report.stages[0].count.total
        fg = calcgraph.build(SYSTEMS / "f_and_g.poly", pipeline, verify=True)
        assert fg.report.final.total < 0.6 * fg.report.stages[0].count.total


def test_the_code_targets_agree_with_the_model(tmp_path):
    model = calcgraph.build(parse_system(DEMO, "demo.poly", "demo"), "best")
    paths = calcgraph.emit(model, ["c", "python", "numpy"], tmp_path)
    assert sorted(p.name for p in paths) == ["demo.c", "demo.h", "demo.py", "demo_batch.py"]
    header = (tmp_path / "demo.h").read_text()
    assert "void demo_eval(const double *x, double *out);" in header
    assert "x[0] = x, x[1] = y, x[2] = z." in header and "out[0] = f, out[1] = g, out[2] = h." in header
    pts = np.random.default_rng(2).uniform(-1, 1, size=(5, 3))
    want = calcgraph.evaluate(model, pts)["out"]
    sys.path.insert(0, str(tmp_path))
    try:
        import demo
        import demo_batch
        assert np.allclose([demo.eval(p) for p in pts], want, rtol=1e-13)
        assert np.allclose(demo_batch.eval(pts), want, rtol=1e-13)
    finally:
        sys.path.remove(str(tmp_path))
        sys.modules.pop("demo", None)
        sys.modules.pop("demo_batch", None)
    (tmp_path / "main.c").write_text(
        '#include <stdio.h>\n#include "demo.h"\nint main(void) { double x[3], out[3]; int i;\n'
        'while (scanf("%lf %lf %lf", &x[0], &x[1], &x[2]) == 3) { demo_eval(x, out);\n'
        'for (i = 0; i < 3; i++) { printf("%.17g ", out[i]); }\nprintf("\\n"); }\nreturn 0; }\n')
    exe = tmp_path / "demo"
    subprocess.run(["gcc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic", str(tmp_path / "main.c"),
                    str(tmp_path / "demo.c"), "-lm", "-o", str(exe)], check=True)
    run = subprocess.run([str(exe)], input="\n".join(" ".join(f"{v:.17g}" for v in p) for p in pts), text=True,
                         capture_output=True, check=True)
    assert np.allclose(np.array([[float(v) for v in line.split()] for line in run.stdout.splitlines()]), want,
                       rtol=1e-13)


def test_symbols_stay_symbols_and_the_code_takes_their_constants():
    x, m = sp.symbols("x m")
    model = calcgraph.build(calcgraph.from_sympy({"f": (m * x + 1)**3 + m**2}, inputs=[x], parameters=[m]), "best")
    assert model.graph.meta["theta"] == ["m"]
    got = calcgraph.evaluate(model, [[0.5]], params={"m": 1.5})["out"][0, 0]
    assert got == pytest.approx((1.5 * 0.5 + 1)**3 + 1.5**2, rel=1e-14)
    files = calcgraph.emit(model, "c")
    assert "void system_params(const double *theta, double *k);" in files["system.h"]
    assert "void system_eval(const double *x, const double *k, double *out);" in files["system.h"]


def test_the_store_keeps_a_system(tmp_path):
    model = calcgraph.build(SYSTEMS / "quickstart.poly", "best")
    db = calcgraph.save(model, tmp_path / "q.db")
    again = calcgraph.open(db)
    pt = [[0.3, -0.7, 1.1]]
    assert np.allclose(calcgraph.evaluate(again, pt)["out"], calcgraph.evaluate(model, pt)["out"], rtol=1e-15)
    assert again.graph.meta["form"] == "system"


def test_the_commands_take_a_system_file(capsys, tmp_path):
    path = str(SYSTEMS / "f_and_g.poly")
    assert main(["build", path, "--pipeline", "best", "--verify"]) == 0
    assert "f_and_g: pipeline" in capsys.readouterr().out
    assert main(["eval", path, "--q", "1,0.1,0.5,0.05", "--only", "f,g"]) == 0
    out = capsys.readouterr().out
    assert "f = 0.99875" in out and "g = 0.04997" in out
    assert main(["print", path, "--pipeline", "best"]) == 0
    assert capsys.readouterr().out.startswith("# f_and_g: ")
    assert main(["query", path, "needs", "g", "--pipeline", "best"]) == 0
    assert capsys.readouterr().out.startswith("g (level ")
    assert main(["emit", path, "--pipeline", "best", "--target", "c", "-o", str(tmp_path)]) == 0
    assert "void f_and_g_eval(const double *x, double *out);" in (tmp_path / "f_and_g.h").read_text()
    for argv, what in ((["build", path, "--form", "tau"], "--form: a polynomial system is its own model"),
                       (["build", path, "--symbolic"], "a polynomial system declares its parameters"),
                       (["build", path, "--base", "floating"], "--base applies to a mechanism file")):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert what in err and "Traceback" not in err


def test_the_f_and_g_series_are_the_recursions():
    """The example's coefficients are those of F_{n+1} = D F_n - u G_n, G_{n+1} = D G_n + F_n."""
    u, p, q, t = sp.symbols("u p q t")

    def D(e):
        return sp.expand(-3 * u * p * sp.diff(e, u) + (q - 2 * p**2) * sp.diff(e, p) - p * (u + 2 * q) * sp.diff(e, q))

    F, G = [sp.Integer(1)], [sp.Integer(0)]
    for _ in range(5):
        F.append(D(F[-1]) - u * G[-1])
        G.append(D(G[-1]) + F[-2])
    f = sum(F[n] * t**n / sp.factorial(n) for n in range(6))
    g = sum(G[n] * t**n / sp.factorial(n) for n in range(6))
    model = calcgraph.load(SYSTEMS / "f_and_g.poly")
    pts = np.random.default_rng(3).uniform(-1, 1, size=(4, 4))
    ref, pts = exact_values([f, g], (u, p, q, t), pts)
    assert np.allclose(calcgraph.evaluate(model, pts)["out"], ref, rtol=1e-14, atol=1e-14)


# ------------------------------------------------------------------------------------------------
# bad input

BAD = [
    ("input x\nf = x + y\noutput f\n", 2, 9, "unknown name 'y'"),
    ("input x\nf = x*f + 1\noutput f\n", 2, 7, "'f' uses itself (f -> f)"),
    ("input x\nf = g + x\ng = 2*h\nh = f^2\noutput f\n", 4, 5, "'f' uses itself (f -> g -> h -> f)"),
    ("input x, y\nf = x/y\noutput f\n", 2, 7, "a division by a variable"),
    ("input x\nf = 1/(x + 1)\noutput f\n", 2, 7, "a division by a variable"),
    ("input x\nf = x/0\noutput f\n", 2, 7, "a division by zero"),
    ("input x\nf = x^0.5\noutput f\n", 2, 7, "a non-integer power (1/2)"),
    ("input x\nf = x^(1/3)\noutput f\n", 2, 7, "a non-integer power (1/3)"),
    ("input x\nf = x**-1\noutput f\n", 2, 8, "a negative power"),
    ("input x, n\nf = x^n\noutput f\n", 2, 7, "the power must be a whole number, not 'n'"),
    ("input x\nf = x^2^3\noutput f\n", 2, 8, "a power of a power"),
    ("input x\nf = x^1001\noutput f\n", 2, 6, "a power above 1000"),
    ("input x\nf = x +\noutput f\n", 3, 1, "'output' is a keyword"),
    ("input x\nf = x + *\noutput f\n", 2, 9, "expected a number, a name or '('"),
    ("input x\nf = 2x\noutput f\n", 2, 6, "expected an operator (+, -, *, /, ^) or the end of the line, found 'x'"),
    ("input x\nf x\noutput f\n", 2, 3, "expected '=' after 'f'"),
    ("input x\nf = (x + 1\noutput f\n", 3, 1, "expected ')'"),
    ("input x\n) = x\n", 2, 1, "expected a statement"),
    ("input x\nf = x $ 2\noutput f\n", 2, 7, "unexpected character '$'"),
    ("input x\nf = exp(x)\noutput f\n", 2, 5, "'exp' is outside the class"),
    ("input x\nf = foo(x)\noutput f\n", 2, 5, "unknown function 'foo'"),
    ("input x\nparameter a = 1\nf = sin(a*x)\noutput f\n", 3, 5, "the angle of sin must be an integer combination"),
    ("input x\nf = cos(x/2)\noutput f\n", 2, 5, "the angle of cos must be an integer combination"),
    ("input x\nf = cos(x^2)\noutput f\n", 2, 5, "the angle of cos must be an integer combination"),
    ("input x\nf = sin x\noutput f\n", 2, 9, "sin takes its angle in parentheses"),
    ("input x\nf = x\nf = 2*x\noutput f\n", 3, 1, "'f' is defined twice"),
    ("input x\nf = x\ninput f\noutput f\n", 3, 7, "is declared twice"),
    ("f = x + 1\ninput x\noutput f\n", 1, 5, "'x' is used before it is declared as an input"),
    ("input x\nf = x\n", 3, 1, "no outputs"),
    ("input x\nf = x\noutput f, f\n", 3, 11, "'f' is listed as an output twice"),
    ("input x\nf = x\noutput x\n", 3, 8, "'x' is an input; an output is a named expression"),
    ("input x\nf = x\noutput g\n", 3, 8, "unknown output 'g'"),
    ("input sin\n", 1, 7, "'sin' is a keyword"),
    ("input x\nparameter a = x\nf = a\noutput f\n", 2, 13, "the value of a parameter is a number"),
    ("input x\nf = " + "(" * 101 + "x" + ")" * 101 + "\noutput f\n", 2, 105, "nested more than 100 deep"),
    ("input x\nf = " + "-" * 150 + "x\noutput f\n", 2, 105, "nested more than 100 deep"),
    ("input x\nf = 1e999*x\noutput f\n", 2, 5, "more than 400 digits"),
    ("input x\nf = (" + "9" * 30 + "*x)^1000\noutput f\n", 2, 39, "a number of more than 65536 bits"),
]


@pytest.mark.parametrize("text,line,column,message", BAD, ids=[b[3][:40] for b in BAD])
def test_bad_system_files_exit_2_with_file_line_and_column(tmp_path, capsys, text, line, column, message):
    path = tmp_path / "bad.poly"
    path.write_text(text)
    assert main(["build", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"calcgraph: error: {path}:{line}:{column}: "), err
    assert message in err and "Traceback" not in err and err.count("\n") == 1, err


def test_a_file_that_is_not_text_or_too_large_is_refused(tmp_path, capsys, monkeypatch):
    path = tmp_path / "bin.poly"
    path.write_bytes(b"input x\nf = x \xff\noutput f\n")
    assert main(["build", str(path)]) == 2
    assert f"{path}:2:7: not UTF-8 text" in capsys.readouterr().err
    path.write_text("input x\nf = x + 1 + 2\noutput f\n")
    assert main(["build", str(path), "--max-input", "16"]) == 2
    assert "more than the input limit of 16 bytes" in capsys.readouterr().err
    assert main(["build", str(tmp_path / "none.poly")]) == 2
    assert "no such file" in capsys.readouterr().err


@pytest.mark.parametrize("expr,message", [
    (lambda x, y: 1 / x, "a division by a variable (a negative power: a system is polynomial): 1/x"),
    (lambda x, y: x * y / (x + y), "a division by a variable (a negative power: a system is polynomial): 1/(x + y)"),
    (lambda x, y: sp.exp(x) + y, "exp is outside the class of polynomial systems"),
    (lambda x, y: sp.sqrt(x + y), "a non-integer power (1/2): a system has whole powers only: sqrt(x + y)"),
    (lambda x, y: x**sp.Rational(3, 2), "a non-integer power (3/2)"),
    (lambda x, y: x**y, "a power that is not a whole number: x**y"),
    (lambda x, y: sp.sin(x * y), "the angle of sin must be an integer combination of inputs"),
    (lambda x, y: sp.pi * x, "not an exact rational number (pi, E, I, oo and the like are not): pi"),
    (lambda x, y: x + sp.Symbol("w"), "unknown name 'w'"),
    (lambda x, y: sp.Symbol("f") + x, "'f' uses itself (f -> f): f"),
])
def test_from_sympy_names_the_output_and_the_sub_expression(expr, message):
    x, y = sp.symbols("x y")
    with pytest.raises(InputError) as info:
        calcgraph.from_sympy({"g": x + y, "f": expr(x, y)}, inputs=[x, y])
    assert str(info.value).startswith("from_sympy: output 'f': ") and message in str(info.value), str(info.value)


def test_a_huge_expansion_stops_at_its_budget(tmp_path, capsys):
    """(x1 + ... + x20)^8 has 2,220,075 terms: expand stops at the term budget, the model is kept
    as it was written, and within a time budget the run ends by the budget's rule."""
    path = tmp_path / "huge.poly"
    xs = [f"x{i}" for i in range(1, 21)]
    path.write_text(f"input {', '.join(xs)}\nf = ({' + '.join(xs)})^8\noutput f\n")
    assert main(["build", str(path), "--pipeline", "zero-one,expand{max-terms=10000000},cse,factor",
                 "--budget-terms", "300000"]) == 0
    out = capsys.readouterr().out
    assert "budget: the expansions would hold" in out and "more than the term budget of 300000" in out
    factor = next(line for line in out.splitlines() if line.startswith("factor"))
    assert factor.split()[1:3] == ["3", "19"]  # as written: three squares, 19 additions


# ------------------------------------------------------------------------------------------------
# fuzzing the reader: only input errors, and quickly

from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

VALID = [DEMO, (SYSTEMS / "f_and_g.poly").read_text(), (SYSTEMS / "quickstart.poly").read_text()]
PIECES = ["(", ")", "+", "-", "*", "/", "^", "**", ",", "=", "\n", " ", "#", "x", "y", "f", "g", "1", "0",
          "2.5", "1e3", "sin", "cos(", "input", "output", "parameter", "exp(", "1/2", "^-1", "\\", "\t", "é",
          "\x00", ".", "9" * 30, "((", "))", "x^1000", "z", "_", "h"]


def read_or_refuse(text: str) -> None:
    try:
        graph = parse_system(text, "fuzz.poly", "fuzz")
    except SourceError as exc:
        assert exc.path == "fuzz.poly" and exc.line >= 1 and exc.column >= 1
        return
    except InputError:
        return
    graph.verify()


@settings(max_examples=400, deadline=2000, suppress_health_check=[HealthCheck.too_slow])
@given(st.binary(max_size=400))
def test_random_bytes_are_read_or_refused(data):
    read_or_refuse(data.decode("utf-8", "replace"))


@settings(max_examples=400, deadline=2000, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(VALID), st.lists(st.tuples(st.integers(0, 10**6), st.integers(0, 3),
                                                  st.sampled_from(PIECES)), min_size=1, max_size=6))
def test_mutated_systems_are_read_or_refused(text, edits):
    chars = list(text)
    for pos, how, piece in edits:
        i = pos % (len(chars) + 1)
        if how == 0:
            chars[i:i] = list(piece)
        elif how == 1:
            del chars[i:i + len(piece)]
        elif how == 2:
            chars[i:i + 1] = list(piece)
        else:
            chars[i:i] = list(piece * 60)  # deep nesting, long sums
    read_or_refuse("".join(chars))


@settings(max_examples=60, deadline=3000)
@given(st.integers(0, 2**32 - 1))
def test_random_sympy_polynomials_are_one_model_with_their_text(seed):
    """A random polynomial in SymPy and its printed text give one model, whose values are SymPy's."""
    rng = random.Random(seed)
    x, y, z = syms = sp.symbols("x y z")

    def tree(depth: int):
        r = rng.random()
        if depth == 0 or r < 0.25:
            return rng.choice([*syms, sp.Integer(rng.randint(-3, 3)), sp.Rational(rng.randint(1, 5), rng.randint(1, 4))])
        if r < 0.5:
            return sp.Add(*(tree(depth - 1) for _ in range(rng.randint(2, 3))))
        if r < 0.75:
            return sp.Mul(*(tree(depth - 1) for _ in range(rng.randint(2, 3))))
        if r < 0.9:
            return tree(depth - 1)**rng.randint(0, 4)
        return rng.choice([sp.sin, sp.cos])(rng.randint(-2, 2) * x + rng.randint(-1, 1) * y)

    expr = tree(4)
    api = calcgraph.from_sympy({"f": expr}, inputs=syms)
    text = parse_system(f"input x, y, z\nf = {expr}\noutput f\n", "r.poly", "system")
    assert print_text(api) == print_text(text)
    pts = np.array([[0.3, -0.4, 0.7], [-1.1, 0.2, 0.5]])
    ref, pts = exact_values([expr], syms, pts)
    got = Evaluator(api).outputs_at(pts)["f"]
    assert np.allclose(got, ref[:, 0], rtol=1e-12, atol=1e-12 * max(1.0, np.abs(ref).max()))


def test_the_readme_example_runs(tmp_path, monkeypatch):
    """README's "Polynomial systems" library example, as printed."""
    import re

    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    block = next(b for b in re.findall(r"^```python\n(.*?)^```$", readme, re.S | re.M) if "from_sympy" in b)
    monkeypatch.chdir(tmp_path)
    env: dict = {}
    exec(compile(block, "README.md", "exec"), env)  # noqa: S102 - the README's own example
    model, values = env["model"], env["values"]
    assert "void system_eval(const double *x, double *out);" in env["files"]["system.h"]
    x, a0, a1, a2, b0, b1, b2 = sp.symbols("x a0 a1 a2 b0 b1 b2")
    R = sp.resultant(a2 * x**2 + a1 * x + a0, b2 * x**2 + b1 * x + b0, x)
    assert values[0] == pytest.approx(float(R.subs(dict(zip((a0, a1, a2, b0, b1, b2), range(1, 7))))), rel=1e-12)
    assert model.report.final.total < model.report.stages[0].count.total


def test_a_study_takes_a_system_as_its_own_model(tmp_path):
    """A [[mechanism]] may be a .poly file: one row per pipeline, of the form system, whatever the
    study's forms; the row builds."""
    from calcgraph.rows import run_row
    from calcgraph.study.spec import load_study

    (tmp_path / "fg.poly").write_text((SYSTEMS / "f_and_g.poly").read_text())
    (tmp_path / "s.toml").write_text('name = "s"\nforms = ["closed", "tau"]\n[[mechanism]]\npath = "fg.poly"\n'
                                     '[[pipeline]]\nspec = "system"\n[[pipeline]]\nspec = "zero-one"\n')
    study = load_study(tmp_path / "s.toml")
    assert [(r.mechanism, r.form, r.pipeline) for r in study.rows] == [("fg", "system", "system"),
                                                                        ("fg", "system", "zero-one")]
    row = run_row(study.rows[0].job)
    assert row["status"] == "ok" and row["form"] == "system" and row["final"]["mult"] < 46
