"""The native benchmark: calcgraph's generated C, Pinocchio's C++ and CasADi's generated C, side by
side in one process.

    python benches/bench_native.py                                  # paper robot, UR5, Panda, xArm 7
    python benches/bench_native.py --robots paper,panda --samples 101 --json out.json
    python benches/bench_native.py --robots tests/fixtures/ur5.urdf --pipeline best --form tau
    python benches/bench_native.py --robots panda,xarm7 --form closed --form closed-links \
        --form-pipeline closed-links=recursive                      # NAME_model of the two forms
    python benches/bench_native.py --base floating --robots solo12,anymal,hyq,talos \
        --form tau,inertia,gravity,coriolis                         # floating bases (free-flyer)

For each robot:

* calcgraph's C: ``calcgraph emit ROBOT --pipeline P --target c`` (with ``--form`` and
  ``--functions`` when given; ``--form`` repeated emits each form, and each is timed beside the
  others, its rows marked ``[--form F]``); every function that ``NAME.h`` declares and the benchmark knows is
  used (``NAME_tau``, ``NAME_inertia``, ``NAME_gravity``, ``NAME_coriolis``, ``NAME_model``, ``NAME_regressor``, ``NAME_base_regressor``), read
  from the header's prototypes, so new functions are picked up as they come. h^G without
  ``NAME_gravity`` is ``NAME_tau(q, 0, 0)``, and c + h^G is always ``NAME_tau(q, q̇, 0)``; the
  table's "via" column says which function each row calls;
* CasADi's C: the SX dynamics of ``benches/native/sx_dynamics.py`` (Newton–Euler for τ, h^G, c and
  c + h^G; the composite-rigid-body algorithm for H; ½ ∂c/∂q̇ for the Coriolis matrix, and
  ½ ∂²c/∂q̇² for the Christoffel symbols of the model; the articulated-body algorithm for q̈; CasADi's Jacobians of these for ``NAME_tau_derivatives`` and
  ``NAME_fd_derivatives``, along the tangent space for a free-flyer), built from the same calcgraph Mechanism,
  ``casadi.Function`` with ``cse``, then ``CodeGenerator``;
* Pinocchio: the wheel's ``libpinocchio_default`` (``rnea``, ``crba``,
  ``computeGeneralizedGravity``, ``nonLinearEffects``, ``computeCoriolisMatrix``, ``aba``,
  ``computeMinverse``, ``computeRNEADerivatives``, ``computeABADerivatives``), called from
  ``benches/native/pinocchio_impl.cpp``; the model is ``pinocchio.buildModelFromUrdf`` of a URDF
  file (the independent reference), or for a mechanism file the model of ``tests/reference.py``.

With ``--casadi-kin-dyn PYTHON`` (the Python of a virtual environment with cmeel-casadi-kin-dyn),
casadi_kin_dyn's ``aba`` (``benches/native/casadi_kin_dyn_aba.py``, URDF robots) is generated and
timed too, and the table's CasADi column takes the faster forward dynamics.

Both generated C files are compiled once per flag set (``--flags``; by default ``-O3
-march=native``, the same with ``-ffp-contract=fast``, and ``-O2``, all with ``-std=c99``, which
turns GCC's floating-point contraction off unless ``-ffp-contract=fast`` turns it back on) into one
shared library per flag set, loaded by the harness (``benches/native/harness.cpp``). The
Pinocchio-calling code is compiled with ``-O3`` for the wheel's SSE2 build: it is never mixed with
``-march=native`` code (Eigen's alignment differs), and only plain ``double *`` arrays cross
between them.

The harness first checks every implementation of every quantity against Pinocchio at 64 random
states (relative difference at most ``--tol`` of max(1, max |reference|); forward dynamics takes
the state's q̈ as its joint forces τ) and times only those that agree (the others are listed, with
their error); then it times all of them interleaved, round robin, ``--samples`` rounds of about ``--batch-us`` µs each, q, q̇ and q̈ taken from a table of 128
states on every call, two entries of each output summed into a volatile sink; it reports the
minimum and median ns per call (thread CPU time). The "empty" rows are the same loop around a
function that does nothing; nothing is subtracted. Operations are counted by the paper's rules
(``compiler/counting.py``): in calcgraph's C, the operators of each function's statements; in
CasADi's, the instructions of its SX function.

Build artefacts go to a temporary directory (``--keep DIR`` keeps them there instead).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
NATIVE = Path(__file__).resolve().parent / "native"
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(NATIVE))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import casadi as ca  # noqa: E402
import pinocchio as pin  # noqa: E402

from calcgraph.backends._code import module_name  # noqa: E402
from calcgraph.compiler.identification import grouping_rules  # noqa: E402
from calcgraph.compiler.mechanism import Mechanism  # noqa: E402
from calcgraph.compiler.loading import load_mechanism  # noqa: E402

import sx_dynamics  # noqa: E402
from bench_generic import count_instructions  # noqa: E402


def cmeel_prefix() -> Path:
    """The ``cmeel.prefix`` directory of the pin wheel (headers, libpinocchio_default, boost, Eigen)."""
    for base in {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"], *sys.path}:
        p = Path(base) / "cmeel.prefix"
        if (p / "include" / "pinocchio").is_dir():
            return p
    raise SystemExit("bench_native: no cmeel.prefix with Pinocchio's headers (pip install -e '.[bench]')")


PREFIX = cmeel_prefix()
ERD = PREFIX / "share" / "example-robot-data" / "robots"
ROBOTS = {
    "paper": (ROOT / "examples" / "paper_6dof.toml", "best"),
    "ur5": (ROOT / "tests" / "fixtures" / "ur5.urdf", "best"),
    "panda": (ROOT / "tests" / "fixtures" / "panda_arm.urdf", "large"),
    "xarm7": (ERD / "xarm_description" / "urdf" / "xarm7.urdf", "large"),
    "solo12": (ROOT / "tests" / "fixtures" / "solo12.urdf", "best"),
    "anymal": (ROOT / "tests" / "fixtures" / "anymal_b.urdf", "recursive"),
    "hyq": (ERD / "hyq_description" / "robots" / "hyq_no_sensors.urdf", "recursive"),
    "talos": (ERD / "talos_data" / "robots" / "talos_reduced.urdf", "zero-one"),
}
"""Short names, each with its file and the default pipeline (``large`` for the skew-axis arms,
where ``best`` runs past its budget). solo12 is a tree of four legs; talos (32 joints, a tree,
fixed base) only with ``--form``: the closed form of 32 joints is far too large."""
NEEDS_FORM = {"talos"}

FLAGS = {
    "O3-native": ["-O3", "-march=native"],
    "O3-native-fma": ["-O3", "-march=native", "-ffp-contract=fast"],
    "O2": ["-O2"],
}
"""Flag sets for the generated C (each with ``-std=c99 -fPIC``)."""
C_STD = ["-std=c99", "-fPIC"]
PIN_FLAGS = ["-std=c++17", "-O3", "-DNDEBUG", "-DPINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION",
             "-DBOOST_MPL_LIMIT_LIST_SIZE=30", "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
             "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", "-DBOOST_FUSION_INVOKE_MAX_ARITY=12"]
"""The Pinocchio-calling translation unit: the compile definitions of the wheel's
``pinocchio::pinocchio_default`` target, no ``-march`` (the library is built for SSE2)."""

QUANTITIES = ("tau", "H", "hG", "nle", "c", "Cmat", "model", "Y", "Yb", "fd", "Minv", "dtau", "dfd")
LABELS = {"tau": "τ", "H": "H", "hG": "h^G", "nle": "c + h^G", "c": "c", "Cmat": "C(q, q̇)",
          "model": "H, C^i_kl, h^G", "Y": "regressor Y", "Yb": "base regressor Yb", "fd": "q̈ (FD)",
          "Minv": "H⁻¹", "dtau": "∂τ/∂q, ∂τ/∂q̇", "dfd": "∂q̈/∂q, ∂q̈/∂q̇, H⁻¹"}
FUNCTIONS = {"tau": ("tau",), "inertia": ("H",), "gravity": ("hG",), "coriolis": ("Cmat", "c"),
             "model": ("model",), "regressor": ("Y",), "base_regressor": ("Yb",), "fd": ("fd",),
             "minv": ("Minv",), "tau_derivatives": ("dtau",), "fd_derivatives": ("dfd",)}
"""calcgraph's C functions that the benchmark knows, NAME_f, and the quantities each may give."""
PARTS = {"tau": (("tau",),), "H": (("H",),), "hG": (("hG", "g"),), "c": (("c",),), "Cmat": (("Cmat", "C"),),
         "model": (("H",), ("C",), ("hG", "g")), "Y": (("Y",),), "Yb": (("Yb",),), "fd": (("qdd",),),
         "Minv": (("Minv",),), "dtau": (("dtau_dq",), ("dtau_dqd",)),
         "dfd": (("dqdd_dq",), ("dqdd_dqd",), ("Minv",))}
