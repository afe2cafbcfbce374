"""The constrained forward dynamics in native code: calcgraph's ``NAME_fd_constrained``, Pinocchio's
``constraintDynamics`` and CasADi's generated KKT solve, side by side in one process.

    python benches/bench_constrained.py                       # the Delta robot, Solo 12 on four feet
    python benches/bench_constrained.py --robots delta --samples 101 --json out.json

For each robot (a mechanism with loops or contacts of kind 3d):

* calcgraph's C: ``calcgraph emit ROBOT --form fd-constrained --functions fd_constrained --target c``
  (``--pipeline``, default the form's own, ``recursive``);
* CasADi's C, for a fixed base: the same KKT system as CasADi's user writes it, in SX: H by the
  composite-rigid-body algorithm and c + h^G by Newton–Euler (``benches/native/sx_dynamics.py``),
  the closing points ρ, ρ' and Q'’s axes C by forward kinematics, J = C · ∂(ρ − ρ')/∂q by
  algorithmic differentiation, J̇q̇ = ∂(J q̇)/∂q · q̇, and ``casadi.solve`` of
  [[H, −Jᵀ], [J, 0]] [q̈; Σ] = [τ − c − h^G; −J̇q̇], generated with ``cse``; for a floating base
  (whose velocities are not the rates of q, so that J is not ∂/∂q of the points) with
  ``--casadi-kin-dyn PYTHON``, casadi_kin_dyn's Pinocchio algorithms on SX instead
  (``benches/native/casadi_kin_dyn_kkt.py``: crba, rnea, frame Jacobians and classical
  accelerations), and otherwise no CasADi row;
* Pinocchio: ``constraintDynamics`` with a ``RigidConstraintModel`` CONTACT_3D in
  LOCAL_WORLD_ALIGNED per closure, between the frames of Q and Q' (``benches/native/constrained_impl.cpp``,
  the wheel's ``libpinocchio_default``, which instantiates it), on the model of tests/constraints.py
  built from the same mechanism; its λ is calcgraph's Σ.

The harness (``benches/native/constrained_harness.cpp``) first checks every implementation
against constraintDynamics at 128 random states whose velocities keep the closures (J q̇ = 0;
Pinocchio's drift term is calcgraph's J̇q̇ there), relative difference at most ``--tol`` of
max(1, max |reference|), then times them interleaved as ``bench_native`` does (thread CPU time,
minimum and median ns per call). Operations are counted by the paper's rules (``div``: divisions;
CasADi's ``other``: its square roots and divisions).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import bench_native as bn  # noqa: E402  (puts tests/ and benches/native on sys.path)

import casadi as ca  # noqa: E402

from calcgraph.compiler.loading import load_mechanism  # noqa: E402
from calcgraph.compiler.mechanism import BASE, Mechanism  # noqa: E402

import sx_dynamics  # noqa: E402
from bench_generic import count_instructions  # noqa: E402
from constraints import ConstraintReference, random_state  # noqa: E402

ROOT = bn.ROOT
ROBOTS = {
    "delta": (ROOT / "examples" / "delta_robot.toml", None, None),
    "solo12": (ROOT / "examples" / "robots" / "solo12.urdf", "floating",
               ROOT / "examples" / "robots" / "solo12_contacts.toml"),
}
"""Short names: the file, its base (for a URDF) and its constraints file."""
STATES = 128


def emit_calcgraph(path: Path, base, constraints, pipeline, out: Path) -> dict:
    cmd = [sys.executable, "-m", "calcgraph", "emit", str(path), "--form", "fd-constrained", "--functions",
           "fd_constrained", "--target", "c", "-o", str(out)]
    cmd += (["--base", base] if base else []) + (["--constraints", str(constraints)] if constraints else [])
    cmd += ["--pipeline", pipeline] if pipeline else []
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"bench_constrained: calcgraph emit failed: {' '.join(cmd)}\n{proc.stderr}")
    header = next(out.glob("*.h"))
    shown = " ".join(["calcgraph", *[str(Path(a).resolve().relative_to(ROOT)) if a.endswith((".toml", ".urdf"))
                                      else a for a in cmd[3:]]]).replace(str(out), "DIR")
    return {"header": header, "source": header.with_suffix(".c"), "seconds": time.perf_counter() - t0,
            "command": shown}


def _export(rows: list[tuple[str, str, str]]) -> list[str]:
    table = ",\n".join(f'    {{"fdc", "{impl}", "{via}", {fn}}}' for impl, via, fn in rows)
    return ["static const struct bench_impl impls[] = {", table, "};", "",
            "const struct bench_impl *bench_impls(int *count);",
            "const struct bench_impl *bench_impls(int *count)", "{",
            "    *count = (int)(sizeof impls / sizeof impls[0]);", "    return impls;", "}", ""]


def calcgraph_adapter(header: Path, nv: int) -> str:
    name = header.stem
    return "\n".join(['#include "bench.h"', f'#include "{header.name}"', "",
                      "static void cg(const double *q, const double *qd, const double *tau, double *out)", "{",
                      f"    {name}_fd_constrained(q, qd, tau, out, out + {nv});", "}", "",
                      *_export([("calcgraph", f"{name}_fd_constrained", "cg")])])


# ------------------------------------------------------------------------------------ CasADi
def vec(v) -> np.ndarray:
    return np.array([float(x) for x in v])


def mat(m) -> np.ndarray:
    return np.array([[float(x) for x in row] for row in m])


def _rot(e, s, c) -> np.ndarray:
    """Rodrigues' rotation about the unit axis e, as an SX 3×3 (numeric e, SX sine and cosine)."""
    K = ca.SX(np.array([[0, -e[2], e[1]], [e[2], 0, -e[0]], [-e[1], e[0], 0]]))
    return ca.SX.eye(3) + s * K + (1 - c) * (K @ K)


