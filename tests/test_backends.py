"""The C, Python and NumPy targets: exact printouts on small graphs, the operator count of the
emitted C against the graph's count, and the compiled or imported code against the evaluator and
Pinocchio (H, C, h^G and P = rnea) at random configurations."""

from __future__ import annotations

import ctypes
import importlib.util
import math
import re
import shutil
import subprocess
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from calcgraph.backends._code import Dependencies, Statement, lines_of, module_name
from calcgraph.backends.base import needed
from calcgraph.backends.c import _PREAMBLE, TABLE, CPrinter, _trig2_helper, _trig4_helper, _trig_helper, emit_c
from calcgraph.backends.numpy_batch import NumpyPrinter, emit_numpy
from calcgraph.backends.python import PythonPrinter, emit_python
from calcgraph.backends.text import print_text
from calcgraph.api import build
from calcgraph.compiler.counting import OpCount, count
from calcgraph.compiler.errors import GraphError
from calcgraph.compiler.evaluate import model_arrays
from calcgraph.compiler.loading import load_mechanism
from calcgraph.compiler.textio import parse_graph
from mechanisms import random_mechanism
from reference import PinocchioReference

ROOT = Path(__file__).resolve().parent.parent
GCC = ["gcc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic"]
PAPER_PIPELINE = ["paper"]
REDUCTION = "zero-one,expand,trig,cse,products,monomials"
"""A reduction for the random tree: the paper's pipeline starts from a subgraph (Q*, e*) that is
closed only for the paper robot."""

TOY = """
q_1 = coordinate(1)
q_2 = coordinate(2)
S_1 = sin(q_1)
K_1 = cos(q_1)
K_2 = cos(q_2)
m = parameter(2.5)
H_1_1 = m*S_1^2 + 1/3
H_1_2 = K_1*K_2
H_2_2 = 0
C_1_2_1 = -S_1*K_2
hG_2 := m*K_2^3 - 2*S_1
outputs H_1_1, H_1_2, H_2_2, C_1_2_1, hG_2
"""


def toy() -> object:
    g = parse_graph(TOY)
    g.name = "toy arm"
    return g


# ------------------------------------------------------------------------------------ helpers
def compile_c(files: dict[str, str], where: Path, *defines: str) -> ctypes.CDLL:
    """Write the C target into ``where``, compile it with the issue's flags into a shared object."""
    where.mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        (where / name).write_text(text)
    src = next(where / n for n in files if n.endswith(".c"))
    lib = where / (src.stem + "".join(d.lower() for d in defines) + ".so")
    r = subprocess.run([*GCC, *defines, "-shared", "-fPIC", str(src), "-o", str(lib), "-lm"],
                       capture_output=True, text=True)
    assert r.returncode == 0 and not r.stderr, r.stderr
    return ctypes.CDLL(str(lib))


def import_file(path: Path) -> object:
    spec = importlib.util.spec_from_file_location(path.stem, path)
    mod = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
    spec.loader.exec_module(mod)  # type: ignore[union-attr]
    return mod


def import_target(files: dict[str, str], where: Path) -> object:
    where.mkdir(parents=True, exist_ok=True)
    (name, text), = files.items()
    (where / name).write_text(text)
    return import_file(where / name)


class CModel:
    """The compiled C target called through ctypes."""

    def __init__(self, lib: ctypes.CDLL, name: str, n: int):
        self.lib, self.name, self.n = lib, name, n

    def _f(self, function: str):
        return getattr(self.lib, f"{self.name}_{function}")

    @staticmethod
    def _p(a: np.ndarray):
        return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))

    def model(self, q):
        n = self.n
        q = np.ascontiguousarray(q, dtype=float)
        H, C, hG = np.full((n, n), np.nan), np.full((n, n, n), np.nan), np.full(n, np.nan)
        self._f("model")(self._p(q), self._p(H), self._p(C), self._p(hG))
        return H, C, hG

    def inertia(self, q):
        q = np.ascontiguousarray(q, dtype=float)
        H = np.full((self.n, self.n), np.nan)
        self._f("inertia")(self._p(q), self._p(H))
        return H

    def tau(self, q, qd, qdd):
        args = [np.ascontiguousarray(a, dtype=float) for a in (q, qd, qdd)]
        out = np.full(self.n, np.nan)
        self._f("tau")(*(self._p(a) for a in args), self._p(out))
        return out

    def closure(self, q):
        q = np.ascontiguousarray(q, dtype=float)
        B = np.full((self.n, 6), np.nan)
        self._f("closure")(self._p(q), self._p(B))
        return B


_C_TOKEN = re.compile(r"\s*(\d+\.\d*(?:[eE][+-]?\d+)?|\d+(?:[eE][+-]?\d+)?|[A-Za-z_]\w*|\S)")


def c_function(source: str, name: str) -> list[str]:
    """The statements of the C function ``name``; for a function split into parts, those of its
    parts in turn, without the loads and stores of the temporaries that cross parts."""
    start = source.index(f"void {name}(")
    body = source[source.index("{", start) + 1:source.index("\n}", start)]
    statements = [s.strip() for s in body.split(";") if s.strip()]
    parts = [re.fullmatch(r"(cg_\w+_\d+)\(.*\)", s) for s in statements[1:]]
    if not statements[0].startswith("double cg_w[") or not all(parts):
        return statements
    return [s for m in parts for s in c_function(source, m.group(1))  # type: ignore[union-attr]
            if not re.fullmatch(r"(const double \w+ = )?cg_w\[\d+\]( = \w+)?", s)]