"""The output arrays of each quantity, in the order of its layout (bench.h), each with the names a
prototype may give it."""


_DERIVED = {"dtau": "tau_derivatives", "dfd": "fd_derivatives"}
"""The derivatives are generated by CasADi only beside calcgraph's function of them (their Jacobians
take CasADi long on large robots)."""


def kd_wanted(emits: list[dict]) -> list[str]:
    """What casadi_kin_dyn generates: its forward dynamics and the Jacobians of its ``rnea`` and
    ``aba``, each beside calcgraph's function of it."""
    return [x for x in ("fd", "dtau", "dfd") if any({"fd": "fd", **_DERIVED}[x] in e["protos"] for e in emits)]


def part_sizes(quantity: str, n: int, base: int = 0, bodies: int | None = None) -> list[int]:
    """The lengths of the arrays of PARTS[quantity] (``n`` the length of v, ``base`` the base
    parameters' count, ``bodies`` those with inertial parameters: n, or n − 5 on a free-flyer)."""
    return {"H": [n * n], "Cmat": [n * n], "Minv": [n * n], "model": [n * n, n ** 3, n],
            "dtau": [n * n, n * n], "dfd": [n * n, n * n, n * n],
            "Y": [10 * n * (bodies or n)],
            "Yb": [n * base]}.get(quantity, [n])


