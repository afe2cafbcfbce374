"""The C99 target: ``NAME.h`` and ``NAME.c``.

``NAME_model(q, H, C, hG)`` fills row-major full arrays, H[i*n+k], C[(i*n+k)*n+l] (C^(i+1)_(k+1)(l+1),
both halves) and hG[i]; ``NAME_inertia(q, H)`` fills H alone; ``NAME_tau(q, qd, qdd, tau)`` computes
P = H q̈ + q̇ᵀ C q̇ + h^G (eq. (1)) straight from the graph's temporaries, without a C tensor; for a
loops and contacts, ``NAME_closure(q, B)`` fills the n×r matrix B (row-major, r the length of Σ). Every function is the
shared walk of :func:`backends.base.program` over the outputs it needs.

The arrays are filled two entries at a time, ``cg_store2(&C[2j], a, b)``: one 16-byte store with
SSE2 (``-DCALCGRAPH_NO_SIMD``, or no ``__SSE2__``, gives two plain stores), which halves the stores
that bound the time of ``NAME_model``. The statements are scheduled depth first from these stores
(:meth:`CPrinter.schedule`): each pair right after the temporaries it needs and each temporary just
before its first use, so that few are alive at once and gcc keeps them in registers; the statements,
and so the operations, are those of the level-order walk. ``NAME_tau`` keeps the level order
(but for the sines and cosines, paired and first).

The sine and cosine of each angle come from one call, ``cg_sincos``: a table of sin and cos at
multiples of 2π/256 and short Taylor polynomials for the remainder (|r| ≤ π/256). It is forced
inline under gcc (gcc -O2 otherwise calls it, and every xmm register is spilled around each call),
with its libm path for large angles in a cold out-of-line function; benches/bench_codegen.py prints
it against glibc (where gcc turns each sin/cos pair into one ``sincos`` call). The angles of a
function (each q_i or a sum of angles, so all computable at once) go four by four to
``cg_sincos4`` (the four lanes of AVX registers where the compiler targets AVX2, else two
``cg_sincos2``), the rest two by two to ``cg_sincos2``: the same operations in the two lanes of SSE2
registers, so the same results to the bit (one angle after the other with ``-DCALCGRAPH_NO_SIMD``
or without SSE2); an odd one goes to ``cg_sincos``. They come first in each function, before any store (:meth:`CPrinter.schedule`).
It agrees with libm to 2.3e-16 (tests/test_backends.py). Angles beyond ±1e5 go to libm (both
angles of a ``cg_sincos2`` take the scalar way if either is beyond), and so does every angle when
the file is compiled with ``-DCALCGRAPH_LIBM_TRIG``.

The code is plain C99 (``gcc -std=c99 -O2 -Wall -Wextra -Werror -pedantic`` compiles it silently);
the header can be included from C++.
"""

from __future__ import annotations

import functools
from typing import ClassVar

from calcgraph.compiler.errors import GraphError
from calcgraph.compiler.forms import form_of
from calcgraph.compiler.graph import CalculatingGraph

from ._code import FUNCTIONS, CodePrinter, Dependencies, Statement, lines_of, origin, system_lines
from ._sincos import sincos_constants

TABLE = 256
"""Entries of the sine/cosine table of ``cg_sincos`` (a power of 2). 256 (4 KB): |r| <= pi/256 needs
sin r = r + S3 r^3 + S5 r^5 and cos r - 1 = C2 r^2 + C4 r^4 + C6 r^6, two Horner steps fewer than
with 64 entries (S7, C8), which shortens the chain every other statement waits for; 1024 entries
(16 KB, one step fewer again) measured hardly faster."""

@functools.cache
def _constants(table: int = TABLE) -> dict[str, str]:
    """The table's rows and the constants of cg_sincos (:mod:`backends._sincos`), as C text."""
    k = sincos_constants(table)
    rows = [f"    {{{s!r}, {c!r}}}" for s, c in k.rows]
    hi, lo, inv = k.hi, k.lo, k.inv
    scoef = [repr(c) for c in k.sin_coefs]
    ccoef = [repr(c) for c in k.cos_coefs]

    def scalar(coefs: list[str]) -> str:
        return _horner(coefs, lambda a, b: f"{a} + z * ({b})" if " " in b else f"{a} + z * {b}")

    def vector(coefs: list[str]) -> str:
        return _horner([f"_mm_set1_pd({c})" for c in coefs], lambda a, b: f"_mm_add_pd({a}, _mm_mul_pd(z, {b}))")

    return {"table": str(table), "mask": f"{table - 1}u", "rows": ",\n".join(rows), "hi": repr(hi),
            "lo": repr(lo), "inv": repr(inv), "spoly": scalar(scoef), "cpoly": scalar(ccoef),
            "vspoly": vector(scoef), "vcpoly": vector(ccoef)}


def _horner(coefs: list[str], step) -> str:
    """c0 + z*(c1 + z*(c2 + ...)), each c + z*(rest) written by ``step(c, rest)``."""
    out = coefs[-1]
    for c in reversed(coefs[:-1]):
        out = step(c, out)
    return out


