"""Speed of the generated code, side by side with Pinocchio, in one run.

    python benches/bench_codegen.py [--mechanism examples/paper_6dof.toml] [--pipeline paper]

Measured as CPU time of the process, each figure the best of several timings (the machine is shared):

* the C target called from a C loop (gcc -O2, q changes every iteration, the model in its own
  object file so nothing is hoisted): ns per evaluation of H, C, h^G (``NAME_model``) with the inline
  sincos and with libm (``-DCALCGRAPH_LIBM_TRIG``), of ``NAME_tau`` and ``NAME_inertia``; and, to
  see where the time goes, two deliberately wrong variants of ``NAME_model``: without C (its stores
  removed, so its entries are not computed either), and with a cg_sincos (and cg_sincos2) that
  computes nothing;
* per call from Python, the same C through a small CPython extension compiled here (numpy arrays in,
  new numpy arrays out, as Pinocchio's Boost.Python bindings do), against ``pinocchio.rnea`` and
  ``pinocchio.crba``; the binding overhead of both sides is shown by a call that does no work (an
  extension function that converts q and returns None; Pinocchio's rnea and crba on a model with no
  joints); ctypes, whose argument conversion is slower, is listed too;
* the NumPy target (``model(Q)`` at N = --batch, into new arrays and with ``out=`` into the arrays
  of an earlier call) in evaluations per second, and the plain-Python target per call.
"""

from __future__ import annotations

import argparse
import ctypes
import importlib.machinery
import importlib.util
import re
import subprocess
import sys
import sysconfig
import tempfile
import time
import timeit
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from calcgraph.backends._code import module_name  # noqa: E402
from calcgraph.backends.c import emit_c  # noqa: E402
from calcgraph.backends.numpy_batch import emit_numpy  # noqa: E402
from calcgraph.backends.python import emit_python  # noqa: E402
from calcgraph.api import build  # noqa: E402
from calcgraph.compiler.counting import count  # noqa: E402
from calcgraph.compiler.loading import load_mechanism  # noqa: E402

GCC = ["gcc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic"]

DRIVER = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "NAME.h"

#define N NAME_DOF
/* CPU time of this process, in ns: a shared machine's other processes do not count */
static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
    return t.tv_sec * 1e9 + t.tv_nsec;
}

int main(int argc, char **argv)
{
    static double q[N], qd[N], qdd[N], H[N * N], C[N * N * N], hG[N], tau[N];
    double acc = 0.0, best[4] = {1e300, 1e300, 1e300, 1e300};
    long it, iters = 20000;
    int i, rep, f, reps = argc > 1 ? atoi(argv[1]) : 50;
    for (i = 0; i < N; i++) { q[i] = 0.3 * i - 1.0; qd[i] = 0.1 * i + 0.2; qdd[i] = 0.5 - 0.2 * i; }
    for (rep = 0; rep < reps; rep++) {
        for (f = 0; f < 4; f++) {
            double t0 = now(), t;
            for (it = 0; it < iters; it++) {
                for (i = 0; i < N; i++) q[i] += 1e-6;
                if (f == 0) { NAME_model(q, H, C, hG); acc += H[1] + C[N + 1] + hG[N - 1]; }
                else if (f == 1) { NAME_tau(q, qd, qdd, tau); acc += tau[0]; }
                else if (f == 2) { NAME_inertia(q, H); acc += H[1]; }
                else { acc += q[0]; }
            }
            t = (now() - t0) / iters;
            if (t < best[f]) best[f] = t;
        }
    }
    printf("%.2f %.2f %.2f %.2f %g\n", best[0], best[1], best[2], best[3], acc);
    return 0;
}
"""

EXTENSION = r"""
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>
#include "NAME.h"

#define N NAME_DOF

/* A new reference to a contiguous float64 array of N numbers: o itself if it is one, else a
   converted copy (Pinocchio's bindings also take any array-like of the right size), or NULL with
   an exception. */
