"""The C99 target: ``NAME.h`` and ``NAME.c``.

``NAME_model(q, H, C, hG)`` fills row-major full arrays, H[i*n+k], C[(i*n+k)*n+l] (C^(i+1)_(k+1)(l+1),
both halves) and hG[i]; ``NAME_inertia(q, H)`` fills H alone; ``NAME_tau(q, qd, qdd, tau)`` computes
P = H q̈ + q̇ᵀ C q̇ + h^G (eq. (1)) straight from the graph's temporaries, without a C tensor; for a
closed chain, ``NAME_closure(q, B)`` fills the n×6 matrix B (row-major). Every function is the
shared walk of :func:`backends.base.program` over the outputs it needs.

The arrays are filled two entries at a time, ``cg_store2(&C[2j], a, b)``: one 16-byte store with
SSE2 (``-DCALCGRAPH_NO_SIMD``, or no ``__SSE2__``, gives two plain stores), which halves the stores
that bound the time of ``NAME_model``. The statements are scheduled depth first from these stores
(:meth:`CPrinter.schedule`): each pair right after the temporaries it needs and each temporary just
before its first use, so that few are alive at once and gcc keeps them in registers; the statements,
and so the operations, are those of the level-order walk. ``NAME_tau`` keeps the level order.

The sine and cosine of each angle come from one call, ``cg_sincos``: a table of sin and cos at
multiples of 2π/64 and short Taylor polynomials for the remainder (|r| ≤ π/64). It is forced inline
under gcc (gcc -O2 otherwise calls it, and every xmm register is spilled around each call), with its
libm path for large angles in a cold out-of-line function; benches/bench_codegen.py prints it
against glibc (where gcc turns each sin/cos pair into one ``sincos`` call).
It agrees with libm to 2.3e-16 (tests/test_backends.py). Angles beyond ±1e5 go to libm, and so
does every angle when the file is compiled with ``-DCALCGRAPH_LIBM_TRIG``.

The code is plain C99 (``gcc -std=c99 -O2 -Wall -Wextra -Werror -pedantic`` compiles it silently);
the header can be included from C++.
"""

from __future__ import annotations

import functools
import math
import re
from decimal import Decimal, localcontext
from fractions import Fraction
from typing import ClassVar

from compiler.counting import count
from compiler.graph import CalculatingGraph

from .base import needed
from ._code import CodePrinter, display_name

TABLE = 64
"""Entries of the sine/cosine table of ``cg_sincos`` (a power of 2)."""

_PI = Decimal("3.14159265358979323846264338327950288419716939937510582097494459230781640628620899")


def _sin_cos(x: Decimal) -> tuple[Decimal, Decimal]:
    """sin and cos of a Decimal by their series (|x| ≤ 2π, at the context's precision)."""
    s, c, term, k = Decimal(0), Decimal(0), Decimal(1), 0
    while True:
        if k % 2 == 0:
            c += term if k % 4 == 0 else -term
        else:
            s += term if k % 4 == 1 else -term
        k += 1
        term = term * x / k
        if abs(term) < Decimal(10) ** -60:
            return s, c