# ------------------------------------------------------------------------------------ calcgraph
def emit_calcgraph(path: Path, pipeline: str | None, out: Path, form: str | None, functions: str | None,
                   form_pipelines: list[str] | None = None, base: str | None = None,
                   layout: str = "dense") -> dict:
    """Run ``calcgraph emit`` into ``out``; its files, wall seconds and peak memory (MB).
    ``form_pipelines``: ``FORM=P`` pipelines of single forms, passed on as ``--pipeline FORM=P``
    where ``form`` (a comma list) builds FORM. The form ``auto`` is emit's own choice: no
    ``--form`` and no ``--pipeline``."""
    auto = form == "auto"
    if auto:
        form, pipeline, form_pipelines = None, None, None
    cmd = [sys.executable, "-m", "calcgraph", "emit", str(path), *(["--pipeline", pipeline] if pipeline else []),
           "--target", "c", "-o", str(out), *(["--layout", layout] if layout != "dense" else []), "--quiet"]
    built = (form or "closed").split(",")
    for spec in form_pipelines or []:
        if spec.partition("=")[0] in built:
            cmd += ["--pipeline", spec]
    if form is not None:
        cmd += ["--form", form]
    if functions is not None:
        cmd += ["--functions", functions]
    if base is not None:
        cmd += ["--base", base]
    log = out / "emit.log"
    t0 = time.perf_counter()
    with open(log, "w") as sink:  # a file, not a pipe: os.wait4 gives the child's own peak memory
        proc = subprocess.Popen(cmd, stdout=sink, stderr=subprocess.STDOUT)
        _, status, rusage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    seconds = time.perf_counter() - t0
    written = [Path(x) for x in log.read_text().split() if x.endswith(".h")]
    header = written[0] if proc.returncode == 0 and written else None
    if header is None:
        raise SystemExit(f"bench_native: calcgraph emit failed: {' '.join(cmd)}\n{log.read_text().strip()}")
    shown = ["calcgraph", *cmd[3:]]
    shown[2] = _shown_path(path)
    shown[shown.index("-o") + 1] = "DIR"
    return {"header": header, "source": header.with_suffix(".c"), "seconds": seconds,
            "peak_mb": rusage.ru_maxrss / 1024, "command": " ".join(shown)}


def _shown_path(path: Path) -> str:
    """``path`` relative to the repository, or to example-robot-data's robots."""
    for base, name in ((ERD, "example-robot-data/"), (ROOT, "")):
        if path.resolve().is_relative_to(base):
            return name + str(path.resolve().relative_to(base))
    return str(path)


_PROTO = re.compile(r"void\s+(\w+)\s*\(([^)]*)\)\s*;")
_ARG = re.compile(r"(const\s+)?double\s*\*\s*(?:restrict\s+|__restrict\s+)?(\w+)$")


def prototypes(header: str, name: str) -> dict[str, list[tuple[bool, str]]]:
    """The functions ``NAME_f`` that ``header`` declares: f → [(is input, argument name)]."""
    out = {}
    for m in _PROTO.finditer(header):
        if not m.group(1).startswith(name + "_"):
            continue
        args = []
        for a in m.group(2).split(","):
            am = _ARG.match(a.strip())
            if am is None:
                break
            args.append((am.group(1) is not None, am.group(2)))
        else:
            out[m.group(1)[len(name) + 1:]] = args
    return out


_TOKEN = re.compile(r"\d+\.?\d*(?:[eE][+-]?\d+)?|\.\d+(?:[eE][+-]?\d+)?|[A-Za-z_]\w*|!=|==|->|\S")
_TYPES = {"double", "const", "casadi_real", "casadi_int", "int", "restrict"}


def c_operations(source: str, function: str) -> dict[str, int]:
    """The operations of one C function's statements, by the paper's rules: each binary * is a
    mult, each binary + or − an add (unary signs are free), sin and cos calls are counted apart
    (``cg_sincos`` is one of each, ``cg_sincos2`` two of each, ``cg_sincos4`` four). Helpers are not counted (they are
    separate functions); the inline sine and cosine are counted as the calls they stand for."""
    start = re.search(rf"\b{re.escape(function)}\s*\([^)]*\)\s*{{", source)
    if start is None:
        raise KeyError(function)
    body = source[start.end():source.index("\n}", start.end())]
    counts = {"mult": 0, "add": 0, "sin": 0, "cos": 0, "other": 0}
    for part in dict.fromkeys(re.findall(r"\b(cg_\w+_\d+)\s*\(", body)):  # a large function's parts
        for k, v in c_operations(source, part).items():
            counts[k] += v
        body = re.sub(rf"\b{part}\s*\([^;]*;", ";", body)
    for st in body.split(";"):
        prev = None
        for tok in _TOKEN.findall(st):
            if tok in ("cg_sincos", "cg_sincos2", "cg_sincos4"):
                k = {"cg_sincos": 1, "cg_sincos2": 2, "cg_sincos4": 4}[tok]
                counts["sin"] += k
                counts["cos"] += k
            elif tok in ("sin", "cg_sin"):
                counts["sin"] += 1
            elif tok in ("cos", "cg_cos"):
                counts["cos"] += 1
            elif tok == "casadi_sq":  # CasADi's OP_SQ
                counts["mult"] += 1
            elif tok in ("*", "+", "-", "/") and prev is not None and prev not in _TYPES and (
                    prev[0].isalnum() or prev[0] in "_.)]"):
                counts["mult" if tok == "*" else "add" if tok in "+-" else "other"] += 1
            prev = tok
    return counts


# ------------------------------------------------------------------------------------ CasADi
def emit_casadi(mech: Mechanism, prefix: str, out: Path, quantities, columns=None) -> dict:
    """CasADi's C for ``quantities`` (of :mod:`sx_dynamics`): file, function names, op counts, seconds."""
    t0 = time.perf_counter()
    fs = sx_dynamics.functions(mech, prefix, quantities, columns=columns)
    cg = ca.CodeGenerator(f"{prefix}.c", {"with_header": True, "casadi_real": "double"})
    for f in fs.values():
        cg.add(f)
    cg.generate(str(out) + os.sep)
    return {"functions": {q: f.name() for q, f in fs.items()},
            "counts": {q: count_instructions(f) for q, f in fs.items()},
            "instructions": {q: f.n_instructions() for q, f in fs.items()},
            "seconds": time.perf_counter() - t0, "source": out / f"{prefix}.c"}