static PyArrayObject *vector(PyObject *o)
{
    PyArrayObject *a;
    if (PyArray_CheckExact(o) && PyArray_TYPE((PyArrayObject *)o) == NPY_DOUBLE
        && PyArray_IS_C_CONTIGUOUS((PyArrayObject *)o) && PyArray_NDIM((PyArrayObject *)o) == 1
        && PyArray_SIZE((PyArrayObject *)o) == N) {  /* the common case: used in place */
        Py_INCREF(o);
        return (PyArrayObject *)o;
    }
    a = (PyArrayObject *)PyArray_FROMANY(o, NPY_DOUBLE, 1, 1, NPY_ARRAY_IN_ARRAY);
    if (a != NULL && PyArray_SIZE(a) != N) {
        Py_DECREF(a);
        PyErr_SetString(PyExc_ValueError, "wrong size");
        return NULL;
    }
    return a;
}

static PyObject *new_array(int nd, npy_intp n) {
    npy_intp dims[3] = {n, n, n};
    return PyArray_SimpleNew(nd, dims, NPY_DOUBLE);
}

static PyObject *model(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    PyArrayObject *q;
    PyObject *H, *C, *hG;
    (void)self;
    if (nargs != 1) { PyErr_SetString(PyExc_TypeError, "model(q)"); return NULL; }
    if ((q = vector(args[0])) == NULL) return NULL;
    H = new_array(2, N); C = new_array(3, N); hG = new_array(1, N);
    if (H == NULL || C == NULL || hG == NULL) { Py_XDECREF(H); Py_XDECREF(C); Py_XDECREF(hG); Py_DECREF(q); return NULL; }
    NAME_model((const double *)PyArray_DATA(q), (double *)PyArray_DATA((PyArrayObject *)H),
               (double *)PyArray_DATA((PyArrayObject *)C), (double *)PyArray_DATA((PyArrayObject *)hG));
    Py_DECREF(q);
    return Py_BuildValue("(NNN)", H, C, hG);
}

static PyObject *inertia(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    PyArrayObject *q;
    PyObject *H;
    (void)self;
    if (nargs != 1) { PyErr_SetString(PyExc_TypeError, "inertia(q)"); return NULL; }
    if ((q = vector(args[0])) == NULL) return NULL;
    if ((H = new_array(2, N)) == NULL) { Py_DECREF(q); return NULL; }
    NAME_inertia((const double *)PyArray_DATA(q), (double *)PyArray_DATA((PyArrayObject *)H));
    Py_DECREF(q);
    return H;
}

static PyObject *tau(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    PyArrayObject *q, *qd, *qdd;
    PyObject *out;
    (void)self;
    if (nargs != 3) { PyErr_SetString(PyExc_TypeError, "tau(q, qd, qdd)"); return NULL; }
    q = vector(args[0]); qd = vector(args[1]); qdd = vector(args[2]);
    if (q == NULL || qd == NULL || qdd == NULL) { Py_XDECREF(q); Py_XDECREF(qd); Py_XDECREF(qdd); return NULL; }
    if ((out = new_array(1, N)) == NULL) { Py_DECREF(q); Py_DECREF(qd); Py_DECREF(qdd); return NULL; }
    NAME_tau((const double *)PyArray_DATA(q), (const double *)PyArray_DATA(qd),
             (const double *)PyArray_DATA(qdd), (double *)PyArray_DATA((PyArrayObject *)out));
    Py_DECREF(q); Py_DECREF(qd); Py_DECREF(qdd);
    return out;
}

static PyObject *noop(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    PyArrayObject *q;
    (void)self;
    if (nargs != 1) { PyErr_SetString(PyExc_TypeError, "noop(q)"); return NULL; }
    if ((q = vector(args[0])) == NULL) return NULL;
    Py_DECREF(q);
    Py_RETURN_NONE;
}