@functools.cache
def _trig_helper() -> str:
    """The C source of ``cg_sincos``, ``cg_sin`` and ``cg_cos``, with correctly rounded constants."""
    with localcontext() as ctx:
        ctx.prec = 70
        step = 2 * _PI / TABLE
        rows = []
        for k in range(TABLE):
            s, c = _sin_cos(step * k)
            s, c = (0 if abs(v) < Decimal(10) ** -50 else v for v in (s, c))  # the series' residue at k*pi/2
            rows.append(f"    {{{float(s)!r}, {float(c)!r}}}")
        m, e = math.frexp(float(step))
        hi = math.ldexp(math.floor(m * 2**33) / 2**33, e)  # 33 bits: k*hi is exact for |k| < 2^20
        lo = float(step - Decimal(hi))
        inv = float(TABLE / (2 * _PI))
    coef = {name: repr(float(Fraction(num, den))) for name, num, den in
            [("S3", -1, 6), ("S5", 1, 120), ("S7", -1, 5040),
             ("C2", -1, 2), ("C4", 1, 24), ("C6", -1, 720), ("C8", 1, 40320)]}
    table = ",\n".join(rows)
    return f"""\
#if !defined(CALCGRAPH_LIBM_TRIG) && defined(FLT_EVAL_METHOD) && FLT_EVAL_METHOD != 0
#define CALCGRAPH_LIBM_TRIG /* the rounding trick below needs double arithmetic in double */
#endif

#ifdef CALCGRAPH_LIBM_TRIG
CG_INLINE static inline void cg_sincos(double x, double *s, double *c)
{{
    *s = sin(x);
    *c = cos(x);
}}
#else
CG_COLD static void cg_sincos_libm(double x, double *s, double *c)
{{
    *s = sin(x);
    *c = cos(x);
}}

/* sin and cos of 2*pi*k/{TABLE}, k = 0..{TABLE - 1} */
static const double cg_table[{TABLE}][2] = {{
{table}
}};

/* sin x and cos x: x = 2*pi*k/{TABLE} + r with |r| <= pi/{TABLE} (the 2*pi/{TABLE} in two parts, so r
   is exact to about 1e-16 for |x| < 1e5), Taylor polynomials of sin r and cos r - 1, and the angle
   sum formulas; beyond |x| < 1e5 (and for NaN or infinity), libm. */
CG_INLINE static inline void cg_sincos(double x, double *s, double *c)
{{
    if (fabs(x) < 1.0e5) {{
        const double k = (x * {inv!r} + 0x1.8p52) - 0x1.8p52;
        const double r = (x - k * {hi!r}) - k * {lo!r};
        const double z = r * r;
        const double sr = r + r * z * ({coef["S3"]} + z * ({coef["S5"]} + z * {coef["S7"]}));
        const double cm = z * ({coef["C2"]} + z * ({coef["C4"]} + z * ({coef["C6"]} + z * {coef["C8"]})));
        const double *t = cg_table[(unsigned int)(int)k & {TABLE - 1}u];
        *s = t[0] + (t[0] * cm + t[1] * sr);
        *c = t[1] + (t[1] * cm - t[0] * sr);
    }} else {{
        cg_sincos_libm(x, s, c);
    }}
}}
#endif
"""


_SINGLE = """\
CG_INLINE static inline double cg_{f}(double x)
{{
    double s, c;
    cg_sincos(x, &s, &c);
    return {v};
}}
"""

_STORE2 = """\
/* p[0] = a, p[1] = b as one 16-byte store where SSE2 is there (x86-64 always; -DCALCGRAPH_NO_SIMD
   for the plain C): it halves the stores of the arrays, which bound the time of NAME_model. */
#if defined(__SSE2__) && !defined(CALCGRAPH_NO_SIMD)
CG_INLINE static inline void cg_store2(double *p, double a, double b)
{
    _mm_storeu_pd(p, _mm_set_pd(b, a));
}
#else
CG_INLINE static inline void cg_store2(double *p, double a, double b)
{
    p[0] = a;
    p[1] = b;
}
#endif
"""

_INCLUDE_SIMD = """\
#if defined(__SSE2__) && !defined(CALCGRAPH_NO_SIMD)
#include <emmintrin.h>
#endif
"""

_PREAMBLE = """\
#if defined(__GNUC__)
#define CG_INLINE __attribute__((always_inline)) /* gcc -O2 would call it: every xmm register spilled */
#define CG_COLD __attribute__((cold, noinline))  /* and keep the rare libm path from spilling the rest */
#else
#define CG_INLINE
#define CG_COLD
#endif
"""

C99_KEYWORDS = frozenset("""
    auto break case char const continue default do double else enum extern float for goto if inline
    int long register restrict return short signed sizeof static struct switch typedef union unsigned
    void volatile while _Bool _Complex _Imaginary""".split())
MATH_H = frozenset("""
    sin cos fabs HUGE_VAL HUGE_VALF HUGE_VALL INFINITY NAN FP_INFINITE FP_NAN FP_NORMAL FP_SUBNORMAL
    FP_ZERO FP_FAST_FMA FP_FAST_FMAF FP_FAST_FMAL FP_ILOGB0 FP_ILOGBNAN MATH_ERRNO MATH_ERREXCEPT
    math_errhandling fpclassify isfinite isinf isnan isnormal signbit isgreater isgreaterequal isless
    islessequal islessgreater isunordered FLT_EVAL_METHOD""".split())


