"""The NumPy target: a vectorised module ``NAME_batch.py`` that evaluates many configurations at once.

``model(Q)`` takes Q of shape (N, n) and returns H (N, n, n), C (N, n, n, n) and h^G (N, n);
``inertia(Q)`` returns H, ``gravity(Q)`` h^G, ``tau(Q, Qd, Qdd)`` P (N, n), ``coriolis(Q, Qd)`` the
Coriolis matrices (N, n, n), and for a closed chain ``closure(Q)`` returns B (N, n, r), r the length of Σ. Each takes ``out=``, the arrays of an earlier call for as many
configurations, to fill them again instead of new memory (at N = 100,000, C alone is 173 MB for a
6-joint mechanism, and first-touching new memory costs more than computing it). The body is the
Python target's, one array operation per operation of the graph, run over blocks of ``CHUNK``
configurations so that the temporaries stay in cache. The sine and cosine of an angle come from one
``_sincos`` (the C target's table and Taylor polynomials, :mod:`backends._sincos`, in array
operations: about 3 times faster than ``np.sin`` and ``np.cos`` together, within 2.3e-16 of them;
``np.sin``/``np.cos`` beyond |x| ≥ 1e5). Each result is filled batch-last (one contiguous row per
entry, written once per block; the entries that are 0 are never written) and returned as the
transposed view: ``H[j]`` is the matrix of configuration j; ``np.ascontiguousarray`` gives C order.
"""

from __future__ import annotations

from typing import ClassVar

from calcgraph.compiler.graph import CalculatingGraph

from ._sincos import LIMIT, sincos_constants
from .c import TABLE
from ._code import FUNCTIONS, lines_of
from .python import PythonPrinter, printers_of

CHUNK = 8192
"""Configurations per block (measured: benches/bench_codegen.py --chunk; 8192 was 3-5% faster than
4096 for the paper robot, 16384 no faster)."""