def c_operators(statements: list[str]) -> OpCount:
    """Operators in C statements: binary * + -, sine and cosine calls (cg_sincos is one of each,
    cg_sincos2 two of each, cg_sincos4 four); unary signs, declarations, loads
    and stores are free. Only the functions' statements are counted, never the helpers' bodies."""
    mult = add = sin = cos = 0
    for st in statements:
        assert "/" not in st, st
        st = re.sub(r"^(const )?double ", "", st)
        if re.fullmatch(r"\w+(, \w+)*", st):  # double S, C (or S0, C0, S1, C1)
            continue
        if st.startswith("cg_sincos2("):  # cg_sincos2(x0, x1, &S0, &C0, &S1, &C1): the angles are plain names
            assert re.fullmatch(r"cg_sincos2\(\w+, \w+(, &\w+){4}\)", st), st
            sin, cos = sin + 2, cos + 2
            continue
        if st.startswith("cg_sincos4("):  # four angles, then their eight sines and cosines
            assert re.fullmatch(r"cg_sincos4\(\w+(, \w+){3}(, &\w+){8}\)", st), st
            sin, cos = sin + 4, cos + 4
            continue
        if st.startswith("cg_sincos("):
            assert re.fullmatch(r"cg_sincos\(\w+(, &\w+){2}\)", st), st
        rhs = st.split("=", 1)[1] if "=" in st else st
        tokens = _C_TOKEN.findall(rhs)
        prev = None
        for tok in tokens:
            if tok == "cg_sincos":
                sin, cos = sin + 1, cos + 1
            elif tok.startswith("cg_sincos"):
                raise AssertionError(f"unknown trig call {tok} in {st}")
            elif tok in ("cg_sin", "sin"):
                sin += 1
            elif tok in ("cg_cos", "cos"):
                cos += 1
            elif tok == "*":
                mult += 1
            elif tok in "+-" and prev is not None and prev not in "(,*+-&":
                add += 1
            prev = tok
    return OpCount(mult, add, sin, cos)


def compare(got, expected, atol, what):
    np.testing.assert_allclose(got, expected, rtol=0, atol=atol, err_msg=what)


# ------------------------------------------------------------------------------------ printouts
TOY_C_TEMPORARIES = """\
    const double q_1 = q[0];
    double S_1, K_1;
    cg_sincos(q_1, &S_1, &K_1);
    const double q_2 = q[1];
    const double K_2 = cg_cos(q_2);
    const double m = 2.5;
    const double C_1_2_1 = -K_2*S_1;
    const double H_1_1 = S_1*S_1*m + 0.3333333333333333;
    const double H_1_2 = K_1*K_2;
    const double hG_2 = K_2*K_2*K_2*m - 2.0*S_1;
"""
"""The temporaries of the toy in C: the sines and cosines first (the sine and cosine of q_1 from
one call), then the level order."""


def test_c_model_printout():
    """The sines and cosines first, then the entries two at a time, the constant pairs first, each
    pair right after the temporaries it needs (the same statements as TOY_C_TEMPORARIES)."""
    text = CPrinter(toy()).filler("model")
    assert text == """\
void toy_arm_model(const double *CG_RESTRICT q, double *CG_RESTRICT H, double *CG_RESTRICT C, double *CG_RESTRICT hG)
{
    const double q_1 = q[0];
    double S_1, K_1;
    cg_sincos(q_1, &S_1, &K_1);
    const double q_2 = q[1];
    const double K_2 = cg_cos(q_2);
    cg_store2(&C[4], 0.0, 0.0);
    cg_store2(&C[6], 0.0, 0.0);
    const double m = 2.5;
    const double H_1_1 = S_1*S_1*m + 0.3333333333333333;
    const double H_1_2 = K_1*K_2;
    cg_store2(&H[0], H_1_1, H_1_2);
    const double H_2_2 = 0.0;
    cg_store2(&H[2], H_1_2, H_2_2);
    const double C_1_2_1 = -K_2*S_1;
    cg_store2(&C[0], 0.0, C_1_2_1);
    cg_store2(&C[2], C_1_2_1, 0.0);
    const double hG_2 = K_2*K_2*K_2*m - 2.0*S_1;
    cg_store2(&hG[0], 0.0, hG_2);
}
"""
    temporaries = [x.strip() for x in TOY_C_TEMPORARIES.splitlines()] + ["const double H_2_2 = 0.0;"]
    assert sorted(x.strip() for x in text.splitlines()[2:-1] if "cg_store2" not in x) == sorted(temporaries)


def test_c_odd_array_ends_with_a_plain_store():
    """An array of odd size (H of one joint): its last entry is a plain store."""
    g = parse_graph("q_1 = coordinate(1)\nK = cos(q_1)\nH_1_1 = 2*K\nhG_1 = K\noutputs H_1_1, hG_1\n")
    assert lines_of(CPrinter(g).stores("H")) == ["H[0] = H_1_1;"]
    assert lines_of(CPrinter(g).stores("C")) == ["C[0] = 0.0;"]


def test_c_tau_printout():
    """P from the temporaries: zero entries left out, 2·q̇_2·q̇_1 for the C^1_21 = C^1_12 pair;
    the zero output H_2_2 is not computed at all."""
    assert CPrinter(toy()).tau() == """\
void toy_arm_tau(const double *CG_RESTRICT q, const double *CG_RESTRICT qd, const double *CG_RESTRICT qdd, \
double *CG_RESTRICT tau)
{
""" + TOY_C_TEMPORARIES + """\
    const double qd_1 = qd[0];
    const double qd_2 = qd[1];
    const double qdd_1 = qdd[0];
    const double qdd_2 = qdd[1];
    const double w_2_1 = 2.0*qd_1*qd_2;
    tau[0] = H_1_1*qdd_1 + H_1_2*qdd_2 + C_1_2_1*w_2_1;
    tau[1] = hG_2 + H_1_2*qdd_1;
}
"""


def test_c_header():
    h = emit_c(toy())["toy_arm.h"]
    assert "#define TOY_ARM_DOF 2\n#define TOY_ARM_NQ 2\n#define TOY_ARM_NV 2\n" in h and "#ifndef TOY_ARM_H\n" in h and 'extern "C" {' in h
    assert "void toy_arm_model(const double *q, double *H, double *C, double *hG);\n" in h
    assert "void toy_arm_tau(const double *q, const double *qd, const double *qdd, double *tau);\n" in h
    assert "closure" not in h