@functools.cache
def _trig_helper(table: int = TABLE) -> str:
    """The C source of ``cg_sincos``."""
    k = _constants(table)
    return f"""\
#if !defined(CALCGRAPH_LIBM_TRIG) && defined(FLT_EVAL_METHOD) && FLT_EVAL_METHOD != 0
#define CALCGRAPH_LIBM_TRIG /* the rounding trick below needs double arithmetic in double */
#endif
#if defined(__FAST_MATH__) && !defined(CALCGRAPH_LIBM_TRIG)
#error "cg_sincos reduces each angle with a rounding trick that -ffast-math (and -Ofast) optimise away, which makes every sine and cosine wrong: compile without them, or add -DCALCGRAPH_LIBM_TRIG to take sin and cos from libm"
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

/* sin and cos of 2*pi*k/{k["table"]}, k = 0..{table - 1} */
static const double cg_table[{k["table"]}][2] = {{
{k["rows"]}
}};

/* sin x and cos x: x = 2*pi*k/{table} + r with |r| <= pi/{table} (the 2*pi/{table} in two parts, so r
   is exact to about 1e-16 for |x| < 1e5), Taylor polynomials of sin r and cos r - 1, and the angle
   sum formulas; beyond |x| < 1e5 (and for NaN or infinity), libm. */
CG_INLINE static inline void cg_sincos(double x, double *s, double *c)
{{
    if (fabs(x) < 1.0e5) {{
        const double k = (x * {k["inv"]} + 0x1.8p52) - 0x1.8p52;
        const double r = (x - k * {k["hi"]}) - k * {k["lo"]};
        const double z = r * r;
        const double sr = r + r * z * ({k["spoly"]});
        const double cm = z * ({k["cpoly"]});
        const double *t = cg_table[(unsigned int)(int)k & {k["mask"]}];
        *s = t[0] + (t[0] * cm + t[1] * sr);
        *c = t[1] + (t[1] * cm - t[0] * sr);
    }} else {{
        cg_sincos_libm(x, s, c);
    }}
}}
#endif /* CALCGRAPH_LIBM_TRIG */
"""


@functools.cache
def _trig2_helper(table: int = TABLE) -> str:
    """The C source of ``cg_sincos2`` (after :func:`_trig_helper`)."""
    k = _constants(table)
    return f"""\
#if defined(__SSE2__) && !defined(CALCGRAPH_NO_SIMD) && !defined(CALCGRAPH_LIBM_TRIG)
CG_COLD static void cg_sincos2_libm(double x0, double x1, double *s0, double *c0, double *s1, double *c1)
{{
    cg_sincos(x0, s0, c0);
    cg_sincos(x1, s1, c1);
}}

/* cg_sincos of two angles at once, in the two lanes of SSE2 registers: the same operations, so
   the same results to the bit; a lane's row {{sin, cos}} of the table is one 16-byte load, k is
   read from the low bits of k + 1.5*2^52. If either angle is beyond 1e5 (or NaN), both go the
   scalar way. */
CG_INLINE static inline void cg_sincos2(double x0, double x1, double *s0, double *c0, double *s1, double *c1)
{{
    const __m128d x = _mm_set_pd(x1, x0);
    if (_mm_movemask_pd(_mm_cmplt_pd(_mm_andnot_pd(_mm_set1_pd(-0.0), x), _mm_set1_pd(1.0e5))) == 3) {{
        const __m128d big = _mm_set1_pd(0x1.8p52);
        const __m128d kb = _mm_add_pd(_mm_mul_pd(x, _mm_set1_pd({k["inv"]})), big);
        const __m128d k = _mm_sub_pd(kb, big);
        const __m128d r = _mm_sub_pd(_mm_sub_pd(x, _mm_mul_pd(k, _mm_set1_pd({k["hi"]}))),
                                     _mm_mul_pd(k, _mm_set1_pd({k["lo"]})));
        const __m128d z = _mm_mul_pd(r, r);
        const __m128i ki = _mm_castpd_si128(kb);
        const unsigned int i0 = (unsigned int)_mm_cvtsi128_si32(ki) & {k["mask"]};
        const unsigned int i1 = (unsigned int)_mm_cvtsi128_si32(_mm_unpackhi_epi64(ki, ki)) & {k["mask"]};
        const __m128d t0 = _mm_loadu_pd(cg_table[i0]);
        const __m128d t1 = _mm_loadu_pd(cg_table[i1]);
        const __m128d ts = _mm_unpacklo_pd(t0, t1);
        const __m128d tc = _mm_unpackhi_pd(t0, t1);
        const __m128d sr = _mm_add_pd(r, _mm_mul_pd(_mm_mul_pd(r, z), {k["vspoly"]}));
        const __m128d cm = _mm_mul_pd(z, {k["vcpoly"]});
        const __m128d s = _mm_add_pd(ts, _mm_add_pd(_mm_mul_pd(ts, cm), _mm_mul_pd(tc, sr)));
        const __m128d c = _mm_add_pd(tc, _mm_sub_pd(_mm_mul_pd(tc, cm), _mm_mul_pd(ts, sr)));
        _mm_store_sd(s0, s);
        _mm_storeh_pd(s1, s);
        _mm_store_sd(c0, c);
        _mm_storeh_pd(c1, c);
    }} else {{
        cg_sincos2_libm(x0, x1, s0, c0, s1, c1);
    }}
}}
#else
/* without SSE2, or with -DCALCGRAPH_NO_SIMD or -DCALCGRAPH_LIBM_TRIG: one angle after the other */
CG_INLINE static inline void cg_sincos2(double x0, double x1, double *s0, double *c0, double *s1, double *c1)
{{
    cg_sincos(x0, s0, c0);
    cg_sincos(x1, s1, c1);
}}
#endif
"""