def emit_casadi_kin_dyn(python: str, path: Path, prefix: str, out: Path, quantities=("fd",),
                        floating: bool = False) -> dict:
    """casadi_kin_dyn's forward dynamics (``aba``) and the Jacobians of its ``rnea`` and ``aba``
    (``quantities`` of fd, dtau, dfd) as C, by ``benches/native/casadi_kin_dyn_aba.py`` run with
    ``python`` (the Python of a virtual environment with cmeel-casadi-kin-dyn, whose
    ``cmeel.prefix`` site-packages go first on PYTHONPATH): the same dict as :func:`emit_casadi`."""
    site = subprocess.run([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          capture_output=True, text=True, check=True).stdout.strip()
    inner = next((Path(site) / "cmeel.prefix" / "lib").glob("python3*/site-packages"))
    env = {**os.environ, "PYTHONPATH": str(inner)}
    t0 = time.perf_counter()
    proc = subprocess.run([python, str(NATIVE / "casadi_kin_dyn_aba.py"), str(path), str(out), prefix,
                           ",".join(quantities), "floating" if floating else "fixed"],
                          capture_output=True, text=True, env=env)
    if proc.returncode != 0:
        raise SystemExit(f"bench_native: casadi_kin_dyn failed on {path}:\n{proc.stderr.strip()[-2000:]}")
    doc = json.loads(proc.stdout.strip().splitlines()[-1])
    return {"functions": doc["functions"], "counts": doc["counts"], "instructions": doc["instructions"],
            "seconds": time.perf_counter() - t0, "source": out / f"{prefix}.c",
            "via": f"casadi_kin_dyn {doc['casadi']}"}


# ------------------------------------------------------------------------------------ Pinocchio
_JOINT_TYPES = {"JointModelRX": "RX", "JointModelRY": "RY", "JointModelRZ": "RZ",
                "JointModelRevoluteUnaligned": "RU", "JointModelPX": "PX", "JointModelPY": "PY",
                "JointModelPZ": "PZ", "JointModelPrismaticUnaligned": "PU"}


def pinocchio_model(path: Path, mech: Mechanism) -> pin.Model:
    """Pinocchio's model: ``buildModelFromUrdf`` for a URDF file, else the model that
    tests/reference.py builds from the Mechanism. Gravity from the mechanism."""
    if path.suffix.lower() == ".urdf":
        model = pin.buildModelFromUrdf(str(path), *((pin.JointModelFreeFlyer(),) if mech.floating else ()))
    else:
        from reference import PinocchioReference

        ref = PinocchioReference(mech)
        if ref.order != list(range(mech.n)):  # (a floating base's free-flyer is joint 1 of both)
            raise SystemExit(f"bench_native: {path}: joints are not in depth-first order")
        model = ref.model
    model.gravity.linear = np.array([float(x) for x in mech.gravity])
    if model.nq != mech.nq or model.nv != mech.nv:
        raise SystemExit(f"bench_native: {path}: Pinocchio's model has nq = {model.nq}, nv = {model.nv} "
                         f"for nq = {mech.nq}, nv = {mech.nv} (continuous joints are not supported here)")
    return model


def write_model(model: pin.Model, out: Path, base_columns: list[int] | None = None) -> None:
    """The text file that pinocchio_impl.cpp reads. An unaligned revolute or prismatic joint whose
    axis is exactly +x, +y or +z is written as Pinocchio's RX, RY, RZ (PX, ...) joint, the same
    joint with the specialised code that buildModelFromUrdf also chooses. ``base_columns`` (the
    regressor's, when it is timed) go on a line of their own."""
    lines = ["# pinocchio model for benches/native/pinocchio_impl.cpp",
             "gravity " + " ".join(repr(float(x)) for x in model.gravity.linear)]
    if base_columns:
        lines.append("base_columns " + " ".join(map(str, base_columns)))
    for j in range(1, model.njoints):
        jm = model.joints[j]
        kind = "FF" if jm.shortname() == "JointModelFreeFlyer" and j == 1 else _JOINT_TYPES.get(jm.shortname())
        if kind is None:
            raise SystemExit(f"bench_native: joint {model.names[j]}: unsupported type {jm.shortname()}")
        axis = np.zeros(3)
        if kind in ("RU", "PU"):
            axis = np.asarray(jm.extract().axis, dtype=float)
            for k, letter in enumerate("XYZ"):
                if np.array_equal(axis, np.eye(3)[k]):
                    kind = kind[0] + letter
        M = model.jointPlacements[j]
        I = model.inertias[j]
        nums = [*axis, *M.rotation.ravel(), *M.translation, I.mass, *I.lever, *I.inertia.ravel()]
        lines.append(f"{model.parents[j]} {kind} " + " ".join(repr(float(x)) for x in nums))
    out.write_text("\n".join(lines) + "\n")


# ------------------------------------------------------------------------------------ the adapters
def _adapter(fn: str, body: str) -> list[str]:
    return [f"static void {fn}(const double *q, const double *qd, const double *qdd, double *out)", "{",
            "    (void)q; (void)qd; (void)qdd; (void)out;", f"    {body}", "}", ""]


def _export(rows: list[dict]) -> list[str]:
    """The table of bench.h's ``bench_impl`` and the function that the harness looks up."""
    table = ",\n".join(f'    {{"{r["quantity"]}", "{r["impl"]}", "{r["via"]}", {r["fn"]}, {r.get("check", "0")}}}'
                       for r in rows)
    return ["static const struct bench_impl impls[] = {", table, "};", "",
            "const struct bench_impl *bench_impls(int *count);",
            "const struct bench_impl *bench_impls(int *count)", "{",
            "    *count = (int)(sizeof impls / sizeof impls[0]);", "    return impls;", "}", ""]


def calcgraph_adapters(cname: str, protos: dict[str, list[tuple[bool, str]]], n: int,
                       form: str | None = None, bodies: int | None = None, header: str = "",
                       layout: str = "dense") -> tuple[str, list[dict]]:
    """The C file that puts calcgraph's functions behind bench.h's interface, and the rows it lists
    (quantity, implementation, via: the function called, with the emitted ``--form``); ``n`` the
    length of v. An array that the ``layout`` writes packed or sparse (``header`` says its length,
    ``NAME_F_A_NNZ``) is written so into ``out`` when timed; the verification scatters it into the
    dense layout first (``NAME_F_A_scatter``)."""
    tag = (f" [--form {form}]" if form else "") + (f" [{layout}]" if layout != "dense" else "")
    lines = ['#include <string.h>', '#include "bench.h"', f'#include "{cname}.h"', "", f"#define N {n}",
             "static const double zero[N];",
             "static double scratch[N * N * N + 10 * N * N + N];", ""]
    rows: list[dict] = []
    have: set[str] = set()
    for func, args in protos.items():
        if any(inp and a not in ("q", "qd", "qdd", "tau") for inp, a in args):
            continue
        outputs = [a for inp, a in args if not inp]
        for quantity in FUNCTIONS.get(func, ()):
            found = [next((a for a in names if a in outputs), None) for names in PARTS[quantity]]
            if None in found:
                continue
            dense = part_sizes(quantity, n, 0, bodies)
            arrays = [names[0] for names in PARTS[quantity]]  # the array's own name (NAME_gravity's g is hG)
            nnz = [re.search(rf"#define {cname.upper()}_{func.upper()}_{a.upper()}_NNZ (\d+)", header) for a in arrays]
            sizes = [int(m.group(1)) if m else d for m, d in zip(nnz, dense)]
            offsets = np.cumsum([0] + sizes)
            where = {a: f"out + {offsets[k]}" for k, a in enumerate(found)}
            call = [("qdd" if a == "tau" else a) if inp else where.get(a, "scratch") for inp, a in args]  # (τ: bench.h)
            fn = f"cg_{func}_{quantity}"
            lines += _adapter(fn, f"{cname}_{func}({', '.join(call)});")
            row = {"quantity": quantity, "impl": "calcgraph", "via": f"{cname}_{func}{tag}", "fn": fn,
                   "counts_of": f"{cname}_{func}"}
            if any(nnz):  # the verification sees the dense arrays
                compact = {a: f"scratch + {offsets[k]}" for k, a in enumerate(found)}
                call = [("qdd" if a == "tau" else a) if inp else compact.get(a, "scratch") for inp, a in args]
                dense_at = np.cumsum([0] + dense)
                body = [f"{cname}_{func}({', '.join(call)});"] + [
                    f"{cname}_{func}_{a}_scatter(scratch + {offsets[k]}, out + {dense_at[k]});" if nnz[k] else
                    f"memcpy(out + {dense_at[k]}, scratch + {offsets[k]}, sizeof(double) * {dense[k]});"
                    for k, a in enumerate(arrays)]
                lines += _adapter(fn + "_check", "\n    ".join(body))
                row["check"] = fn + "_check"
            rows.append(row)
            have.add(quantity)
    if "tau" in protos:
        fallbacks = [("nle", "qd", "q̇, 0")] + ([("hG", "zero", "0, 0")] if "hG" not in have else [])
        for quantity, velocity, text in fallbacks:
            fn = f"cg_tau_{quantity}"
            lines += _adapter(fn, f"{cname}_tau(q, {velocity}, zero, out);")
            rows.append({"quantity": quantity, "impl": "calcgraph", "via": f"{cname}_tau(q, {text}){tag}",
                         "fn": fn, "counts_of": f"{cname}_tau"})
    return "\n".join(lines + _export(rows)), rows


def casadi_adapters(cas: dict, header: str) -> tuple[str, list[dict]]:
    """The C file that puts CasADi's generated functions (and an empty one) behind bench.h's
    interface, and the rows it lists."""
    lines = ['#include "bench.h"', f'#include "{header}"', ""]
    rows: list[dict] = []
    for quantity, fname in cas["functions"].items():
        lines += _adapter(f"cas_{quantity}", "\n    ".join([
            f"const double *arg[{fname}_SZ_ARG] = {{q, qd, qdd}};", f"double *res[{fname}_SZ_RES] = {{out}};",
            f"static casadi_int iw[{fname}_SZ_IW + 1];", f"static double w[{fname}_SZ_W + 1];",
            f"{fname}(arg, res, iw, w, 0);"]))
        rows.append({"quantity": quantity, "impl": "casadi", "via": fname, "fn": f"cas_{quantity}"})
    lines += _adapter("empty", "return;")
    rows.append({"quantity": "empty", "impl": "empty", "via": "a function that does nothing", "fn": "empty"})
    return "\n".join(lines + _export(rows)), rows


# ------------------------------------------------------------------------------------ building
def run(cmd: list[str], what: str) -> None:
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"bench_native: {what} failed:\n{' '.join(cmd)}\n{proc.stderr.strip()[-4000:]}")