def test_python_printout():
    assert PythonPrinter(toy()).filler("model") == '''\
def model(q):
    """H (n, n), C (n, n, n) with C[i, k, l] = C^i_kl, and h^G (n,) at the configuration q."""
    if len(q) != NQ:
        raise ValueError(f"q has {len(q)} values; the model has {NQ} coordinates")
    H_2_2 = 0.0
    m = 2.5
    q_1 = float(q[0])
    q_2 = float(q[1])
    S_1 = sin(q_1)
    K_1 = cos(q_1)
    K_2 = cos(q_2)
    C_1_2_1 = -K_2*S_1
    H_1_1 = S_1*S_1*m + 0.3333333333333333
    H_1_2 = K_1*K_2
    hG_2 = K_2*K_2*K_2*m - 2.0*S_1
    _H = np.array([
        H_1_1, H_1_2,
        H_1_2, H_2_2]).reshape(2, 2)
    _C = np.array([
        0.0, C_1_2_1,
        C_1_2_1, 0.0,
        0.0, 0.0,
        0.0, 0.0]).reshape(2, 2, 2)
    _hG = np.array([
        0.0, hG_2])
    return _H, _C, _hG
'''
    assert PythonPrinter(toy()).tau().endswith('''\
    w_2_1 = 2.0*qd_1*qd_2
    return np.array([
        H_1_1*qdd_1 + H_1_2*qdd_2 + C_1_2_1*w_2_1,
        hG_2 + H_1_2*qdd_1])
''')


def test_numpy_printout():
    """Blocks of configurations, batch-last results (zero rows never written), dead arrays freed."""
    assert NumpyPrinter(toy()).filler("model") == '''\
def model(Q, out=None):
    """H (N, n, n), C (N, n, n, n) with C[j, i, k, l] = C^i_kl, and h^G (N, n) at the configurations Q (N, n).

    out: what an earlier call returned for as many configurations, to be filled again in place.
    """
    _q = _columns(Q, 'Q', NQ, False)
    _N = _q.shape[0]
    _H, _C, _hG = _results(out, _N, ((2, 2), (3,)), ((2, 2, 2), (0, 3, 4, 5, 6, 7)), ((2,), (0,)))
    for _s in range(0, _N, CHUNK):
        _e = _s + CHUNK
        H_2_2 = 0.0
        m = 2.5
        q_1 = _q[_s:_e, 0]
        q_2 = _q[_s:_e, 1]
        S_1, K_1 = _sincos(q_1)
        K_2 = np.cos(q_2)
        del q_2
        del q_1
        C_1_2_1 = -K_2*S_1
        H_1_1 = S_1*S_1*m + 0.3333333333333333
        H_1_2 = K_1*K_2
        del K_1
        hG_2 = K_2*K_2*K_2*m - 2.0*S_1
        _H[0, _s:_e] = H_1_1
        _H[1, _s:_e] = _H[2, _s:_e] = H_1_2
        _C[1, _s:_e] = _C[2, _s:_e] = C_1_2_1
        _hG[1, _s:_e] = hG_2
    return _H.reshape(2, 2, _N).transpose(2, 0, 1), _C.reshape(2, 2, 2, _N).transpose(3, 0, 1, 2), _hG.T
'''


def test_numpy_out_refills_in_place(tmp_path):
    nb = import_target(emit_numpy(toy(), chunk=3), tmp_path)
    rng = np.random.default_rng(9)
    Q1, Q2 = rng.uniform(-3, 3, (10, 2)), rng.uniform(-3, 3, (10, 2))
    first = nb.model(Q1)
    for a in first:
        a[...] = 7.0  # every entry, the zero ones too, must be written again
    again = nb.model(Q2, out=first)
    fresh = nb.model(Q2)
    for a, b, c in zip(first, again, fresh):
        assert np.shares_memory(a, b) and np.array_equal(a, c) and np.array_equal(b, c)
    P = nb.tau(Q1, Q1, Q1)
    P2 = nb.tau(Q2, Q2, Q2, out=P)
    assert np.shares_memory(P, P2) and np.array_equal(P, nb.tau(Q2, Q2, Q2))
    with pytest.raises(ValueError, match="earlier call returned for 10"):
        nb.model(Q2, out=(np.zeros((10, 2, 2)), np.zeros((10, 2, 2, 2)), np.zeros((10, 2))))
    with pytest.raises(ValueError, match="earlier call"):
        nb.model(Q2[:5], out=first)
    with pytest.raises(ValueError, match=r"shape \(N, 2\)"):
        nb.model(np.zeros((4, 3)))


def test_text_target_unchanged_by_the_subset_walk():
    """The text printout still walks every live variable (backends.base.program's default)."""
    assert print_text(toy()).splitlines()[2:] == [
        "H_2_2 = 0", "m = 2.5", "K_1 = cos(q_1)", "K_2 = cos(q_2)", "S_1 = sin(q_1)",
        "C_1_2_1 = -K_2*S_1", "H_1_1 = S_1^2*m + 1/3", "H_1_2 = K_1*K_2", "hG_2 = K_2*K_2*K_2*m - 2*S_1"]


def test_module_name():
    g = toy()
    assert module_name(g) == "toy_arm"
    g.meta["mechanism"] = "6-dof arm (v2)"
    assert module_name(g) == "m6_dof_arm__v2_"


# ------------------------------------------------------------------------------------ names, errors
AWKWARD = """
q_1 = coordinate(1)
sin = sin(q_1)
int = cos(q_1)
C = 3*sin*int
double = C - 1/4
H_1_1 = double^2 + int
tau = 2*C
hG_1 = tau + sin
C_1_1_1 = C
outputs H_1_1, C_1_1_1, hG_1
"""


def test_awkward_names_compile_and_agree(tmp_path):
    """Variables called like C keywords, math functions or the functions' arguments are renamed."""
    g = parse_graph(AWKWARD)
    g.name = "awkward"
    lib = compile_c(emit_c(g), tmp_path / "c")
    py = import_target(emit_python(g), tmp_path / "py")
    nb = import_target(emit_numpy(g), tmp_path / "nb")
    cm = CModel(lib, "awkward", 1)
    Q = np.random.default_rng(3).uniform(-4, 4, (20, 1))
    ref = model_arrays(g, Q)
    H, C, hG = nb.model(Q)
    for t, q in enumerate(Q):
        for got in (cm.model(q), py.model(q), (H[t], C[t], hG[t])):
            for k, v in zip(("H", "C", "hG"), got):
                compare(v, ref[k][t], 1e-12, k)
    source = emit_c(g)["awkward.c"]
    assert "double sin_, int_;" in source and "const double C_ = " in source and "double_*double_" in source