class CPrinter(CodePrinter):
    """C99: ``const double`` temporaries, row-major output arrays, restrict pointers."""

    reserved: ClassVar[frozenset[str]] = C99_KEYWORDS | MATH_H | frozenset(
        "q qd qdd H C hG tau B cg_sincos cg_sincos_libm cg_sin cg_cos cg_table cg_store2 CG_INLINE CG_COLD "
        "CALCGRAPH_LIBM_TRIG CALCGRAPH_NO_SIMD".split())
    indent: ClassVar[str] = "    "

    def function_names(self) -> set[str]:
        return {f"{self.name}_{f}" for f in ("model", "inertia", "tau", "closure")} | {self.guard, self.dof_macro}

    @property
    def guard(self) -> str:
        return f"{self.name.upper()}_H"

    @property
    def dof_macro(self) -> str:
        return f"{self.name.upper()}_DOF"

    # ---------------------------------------------------------------- syntax
    def assign(self, ident: str, expr: str) -> str:
        return f"const double {ident} = {expr};"

    def coordinate(self, array: str, index: int) -> str:
        return f"{array}[{index}]"

    def trig(self, arg: str, sin: str | None, cos: str | None) -> list[str]:
        if sin is not None and cos is not None:
            return [f"double {sin}, {cos};", f"cg_sincos({arg}, &{sin}, &{cos});"]
        if sin is not None:
            return [self.assign(sin, f"cg_sin({arg})")]
        return [self.assign(cos, f"cg_cos({arg})")]  # type: ignore[arg-type]

    def store(self, array: str, index: int, value: str) -> str:
        return f"{array}[{index}] = {value};"

    # ---------------------------------------------------------------- functions
    def signature(self, function: str) -> str:
        args = {"model": "const double *q, double *H, double *C, double *hG",
                "inertia": "const double *q, double *H",
                "tau": "const double *q, const double *qd, const double *qdd, double *tau",
                "closure": "const double *q, double *B"}[function]
        return f"void {self.name}_{function}({args})"

    def definition(self, function: str) -> str:
        return self.signature(function).replace("*", "*restrict ")

    def function(self, function: str, body: list[str]) -> str:
        """A function definition; an argument the body never reads is marked unused."""
        uses = "\n".join(body)
        unused = [a for a in ("q", "qd", "qdd") if f" *{a}," in self.signature(function) + ","
                  and f"{a}[" not in uses]
        lines = [f"(void){a};" for a in unused] + body
        return "\n".join([self.definition(function), "{", *(self.indent + x for x in lines), "}", ""])

    def filler(self, function: str) -> str:
        """``model``, ``inertia`` or ``closure``: the entries of each array two at a time
        (:meth:`stores`), each pair right after the temporaries it needs (:meth:`schedule`)."""
        arrays = self.ARRAYS[function]
        body = self.body(self.outputs_of(arrays))
        return self.function(function, self.schedule(body, [s for a in arrays for s in self.stores(a)]))

    def stores(self, array: str) -> list[str]:
        """The stores of ``array``: ``cg_store2(&C[2*j], a, b)`` for each pair of entries 2j, 2j+1
        (0 for an entry no output holds), and a plain store for an odd last entry."""
        values = [self.entry(c) for _, c in self.entries(array)]
        out = [f"cg_store2(&{array}[{i}], {values[i]}, {values[i + 1]});" for i in range(0, len(values) - 1, 2)]
        if len(values) % 2:
            out.append(self.store(array, len(values) - 1, values[-1]))
        return out

    _DEFINES = re.compile(r"const double (\w+) = |double (\w+), (\w+);")
    _WORD = re.compile(r"[A-Za-z_]\w*")

    def schedule(self, body: list[str], stores: list[str]) -> list[str]:
        """The statements of ``body`` and ``stores`` in the order the stores come, each statement
        just before the first one that reads it (depth first): the same statements, so the same
        operations, but few live temporaries, so that gcc keeps them in registers instead of
        spilling them (the level order of ``body`` keeps every temporary of a level alive until
        the end). The stores of constants go first, while the sines and cosines are computed."""
        blocks: list[list[str]] = []
        defined: dict[str, int] = {}
        for line in body:
            if line.startswith("cg_sincos("):  # second line of "double S, K; cg_sincos(x, &S, &K);"
                blocks[-1].append(line)
                continue
            m = self._DEFINES.match(line)
            assert m is not None, line
            for ident in filter(None, m.groups()):
                defined[ident] = len(blocks)
            blocks.append([line])

        def reads(lines: list[str]) -> list[int]:
            rhs = " ".join(x.split("=", 1)[1] if x.startswith("const double ") else x for x in lines)
            return sorted({defined[w] for w in self._WORD.findall(rhs) if w in defined})

        varies: list[bool] = []  # whether a block reads q, qd or qdd, maybe through other blocks
        for b, lines in enumerate(blocks):
            varies.append(any(f"{a}[" in lines[0] for a in ("q", "qd", "qdd")) or any(varies[d] for d in reads(lines)))
        done: set[int] = set()
        out: list[str] = []

        def emit(b: int) -> None:
            stack = [(b, False)]
            while stack:
                b, ready = stack.pop()
                if ready:
                    out.extend(blocks[b])
                elif b not in done:
                    done.add(b)
                    stack.append((b, True))
                    stack.extend((d, False) for d in reversed(reads(blocks[b])) if d not in done)

        for st in sorted(stores, key=lambda st: any(varies[d] for d in reads([st]))):  # constants first
            for d in reads([st]):
                emit(d)
            out.append(st)
        for b in range(len(blocks)):  # (none: every temporary of body is read by a store)
            emit(b)
        return out

    def tau(self) -> str:
        """``NAME_tau``: P = H q̈ + q̇ᵀ C q̇ + h^G from the output temporaries (eq. (1))."""
        body, forces = self.forces()
        body += [self.store("tau", i, p) for i, p in enumerate(forces)]
        return self.function("tau", body)

    def header(self) -> str:
        lines = [f"/* {self.name}.h: the closed-form dynamic model of {display_name(self.graph)}, "
                 "generated by calcgraph.",
                 " * P = H q'' + q'^T C q' + h^G" + (" + B Sigma" if self.layout.B else "")
                 + "; arrays are row-major, 0-based: H[i*n+k], C[(i*n+k)*n+l] = C^(i+1)_(k+1)(l+1)"
                 + (", hG[i], B[i*6+j]. */" if self.layout.B else ", hG[i]. */"),
                 f"#ifndef {self.guard}", f"#define {self.guard}", "",
                 f"#define {self.dof_macro} {self.n}", "",
                 "#ifdef __cplusplus", 'extern "C" {', "#endif", ""]
        lines += [self.signature(f) + ";" for f in self.functions()]
        lines += ["", "#ifdef __cplusplus", "}", "#endif", "", f"#endif /* {self.guard} */", ""]
        return "\n".join(lines)

    def source(self) -> str:
        funcs = [self.tau() if f == "tau" else self.filler(f) for f in self.functions()]
        code = "\n".join(funcs)
        helpers = [_PREAMBLE]
        if "cg_store2" in code:
            helpers.append(_STORE2)
        if "cg_sin" in code or "cg_cos" in code:
            helpers.append(_trig_helper())
            if "cg_sin(" in code:
                helpers.append(_SINGLE.format(f="sin", v="s"))
            if "cg_cos(" in code:
                helpers.append(_SINGLE.format(f="cos", v="c"))
        cost = count(self.graph, needed(self.graph, self.outputs_of(self.ARRAYS["model"])))
        head = [f"/* {self.name}.c: generated by calcgraph from the calculating graph of "
                f"{display_name(self.graph)}.",
                f" * {self.name}_model costs {cost} (as compiler.counting counts); "
                "-DCALCGRAPH_LIBM_TRIG takes sin and cos from libm. */",
                f'#include "{self.name}.h"', "", "#include <float.h>", "#include <math.h>",
                *([_INCLUDE_SIMD] if "cg_store2" in code else [""])]
        return "\n".join(head) + ("\n".join(helpers) + "\n" if helpers else "") + code


def emit_c(graph: CalculatingGraph, name: str | None = None) -> dict[str, str]:
    """The C target: {"NAME.h": ..., "NAME.c": ...}."""
    p = CPrinter(graph, name)
    return {f"{p.name}.h": p.header(), f"{p.name}.c": p.source()}