def start_harness_build(build: Path) -> tuple[subprocess.Popen, Path]:
    """Compile the harness (Pinocchio's TU and the driver) in the background; the executable's path."""
    inc = [f"-I{PREFIX / 'include'}", f"-I{PREFIX / 'include' / 'eigen3'}", f"-I{NATIVE}"]
    exe = build / "harness"
    script = " && ".join([
        " ".join(["g++", *PIN_FLAGS, *inc, "-c", str(NATIVE / "pinocchio_impl.cpp"), "-o", str(build / "pin.o")]),
        " ".join(["g++", "-std=c++17", "-O2", f"-I{NATIVE}", "-c", str(NATIVE / "harness.cpp"), "-o",
                  str(build / "harness.o")]),
        " ".join(["g++", str(build / "harness.o"), str(build / "pin.o"), "-o", str(exe), f"-L{PREFIX / 'lib'}",
                  "-lpinocchio_default", f"-Wl,-rpath,{PREFIX / 'lib'}", "-ldl"])])
    return subprocess.Popen(["/bin/sh", "-c", script], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True), exe


def build_library(where: Path, label: str, flags: list[str], sources: list[Path]) -> Path:
    """The generated C and the adapters, compiled with ``flags``, as one shared library."""
    objs = []
    for src in sources:
        obj = where / f"{src.stem}.{label}.o"
        run(["gcc", *C_STD, *flags, f"-I{NATIVE}", f"-I{where}", "-c", str(src), "-o", str(obj)],
            f"compiling {src.name} with {' '.join(flags)}")
        objs.append(str(obj))
    lib = where / f"gen.{label}.so"
    run(["gcc", "-shared", *objs, "-o", str(lib), "-lm"], f"linking {lib.name}")
    return lib