class NumpyPrinter(PythonPrinter):
    """NumPy: the Python printer's expressions over arrays of one block of configurations."""

    sin_function: ClassVar[str] = "np.sin"
    cos_function: ClassVar[str] = "np.cos"
    imports: ClassVar[tuple[str, ...]] = ("import numpy as np",)
    args: ClassVar[dict[str, str]] = {"model": "Q, out=None", "inertia": "Q, out=None",
                                      "gravity": "Q, out=None", "closure": "Q, out=None",
                                      "tau": "Q, Qd, Qdd, out=None", "coriolis": "Q, Qd, out=None",
                                      "regressor": "Q, Qd, Qdd, out=None", "base_regressor": "Q, Qd, Qdd, out=None",
                                      "fd": "Q, Qd, Tau, out=None", "minv": "Q, out=None",
                                      "fd_constrained": "Q, Qd, Tau, out=None", "eval": "X, out=None",
                                      "tau_derivatives": "Q, Qd, Qdd, out=None", "fd_derivatives": "Q, Qd, Tau, out=None",
                                      "gravity_derivatives": "Q, out=None", "inertia_derivatives": "Q, out=None",
                                      "coriolis_derivatives": "Q, Qd, out=None"}
    docs: ClassVar[dict[str, str]] = {
        "model": "H (N, n, n), C (N, n, n, n) with C[j, i, k, l] = C^i_kl, and h^G (N, n) at the "
                 "configurations Q (N, n).",
        "inertia": "H (N, n, n) at the configurations Q (N, n).",
        "gravity": "h^G (N, n) at the configurations Q (N, n).",
        "closure": "B (N, n, r) of the loops and contacts (r reactions) at the configurations Q (N, n).",
        "tau": "P = H q'' + q'^T C q' + h^G (N, n) at the rows of Q, Qd = q' and Qdd = q''.",
        "coriolis": "The Coriolis matrices (N, n, n) at the rows of Q and Qd = q'.",
        "regressor": "The joint torque regressors Y (N, n, 10n) at the rows of Q, Qd = q' and Qdd = q'': "
                     "tau = Y theta, theta each link's m, mx, my, mz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz about its joint.",
        "base_regressor": "The base regressors Yb (N, n, b) at the rows of Q, Qd = q' and Qdd = q'': "
                          "tau = Yb theta_b, theta_b the base parameters (calcgraph base-params).",
        "fd": "Forward dynamics q'' (N, n) at the rows of Q, Qd = q' and Tau, the joint forces. It divides "
              "by pivots: where one is 0 the row is infinite or NaN (numpy warns).",
        "minv": "H^-1 (N, n, n) at the configurations Q (N, n). It divides by pivots: where one is 0 the "
                "matrix is infinite or NaN (numpy warns).",
        "fd_constrained": "Constrained forward dynamics: q'' (N, n) and the reactions Sigma (N, r) of the loops "
                          "and contacts at the rows of Q, Qd = q' and Tau (H q'' + h + B Sigma = tau, "
                          "J q'' + J' q' = 0). Where the closures are redundant the row is infinite or NaN "
                          "(numpy warns).",
        "eval": "The outputs (N, m) of the polynomial system at the rows of X (N, DOF).",
        "tau_derivatives": "dtau/dq and dtau/dqd (N, n, n) at the rows of Q, Qd = q' and Qdd = q'' (for a "
                           "floating base, dq along the tangent space, as Pinocchio's).",
        "fd_derivatives": "dqdd/dq, dqdd/dqd and dqdd/dtau = H^-1 (N, n, n) at the rows of Q, Qd = q' and Tau, "
                          "the joint forces (for a floating base, dq along the tangent space). It divides by "
                          "pivots: where one is 0 the row is infinite or NaN (numpy warns).",
        "gravity_derivatives": "dh^G/dq (N, n, n) at the configurations Q (N, n).",
        "inertia_derivatives": "dH/dq (N, n, n, n) at the configurations Q (N, n): [j, a, b, k] the derivative "
                               "of H_ab by q_k.",
        "coriolis_derivatives": "dCmat/dq and dCmat/dqd (N, n, n, n) at the rows of Q and Qd = q'.",
    }
    docs = {k: v + "\n\n    out: what an earlier call returned for as many configurations, to be filled "
            "again in place.\n    " for k, v in docs.items()}
    # the scaffolding names start with "_", which no temporary does; these are the rest
    reserved: ClassVar[frozenset[str]] = PythonPrinter.reserved | frozenset({"CHUNK", "Q", "Qd", "Qdd", "Tau", "X"})

    def __init__(self, graph: CalculatingGraph, name: str | None = None, chunk: int = CHUNK):
        super().__init__(graph, name)
        self.chunk = chunk

    def checks(self, function: str) -> list[str]:
        """``_columns`` checks the shape of each array of configurations; here, the length of θ
        or k of a symbolic model."""
        args = self.arguments(function).split(", ")
        return [line for a in ("theta", "k") if a in args for line in PythonPrinter.checks_of(self, a)]

    def coordinate(self, array: str, index: int) -> str:
        """q is read in place, a strided column of the block (it feeds few operations: cheaper
        than a transposed copy); q' and q'' from their transposed copies (they feed many); θ and
        the constants k, one number each for every configuration."""
        if array in ("theta", "k"):
            return f"float({array}[{index}])"
        return f"_q[_s:_e, {index}]" if array == self.input_array else f"_{array}T[{index}, _s:_e]"

    def trig(self, arg: str, sin: str | None, cos: str | None) -> list[str]:
        """``S, K = _sincos(x)`` where both are needed (one range reduction for the two; about 3
        times faster than ``np.sin`` and ``np.cos`` here), else ``np.sin`` or ``np.cos``."""
        if sin is not None and cos is not None:
            return [f"{sin}, {cos} = _sincos({arg})"]
        return super().trig(arg, sin, cos)

    def release(self, idents: list[str]) -> list[str]:
        """``del`` the arrays no later statement reads, so that a block's live temporaries stay
        few and in cache (a statement, not an operation: the count is unchanged)."""
        return [f"del {', '.join(idents)}"] if idents else []

    def loop(self, inputs: list[tuple[str, str]], results: list[str], body: list[str],
             zero: dict[str, tuple[int, ...]] | None = None) -> list[str]:
        """The block loop: transposed inputs, the batch-last results (new, or those of ``out``;
        ``zero`` gives the rows never written, default :meth:`zero_rows`), the body per block."""
        zero = zero or {}
        ind = self.indent
        assert inputs[0][0] == self.input_array
        lines = [f"_q = _columns({inputs[0][1]}, {inputs[0][1]!r}, NQ, False)"]
        lines += [f"_{a}T = _columns({arg}, {arg!r}, NV)" for a, arg in inputs[1:]]
        lines.append("_N = _q.shape[0]")
        specs = ", ".join(f"({self.shape(r)}, {zero[r] if r in zero else self.zero_rows(r)})" for r in results)
        names = ", ".join("_" + r for r in results) + ("," if len(results) == 1 else "")
        lines.append(f"{names} = _results(out, _N, {specs})")
        lines.append("for _s in range(0, _N, CHUNK):")
        lines.append(f"{ind}_e = _s + CHUNK")
        lines += [ind + x for x in body]
        return lines

    def zero_rows(self, array: str) -> tuple[int, ...]:
        """The rows of ``array`` that :meth:`stores` never writes (its entries equal to 0)."""
        return tuple(i for i, c in self.entries(array) if self.entry_value(c) == 0)

    INPUT_ARGS: ClassVar[dict[str, str]] = {"q": "Q", "qd": "Qd", "qdd": "Qdd", "tau": "Tau", "x": "X"}

    def stores(self, array: str) -> list[str]:
        """``_H[1, _s:_e] = _H[6, _s:_e] = H_1_2``: the rows of each non-zero output."""
        rows: dict[str, list[int]] = {}
        for flat, code in self.entries(array):
            if code is not None and self.entry_value(code) != 0:
                rows.setdefault(code, []).append(flat)
        return [" = ".join([f"_{array}[{i}, _s:_e]" for i in idx] + [self.symbol(code)])
                for code, idx in rows.items()]

    def view(self, array: str) -> str:
        """The batch-last result as an (N, ...) view."""
        shape = self.shape(array)
        if len(shape) == 1:
            return f"_{array}.T"
        order = (len(shape),) + tuple(range(len(shape)))
        return f"_{array}.reshape({', '.join(map(str, shape))}, _N).transpose{order}"

    def filler(self, function: str) -> str:
        arrays = self.ARRAYS[function]
        body = self.body(self.outputs_of(arrays))
        for a in arrays:
            body += self.stores(a)
        inputs = [(a, self.INPUT_ARGS[a]) for a in FUNCTIONS[function].inputs]
        lines = self.loop(inputs, list(arrays), body)
        views = [self.view(a) for a in arrays]
        lines.append("return " + (views[0] if len(views) == 1 else ", ".join(views)))
        return self.function(function, lines)

    def tau(self, function: str = "tau") -> str:
        """``tau`` by eq. (1), or ``coriolis`` by the Christoffel contraction, one row per entry."""
        statements, rows = self.forces(function)
        array = FUNCTIONS[function].arrays[0]
        body = lines_of(statements)
        body += [f"_{array}[{i}, _s:_e] = {p}" for i, p in enumerate(rows)]
        inputs = [(a, self.INPUT_ARGS[a]) for a in FUNCTIONS[function].inputs]
        lines = self.loop(inputs, [array], body, zero={array: ()})
        lines.append(f"return {self.view(array)}")
        return self.function(function, lines)

    def module(self, plan=None) -> str:
        text = super().module(plan)
        helper = f'''CHUNK = {self.chunk}


def _columns(a, name, size, transpose=True):
    """The (N, size) array ``a`` as size contiguous rows of N (or, without ``transpose``, as it is)."""
    a = np.asarray(a, dtype=float)
    if a.ndim != 2 or a.shape[1] != size:
        raise ValueError(f"{{name}} must have shape (N, {{size}}), not {{a.shape}}")
    return np.ascontiguousarray(a.T) if transpose else a


def _results(out, n, *specs):
    """The batch-last buffers (rows, N) of the results, one per (shape, zero rows) in ``specs``:
    new zeroed ones, or, given ``out`` (what an earlier call returned for the same N), those of
    its arrays, with the rows that stay 0 cleared; then no new memory is touched."""
    if out is None:
        return [np.zeros((int(np.prod(shape)), n)) for shape, _ in specs]
    out = (out,) if isinstance(out, np.ndarray) else tuple(out)
    bufs = []
    for a, (shape, zero) in zip(out, specs, strict=True):
        b = np.moveaxis(a, 0, -1) if isinstance(a, np.ndarray) and a.shape == (n, *shape) else None
        if b is None or b.dtype != np.float64 or not b.flags.c_contiguous:
            raise ValueError(f"out must be the arrays that an earlier call returned for {{n}} configurations")
        b = b.reshape(-1, n)
        b[list(zero)] = 0.0
        bufs.append(b)
    return bufs


'''
        if "_sincos(" in text:
            helper += _sincos_source()
        first = text.index("\ndef ") + 1
        return text[:first] + helper + text[first:]