@functools.cache
def _trig4_helper(table: int = TABLE) -> str:
    """The C source of ``cg_sincos4`` (after :func:`_trig2_helper`)."""
    k = _constants(table)
    vs, vc = (k[v].replace("_mm_", "_mm256_") for v in ("vspoly", "vcpoly"))
    return f"""\
#if defined(__AVX2__) && !defined(CALCGRAPH_NO_SIMD) && !defined(CALCGRAPH_LIBM_TRIG)
/* cg_sincos of four angles at once, in the four lanes of AVX registers: the same operations as
   cg_sincos, so the same results to the bit. If any angle is beyond 1e5 (or NaN), the four go to
   two cg_sincos2. */
CG_INLINE static inline void cg_sincos4(double x0, double x1, double x2, double x3, double *s0, double *c0,
                                        double *s1, double *c1, double *s2, double *c2, double *s3, double *c3)
{{
    const __m256d x = _mm256_set_pd(x3, x2, x1, x0);
    if (_mm256_movemask_pd(_mm256_cmp_pd(_mm256_andnot_pd(_mm256_set1_pd(-0.0), x), _mm256_set1_pd(1.0e5), _CMP_LT_OQ)) == 15) {{
        const __m256d big = _mm256_set1_pd(0x1.8p52);
        const __m256d kb = _mm256_add_pd(_mm256_mul_pd(x, _mm256_set1_pd({k["inv"]})), big);
        const __m256d k = _mm256_sub_pd(kb, big);
        const __m256d r = _mm256_sub_pd(_mm256_sub_pd(x, _mm256_mul_pd(k, _mm256_set1_pd({k["hi"]}))),
                                        _mm256_mul_pd(k, _mm256_set1_pd({k["lo"]})));
        const __m256d z = _mm256_mul_pd(r, r);
        const __m256i ki = _mm256_castpd_si256(kb);
        const __m128i lo = _mm256_castsi256_si128(ki), hi = _mm256_extracti128_si256(ki, 1);
        const unsigned int i0 = (unsigned int)_mm_cvtsi128_si32(lo) & {k["mask"]};
        const unsigned int i1 = (unsigned int)_mm_extract_epi32(lo, 2) & {k["mask"]};
        const unsigned int i2 = (unsigned int)_mm_cvtsi128_si32(hi) & {k["mask"]};
        const unsigned int i3 = (unsigned int)_mm_extract_epi32(hi, 2) & {k["mask"]};
        /* lanes 0, 2 and 1, 3: the rows {{sin, cos}} of angles 0 and 2, and of 1 and 3 */
        const __m256d t02 = _mm256_insertf128_pd(_mm256_castpd128_pd256(_mm_loadu_pd(cg_table[i0])), _mm_loadu_pd(cg_table[i2]), 1);
        const __m256d t13 = _mm256_insertf128_pd(_mm256_castpd128_pd256(_mm_loadu_pd(cg_table[i1])), _mm_loadu_pd(cg_table[i3]), 1);
        const __m256d ts = _mm256_unpacklo_pd(t02, t13);
        const __m256d tc = _mm256_unpackhi_pd(t02, t13);
        const __m256d sr = _mm256_add_pd(r, _mm256_mul_pd(_mm256_mul_pd(r, z), {vs}));
        const __m256d cm = _mm256_mul_pd(z, {vc});
        const __m256d s = _mm256_add_pd(ts, _mm256_add_pd(_mm256_mul_pd(ts, cm), _mm256_mul_pd(tc, sr)));
        const __m256d c = _mm256_add_pd(tc, _mm256_sub_pd(_mm256_mul_pd(tc, cm), _mm256_mul_pd(ts, sr)));
        const __m128d s01 = _mm256_castpd256_pd128(s), s23 = _mm256_extractf128_pd(s, 1);
        const __m128d c01 = _mm256_castpd256_pd128(c), c23 = _mm256_extractf128_pd(c, 1);
        _mm_store_sd(s0, s01);
        _mm_storeh_pd(s1, s01);
        _mm_store_sd(s2, s23);
        _mm_storeh_pd(s3, s23);
        _mm_store_sd(c0, c01);
        _mm_storeh_pd(c1, c01);
        _mm_store_sd(c2, c23);
        _mm_storeh_pd(c3, c23);
    }} else {{
        cg_sincos2(x0, x1, s0, c0, s1, c1);
        cg_sincos2(x2, x3, s2, c2, s3, c3);
    }}
}}
#else
/* without AVX2, or with -DCALCGRAPH_NO_SIMD or -DCALCGRAPH_LIBM_TRIG: two angles after two */
CG_INLINE static inline void cg_sincos4(double x0, double x1, double x2, double x3, double *s0, double *c0,
                                        double *s1, double *c1, double *s2, double *c2, double *s3, double *c3)
{{
    cg_sincos2(x0, x1, s0, c0, s1, c1);
    cg_sincos2(x2, x3, s2, c2, s3, c3);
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

_INCLUDE_AVX = """\
#if defined(__AVX2__) && !defined(CALCGRAPH_NO_SIMD) && !defined(CALCGRAPH_LIBM_TRIG)
#include <immintrin.h>
#endif
"""

_PREAMBLE = """\
#if !defined(__cplusplus)
#define CG_RESTRICT restrict
#elif defined(__GNUC__) || defined(_MSC_VER)
#define CG_RESTRICT __restrict /* C++ has no restrict; g++, clang++ and MSVC take __restrict */
#else
#define CG_RESTRICT
#endif
#if defined(__GNUC__)
#define CG_INLINE __attribute__((always_inline)) /* gcc -O2 would call it: every xmm register spilled */
#define CG_COLD __attribute__((cold, noinline))  /* and keep the rare libm path from spilling the rest */
#else
#define CG_INLINE
#define CG_COLD
#endif
"""

_PART = """\
/* a part of a long function, compiled on its own (gcc's time grows faster than the size of a
   function); gcc's SLP vectoriser is slow on the parts' many loads and stores and, measured,
   gains nothing in them */