# ------------------------------------------------------------------------------------ one robot
def prepare_robot(key: str, path: Path, pipeline: str, args, build: Path) -> dict:
    """Generate calcgraph's C (one emit per ``--form``), CasADi's C, Pinocchio's model file and the
    adapters, and compile them: per flag set, one library for each emit and one for CasADi."""
    mech = load_mechanism(path, args.base)
    where = build / re.sub(r"\W", "_", key)
    where.mkdir()
    emits, libs = [], []
    for k, (form, layout) in enumerate((f, lay) for f in args.form for lay in args.layout):
        out = where / f"calcgraph{k}"
        out.mkdir()
        emitted = emit_calcgraph(path, pipeline, out, form, args.functions, args.form_pipeline, args.base, layout)
        cname = emitted["header"].stem
        header = emitted["header"].read_text()
        protos = prototypes(header, cname)
        source, rows = calcgraph_adapters(cname, protos, mech.nv, form, mech.n + mech.floating, header, layout)
        (out / "impl.c").write_text(source)
        emits.append({**emitted, "form": form, "protos": protos, "rows": rows, "dir": out})
    # the Christoffel symbols (n³ of them) only beside a calcgraph NAME_model, the regressors
    # beside a calcgraph NAME_regressor (the base columns those of the grouping rules, as calcgraph's)
    regressor = any("regressor" in e["protos"] for e in emits)
    columns = list(grouping_rules(mech).columns) if regressor else None
    quantities = [x for x in sx_dynamics.QUANTITIES if (x != "model" or any("model" in e["protos"] for e in emits))
                  and (x not in ("Y", "Yb") or regressor)
                  and not (x == "model" and mech.floating)  # (no Christoffel model of a free-flyer)
                  and (x not in ("dtau", "dfd") or any(_DERIVED[x] in e["protos"] for e in emits))]
    cas_dir = where / "casadi"
    cas_dir.mkdir()
    cas = emit_casadi(mech, "cas_" + re.sub(r"\W", "_", key), cas_dir, quantities, columns)
    source, _ = casadi_adapters(cas, cas["source"].with_suffix(".h").name)
    (cas_dir / "impl.c").write_text(source)
    cas_sets = [(cas_dir, cas)]
    if args.casadi_kin_dyn and path.suffix.lower() == ".urdf" and kd_wanted(emits):  # URDF robots only
        kd_dir = where / "casadi_kin_dyn"
        kd_dir.mkdir()
        kd_quantities = kd_wanted(emits)
        kd = emit_casadi_kin_dyn(args.casadi_kin_dyn, path, "ckd_" + re.sub(r"\W", "_", key), kd_dir,
                                 kd_quantities, mech.floating)
        source, _ = casadi_adapters(kd, kd["source"].with_suffix(".h").name)
        (kd_dir / "impl.c").write_text(source)
        cas_sets.append((kd_dir, kd))
    model_file = where / "pinocchio_model.txt"
    write_model(pinocchio_model(path, mech), model_file, columns)
    t0 = time.perf_counter()
    for label in args.flags:
        for e in emits:
            libs.append((label, build_library(e["dir"], label, FLAGS[label], [e["source"], e["dir"] / "impl.c"])))
        for d, c in cas_sets:
            libs.append((label, build_library(d, label, FLAGS[label], [c["source"], d / "impl.c"])))
    casadi_counts = {c["functions"][q]: (c["counts"][q], c["instructions"][q]) for _, c in cas_sets for q in c["functions"]}
    return {"key": key, "path": path, "pipeline": pipeline, "mech": mech, "emits": emits, "cas": cas,
            "casadi_counts": casadi_counts,
            "model_file": model_file, "libs": libs, "compile_seconds": time.perf_counter() - t0}