def test_odd_mechanism_name_and_unused_coordinates(tmp_path):
    """A name that would end a C comment or a docstring, and a function that reads no q (H is
    constant here), still compile silently and import."""
    g = parse_graph("q_1 = coordinate(1)\nH_1_1 = 2\nhG_1 = 3*q_1\noutputs H_1_1, hG_1\n")
    g.name = 'odd */ name """ \\'
    name = module_name(g)
    assert name == "odd____name______"
    files = emit_c(g)
    assert "(void)q" in c_function(files[f"{name}.c"], f"{name}_inertia")
    assert "(void)qd" in c_function(files[f"{name}.c"], f"{name}_tau")
    cm = CModel(compile_c(files, tmp_path / "c"), name, 1)
    assert cm.inertia(np.array([0.5]))[0, 0] == 2.0 and cm.model(np.array([0.5]))[2][0] == 1.5
    py = import_target(emit_python(g), tmp_path / "py")
    nb = import_target(emit_numpy(g), tmp_path / "nb")
    assert py.model([0.5])[2][0] == 1.5 and nb.model([[0.5], [1.0]])[2][:, 0].tolist() == [1.5, 3.0]


def test_a_symbolic_parameter_is_read_from_the_constants():
    """A parameter without a value: every function takes the constants k, which params(theta)
    computes (tests/test_symbolic_code.py checks symbolic models in full)."""
    g = parse_graph("q_1 = coordinate(1)\nm = parameter(?)\nH_1_1 = m*q_1\noutputs H_1_1\n")
    files = emit_c(g)
    (header,) = [t for n, t in files.items() if n.endswith(".h")]
    assert "_params(const double *theta, double *k);" in header and "_NK 1" in header


def test_foreign_output_is_refused():
    g = parse_graph("q_1 = coordinate(1)\nX = 2*q_1\noutputs X\n")
    with pytest.raises(GraphError, match="output 'X' is not an entry"):
        emit_python(g)
    g = parse_graph("q_1 = coordinate(1)\nH_1_2 = 2*q_1\noutputs H_1_2\n")
    with pytest.raises(GraphError, match="outside the 1x1 H"):
        emit_c(g)


# ------------------------------------------------------------------------------------ op counts
def test_op_count_of_the_toy():
    g = toy()
    source = emit_c(g)["toy_arm.c"]
    assert c_operators(c_function(source, "toy_arm_model")) == count(g) == OpCount(8, 2, 1, 2)


CLOSED = """
q_1 = coordinate(1)
q_2 = coordinate(2)
S_1 = sin(q_1)
K_1 = cos(q_1)
S_2 = sin(q_2)
K_2 = cos(q_2)
A = K_1*K_2 - S_1*S_2
H_1_1 = 2*A + 1
H_2_2 = A*S_1
hG_1 = 9.81*K_1
B_1_1 = A*K_2 - 0.5
B_2_6 := S_2^4 + 3*S_2
outputs H_1_1, H_2_2, hG_1, B_1_1, B_2_6
"""


def test_closure_is_emitted_on_its_own(tmp_path):
    """B Σ goes to NAME_closure only; each function costs exactly what its outputs need."""
    g = parse_graph(CLOSED)
    g.name = "closed"
    source = emit_c(g)["closed.c"]
    model_outputs = ["H_1_1", "H_2_2", "hG_1"]
    assert c_operators(c_function(source, "closed_model")) == count(g, needed(g, model_outputs))
    assert c_operators(c_function(source, "closed_closure")) == count(g, needed(g, ["B_1_1", "B_2_6"]))
    assert "B" not in "".join(c_function(source, "closed_model"))
    cm = CModel(compile_c(emit_c(g), tmp_path / "c"), "closed", 2)
    py = import_target(emit_python(g), tmp_path / "py")
    nb = import_target(emit_numpy(g), tmp_path / "nb")
    Q = np.random.default_rng(5).uniform(-3, 3, (10, 2))
    ref = model_arrays(g, Q)["B"]
    nbB = nb.closure(Q)
    assert nbB.shape == (10, 2, 6)
    for t, q in enumerate(Q):
        for got in (cm.closure(q), py.closure(q), nbB[t]):
            compare(got, ref[t], 1e-12, "B")


# ------------------------------------------------------------------------------------ sin and cos
def test_inline_sincos_agrees_with_libm(tmp_path):
    """cg_sincos (table and Taylor) against libm, near the table's nodes, far out and beyond the
    1e5 fallback; and -DCALCGRAPH_LIBM_TRIG is libm itself."""
    g = parse_graph("q_1 = coordinate(1)\nS = sin(q_1)\nK = cos(q_1)\nH_1_1 = S\nhG_1 = K\n"
                    "outputs H_1_1, hG_1\n")
    g.name = "trig"
    files = emit_c(g)
    rng = np.random.default_rng(11)
    nodes = np.arange(-200, 200) * (2 * np.pi / TABLE)
    x = np.concatenate([rng.uniform(-4, 4, 4000), rng.uniform(-1e5, 1e5, 2000), nodes,
                        nodes + 1e-9, nodes - np.pi / TABLE, [0.0, -0.0, 1e-300, 99999.9, 1e5, -3e7, 1e12]])
    for defines, tol in (((), 2.3e-16), (("-DCALCGRAPH_LIBM_TRIG",), 0.0)):
        cm = CModel(compile_c(files, tmp_path / "trig", *defines), "trig", 1)
        err = 0.0
        for v in x:
            H, _, hG = cm.model(np.array([v]))
            err = max(err, abs(H[0, 0] - math.sin(v)), abs(hG[0] - math.cos(v)))
        assert err <= tol, (defines, err)