#if defined(__GNUC__) && !defined(__clang__)
#define CG_PART __attribute__((noinline, optimize("no-tree-slp-vectorize")))
#elif defined(__GNUC__)
#define CG_PART __attribute__((noinline))
#else
#define CG_PART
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


def _size(statements: list[Statement]) -> int:
    """The characters of the statements' lines."""
    return sum(len(x) + 1 for st in statements for x in st.lines)


class CPrinter(CodePrinter):
    """C99: ``const double`` temporaries, row-major output arrays, restrict pointers."""

    reserved: ClassVar[frozenset[str]] = C99_KEYWORDS | MATH_H | frozenset(
        "q qd qdd sigma k theta x out H C hG g tau Cmat B Y Yb Minv dtau_dq dtau_dqd dqdd_dq dqdd_dqd dhG_dq dH_dq dCmat_dq dCmat_dqd cg_sincos cg_sincos_libm cg_sincos2 cg_sincos2_libm cg_sincos4 cg_sin "
        "cg_cos cg_table cg_store2 cg_w CG_INLINE CG_COLD CG_PART CG_RESTRICT CALCGRAPH_LIBM_TRIG "
        "CALCGRAPH_NO_SIMD".split())
    reserved_prefixes: ClassVar[tuple[str, ...]] = ("cg_", "CG_", "CALCGRAPH_")
    indent: ClassVar[str] = "    "

    def function_names(self) -> set[str]:
        return ({f"{self.name}_{f}" for f in (*FUNCTIONS, "params", "theta_names")}
                | {self.guard, self.dof_macro, f"{self.name.upper()}_NQ", f"{self.name.upper()}_NV",
                   f"{self.name.upper()}_NTHETA", f"{self.name.upper()}_NK"})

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
    ARGS: ClassVar[dict[str, tuple[str, ...]]] = {
        "model": ("q", "H", "C", "hG"), "inertia": ("q", "H"), "tau": ("q", "qd", "qdd", "tau"),
        "gravity": ("q", "g"), "coriolis": ("q", "qd", "Cmat"), "closure": ("q", "B"),
        "regressor": ("q", "qd", "qdd", "Y"), "base_regressor": ("q", "qd", "qdd", "Yb"),
        "fd": ("q", "qd", "tau", "qdd"), "minv": ("q", "Minv"),
        "fd_constrained": ("q", "qd", "tau", "qdd", "sigma"), "eval": ("x", "out"),
        "tau_derivatives": ("q", "qd", "qdd", "dtau_dq", "dtau_dqd"),
        "fd_derivatives": ("q", "qd", "tau", "dqdd_dq", "dqdd_dqd", "Minv"),
        "gravity_derivatives": ("q", "dhG_dq"), "inertia_derivatives": ("q", "dH_dq"),
        "coriolis_derivatives": ("q", "qd", "dCmat_dq", "dCmat_dqd")}
    """The arrays each function takes: its inputs (read: q, qd, qdd, tau) and the arrays it fills."""
    PARAMS: ClassVar[dict[tuple[str, str], str]] = {("gravity", "hG"): "g"}
    """The argument that an array goes to where it is not named after the array (NAME_gravity(q, g))."""

    def param(self, function: str, array: str) -> str:
        return self.PARAMS.get((function, array), array)

    def args(self, function: str) -> tuple[str, ...]:
        """The arrays ``function`` takes; for a symbolic model every function but ``params``
        (θ → k) also reads the constants k, after its other inputs."""
        if function == "params":
            return ("theta", "k")
        args = self.ARGS[function]
        if self.block is None:
            return args
        cut = len(FUNCTIONS[function].inputs)
        return args[:cut] + ("k",) + args[cut:]

    def parameters(self, function: str, restrict: bool = False) -> list[str]:
        r = "CG_RESTRICT " if restrict else ""
        read = {"theta"} if function == "params" else {*FUNCTIONS[function].inputs, "k"}
        return [f"const double *{r}{a}" if a in read else f"double *{r}{a}" for a in self.args(function)]

    def signature(self, function: str) -> str:
        return f"void {self.name}_{function}({', '.join(self.parameters(function))})"

    def definition(self, function: str) -> str:
        return f"void {self.name}_{function}({', '.join(self.parameters(function, True))})"

    PART_SIZE: ClassVar[int] = 64_000
    """Characters of C per part: a function more than twice this long is split into parts of
    about this size (:meth:`parts`), so that gcc compiles it in time linear in its size. gcc's
    register allocation and SLP vectoriser grow faster than the size of a function: one function of
    the whole model of a 10-joint chain took gcc -O2 minutes and gigabytes. Shorter functions are
    left whole: gcc's own optimisations across a whole function make it faster to run (the
    default-pipeline paper robot's NAME_model, 70 KB, took 26 % longer in two parts); measured by
    benches/bench_compile.py."""

    def __init__(self, graph: CalculatingGraph, name: str | None = None, part_size: int | None = None,
                 layout: str = "dense"):
        super().__init__(graph, name, layout)
        self.part_size = self.PART_SIZE if part_size is None else part_size

    def function(self, function: str, body: list[Statement]) -> str:
        """The definition of ``function`` with the statements ``body``, split into parts of about
        :attr:`part_size` characters if it is more than twice as long (:meth:`parts`)."""
        body = [st for st in body if st.lines]
        if self.long(body):
            return self.parts(function, body)
        return self._define(self.definition(function), self.args(function), body)

    def long(self, body: list[Statement]) -> bool:
        """Whether ``body`` is long enough to be split into parts."""
        return _size(body) > 2 * self.part_size

    def _define(self, head: str, args: tuple[str, ...], body: list[Statement]) -> str:
        """``head { body }``; an argument no statement reads or fills is marked unused."""
        used = {a for st in body for a in (*st.arrays, *st.writes)}
        lines = [f"(void){a};" for a in args if a not in used] + lines_of(body)
        return "\n".join([head, "{", *(self.indent + x for x in lines), "}", ""])

    def parts(self, function: str, body: list[Statement]) -> str:
        """``function`` as consecutive parts of at most :attr:`part_size` characters (or one
        statement, if that is longer), each a static function that gcc must not inline back (``CG_PART``), called in turn. A temporary
        that a later part reads goes through the caller's array ``cg_w``: stored after the
        statement that computes it, loaded just before its first use in each part that reads it (a
        load and a store, no operation)."""
        chunks: list[list[Statement]] = [[]]
        size = 0
        for st in body:
            if chunks[-1] and size + _size([st]) > self.part_size:
                chunks.append([])
                size = 0
            chunks[-1].append(st)
            size += _size([st])
        part_of = {c: k for k, chunk in enumerate(chunks) for st in chunk for c in st.defines}
        slot: dict[str, int] = {}
        for k, chunk in enumerate(chunks):
            for st in chunk:
                for c in st.reads:
                    if c not in part_of or part_of[c] > k:
                        raise GraphError(f"the emitted code reads '{c}' before it computes it")
                    if part_of[c] < k:
                        slot.setdefault(c, len(slot))
        args = self.args(function)
        params = ", ".join(self.parameters(function, True) + ["double *restrict cg_w"])
        out = []
        for k, chunk in enumerate(chunks):
            stmts, loaded = [], set()
            for st in chunk:
                load = [c for c in st.reads if c in slot and part_of[c] < k and c not in loaded]
                if load:
                    loaded.update(load)
                    stmts.append(Statement(tuple(f"const double {self.symbol(c)} = cg_w[{slot[c]}];" for c in load)))
                stmts.append(st)
                saved = [c for c in st.defines if c in slot]
                if saved:
                    stmts.append(Statement(tuple(f"cg_w[{slot[c]}] = {self.symbol(c)};" for c in saved)))
            out.append(self._define(f"CG_PART static void cg_{function}_{k + 1}({params})", args, stmts))
        call = ", ".join([*args, "cg_w"])
        out.append("\n".join([self.definition(function), "{", f"{self.indent}double cg_w[{max(1, len(slot))}];",
                              *(f"{self.indent}cg_{function}_{k + 1}({call});" for k in range(len(chunks))),
                              "}", ""]))
        return "\n".join(out)

    def filler(self, function: str) -> str:
        """A function whose arrays are outputs of the graph (``model``, ``inertia``, ``gravity``,
        ``closure``, and ``tau`` or ``coriolis`` of the recursive forms): the entries of each array
        two at a time (:meth:`stores`), each pair right after the temporaries it needs
        (:meth:`schedule`)."""
        arrays = self.ARRAYS[function]
        body = self.statements(self.outputs_of(arrays))
        stores = [s for a in arrays for s in self.stores(a, self.param(function, a))]
        return self.function(function, self.schedule(body, stores))

    def emit_function(self, function: str) -> str:
        """The definition of ``function``, as this graph gives it (:meth:`CodePrinter.how`)."""
        if function == "params":
            return self.params()
        return self.filler(function) if self.how(function) == "fill" else self.tau(function)

    # ---------------------------------------------------------------- packed and sparse layouts
    def packed_arrays(self, function: str) -> list[str]:
        """The arrays of ``function`` that this layout writes other than dense (none for a dense
        layout, for ``params``, and for τ or the Coriolis matrix assembled over H, C and h^G)."""
        if self.layout_name == "dense" or function == "params" or self.how(function) != "fill":
            return []
        return list(self.ARRAYS[function])

    def layout_header(self, function: str) -> list[str]:
        """NAME.h's description of each packed or sparse array of ``function``: its length
        ``NAME_F_A_NNZ``, the row-major index in the dense array of each entry it holds
        (``NAME_F_A_index``), for the sparse layout the entries it leaves out because they are
        constants (``NAME_F_A_const_index``, ``NAME_F_A_const_value``; 0 included), and the
        helper that writes the dense array from it (``NAME_F_A_scatter``, both halves of a
        symmetric matrix)."""
        out = []
        for a in self.packed_arrays(function):
            base = f"{self.name}_{function}_{a}"
            kept = self.kept(a)
            out += ["", f"/* {self.name}_{function} writes {a} {self.layout_name}: {len(kept)} of its "
                    f"{len(self.entries(a))} entries, {a}[k] = dense[{base}_index[k]] */",
                    f"#define {base.upper()}_NNZ {len(kept)}",
                    f"static const int {base}_index[{max(1, len(kept))}] = {{{', '.join(str(f) for f, _ in kept) or '0'}}};"]
            if self.layout_name == "sparse":
                const = self.constants_of(a)
                out.append(f"#define {base.upper()}_NCONST {len(const)}")
                if const:
                    out += [f"static const int {base}_const_index[{len(const)}] = {{{', '.join(str(f) for f, _ in const)}}};",
                            f"static const double {base}_const_value[{len(const)}] = "
                            f"{{{', '.join(self.number(v) for _, v in const)}}};"]
            out.append(f"void {base}_scatter(const double *{a}, double *dense);")
        return out

    def scatters(self, function: str) -> list[str]:
        """The definitions of the scatter helpers of :meth:`layout_header`: the dense array from
        the packed or sparse one (and the constants of the sparse layout)."""
        out = []
        for a in self.packed_arrays(function):
            base = f"{self.name}_{function}_{a}"
            size = len(self.entries(a))
            body = [f"memset(dense, 0, sizeof(double) * {size});"]
            for k, (flat, _) in enumerate(self.kept(a)):
                other = self.mirror(a, flat)
                body.append(f"dense[{flat}] = " + (f"dense[{other}] = " if other is not None else "") + f"{a}[{k}];")
            if self.layout_name == "sparse":
                for flat, value in self.constants_of(a):
                    if value:
                        other = self.mirror(a, flat)
                        body.append(f"dense[{flat}] = " + (f"dense[{other}] = " if other is not None else "")
                                    + f"{self.number(value)};")
            out.append("\n".join([f"void {base}_scatter(const double *{a}, double *dense)", "{",
                                   *(self.indent + x for x in body), "}", ""]))
        return out

    def params(self) -> str:
        """``NAME_params(theta, k)``: the constants block, once per parameter set."""
        assert self.block is not None
        stores = [Statement((self.store("k", j, self.symbol(c)),), reads=(c,), writes=("k",))
                  for j, c in enumerate(self.block.k)]
        return self.function("params", self.schedule(self.params_statements(), stores))

    def stores(self, array: str, target: str | None = None) -> list[Statement]:
        """The stores of ``array`` into the argument ``target`` (default: the array's name):
        ``cg_store2(&C[2*j], a, b)`` for each pair of entries 2j, 2j+1 (0 for an entry no output
        holds), and a plain store for an odd last entry."""
        target = target or array
        codes = [c for _, c in self.kept(array)]
        values = [self.entry(c) for c in codes]

        def store(i: int, line: str) -> Statement:
            return Statement((line,), reads=tuple(dict.fromkeys(c for c in codes[i:i + 2] if c is not None)),
                             writes=(target,))

        out = [store(i, f"cg_store2(&{target}[{i}], {values[i]}, {values[i + 1]});")
               for i in range(0, len(values) - 1, 2)]
        if len(values) % 2:
            out.append(store(len(values) - 1, self.store(target, len(values) - 1, values[-1])))
        return out

    def sincos2(self, a: tuple[str, str, str], b: tuple[str, str, str]) -> Statement:
        """One ``cg_sincos2`` for the (angle, sine, cosine) ``a`` and ``b``."""
        (xa, sa, ca), (xb, sb, cb) = ([self.symbol(c) for c in t] for t in (a, b))
        return Statement((f"double {sa}, {ca}, {sb}, {cb};", f"cg_sincos2({xa}, {xb}, &{sa}, &{ca}, &{sb}, &{cb});"),
                         (a[1], a[2], b[1], b[2]), (a[0], b[0]), trig=True, sincos=(a, b))

    def sincos4(self, *angles: tuple[str, str, str]) -> Statement:
        """One ``cg_sincos4`` for four (angle, sine, cosine)."""
        names = [[self.symbol(c) for c in t] for t in angles]
        xs = ", ".join(x for x, _, _ in names)
        outs = [v for _, s_, c in names for v in (s_, c)]
        return Statement((f"double {', '.join(outs)};", f"cg_sincos4({xs}, {', '.join('&' + v for v in outs)});"),
                         tuple(v for t in angles for v in t[1:]), tuple(t[0] for t in angles), trig=True,
                         sincos=tuple(angles))

    QUAD: ClassVar[bool] = True
    """Whether the sines and cosines of four angles come from one ``cg_sincos4`` (four AVX lanes,
    or two ``cg_sincos2`` without AVX2), before the rest go two by two."""
    PAIR: ClassVar[bool] = True
    """Whether the sines and cosines of two angles come from one ``cg_sincos2`` (two SSE2 lanes)."""
    HOIST: ClassVar[bool] = True
    """Whether the sines and cosines (and the angles they need) go first, before any store: every
    other temporary waits for them, and the stores of constants are done meanwhile."""

    def _pair(self, deps: Dependencies, order: list[int]) -> list[Statement]:
        """The statements with the sincos statements among ``order`` merged two by two, in that
        order, into ``cg_sincos2`` calls: the first of a pair becomes the call, the second is left
        empty. Only angles whose temporaries need no sine or cosine are paired (all of them, in
        practice: an angle is q_i or a sum of angles), so that the merged call can go wherever the
        first one did."""
        stmts = list(deps.statements)
        pairable = [i for i in order if len(stmts[i].sincos) == 1
                    and not any(stmts[d].trig for d in deps.closure(deps.reads[i]))]
        quads = len(pairable) // 4 * 4 if self.QUAD else 0
        for a, b, c, d in zip(*(pairable[i:quads:4] for i in range(4))):
            stmts[a] = self.sincos4(*(stmts[i].sincos[0] for i in (a, b, c, d)))
            stmts[b] = stmts[c] = stmts[d] = Statement(())
        rest = pairable[quads:]
        for a, b in zip(rest[::2], rest[1::2]):
            stmts[a] = self.sincos2(stmts[a].sincos[0], stmts[b].sincos[0])
            stmts[b] = Statement(())
        return stmts

    def schedule(self, body: list[Statement], stores: list[Statement]) -> list[Statement]:
        """The statements of ``body`` and ``stores`` in the order the stores come, each statement
        just before the first one that reads it (depth first): the same statements, so the same
        operations, but few live temporaries, so that gcc keeps them in registers instead of
        spilling them (the level order of ``body`` keeps every temporary of a level alive until
        the end). The sines and cosines go first (:attr:`HOIST`), then the stores of constants,
        while they are computed. The sincos statements are paired into ``cg_sincos2`` in the
        order they come (:attr:`PAIR`), and the statements ordered again."""
        deps = Dependencies(body)
        order = self._order(deps, stores)
        if self.PAIR:
            deps = Dependencies(self._pair(deps, [i for i in order if i >= 0]))
            order = self._order(deps, stores)
        return [stores[-1 - i] if i < 0 else deps.statements[i] for i in order]

    def _order(self, deps: Dependencies, stores: list[Statement]) -> list[int]:
        """The depth-first order of :meth:`schedule`: indices of ``deps.statements``, and of the
        stores as -1 - their index."""
        store_reads = [deps.indices(st.reads) for st in stores]
        varies = deps.varies()
        done: set[int] = set()
        out: list[int] = []
        if self.HOIST:
            for i, st in enumerate(deps.statements):
                if st.trig:
                    deps.post_order(i, done, out)
        first = [j for j, r in enumerate(store_reads) if not any(varies[d] for d in r)]
        rest = [j for j, r in enumerate(store_reads) if any(varies[d] for d in r)]
        for j in first + rest:  # constants first
            for d in store_reads[j]:
                deps.post_order(d, done, out)
            out.append(-1 - j)
        for i in range(len(deps.statements)):  # (none: every temporary of body is read by a store)
            deps.post_order(i, done, out)
        return out

    def tau(self, function: str = "tau") -> str:
        """``NAME_tau``: P = H q̈ + q̇ᵀ C q̇ + h^G from the output temporaries (eq. (1)), or
        ``NAME_coriolis``: Cmat_ik = Σ_l C^i_kl q̇_l (:meth:`CodePrinter.assembly`). In level
        order, but for the sincos, paired and first; a function long enough to be split into parts
        is ordered depth first from its stores instead (:meth:`schedule`), so that few temporaries
        cross from one part to the next."""
        body, rows = self.forces(function)
        target = FUNCTIONS[function].arrays[0]
        stores = [Statement((self.store(target, i, p),), reads=tuple(dict.fromkeys(
            f for a in terms for f, _ in a.factors)), writes=(target,))
            for i, (p, terms) in enumerate(zip(rows, self.assembly(function)))]
        if self.long(body + stores):
            return self.function(function, self.schedule(body, stores))
        if self.PAIR:
            deps = Dependencies(body)
            deps = Dependencies(self._pair(deps, [i for i, st in enumerate(body) if len(st.sincos) == 1]))
            body = [deps.statements[i] for i in self._order(deps, [])]
        return self.function(function, body + stores)

    def header(self) -> str:
        return c_header(self.plan())

    def plan(self) -> "list[tuple[CPrinter, str]]":
        """This graph's default functions, each from this graph."""
        return [(self, f) for f in self.functions()]

    def theta_header(self) -> list[str]:
        """For a symbolic model: the sizes of θ and k, and θ's order."""
        if self.block is None:
            return []
        up = self.name.upper()
        theta = self.block.theta
        lines = ["", f"/* Symbolic model: {self.name}_params(theta, k) computes the constants k once per",
                 f" * parameter set; every other function reads them. theta[{up}_NTHETA] holds, in order:"]
        row = " *"
        for i, c in enumerate(theta):
            item = f" [{i}] {c}" + ("," if i + 1 < len(theta) else ".")
            if len(row) + len(item) > 96:
                lines.append(row)
                row = " *"
            row += item
        lines += [row, " */", f"#define {up}_NTHETA {len(theta)}", f"#define {up}_NK {len(self.block.k)}"]
        return lines

    def theta_names(self) -> str:
        """The definition of ``NAME_theta_names``: θ's names, so that a program can read its order."""
        assert self.block is not None
        names = ", ".join(f'"{c}"' for c in self.block.theta)
        return (f"const char *const {self.name}_theta_names[{self.name.upper()}_NTHETA] = {{{names}}};\n")

    def source(self) -> str:
        return c_source(self.plan())