def forward_kinematics(mech: Mechanism, q) -> tuple[list, list]:
    """Each link frame's rotation and origin in the base frame (SX), as tests/reference.py places them."""
    R, O = [], []
    for i, jt in enumerate(mech.joints):
        Rp, Op = (ca.SX.eye(3), ca.SX.zeros(3)) if jt.parent == BASE else (R[jt.parent], O[jt.parent])
        A0, e = ca.SX(mat(jt.rotation)), vec(jt.axis)
        d = vec(jt.from_parent) - (vec(mech.joints[jt.parent].to_joint) if jt.parent != BASE else 0)
        if jt.revolute:
            R.append(Rp @ A0 @ _rot(e, ca.sin(q[i]), ca.cos(q[i])))
            O.append(Op + Rp @ ca.SX(d))
        else:
            R.append(Rp @ A0)
            O.append(Op + Rp @ (ca.SX(d) + q[i] * (A0 @ ca.SX(e))))
    return R, O


def casadi_kkt(mech: Mechanism, prefix: str, out: Path) -> dict:
    """CasADi's C of the KKT solve (see the module's docstring): q̈ then Σ from (q, qd, tau)."""
    if mech.floating:
        raise ValueError("this bench's SX KKT differentiates the closing points over q: a fixed base "
                         "(--casadi-kin-dyn for a floating one)")
    n = mech.n
    q, qd, tau = ca.SX.sym("q", n), ca.SX.sym("qd", n), ca.SX.sym("tau", n)
    qs, qds = [q[i] for i in range(n)], [qd[i] for i in range(n)]
    t0 = time.perf_counter()
    H = ca.SX(n, n)
    for i, row in enumerate(sx_dynamics.crba(mech, qs)):
        for k, x in enumerate(row):
            H[i, k] = x
    nle = ca.vertcat(*sx_dynamics.rnea(mech, qs, qds, [0.0] * n))
    R, O = forward_kinematics(mech, q)
    rows = []
    for loop in mech.loops:
        if loop.kind == "6d":
            raise ValueError("the CasADi KKT of this bench takes point closures (3d, 2d)")

        def point(link, p):
            if link < 0:
                return ca.SX(vec(p))
            return O[link] + R[link] @ ca.SX(vec(p) - vec(mech.joints[link].to_joint))

        axes = ca.SX(mat(loop.other_axes))
        C = axes @ R[loop.other].T if loop.other >= 0 else axes
        J = C @ ca.jacobian(point(loop.end, loop.point) - point(loop.other, loop.other_point), q)
        rows.append(J[:loop.reactions, :])
    J = ca.vertcat(*rows)
    bias = ca.jtimes(J @ qd, q, qd)
    r = J.shape[0]
    K = ca.blockcat([[H, -J.T], [J, ca.SX(r, r)]])
    x = ca.solve(K, ca.vertcat(tau - nle, -bias))
    f = ca.Function(f"{prefix}_fdc", [q, qd, tau], [ca.densify(x)], ["q", "qd", "tau"], ["out"], {"cse": True})
    cg = ca.CodeGenerator(f"{prefix}.c", {"with_header": True, "casadi_real": "double"})
    cg.add(f)
    cg.generate(str(out) + "/")
    name = f.name()
    (out / "impl.c").write_text(casadi_adapter(prefix, name, f"{name} (casadi.solve of the KKT system)"))
    return {"source": out / f"{prefix}.c", "impl": out / "impl.c", "counts": count_instructions(f),
            "instructions": f.n_instructions(), "seconds": time.perf_counter() - t0}