SINCOS2_HARNESS = r"""
#include <float.h>
#include <math.h>
#if defined(__SSE2__) && !defined(CALCGRAPH_NO_SIMD)
#include <emmintrin.h>
#endif
HELPERS
/* the angles two by two through cg_sincos2, and one by one through cg_sincos */
void cg_test(long n, const double *x, double *s2, double *c2, double *s1, double *c1)
{
    long i;
    for (i = 0; i + 1 < n; i += 2)
        cg_sincos2(x[i], x[i + 1], &s2[i], &c2[i], &s2[i + 1], &c2[i + 1]);
    for (i = 0; i < n; i++)
        cg_sincos(x[i], &s1[i], &c1[i]);
}
/* four by four through cg_sincos4 (n a multiple of 4) */
void cg_test4(long n, const double *x, double *s, double *c)
{
    long i;
    for (i = 0; i + 3 < n; i += 4)
        cg_sincos4(x[i], x[i + 1], x[i + 2], x[i + 3], &s[i], &c[i], &s[i + 1], &c[i + 1],
                   &s[i + 2], &c[i + 2], &s[i + 3], &c[i + 3]);
}
"""


def _cpu_has(flag: str) -> bool:
    """Whether this (Linux) machine's CPU has ``flag`` (e.g. avx2), from /proc/cpuinfo."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return False
    return any(flag in line.split() for line in text.splitlines() if line.startswith("flags"))


AVX2 = [("-mavx2",)] if _cpu_has("avx2") else []
"""The build with cg_sincos4's AVX lanes, where this machine can run it."""


@pytest.mark.parametrize("defines", [(), ("-DCALCGRAPH_NO_SIMD",), *AVX2])
def test_sincos2_agrees_with_libm_and_cg_sincos(tmp_path, defines):
    """cg_sincos2 (SSE2 lanes, or one angle after the other) and cg_sincos4 (AVX lanes with
    -mavx2, else two cg_sincos2) over 2*10^5 random angles in [-1e5, 1e5] and [-4, 4] and near the
    table's nodes, and groups with one lane beyond 1e5 (or NaN, or infinite): libm to 2.3e-16, and
    cg_sincos to the bit."""
    src = SINCOS2_HARNESS.replace("HELPERS", _PREAMBLE + _trig_helper() + _trig2_helper() + _trig4_helper())
    src = src.replace("#include <emmintrin.h>", "#include <emmintrin.h>\n#endif\n#if defined(__AVX2__)\n#include <immintrin.h>")
    (tmp_path / "h.c").write_text(src)
    lib = tmp_path / ("h" + "".join(d.lower() for d in defines) + ".so")
    r = subprocess.run([*GCC, *defines, "-shared", "-fPIC", str(tmp_path / "h.c"), "-o", str(lib), "-lm"],
                       capture_output=True, text=True)
    assert r.returncode == 0 and not r.stderr, r.stderr
    test = ctypes.CDLL(str(lib)).cg_test
    rng = np.random.default_rng(23)
    nodes = np.arange(-500, 500) * (2 * np.pi / TABLE)
    far = rng.uniform(-1e5, 1e5, 6000)
    far[::2] = rng.choice([1e5, -1e5, 1.5e5, -3e7, 1e300, np.inf, -np.inf, np.nan], 3000)  # lane 0 out of range
    x = np.concatenate([rng.uniform(-1e5, 1e5, 150_000), rng.uniform(-4, 4, 50_000), nodes, nodes + 1e-12,
                        nodes - np.pi / TABLE, far, far[::-1], [0.0, -0.0, 1e-300, -1e-300, 99999.99, -99999.99]])
    out = [np.full(len(x), np.nan) for _ in range(4)]
    p = CModel._p
    test(ctypes.c_long(len(x)), p(x), *(p(a) for a in out))
    s2, c2, s1, c1 = out
    assert np.array_equal(s2, s1, equal_nan=True) and np.array_equal(c2, c1, equal_nan=True)
    m = len(x) // 4 * 4
    s4, c4 = np.full(m, np.nan), np.full(m, np.nan)
    ctypes.CDLL(str(lib)).cg_test4(ctypes.c_long(m), p(x), p(s4), p(c4))
    assert np.array_equal(s4, s1[:m], equal_nan=True) and np.array_equal(c4, c1[:m], equal_nan=True)
    finite = np.isfinite(x)
    assert np.isnan(s2[~finite]).all() and np.isnan(c2[~finite]).all()
    libm_s = np.array([math.sin(v) for v in x[finite]])
    libm_c = np.array([math.cos(v) for v in x[finite]])
    err = max(np.abs(s2[finite] - libm_s).max(), np.abs(c2[finite] - libm_c).max())
    assert err <= 2.3e-16, err
    big = finite & (np.abs(x) >= 1e5)  # beyond the limit: libm itself
    assert np.array_equal(s2[big], libm_s[big[finite]]) and np.array_equal(c2[big], libm_c[big[finite]])


ANGLES = """
q_1 = coordinate(1)
q_2 = coordinate(2)
q_3 = coordinate(3)
Z_12 = q_1 + q_2
Z_123 = q_3 + Z_12
S_1 = sin(q_1)
K_1 = cos(q_1)
S_2 = sin(q_2)
K_2 = cos(q_2)
S_3 = sin(q_3)
K_3 = cos(q_3)
S_12 = sin(Z_12)
K_12 = cos(Z_12)
S_123 = sin(Z_123)
K_123 = cos(Z_123)
H_1_1 = 3*S_1*K_2 + K_12*K_12 + 1
H_1_2 = S_12*K_3 - 2*S_123
H_2_2 = K_1*S_2 + S_3*K_123
H_3_3 = K_123 + 4
H_1_3 = S_3*S_12
C_1_2_3 = K_1*S_123 - S_2
hG_3 := S_1*K_1 + K_2*K_3
outputs H_1_1, H_1_2, H_2_2, H_3_3, H_1_3, C_1_2_3, hG_3
"""