def _described(plan: "list[tuple[CPrinter, str]]") -> list[str]:
    """One comment line per function: which form it comes from, how, and what it costs."""
    out = []
    for p, f in plan:
        if f == "params":
            out.append(f" * {p.name}_params: the constants k of the form {form_of(p.graph)}, once per "
                       f"parameter set; costs {p.cost(f)}.")
            continue
        how = {"fill": "", "eq1": ", by eq. (1) over H, C, h^G", "christoffel": ", as sum_l C^i_kl qd_l"}[p.how(f)]
        per = " per configuration" if p.block is not None else ""
        out.append(f" * {p.name}_{f}: from the form {form_of(p.graph)}{how}; costs {p.cost(f)}{per}.")
        if p.choice(f):
            out.append(f" *   ({p.choice(f)})")
    skipped = [x for p in {id(p): p for p, _ in plan}.values() for x in p.graph.meta.get("choice_skipped") or ()]
    out += [f" * not a candidate: {x}" for x in skipped]
    return out


def _divisions(plan: "list[tuple[CPrinter, str]]") -> list[str]:
    """What a function that divides does at a state where a divisor is 0: a comment line."""
    dividing = [f"{p.name}_{f}" for p, f in plan if f != "params" and p.cost(f).div]
    if not dividing:
        return []
    return [f" * {', '.join(dividing)} divide{'s' if len(dividing) == 1 else ''} by pivots (the articulated "
            "inertias about the joints' axes, positive for a real mechanism): where one is 0 or not a "
            "number, the results are infinite or NaN; nothing is checked."]