def measure_robot(prep: dict, args, harness: Path) -> dict:
    """Run the harness on a prepared robot; its entries with op counts, and what was run."""
    mech, cas = prep["mech"], prep["cas"]
    cmd = [str(harness), str(prep["model_file"]), str(args.samples), str(args.batch_us), repr(args.tol),
           *[f"{label}={lib}" for label, lib in prep["libs"]]]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"bench_native: the harness failed on {prep['key']}:\n{proc.stderr.strip()}")
    result = json.loads(proc.stdout)
    counts = {}
    for e in prep["emits"]:
        source = e["source"].read_text()
        counts.update({r["via"]: c_operations(source, r["counts_of"]) for r in e["rows"]})
    for e in result["entries"]:
        if e["impl"] == "calcgraph":
            e["ops"] = counts[e["via"]]
        elif e["impl"] == "casadi":
            e["ops"], e["sx_instructions"] = prep["casadi_counts"][e["via"]]
    return {"robot": prep["key"] + (" (floating)" if mech.floating else ""), "mechanism": mech.name,
            "file": _shown_path(prep["path"]), "dof": mech.nv,
            "pipeline": prep["pipeline"],
            "emits": [{"form": e["form"], "functions": sorted(e["protos"]),
                       **{k: e[k] for k in ("seconds", "peak_mb", "command")}} for e in prep["emits"]],
            "casadi_seconds": cas["seconds"], "compile_seconds": prep["compile_seconds"],
            "flags": {label: " ".join(C_STD[:1] + FLAGS[label]) for label in args.flags},
            "harness": {k: v for k, v in result.items() if k != "entries"}, "entries": result["entries"]}


# ------------------------------------------------------------------------------------ the table
def _ops(o: dict | None) -> str:
    if not o:
        return ""
    text = f"{o['mult']}/{o['add']}/{o['sin']}/{o['cos']}"
    return text + (f" +{o['other']} div" if o.get("other") else "")


def _ns(e: dict | None) -> str:
    if e is None:
        return "—"
    if not e["ok"]:
        return f"DIFFERS ({e['error']:.1e})"
    return f"{e['min_ns']:.4g} ({e['median_ns']:.4g})"


def _find(entries: list[dict], quantity: str, impl: str, flags: str) -> list[dict]:
    """The entries of ``quantity`` by ``impl`` (Pinocchio's under any flags: it is built once)."""
    return [e for e in entries if e["quantity"] == quantity and e["impl"] == impl
            and (impl == "pinocchio" or e["flags"] == flags)]


def _ratio(a: dict | None, b: dict | None) -> str:
    if a is None or b is None or not a["ok"] or not b["ok"]:
        return ""
    return f"{a['min_ns'] / b['min_ns']:.2f}"


def _fastest(entries: list[dict]) -> dict | None:
    """The fastest of several CasADi implementations that agreed (the bench's SX, casadi_kin_dyn's)."""
    ok = [e for e in entries if e["ok"]]
    return min(ok, key=lambda e: e["min_ns"]) if ok else next(iter(entries), None)


def table(results: list[dict], flags: str) -> str:
    """One table for the generated C compiled with ``flags``: a row per quantity and calcgraph
    function (one per ``--form`` emitted), beside Pinocchio's and CasADi's."""
    head = ("| robot | quantity | calcgraph via | calcgraph ns | Pinocchio ns | CasADi ns | cg / CasADi | "
            "cg / Pinocchio | calcgraph ops | CasADi ops |")
    out = [head, "|" + "---|" * 4 + "---:|" * 5 + "---:|"]
    for r in results:
        ent = r["entries"]
        for quantity in QUANTITIES:
            pi = next(iter(_find(ent, quantity, "pinocchio", flags)), None)
            cs = _fastest(_find(ent, quantity, "casadi", flags))
            cgs = _find(ent, quantity, "calcgraph", flags) or [None]
            if cgs == [None] and pi is None and cs is None:
                continue
            for cg in cgs:
                out.append(f"| {r['robot']} ({r['dof']}) | {LABELS[quantity]} | {cg['via'] if cg else '—'} | "
                           f"{_ns(cg)} | {_ns(pi)} | {_ns(cs)} | {_ratio(cg, cs)} | {_ratio(cg, pi)} | "
                           f"{_ops(cg.get('ops') if cg else None)} | {_ops(cs.get('ops') if cs else None)} |")
        for empty in _find(ent, "empty", "empty", flags)[:1]:
            out.append(f"| {r['robot']} ({r['dof']}) | empty loop | | {_ns(empty)} | | | | | | |")
    return "\n".join(out)


def flags_table(results: list[dict], flags: list[str]) -> str:
    """calcgraph's and CasADi's minimum ns under each flag set, side by side."""
    head = "| robot | quantity | calcgraph via | " + " | ".join(f"calcgraph `{f}` | CasADi `{f}`" for f in flags) + " |"
    out = [head, "|---|---|---|" + "---:|" * (2 * len(flags))]

    def cell(e: dict | None) -> str:
        return "—" if e is None else f"{e['min_ns']:.4g}" if e["ok"] else "DIFFERS"

    for r in results:
        for quantity in QUANTITIES:
            vias = dict.fromkeys(e["via"] for e in r["entries"] if e["quantity"] == quantity and e["impl"] == "calcgraph")
            for via in vias:
                cells = []
                for f in flags:
                    cg = next((e for e in _find(r["entries"], quantity, "calcgraph", f) if e["via"] == via), None)
                    cells += [cell(cg), cell(next(iter(_find(r["entries"], quantity, "casadi", f)), None))]
                out.append(f"| {r['robot']} | {LABELS[quantity]} | {via} | " + " | ".join(cells) + " |")
    return "\n".join(out)