def test_angles_go_four_by_four(tmp_path):
    """Five angles (three coordinates and two sums): one cg_sincos4 and one cg_sincos in each
    function, before any store, with the graph's operator count; compiled with and without
    -DCALCGRAPH_NO_SIMD and -DCALCGRAPH_LIBM_TRIG, and with -mavx2 where the CPU has it (the four
    AVX lanes), against the evaluator to 1e-10, with angles beyond 1e5 in one lane only (the SIMD
    and plain builds agree to the bit)."""
    g = parse_graph(ANGLES)
    g.name = "angles"
    files = emit_c(g)
    source = files["angles.c"]
    for function, outputs in (("model", None), ("inertia", g.match(["H_*"]))):
        body = c_function(source, f"angles_{function}")
        pairs = [s for s in body if s.startswith("cg_sincos4(")]
        singles = [s for s in body if s.startswith("cg_sincos(")]
        assert len(pairs) == 1 and len(singles) == 1 and "cg_sincos2(" not in "".join(body), body
        first_store = next(i for i, s in enumerate(body) if "cg_store2(" in s or re.match(r"\w+\[\d+\] = ", s))
        assert all(body.index(s) < first_store for s in pairs + singles)
        expected = count(g) if outputs is None else count(g, needed(g, outputs))
        assert c_operators(body) == expected
    tau = c_function(source, "angles_tau")
    assert len([s for s in tau if s.startswith("cg_sincos4(")]) == 1
    rng = np.random.default_rng(17)
    Q = [rng.uniform(-np.pi, np.pi, (12, 3)), rng.uniform(-1e3, 1e3, (4, 3))]
    for k in range(3):  # one coordinate beyond 1e5: one lane of a pair, and the sums it enters
        for v in (2.5e5, -1.0e5, 7.0e6):
            q = rng.uniform(-np.pi, np.pi, (1, 3))
            q[0, k] = v
            Q.append(q)
    Q.append(np.array([[0.5, -1.0e5 - 0.25, 1.0e5 + 0.5]]))  # q_1 + q_2 just within, q_2 beyond
    Q = np.vstack(Q)
    ref = model_arrays(g, Q)
    Qd, Qdd = rng.normal(0, 2, Q.shape), rng.normal(0, 2, Q.shape)
    results = {}
    for defines in ((), ("-DCALCGRAPH_NO_SIMD",), ("-DCALCGRAPH_LIBM_TRIG",),
                    ("-DCALCGRAPH_NO_SIMD", "-DCALCGRAPH_LIBM_TRIG"), *AVX2):
        cm = CModel(compile_c(files, tmp_path, *defines), "angles", 3)
        got = results[defines] = [(cm.model(q), cm.inertia(q), cm.tau(q, qd, qdd)) for q, qd, qdd in zip(Q, Qd, Qdd)]
        for t, ((H, C, hG), Hi, P) in enumerate(got):
            for k, v in (("H", H), ("C", C), ("hG", hG)):
                compare(v, ref[k][t], 1e-10, f"{defines} {k} at {Q[t]}")
            compare(Hi, ref["H"][t], 1e-10, f"{defines} inertia at {Q[t]}")
            expected = ref["H"][t] @ Qdd[t] + np.einsum("ikl,k,l->i", ref["C"][t], Qd[t], Qd[t]) + ref["hG"][t]
            compare(P, expected, 1e-10 * max(1.0, np.abs(expected).max()), f"{defines} tau at {Q[t]}")
    for simd in ((), *AVX2):
        for a, b in zip(results[simd], results[("-DCALCGRAPH_NO_SIMD",)]):
            for x, y in zip(a[0] + (a[1], a[2]), b[0] + (b[1], b[2])):
                assert np.array_equal(x, y)


# ------------------------------------------------------------------------------------ against Pinocchio
MECHANISMS = {
    "paper": lambda: load_mechanism(ROOT / "examples" / "paper_6dof.toml"),
    "tree": lambda: random_mechanism(3, 6, tree=True, prismatic=0.3),
}
CASES = [("paper", "zero-one"), *(("paper", p) for p in PAPER_PIPELINE), ("tree", "zero-one"), ("tree", REDUCTION)]


@pytest.fixture(scope="module", params=CASES, ids=lambda mp: f"{mp[0]}-{mp[1].split(',')[-1]}")
def built(request, tmp_path_factory):
    """A mechanism after a pipeline, with its three targets compiled or imported."""
    mech_name, pipeline = request.param
    mech = MECHANISMS[mech_name]()
    graph = build(mech, pipeline).graph
    where = tmp_path_factory.mktemp(f"{mech_name}-{pipeline}")
    name = module_name(graph)
    return {
        "mech": mech, "graph": graph, "pipeline": pipeline, "c_files": emit_c(graph),
        "c": CModel(compile_c(emit_c(graph), where / "c"), name, mech.n),
        "python": import_target(emit_python(graph), where / "py"),
        "numpy": import_target(emit_numpy(graph, chunk=7), where / "nb"),
    }


def test_random_tree_has_what_it_should():
    mech = MECHANISMS["tree"]()
    assert not all(j.revolute for j in mech.joints) and any(j.revolute for j in mech.joints)
    parents = [j.parent for j in mech.joints]
    assert len(set(parents)) < len(parents)  # a joint with two children: a tree, not a chain


def test_emitted_c_costs_what_the_graph_counts(built):
    g = built["graph"]
    name = module_name(g)
    source = built["c_files"][f"{name}.c"]
    assert c_operators(c_function(source, f"{name}_model")) == count(g)
    assert c_operators(c_function(source, f"{name}_inertia")) == count(g, needed(g, g.match(["H_*"])))
    for function in ("model", "inertia", "tau"):
        body = c_function(source, f"{name}_{function}")
        trig = [s for s in body if "cg_sin" in s or "cg_cos" in s]
        calls = [re.match(r"\w+\((\w+)(?:, (\w+), &)?", s) for s in trig]
        angles = [a for m in calls for a in m.groups() if a]  # type: ignore[union-attr]
        assert len(angles) == len(set(angles))  # each angle's sine and cosine come from one call
        pairs = [s for s in trig if s.startswith("cg_sincos2(")]
        assert len([s for s in trig if s.startswith("cg_sincos(")]) <= 1  # the angles two by two
        assert pairs or len(angles) < 2


def _samples(n: int, count: int, seed: int):
    rng = np.random.default_rng(seed)
    return (rng.uniform(-np.pi, np.pi, (count, n)), rng.normal(0, 2, (count, n)),
            rng.normal(0, 2, (count, n)))