def _symbolic(plan: "list[tuple[CPrinter, str]]") -> "CPrinter | None":
    """The printer of the one symbolic graph of ``plan`` (its θ and k), if any."""
    found = {id(p): p for p, _ in plan if p.block is not None}
    if len(found) > 1:
        raise GraphError("code of several symbolic forms at once: each has its own constants k; "
                         "emit one form at a time")
    return next(iter(found.values()), None)


def _flat(shape: tuple[int, ...]) -> str:
    """The row-major index of an entry of an array of ``shape``: ``i*m+j``, ``(i*m+j)*p+k``."""
    expr = "i"
    for size, index in zip(shape[1:], "jkl"):
        expr = f"{expr}*{size}+{index}" if expr == "i" else f"({expr})*{size}+{index}"
    return expr


def c_header(plan: "list[tuple[CPrinter, str]]") -> str:
    """``NAME.h`` of the functions of ``plan``, (printer, function) each."""
    first, sym = plan[0][0], _symbolic(plan)
    closed = any(p.layout.B for p, _ in plan)
    reactions = any(f == "fd_constrained" for _, f in plan)
    r = next((p.layout.r for p, f in plan if p.layout.B or f == "fd_constrained"), 0)  # Σ's length
    system = [line for p, f in plan if f == "eval" for line in system_lines(p.graph, " * ")]
    lines = [f"/* {first.name}.h: the {'polynomial system' if system else 'dynamic model'}, {origin(first.graph)}.",
             *(system or (
                 " * P = H q'' + q'^T C q' + h^G" + (" + B Sigma" if closed else "")
                 + "; arrays are row-major, 0-based: H[i*n+k], C[(i*n+k)*n+l] = C^(i+1)_(k+1)(l+1)"
                 + ", hG[i], tau[i], Cmat[i*n+k]" + (f", B[i*{r}+j]" if closed else "")
                 + (", qdd[i]" if any(f == "fd" for _, f in plan) else "")
                 + (", Minv[i*n+k]" if any(f == "minv" for _, f in plan) else "")
                 + (", sigma[j]" if reactions else "")
                 + "".join(f", {a}[{_flat(p.shape(a))}]" for p, f in plan for a in p.ARRAYS.get(f, ())
                           if a in p.layout.declared) + ".",)),
             *_described(plan), *_divisions(plan), " */",
             f"#ifndef {first.guard}", f"#define {first.guard}", "",
             f"#define {first.dof_macro} {first.n}", f"#define {first.name.upper()}_NQ {first.nq}",
             f"#define {first.name.upper()}_NV {first.n}",
             *([f"#define {first.name.upper()}_NSIGMA {r}"] if closed or reactions else []),
             *(sym.theta_header() if sym else []), "",
             "#ifdef __cplusplus", 'extern "C" {', "#endif", ""]
    lines += [p.signature(f) + ";" for p, f in plan]
    if sym is not None:
        lines.append(f"extern const char *const {sym.name}_theta_names[{sym.name.upper()}_NTHETA];")
    lines += [x for p, f in plan for x in p.layout_header(f)]
    lines += ["", "#ifdef __cplusplus", "}", "#endif", "", f"#endif /* {first.guard} */", ""]
    return "\n".join(lines)