static PyMethodDef methods[] = {
    {"model", (PyCFunction)(void (*)(void))model, METH_FASTCALL, "H, C, hG"},
    {"inertia", (PyCFunction)(void (*)(void))inertia, METH_FASTCALL, "H"},
    {"tau", (PyCFunction)(void (*)(void))tau, METH_FASTCALL, "P"},
    {"noop", (PyCFunction)(void (*)(void))noop, METH_FASTCALL, "convert q, return None"},
    {NULL, NULL, 0, NULL}
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "MODULE", NULL, -1, methods, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit_MODULE(void)
{
    import_array();
    return PyModule_Create(&module);
}
"""


def run(cmd: list[str]) -> str:
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)}\n{r.stderr}")
    return r.stdout


CPU = time.process_time
"""The timer: CPU time of this process, so that the other processes of a shared machine do not
count (wall-clock time would charge their time slices to whatever runs here)."""


def best(fn, repeat: int, target: float = 0.02) -> float:
    """Seconds per call: the best of ``repeat`` CPU timings of about ``target`` seconds each."""
    number = 1
    while True:
        t = timeit.timeit(fn, number=number, timer=CPU)
        if t > target / 5:
            break
        number *= 4
    number = max(1, int(number * target / t))
    return min(timeit.repeat(fn, number=number, repeat=repeat, timer=CPU)) / number


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--mechanism", default=str(ROOT / "examples" / "paper_6dof.toml"))
    ap.add_argument("--pipeline", default="paper")
    ap.add_argument("--batch", type=int, default=100_000, help="N of the NumPy batch")
    ap.add_argument("--chunk", type=int, nargs="*", default=[8192],
                    help="block sizes of the NumPy target to try (the best is reported)")
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args(argv)

    import pinocchio as pin
    from reference import PinocchioReference

    mech = load_mechanism(args.mechanism)
    graph = build(mech, args.pipeline).graph
    name = module_name(graph)
    n = mech.n
    cost = count(graph)
    rows: list[tuple[str, str, str, str]] = []

    with tempfile.TemporaryDirectory(prefix="bench_codegen_") as tmp:
        d = Path(tmp)
        for fname, text in emit_c(graph).items():
            (d / fname).write_text(text)
        # ---------------------------------------------------------------- the C loop
        (d / "driver.c").write_text(_named(DRIVER, name))
        loop = {}
        source = (d / f"{name}.c").read_text()
        (d / "no_c_stores.c").write_text(_without_c_stores(source, name))
        (d / "no_trig.c").write_text(_without_trig(source))
        plain = GCC[:3]  # the diagnosis variants leave temporaries unused: no -Werror for them
        for variant, flags, src in (("inline", GCC, f"{name}.c"),
                                    ("libm", [*GCC, "-DCALCGRAPH_LIBM_TRIG"], f"{name}.c"),
                                    ("no_c_stores", plain, "no_c_stores.c"), ("no_trig", plain, "no_trig.c")):
            run([*flags, f"-I{d}", "-c", str(d / src), "-o", str(d / f"{variant}.o")])
            run(["gcc", "-std=c11", "-O2", str(d / "driver.c"), str(d / f"{variant}.o"),
                 "-o", str(d / variant), "-lm"])
            loop[variant] = [float("inf")] * 4
        for _ in range(3 * args.repeat):  # round robin, so that every variant sees the same machine
            for variant, best_so_far in loop.items():
                got = [float(x) for x in run([str(d / variant), "5"]).split()[:4]]
                loop[variant] = [min(a, b) for a, b in zip(best_so_far, got)]
        # ---------------------------------------------------------------- the extension and ctypes
        modname = f"_bench_{name}"
        ext_src = d / f"{modname}.c"
        ext_src.write_text(_named(EXTENSION, name).replace("MODULE", modname))
        suffix = importlib.machinery.EXTENSION_SUFFIXES[0]
        so = d / f"{modname}{suffix}"
        run(["gcc", "-O2", "-shared", "-fPIC", f"-I{sysconfig.get_paths()['include']}", f"-I{np.get_include()}",
             str(ext_src), str(d / f"{name}.c"), "-o", str(so), "-lm"])
        spec = importlib.util.spec_from_file_location(modname, so)
        ext = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
        spec.loader.exec_module(ext)  # type: ignore[union-attr]
        (d / "noop.c").write_text("void cg_noop(const double *q, double *H, double *C, double *hG)"
                                  " { (void)q; (void)H; (void)C; (void)hG; }\n")
        run([*GCC, "-shared", "-fPIC", str(d / f"{name}.c"), str(d / "noop.c"), "-o", str(d / "lib.so"), "-lm"])
        lib = ctypes.CDLL(str(d / "lib.so"))
        # ---------------------------------------------------------------- Python targets
        for fname, text in {**emit_python(graph), **emit_numpy(graph)}.items():
            (d / fname).write_text(text)
        py = _import(d / f"{name}.py")
        nb = _import(d / f"{name}_batch.py")

        ref = PinocchioReference(mech)
        rng = np.random.default_rng(0)
        q, qd, qdd = (rng.uniform(-np.pi, np.pi, n) for _ in range(3))
        qp, qdp, qddp = (ref._to_pin(v) for v in (q, qd, qdd))
        pm, pdata = ref.model, ref.data
        m0 = pin.Model()
        d0 = m0.createData()
        e0 = np.zeros(0)
        H, C, hG = np.zeros((n, n)), np.zeros((n, n, n)), np.zeros(n)
        cargs = [ctypes.c_void_p(a.ctypes.data) for a in (q, H, C, hG)]
        cmodel, cnoop = getattr(lib, f"{name}_model"), lib.cg_noop
        for f in (cmodel, cnoop):
            f.argtypes = [ctypes.c_void_p] * 4
            f.restype = None

        # sanity: the code being timed computes what Pinocchio does
        np.testing.assert_allclose(ext.tau(q, qd, qdd), ref.rnea(q, qd, qdd), atol=1e-9)
        np.testing.assert_allclose(ext.inertia(q), ref.H(q), atol=1e-9)

        R = args.repeat
        per_call = {  # measured interleaved, one after the other, in this one run
            "ext_model": lambda: ext.model(q), "ext_inertia": lambda: ext.inertia(q),
            "ext_tau": lambda: ext.tau(q, qd, qdd), "ext_noop": lambda: ext.noop(q),
            "pin_rnea": lambda: pin.rnea(pm, pdata, qp, qdp, qddp), "pin_crba": lambda: pin.crba(pm, pdata, qp),
            "pin_rnea0": lambda: pin.rnea(m0, d0, e0, e0, e0), "pin_crba0": lambda: pin.crba(m0, d0, e0),
            "ctypes_model": lambda: cmodel(*cargs), "ctypes_noop": lambda: cnoop(*cargs),
            "py_model": lambda: py.model(q), "py_tau": lambda: py.tau(q, qd, qdd),
        }
        t = {k: float("inf") for k in per_call}
        for _ in range(3):
            for k, fn in per_call.items():
                t[k] = min(t[k], best(fn, R))
        Q = rng.uniform(-np.pi, np.pi, (args.batch, n))
        batch = {}
        for chunk in args.chunk:
            nb.CHUNK = chunk
            batch[chunk] = min(timeit.repeat(lambda: nb.model(Q), number=1, repeat=R, timer=CPU))
        chunk = min(batch, key=batch.get)  # type: ignore[arg-type]
        nb.CHUNK = chunk
        out = nb.model(Q)
        batch_out = min(timeit.repeat(lambda: nb.model(Q, out=out), number=1, repeat=R, timer=CPU))
        del out
        tau_batch = min(timeit.repeat(lambda: nb.tau(Q, Q, Q), number=1, repeat=R, timer=CPU))

    ns = {k: v * 1e9 for k, v in t.items()}
    inl, lm = loop["inline"], loop["libm"]
    rows += [
        ("C loop: H, C, h^G (NAME_model, inline sincos)", f"{inl[0]:.0f} ns", "", ""),
        ("C loop: H, C, h^G (NAME_model, libm sin/cos)", f"{lm[0]:.0f} ns", "", f"inline {lm[0] / inl[0]:.2f}x faster"),
        ("C loop: tau (NAME_tau)", f"{inl[1]:.0f} ns", "", ""),
        ("C loop: H (NAME_inertia)", f"{inl[2]:.0f} ns", "", ""),
        ("C loop: the loop alone (q update)", f"{inl[3]:.1f} ns", "", "included above"),
        ("  diagnosis: NAME_model without C (H and h^G only)", f"{loop['no_c_stores'][0]:.0f} ns", "",
         f"C's {n ** 3} entries: {inl[0] - loop['no_c_stores'][0]:.0f} ns"),
        ("  diagnosis: NAME_model with sin, cos not computed", f"{loop['no_trig'][0]:.0f} ns", "",
         f"sincos: {inl[0] - loop['no_trig'][0]:.0f} ns"),
        ("Python, extension: tau vs pinocchio.rnea", f"{ns['ext_tau']:.0f} ns", f"{ns['pin_rnea']:.0f} ns",
         f"{ns['pin_rnea'] / ns['ext_tau']:.1f}x"),
        ("Python, extension: H vs pinocchio.crba", f"{ns['ext_inertia']:.0f} ns", f"{ns['pin_crba']:.0f} ns",
         f"{ns['pin_crba'] / ns['ext_inertia']:.1f}x"),
        ("Python, extension: H, C, h^G vs pinocchio.crba", f"{ns['ext_model']:.0f} ns", f"{ns['pin_crba']:.0f} ns",
         f"{ns['pin_crba'] / ns['ext_model']:.1f}x"),
        ("Python, binding overhead (no-op / 0-joint model)", f"{ns['ext_noop']:.0f} ns",
         f"rnea {ns['pin_rnea0']:.0f} / crba {ns['pin_crba0']:.0f} ns", ""),
        ("Python, ctypes: H, C, h^G", f"{ns['ctypes_model']:.0f} ns", "", ""),
        ("Python, ctypes: no-op call (4 pointers)", f"{ns['ctypes_noop']:.0f} ns", "", ""),
        ("plain Python target: model(q) / tau", f"{ns['py_model'] / 1e3:.1f} / {ns['py_tau'] / 1e3:.1f} us", "", ""),
        (f"NumPy target: model(Q), N = {args.batch:,} (CHUNK {chunk})", f"{args.batch / batch[chunk]:.3g} /s",
         "", f"{batch[chunk] * 1e3:.0f} ms"),
        (f"NumPy target: model(Q, out=earlier result), N = {args.batch:,}", f"{args.batch / batch_out:.3g} /s",
         "", f"{batch_out * 1e3:.0f} ms"),
        (f"NumPy target: tau(Q, Qd, Qdd), N = {args.batch:,}", f"{args.batch / tau_batch:.3g} /s", "",
         f"{tau_batch * 1e3:.0f} ms"),
    ]
    print(f"{mech.name}, pipeline {args.pipeline}: {cost} (NAME_model); "
          f"best of {args.repeat} timings; pinocchio {pin.__version__}")
    w = max(len(r[0]) for r in rows)
    print(f"{'':<{w}}  {'calcgraph':>12}  {'pinocchio':>24}  ratio")
    for label, a, b, r in rows:
        print(f"{label:<{w}}  {a:>12}  {b:>24}  {r}")
    if len(batch) > 1:
        print("NumPy CHUNK: " + ", ".join(f"{c}: {args.batch / s:.3g}/s" for c, s in sorted(batch.items())))
    return 0


def _without_c_stores(source: str, name: str) -> str:
    """Diagnosis only (wrong results): NAME_model without its stores into C, and so (the compiler
    drops what no store needs) without computing C's entries."""
    start = source.index(f"void {name}_model(")
    end = source.index("\n}\n", start)
    body = "\n".join(line for line in source[start:end].split("\n")
                     if not re.match(r"\s+(C\[\d+\] = |cg_store2\(&C\[)", line))
    return source[:start] + body + source[end:]


def _without_trig(source: str) -> str:
    """Diagnosis only (wrong results): cg_sincos that computes nothing, and cg_sincos2 and
    cg_sincos4 as two of the smaller ones (their SSE2 and AVX versions left out)."""
    start = source.index("CG_INLINE static inline void cg_sincos", source.index("static const double cg_table"))
    end = source.index("#endif /* CALCGRAPH_LIBM_TRIG */", start)
    source = (source[:start] + "CG_INLINE static inline void cg_sincos(double x, double *s, double *c)"
              " { *s = x; *c = 1.0 - x; }\n" + source[end:])
    simd = "#if defined(__SSE2__) && !defined(CALCGRAPH_NO_SIMD) && !defined(CALCGRAPH_LIBM_TRIG)\nCG_COLD"
    avx = "#if defined(__AVX2__) && !defined(CALCGRAPH_NO_SIMD) && !defined(CALCGRAPH_LIBM_TRIG)\n/* cg_sincos of four"
    assert source.count(simd) <= 1 and source.count(avx) <= 1
    return source.replace(simd, "#if 0\nCG_COLD").replace(avx, "#if 0\n/* cg_sincos of four")


def _named(template: str, name: str) -> str:
    return template.replace("NAME_DOF", f"{name.upper()}_DOF").replace("NAME", name)


def _import(path: Path):
    spec = importlib.util.spec_from_file_location(path.stem, path)
    mod = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
    spec.loader.exec_module(mod)  # type: ignore[union-attr]
    return mod


if __name__ == "__main__":
    sys.exit(main())