def test_targets_match_the_evaluator(built):
    g, n = built["graph"], built["mech"].n
    Q, Qd, Qdd = _samples(n, 40, 1)
    ref = model_arrays(g, Q)
    nH, nC, nhG = built["numpy"].model(Q)
    assert nH.shape == (40, n, n) and nC.shape == (40, n, n, n) and nhG.shape == (40, n)
    compare(built["numpy"].inertia(Q), ref["H"], 1e-10, "numpy H")
    for t, q in enumerate(Q):
        for target, got in (("c", built["c"].model(q)), ("python", built["python"].model(q)),
                            ("numpy", (nH[t], nC[t], nhG[t]))):
            for k, v in zip(("H", "C", "hG"), got):
                compare(v, ref[k][t], 1e-10, f"{target} {k} at {q}")
        compare(built["c"].inertia(q), ref["H"][t], 1e-10, "c inertia")
        compare(built["python"].inertia(q), ref["H"][t], 1e-10, "python inertia")


def test_targets_match_pinocchio(built):
    n = built["mech"].n
    ref = PinocchioReference(built["mech"])
    Q, Qd, Qdd = _samples(n, 15, 2)
    nH, nC, nhG = built["numpy"].model(Q)
    ntau = built["numpy"].tau(Q, Qd, Qdd)
    assert ntau.shape == (15, n)
    for t in range(len(Q)):
        q, qd, qdd = Q[t], Qd[t], Qdd[t]
        expected = {"H": ref.H(q), "C": ref.C(q), "hG": ref.hG(q)}
        rnea = ref.rnea(q, qd, qdd)
        for target, got in (("c", built["c"].model(q)), ("python", built["python"].model(q)),
                            ("numpy", (nH[t], nC[t], nhG[t]))):
            for k, v in zip(("H", "C", "hG"), got):
                compare(v, expected[k], 1e-9, f"{target} {k} at q={q}")
        compare(built["c"].tau(q, qd, qdd), rnea, 1e-9, f"c tau at q={q}")
        compare(built["python"].tau(q, qd, qdd), rnea, 1e-9, f"python tau at q={q}")
        compare(ntau[t], rnea, 1e-9, f"numpy tau at q={q}")


@pytest.mark.parametrize("defines", [("-DCALCGRAPH_NO_SIMD",), ("-DCALCGRAPH_LIBM_TRIG",),
                                     ("-DCALCGRAPH_NO_SIMD", "-DCALCGRAPH_LIBM_TRIG")])
def test_c_variants_match_the_evaluator(built, defines, tmp_path):
    """The plain-C stores (-DCALCGRAPH_NO_SIMD: the same values as the SSE2 ones, to the bit) and
    libm's sine and cosine (-DCALCGRAPH_LIBM_TRIG) compile silently and agree with the evaluator;
    so do angles beyond 1e5, where the inline sincos falls back to libm."""
    g, n = built["graph"], built["mech"].n
    name = module_name(g)
    cm = CModel(compile_c(built["c_files"], tmp_path, *defines), name, n)
    Q = np.vstack([_samples(n, 10, 3)[0], np.full((1, n), 2.5e5), np.full((1, n), -1.0e5)])
    ref = model_arrays(g, Q)
    for t, q in enumerate(Q):
        got, fast = cm.model(q), built["c"].model(q)
        for k, v, w in zip(("H", "C", "hG"), got, fast):
            compare(v, ref[k][t], 1e-10 * max(1.0, np.abs(ref[k][t]).max()), f"{defines} {k} at {q}")
            if "-DCALCGRAPH_LIBM_TRIG" not in defines:
                assert np.array_equal(v, w), (defines, k)
        compare(cm.inertia(q), ref["H"][t], 1e-10 * max(1.0, np.abs(ref["H"][t]).max()), f"{defines} inertia")


def test_c_stores_every_entry_once_in_pairs(built):
    """NAME_model writes each entry of H, C and h^G exactly once: cg_store2 at even indices (the
    pair i, i+1) and a plain store only for an odd array's last entry."""
    g, n = built["graph"], built["mech"].n
    name = module_name(g)
    body = c_function(built["c_files"][f"{name}.c"], f"{name}_model")
    size = {"H": n * n, "C": n ** 3, "hG": n}
    written: dict[str, list[int]] = {a: [] for a in size}
    for st in body:
        pair = re.match(r"cg_store2\(&(\w+)\[(\d+)\], ", st)
        plain = re.match(r"(\w+)\[(\d+)\] = ", st)
        if pair:
            a, i = pair.group(1), int(pair.group(2))
            assert i % 2 == 0 and i + 1 < size[a], st
            written[a] += [i, i + 1]
        elif plain:
            a, i = plain.group(1), int(plain.group(2))
            assert i == size[a] - 1 and size[a] % 2 == 1, st
            written[a].append(i)
    assert {a: sorted(v) for a, v in written.items()} == {a: list(range(m)) for a, m in size.items()}


def test_c_tau_builds_no_c_tensor(built):
    """NAME_tau writes tau only: no H, C or h^G array is filled on the way."""
    name = module_name(built["graph"])
    body = c_function(built["c_files"][f"{name}.c"], f"{name}_tau")
    assert not any(re.match(r"(C|H|hG)\[", s) for s in body)