def c_source(plan: "list[tuple[CPrinter, str]]") -> str:
    """``NAME.c`` of the functions of ``plan``, (printer, function) each: the helpers once, then
    every function, each the walk of its own graph."""
    first, sym = plan[0][0], _symbolic(plan)
    code = "\n".join(([sym.theta_names()] if sym else []) + [p.emit_function(f) for p, f in plan]
                     + [x for p, f in plan for x in p.scatters(f)])
    helpers = [_PREAMBLE] + ([_PART] if "CG_PART static" in code else [])
    if "cg_store2" in code:
        helpers.append(_STORE2)
    if "cg_sin" in code or "cg_cos" in code:
        helpers.append(_trig_helper())
        if "cg_sincos2(" in code or "cg_sincos4(" in code:
            helpers.append(_trig2_helper())
        if "cg_sincos4(" in code:
            helpers.append(_trig4_helper())
        if "cg_sin(" in code:
            helpers.append(_SINGLE.format(f="sin", v="s"))
        if "cg_cos(" in code:
            helpers.append(_SINGLE.format(f="cos", v="c"))
    system = any(f == "eval" for _, f in plan)
    head = [f"/* {first.name}.c: the {'polynomial system' if system else 'dynamic model'}, {origin(first.graph)}.",
            *_described(plan),
            " * Costs are as compiler.counting counts; -DCALCGRAPH_LIBM_TRIG takes sin and cos from libm. */",
            f'#include "{first.name}.h"', "", "#include <float.h>", "#include <math.h>",
            *(["#include <string.h>"] if "_scatter(" in code else []),
            *([_INCLUDE_SIMD] if "cg_store2" in code or "cg_sincos2(" in code or "cg_sincos4(" in code else [""]),
            *([_INCLUDE_AVX] if "cg_sincos4(" in code else [])]
    return "\n".join(head) + ("\n".join(helpers) + "\n" if helpers else "") + code


def emit_c(graph: CalculatingGraph, name: str | None = None) -> dict[str, str]:
    """The C target of one graph's default functions: {"NAME.h": ..., "NAME.c": ...}."""
    return emit_c_plan([(graph, f) for f in CPrinter(graph, name).functions()], name)


def emit_c_plan(plan: list[tuple[CalculatingGraph, str]], name: str | None = None,
                layout: str = "dense") -> dict[str, str]:
    """The C target of the functions of ``plan``, each (graph, function) from its own graph (the
    forms of one mechanism), its arrays in ``layout`` (:data:`backends._code.LAYOUTS`):
    {"NAME.h": ..., "NAME.c": ...}."""
    printers: dict[int, CPrinter] = {}
    steps = [(printers.setdefault(id(g), CPrinter(g, name, layout=layout)), f) for g, f in plan]
    p = steps[0][0]
    return {f"{p.name}.h": c_header(steps), f"{p.name}.c": c_source(steps)}