def summary(results: list[dict]) -> str:
    lines = []
    for r in results:
        lines.append(f"{r['robot']}: {r['mechanism']}, {r['dof']} joints, {r['file']}; CasADi "
                     f"{r['casadi_seconds']:.1f} s; compiling {r['compile_seconds']:.1f} s")
        for e in r["emits"]:
            lines.append(f"  `{e['command']}` took {e['seconds']:.1f} s, {e['peak_mb']:.0f} MB; functions "
                         f"{', '.join(e['functions'])}")
        kinds = [e for e in r["entries"] if e["impl"] == "casadi" and e["quantity"] == "fd" and e["ok"]]
        if len(kinds) > 1:
            lines.append("  CasADi's forward dynamics: " + ", ".join(
                f"{e['via']} ({e['flags']}) {e['min_ns']:.4g} ns" for e in kinds) + "; the table takes the fastest")
        for e in r["entries"]:
            if not e["ok"]:
                lines.append(f"  NOT TIMED: {e['impl']} {e['via']} ({e['flags']}) differs from Pinocchio by "
                             f"{e['error']:.3g} (relative), tolerance {r['harness']['tol']:g}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--robots", default="paper,ur5,panda,xarm7",
                   help=f"comma-separated: {', '.join(ROBOTS)} or paths to .toml/.urdf files "
                        "(default: paper,ur5,panda,xarm7; talos needs --form)")
    p.add_argument("--pipeline", help="calcgraph pipeline for every robot (default: best for paper and "
                                      "ur5, large for panda, xarm7 and files; with --base floating, each "
                                      "form's own default)")
    p.add_argument("--form", action="append",
                   help="passed to calcgraph emit --form; repeat to emit (and time) several forms side by side; "
                        "auto: emit's own choice (no --form, no --pipeline)")
    p.add_argument("--form-pipeline", action="append", metavar="FORM=P",
                   help="passed to calcgraph emit as --pipeline FORM=P: the pipeline of one form (repeat it)")
    p.add_argument("--functions", help="passed to calcgraph emit --functions")
    p.add_argument("--layout", action="append", choices=("dense", "packed", "sparse"),
                   help="passed to calcgraph emit --layout; repeat to time several layouts side by side "
                        "(default dense)")
    p.add_argument("--casadi-kin-dyn", metavar="PYTHON",
                   help="also time casadi_kin_dyn's aba (URDF robots), generated by this Python of a virtual "
                        "environment with cmeel-casadi-kin-dyn; CasADi's column takes the faster forward dynamics")
    p.add_argument("--base", choices=("fixed", "floating"),
                   help="the robots' base (passed to calcgraph emit --base): floating models the root "
                        "link as Pinocchio's free-flyer, in all three implementations")
    p.add_argument("--flags", default=",".join(FLAGS), help=f"comma-separated flag sets: {', '.join(FLAGS)}")
    p.add_argument("--samples", type=int, default=51, help="interleaved rounds (default 51)")
    p.add_argument("--batch-us", type=float, default=100.0, help="CPU µs per batch of calls (default 100)")
    p.add_argument("--tol", type=float, default=1e-9, help="relative tolerance of the verification (1e-9)")
    p.add_argument("--json", type=Path, help="write every measurement as JSON to this file")
    p.add_argument("--keep", type=Path, help="build in this (new) directory and keep it")
    args = p.parse_args(argv)
    args.flags = [f for f in args.flags.split(",") if f]
    args.form = args.form or [None]
    args.layout = args.layout or ["dense"]
    for f in args.flags:
        if f not in FLAGS:
            p.error(f"--flags: unknown flag set {f!r} (known: {', '.join(FLAGS)})")
    robots = []
    for item in args.robots.split(","):
        if item in ROBOTS:
            if (item in NEEDS_FORM or args.base == "floating") and args.form == [None]:
                p.error(f"--robots: {item} needs --form (" + ("a floating base has no closed form)"
                        if args.base == "floating" else "its closed form is far too large)"))
            path, default = ROBOTS[item]
            robots.append((item, path, args.pipeline or (None if args.base == "floating" else default)))
        elif Path(item).is_file():
            robots.append((Path(item).stem, Path(item).resolve(), args.pipeline or "large"))
        else:
            p.error(f"--robots: {item!r} is neither a known robot ({', '.join(ROBOTS)}) nor a file")
    if args.keep is not None:
        args.keep.mkdir(parents=True)
        build = args.keep.resolve()
    else:
        tmp = tempfile.mkdtemp(prefix="bench_native_")
        build = Path(tmp)
    proc = None
    try:
        proc, harness = start_harness_build(build)  # in the background, while the code is generated
        done = []
        for key, path, pipeline in robots:
            prepared = prepare_robot(key, path, pipeline, args, build)
            if proc is not None:
                _, err = proc.communicate()
                if proc.returncode != 0:
                    raise SystemExit(f"bench_native: building the harness failed:\n{err.strip()[-4000:]}")
                proc = None
            r = measure_robot(prepared, args, harness)
            done.append(r)
            print(summary([r]), file=sys.stderr)
        info = (f"calcgraph vs Pinocchio {pin.__version__} (wheel, libpinocchio_default) vs CasADi "
                f"{ca.__version__}; gcc {subprocess.run(['gcc', '-dumpfullversion'], capture_output=True, text=True).stdout.strip()}; "
                f"{args.samples} interleaved samples of ~{args.batch_us:g} µs; ns per call: minimum (median)")
        print(info)
        print(summary(done))
        for label in args.flags:
            print(f"\n### generated C compiled with `gcc {' '.join(C_STD[:1] + FLAGS[label])}`\n")
            print(table(done, label))
        if len(args.flags) > 1:
            print("\n### minimum ns per call under each flag set\n")
            print(flags_table(done, args.flags))
        print("\nops: mult/add/sin/cos by the paper's rules (+other: divisions); Pinocchio's C++ is "
              "compiled once (g++ -O3, SSE2, the wheel's library). 'empty loop': the timing loop around "
              "a function that does nothing (not subtracted).")
        if args.json is not None:
            args.json.write_text(json.dumps({"info": info, "results": done}, indent=1, default=str))
    finally:
        if proc is not None and proc.poll() is None:  # the harness build, when something failed first
            proc.kill()
            proc.wait()
        if args.keep is None:
            shutil.rmtree(build, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