def contact_frame(path: Path, mech: Mechanism, loop) -> str:
    """The URDF link whose frame origin a contact's point is (what casadi_kin_dyn names a frame)."""
    from calcgraph.compiler.urdf import read_urdf

    model = read_urdf(path, "floating")
    for name, (body, frame) in model.frames.items():
        to_joint = mech.joints[body].to_joint if body != BASE else (0, 0, 0)
        origin = tuple(t + r for t, r in zip(frame.translation, to_joint)) if body != BASE else frame.translation
        if body == loop.end and tuple(origin) == tuple(loop.point):
            return name
    raise SystemExit("bench_constrained: a contact that is not at a URDF link's origin")


def casadi_kin_dyn_kkt(python: str, path: Path, prefix: str, out: Path, feet: list[str]) -> dict:
    """casadi_kin_dyn's KKT solve (benches/native/casadi_kin_dyn_kkt.py, run with ``python``)."""
    site = subprocess.run([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          capture_output=True, text=True, check=True).stdout.strip()
    inner = next((Path(site) / "cmeel.prefix" / "lib").glob("python3*/site-packages"))
    t0 = time.perf_counter()
    proc = subprocess.run([python, str(bn.NATIVE / "casadi_kin_dyn_kkt.py"), str(path), str(out), prefix, *feet],
                          capture_output=True, text=True, env={**os.environ, "PYTHONPATH": str(inner)})
    if proc.returncode != 0:
        raise SystemExit(f"bench_constrained: casadi_kin_dyn failed:\n{proc.stderr.strip()[-2000:]}")
    doc = json.loads(proc.stdout.strip().splitlines()[-1])
    name = doc["function"]
    (out / "impl.c").write_text(casadi_adapter(prefix, name, f"{name} (casadi_kin_dyn {doc['casadi']}, casadi.solve)"))
    return {"source": out / f"{prefix}.c", "impl": out / "impl.c", "counts": doc["counts"],
            "instructions": doc["instructions"], "seconds": time.perf_counter() - t0}


def casadi_adapter(prefix: str, name: str, via: str) -> str:
    """The C that puts CasADi's generated ``name`` (in PREFIX.c) behind bench.h's interface."""
    return "\n".join(['#include "bench.h"', f'#include "{prefix}.h"', "",
                      "static void cas(const double *q, const double *qd, const double *tau, double *out)", "{",
                      f"    const double *arg[{name}_SZ_ARG] = {{q, qd, tau}};",
                      f"    double *res[{name}_SZ_RES] = {{out}};",
                      f"    static casadi_int iw[{name}_SZ_IW + 1];", f"    static double w[{name}_SZ_W + 1];",
                      f"    {name}(arg, res, iw, w, 0);", "}", "", *_export([("casadi", via, "cas")])])


# ------------------------------------------------------------------------------------ Pinocchio
JOINT_TYPES = {"JointModelFreeFlyer": "FF", "JointModelRevoluteUnaligned": "RU", "JointModelPrismaticUnaligned": "PU"}
"""The joints of tests/constraints.py's models, as constrained_impl.cpp names them."""


def write_model(ref: ConstraintReference, out: Path) -> None:
    """constrained_impl.cpp's file: the joints of ``ref.model`` and a CONTACT_3D per closure."""
    model = ref.model
    lines = ["# pinocchio model and constraints for benches/native/constrained_impl.cpp",
             "gravity " + " ".join(repr(float(x)) for x in model.gravity.linear)]
    num = lambda xs: " ".join(repr(float(x)) for x in xs)  # noqa: E731
    for j in range(1, model.njoints):
        jm = model.joints[j]
        kind = JOINT_TYPES[jm.shortname()]
        axis = np.asarray(jm.extract().axis, dtype=float) if kind in ("RU", "PU") else np.zeros(3)
        M, I = model.jointPlacements[j], model.inertias[j]
        lines.append(f"{model.parents[j]} {kind} " + num([*axis, *M.rotation.ravel(), *M.translation, I.mass,
                                                             *I.lever, *I.inertia.ravel()]))
    for loop, (fq, fo) in zip(ref.mech.loops, ref.frames):
        if loop.kind != "3d":
            raise SystemExit("bench_constrained: Pinocchio's rows take 3d closures")
        a, b = model.frames[fq], model.frames[fo]
        lines.append(f"contact3d {a.parentJoint} {num([*a.placement.rotation.ravel(), *a.placement.translation])} "
                     f"{b.parentJoint} {num([*b.placement.rotation.ravel(), *b.placement.translation])}")
    out.write_text("\n".join(lines) + "\n")


def write_states(mech: Mechanism, ref: ConstraintReference, out: Path, seed: int = 5) -> None:
    """STATES random states: q (a unit quaternion for a floating base), q̇ projected onto the
    closures' null space, τ; in Pinocchio's order, which must be the file's (depth-first)."""
    if ref.order != list(range(mech.n)):
        raise SystemExit("bench_constrained: the joints are not in depth-first order")
    rng = np.random.default_rng(seed)
    Q, V, _ = random_state(mech, rng, STATES)
    T = rng.normal(scale=2, size=V.shape)
    for t in range(STATES):
        J = ref.jacobian(Q[t])
        V[t] -= np.linalg.pinv(J) @ (J @ V[t])
    with open(out, "wb") as f:
        f.write(np.array([STATES, mech.nq, mech.nv], dtype=np.int32).tobytes())
        f.write(np.hstack([Q, V, T]).astype(np.float64).tobytes())


def build_harness(build: Path) -> Path:
    inc = [f"-I{bn.PREFIX / 'include'}", f"-I{bn.PREFIX / 'include' / 'eigen3'}", f"-I{bn.NATIVE}"]
    exe = build / "constrained_harness"
    bn.run(["g++", *bn.PIN_FLAGS, *inc, "-c", str(bn.NATIVE / "constrained_impl.cpp"), "-o", str(build / "pinc.o")],
           "compiling constrained_impl.cpp")
    bn.run(["g++", "-std=c++17", "-O2", f"-I{bn.NATIVE}", "-c", str(bn.NATIVE / "constrained_harness.cpp"), "-o",
            str(build / "charness.o")], "compiling constrained_harness.cpp")
    bn.run(["g++", str(build / "charness.o"), str(build / "pinc.o"), "-o", str(exe), f"-L{bn.PREFIX / 'lib'}",
            "-lpinocchio_default", f"-Wl,-rpath,{bn.PREFIX / 'lib'}", "-ldl"], "linking the harness")
    return exe


def measure(key: str, args, build: Path, harness: Path) -> dict:
    path, base, constraints = ROBOTS[key]
    mech = load_mechanism(path, base, constraints)
    where = build / key
    (where / "cg").mkdir(parents=True)
    emitted = emit_calcgraph(path, base, constraints, args.pipeline, where / "cg")
    (where / "cg" / "impl.c").write_text(calcgraph_adapter(emitted["header"], mech.nv))
    sets = [(where / "cg", [emitted["source"], where / "cg" / "impl.c"])]
    (where / "cas").mkdir()
    try:
        cas = casadi_kkt(mech, f"cas_{key}", where / "cas")
    except ValueError as exc:
        cas = {"missing": str(exc)}
        if args.casadi_kin_dyn and path.suffix == ".urdf" and mech.floating:
            feet = [contact_frame(path, mech, lp) for lp in mech.loops]
            cas = casadi_kin_dyn_kkt(args.casadi_kin_dyn, path, f"ckd_{key}", where / "cas", feet)
    if "source" in cas:
        sets.append((where / "cas", [cas["source"], cas["impl"]]))
    ref = ConstraintReference(mech)
    write_model(ref, where / "model.txt")
    write_states(mech, ref, where / "states.bin")
    libs = []
    for label in args.flags:
        for d, sources in sets:
            libs.append(f"{label}={bn.build_library(d, label, bn.FLAGS[label], sources)}")
    proc = subprocess.run([str(harness), str(where / "model.txt"), str(where / "states.bin"), str(args.samples),
                           str(args.batch_us), repr(args.tol), *libs], capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"bench_constrained: the harness failed on {key}:\n{proc.stderr}")
    result = json.loads(proc.stdout)
    ops = bn.c_operations(emitted["source"].read_text(), f"{emitted['header'].stem}_fd_constrained")
    return {"robot": key, "mechanism": mech.name, "nv": mech.nv, "reactions": mech.reactions,
            "closures": [lp.kind for lp in mech.loops], "emit": emitted["command"],
            "emit_seconds": emitted["seconds"], "calcgraph_ops": ops,
            "casadi": {k: v for k, v in cas.items() if k not in ("source", "impl")},
            "entries": result["entries"]}


def _ops(o: dict | None) -> str:
    if not o:
        return "—"
    return f"{o['mult']}/{o['add']}/{o['sin']}/{o['cos']}" + (f" +{o['other']}" if o.get("other") else "")


def table(results: list[dict], flags: str) -> str:
    out = ["| robot | nv | r | calcgraph ns | Pinocchio ns | CasADi ns | cg / Pinocchio | cg / CasADi | "
           "calcgraph ops | CasADi ops |", "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in results:
        def pick(impl):
            return next((e for e in r["entries"] if e["impl"] == impl and (impl == "pinocchio" or e["flags"] == flags)), None)

        cg, pi, cs = pick("calcgraph"), pick("pinocchio"), pick("casadi")
        cell = lambda e: "—" if e is None else (f"{e['min_ns']:.4g} ({e['median_ns']:.4g})" if e["ok"]  # noqa: E731
                                                 else f"DIFFERS ({e['error']:.1e})")
        ratio = lambda a, b: f"{a['min_ns'] / b['min_ns']:.2f}" if a and b and a["ok"] and b["ok"] else ""  # noqa: E731
        out.append(f"| {r['robot']} | {r['nv']} | {r['reactions']} | {cell(cg)} | {cell(pi)} | {cell(cs)} | "
                   f"{ratio(cg, pi)} | {ratio(cg, cs)} | {_ops(r['calcgraph_ops'])} | "
                   f"{_ops(r['casadi'].get('counts'))} |")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--robots", default=",".join(ROBOTS), help=f"comma-separated: {', '.join(ROBOTS)}")
    p.add_argument("--pipeline", help="calcgraph's pipeline (default: the form's own, recursive)")
    p.add_argument("--flags", default="O3-native,O3-native-fma", help=f"comma-separated: {', '.join(bn.FLAGS)}")
    p.add_argument("--samples", type=int, default=51)
    p.add_argument("--batch-us", type=float, default=100.0)
    p.add_argument("--tol", type=float, default=1e-9)
    p.add_argument("--casadi-kin-dyn", metavar="PYTHON",
                   help="the CasADi row of a floating base (a URDF robot): casadi_kin_dyn's KKT solve, generated "
                        "by this Python of a virtual environment with cmeel-casadi-kin-dyn")
    p.add_argument("--json", type=Path)
    p.add_argument("--keep", type=Path)
    args = p.parse_args(argv)
    args.flags = [f for f in args.flags.split(",") if f]
    robots = [k for k in args.robots.split(",") if k]
    for k in robots:
        if k not in ROBOTS:
            p.error(f"--robots: unknown robot {k!r} (known: {', '.join(ROBOTS)})")
    build = args.keep.resolve() if args.keep else Path(tempfile.mkdtemp(prefix="bench_constrained_"))
    build.mkdir(parents=True, exist_ok=True)
    try:
        harness = build_harness(build)
        done = []
        for key in robots:
            r = measure(key, args, build, harness)
            done.append(r)
            print(f"{key}: {r['mechanism']}, nv {r['nv']}, {len(r['closures'])} closures "
                  f"({', '.join(r['closures'])}), r {r['reactions']}; `{r['emit']}` {r['emit_seconds']:.1f} s"
                  + (f"; CasADi: {r['casadi']['missing']}" if "missing" in r["casadi"] else
                     f"; CasADi {r['casadi']['seconds']:.1f} s, {r['casadi']['instructions']} SX instructions"),
                  file=sys.stderr)
            for e in r["entries"]:
                if not e["ok"]:
                    print(f"  NOT TIMED: {e['impl']} {e['via']} ({e['flags']}) differs by {e['error']:.3g}",
                          file=sys.stderr)
        print(f"constrained forward dynamics: calcgraph vs Pinocchio {bn.pin.__version__} constraintDynamics vs "
              f"CasADi {ca.__version__}; {args.samples} interleaved samples of ~{args.batch_us:g} µs; ns per call: "
              "minimum (median)")
        for label in args.flags:
            print(f"\n### generated C compiled with `gcc {' '.join(bn.C_STD[:1] + bn.FLAGS[label])}`\n")
            print(table(done, label))
        print("\nops: mult/add/sin/cos (+ divisions; CasADi's: + square roots and divisions)")
        if args.json:
            args.json.write_text(json.dumps(done, indent=1, default=str))
    finally:
        if args.keep is None:
            shutil.rmtree(build, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