def _horner_lines(name: str, coefs: tuple[float, ...], last: str) -> list[str]:
    """In-place Horner: ``name`` = z·(c0 + z·(c1 + …)), then ``name *= last`` where given."""
    lines = [f"{name} = z * {coefs[-1]!r}"]
    for c in reversed(coefs[:-1]):
        lines += [f"{name} += {c!r}", f"{name} *= z"]
    if last:
        lines.append(f"{name} *= {last}")
    return lines


def _sincos_source() -> str:
    """``_sincos(x)``: the C target's method (:mod:`backends._sincos`, the same table size) in
    array operations, in place where it can."""
    k = sincos_constants(TABLE)
    rows = ",\n    ".join(f"({sv!r}, {cv!r})" for sv, cv in k.rows)
    body = [f"k = np.rint(x * {k.inv!r})", f"r = x - k * {k.hi!r}", f"r -= k * {k.lo!r}", "z = r * r",
            *_horner_lines("sr", k.sin_coefs, "r"), "sr += r", *_horner_lines("cm", k.cos_coefs, ""),
            "i = k.astype(np.intp)", f"i &= {TABLE - 1}", "ts = _TABLE_S.take(i)", "tc = _TABLE_C.take(i)",
            "s = ts * cm", "s += tc * sr", "s += ts", "c = tc * cm", "c -= ts * sr", "c += tc"]
    code = "\n".join("    " + line for line in body)
    return f'''_TABLE = np.array([
    {rows}
])
_TABLE_S = np.ascontiguousarray(_TABLE[:, 0])
_TABLE_C = np.ascontiguousarray(_TABLE[:, 1])


def _sincos(x):
    """sin x and cos x of one block: x = 2*pi*k/{TABLE} + r, |r| <= pi/{TABLE}, Taylor polynomials of
    sin r and cos r - 1, the table's sin and cos of 2*pi*k/{TABLE}, the angle-sum formulas; np.sin
    and np.cos where |x| >= {LIMIT:g} or x is not finite."""
    x0 = x
    ok = np.abs(x) < {LIMIT!r}
    far = not ok.all()
    if far:
        x = np.where(ok, x, 0.0)
{code}
    if far:
        s[~ok] = np.sin(x0[~ok])
        c[~ok] = np.cos(x0[~ok])
    return s, c


'''


def emit_numpy(graph: CalculatingGraph, name: str | None = None, chunk: int = CHUNK) -> dict[str, str]:
    """The NumPy target of one graph's default functions: {"NAME_batch.py": ...}."""
    return emit_numpy_plan([(graph, f) for f in NumpyPrinter(graph, name).functions()], name, chunk)


def emit_numpy_plan(plan: list[tuple[CalculatingGraph, str]], name: str | None = None,
                    chunk: int = CHUNK) -> dict[str, str]:
    """The NumPy target of ``plan``, (graph, function) each: {"NAME_batch.py": ...}."""
    steps = printers_of(NumpyPrinter, plan, name, chunk=chunk)
    p = steps[0][0]
    return {f"{p.name}_batch.py": p.module(steps)}