@pytest.mark.skipif(shutil.which("g++") is None, reason="no C++ compiler")
def test_header_is_valid_cpp(tmp_path):
    (tmp_path / "toy_arm.h").write_text(emit_c(toy())["toy_arm.h"])
    (tmp_path / "use.cpp").write_text('#include "toy_arm.h"\nint main() { double q[2] = {0, 0}, H[4];'
                                      " toy_arm_inertia(q, H); return 0; }\n")
    r = subprocess.run(["g++", "-fsyntax-only", "-Wall", "-Werror", str(tmp_path / "use.cpp")],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_constants_keep_full_precision():
    g = parse_graph("q_1 = coordinate(1)\nH_1_1 = 1/3*q_1 + 2/7\noutputs H_1_1\n")
    g.name = "p"
    text = emit_c(g)["p.c"]
    assert repr(float(Fraction(1, 3))) in text and repr(float(Fraction(2, 7))) in text


# ------------------------------------------------------------------------------------ scheduling on the IR
def test_scheduler_orders_statements_by_what_they_define_and_read():
    """The C scheduler works from what each statement defines and reads, never from its text:
    statements whose lines are not C at all are ordered depth first from the stores, a constant
    store first, each statement just before the first that reads it."""
    p = CPrinter(toy())
    body = [Statement(("<a>",), ("a",), arrays=("q",)), Statement(("<b>",), ("b",), ("a",)),
            Statement(("<k>",), ("k",)), Statement(("<c>",), ("c",), ("a", "b"))]
    stores = [Statement(("<store c>",), reads=("c",)), Statement(("<store k>",), reads=("k",))]
    assert lines_of(p.schedule(body, stores)) == ["<k>", "<store k>", "<a>", "<b>", "<c>", "<store c>"]


def test_scheduler_refuses_what_it_cannot_order():
    """A statement that reads a code no statement computes, or two statements computing one code,
    is a calcgraph error (not an assert)."""
    with pytest.raises(GraphError, match="reads 'b', which no statement computes"):
        Dependencies([Statement(("x",), ("a",), ("b",))])
    with pytest.raises(GraphError, match="'a' is computed by two statements"):
        Dependencies([Statement(("x",), ("a",)), Statement(("y",), ("a",))])
    with pytest.raises(GraphError, match="reads 'zz'"):
        CPrinter(toy()).schedule([Statement(("x",), ("a",))], [Statement(("s",), reads=("zz",))])


@pytest.fixture(scope="module")
def split(tmp_path_factory):
    """A random tree after zero-one, printed whole and in parts of 3000 characters, both compiled."""
    graph = build(random_mechanism(5, 4, tree=True, prismatic=0.3), "zero-one").graph
    where = tmp_path_factory.mktemp("split")
    whole, parts = CPrinter(graph, "split"), CPrinter(graph, "split", part_size=3000)
    files = {"whole": {"split.h": whole.header(), "split.c": whole.source()},
             "parts": {"split.h": parts.header(), "split.c": parts.source()}}
    return {"graph": graph, "files": files,
            "c": {k: CModel(compile_c(f, where / k), "split", 4) for k, f in files.items()}}


def test_long_functions_are_split_into_parts_of_bounded_size(split):
    """Each function of the long model is split into parts of at most 3000 characters (or one
    statement) that gcc must not inline back; the whole model is one function each."""
    source = split["files"]["parts"]["split.c"]
    assert "CG_PART static" not in split["files"]["whole"]["split.c"]
    for function in ("model", "inertia", "tau"):
        parts = re.findall(rf"^CG_PART static void (cg_{function}_\d+)\(", source, re.M)
        assert len(parts) >= 3, function
        calls = re.findall(rf"^    (cg_{function}_\d+)\(q, ", source, re.M)
        assert calls == parts
        for part in parts:
            start = source.index(f"void {part}(")
            body = source[source.index("{", start) + 1:source.index("\n}", start)].splitlines()
            longest = max(len(x) for x in body)
            kept = [x for x in body if "cg_w[" not in x and not x.strip().startswith("(void)")]
            assert sum(len(x) - 3 for x in kept) <= 3000 + longest, part
    assert '__attribute__((noinline, optimize("no-tree-slp-vectorize")))' in source


def test_parts_compute_what_the_whole_does(split):
    """The parts perform the same operations as the whole functions, the graph's count, and give
    the same numbers to the bit; both agree with the evaluator."""
    g = split["graph"]
    source = split["files"]["parts"]["split.c"]
    assert c_operators(c_function(source, "split_model")) == count(g)
    assert c_operators(c_function(source, "split_inertia")) == count(g, needed(g, g.match(["H_*"])))
    Q, Qd, Qdd = _samples(4, 10, 11)
    ref = model_arrays(g, Q)
    whole, parts = split["c"]["whole"], split["c"]["parts"]
    for t, (q, qd, qdd) in enumerate(zip(Q, Qd, Qdd)):
        for a, b, k in zip(parts.model(q), whole.model(q), ("H", "C", "hG")):
            assert np.array_equal(a, b), k
            compare(a, ref[k][t], 1e-10, k)
        assert np.array_equal(parts.inertia(q), whole.inertia(q))
        expected = ref["H"][t] @ qdd + np.einsum("ikl,k,l->i", ref["C"][t], qd, qd) + ref["hG"][t]
        compare(parts.tau(q, qd, qdd), expected, 1e-9, "tau")


def test_fast_math_is_refused_with_the_reason(tmp_path):
    """-ffast-math and -Ofast would optimise cg_sincos's range reduction away (wrong sines and
    cosines, silently): the C refuses to compile under them, saying why and what to do instead;
    with -DCALCGRAPH_LIBM_TRIG (sin and cos from libm) it compiles under -ffast-math and agrees
    with the evaluator."""
    g = parse_graph(ANGLES)
    g.name = "fast"
    files = emit_c(g)
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    for flags in (["-O2", "-ffast-math"], ["-Ofast"]):
        r = subprocess.run([*GCC, *flags, "-c", str(tmp_path / "fast.c"), "-o", str(tmp_path / "fast.o")],
                           capture_output=True, text=True)
        assert r.returncode != 0 and "#error" in r.stderr, flags
        assert "-ffast-math" in r.stderr and "-DCALCGRAPH_LIBM_TRIG" in r.stderr
    cm = CModel(compile_c(files, tmp_path / "libm", "-DCALCGRAPH_LIBM_TRIG", "-ffast-math"), "fast", 3)
    Q = np.random.default_rng(5).uniform(-np.pi, np.pi, (20, 3))
    ref = model_arrays(g, Q)
    for t, q in enumerate(Q):
        for k, v in zip(("H", "C", "hG"), cm.model(q)):
            compare(v, ref[k][t], 1e-9, f"fast-math {k}")


def test_python_target_refuses_arguments_of_the_wrong_length(tmp_path):
    """model(q) of the plain-Python target takes exactly n values; so do tau's q, qd and qdd."""
    g = parse_graph(ANGLES)
    g.name = "length"
    py = import_target(emit_python(g), tmp_path)
    for q in ([0.1] * 2, [0.1] * 4, []):
        with pytest.raises(ValueError, match=f"q has {len(q)} values; the model has 3 coordinates"):
            py.model(q)
        with pytest.raises(ValueError, match=f"q has {len(q)} values"):
            py.inertia(q)
    with pytest.raises(ValueError, match="qdd has 2 values"):
        py.tau([0.1] * 3, [0.2] * 3, [0.3] * 2)
    assert py.tau([0.1] * 3, [0.2] * 3, [0.3] * 3).shape == (3,)
