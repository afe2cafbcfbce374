"""The closed form at scale (issue 13): final counts, time and peak memory of a pipeline, and the
compile time and memory of its C, over robots of example-robot-data and random chains and trees.

Each run is a fresh process under a memory cap (``RLIMIT_AS``) and a timeout, so that one robot
cannot take the machine or the others' numbers. In the child: form and reduce the model
(``calcgraph.api.build``; the pipeline's own budget applies), check H, C and h^G against Pinocchio
at random configurations (``--verify N``), emit the C and compile it with ``gcc -O2 -c``
(``--compile``), and optionally count CasADi's simplify + cse of an independent derivation
(``--casadi``, benches/bench_generic.py). Prints the table of issue 13 (markdown), and with
``--plot FILE`` plots ops, time and memory against DOF.

    python benches/bench_scale.py --pipelines scale large --compile --verify 3
    python benches/bench_scale.py --robots xarm7 z1 --pipelines scale --casadi
    python benches/bench_scale.py --json docs/scale.json --plot docs/scale.png
    python benches/bench_scale.py --rows run1.json run2.json --json docs/scale.json --plot docs/scale.png
    python benches/bench_scale.py --robots panda xarm7 --forms closed closed-links --pipelines recursive scale

``--forms`` forms each model by each form given (default: the form the pipeline names, closed-links
for ``scale``, else closed; a form other than closed gives the same H, C and h^G, as closed-links
does), every form with every pipeline, the rows marked by form.

Robot files are read from example-robot-data where it is installed (the bench extra); robots it
does not have, or that calcgraph refuses, are rows that say so.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

ROBOTS = {  # name -> path under example-robot-data/robots
    "ur10": "ur_description/urdf/ur10_robot.urdf",
    "z1": "z1_description/urdf/z1.urdf",
    "kinova": "kinova_description/robots/kinova.urdf",
    "so101": "so_arm_description/urdf/so101.urdf",
    "panda": "panda_description/urdf/panda.urdf",
    "xarm7": "xarm_description/urdf/xarm7.urdf",
    "talos-arm": "talos_data/robots/talos_left_arm.urdf",
    "solo12": "solo_description/robots/solo12.urdf",
    "talos": "talos_data/robots/talos_reduced.urdf",
    "g1": "g1_description/urdf/g1_29dof_rev_1_0.urdf",
    "icub": "icub_description/robots/icub_reduced.urdf",
    "romeo": "romeo_description/urdf/romeo_small.urdf",
}
RANDOM = {"chain10": (10, False), "chain12": (12, False), "tree16": (16, True)}
"""Random mechanisms of tests/mechanisms.py (seed 1): name -> (joints, tree)."""

DEFAULT = ["ur10", "z1", "kinova", "so101", "xarm7", "talos-arm", "solo12", "chain10", "chain12",
           "talos", "g1", "icub"]


def robots_dir() -> Path | None:
    for base in [Path(sys.prefix), *map(Path, sys.path)]:
        for cand in (base / "cmeel.prefix/share/example-robot-data/robots",
                     base / "lib/python3.11/site-packages/cmeel.prefix/share/example-robot-data/robots"):
            if cand.is_dir():
                return cand
    return None


CHILD = r"""
import json, resource, subprocess, sys, tempfile, time
from pathlib import Path
import numpy as np
root, spec = Path(sys.argv[1]), json.loads(sys.argv[2])
sys.path.insert(0, str(root / "tests"))
sys.path.insert(0, str(root / "benches"))
from calcgraph.api import build
from calcgraph.compiler.evaluate import model_arrays
from calcgraph.compiler.loading import load_mechanism
out = {}
if "random" in spec:
    from mechanisms import random_mechanism
    n, tree = spec["random"]
    mech = random_mechanism(1, n, tree=tree)
else:
    mech = load_mechanism(spec["path"])
out["dof"] = mech.n
t0, c0 = time.perf_counter(), time.process_time()
r = build(mech, spec["pipeline"], form=spec["form"])
from calcgraph.compiler.forms import form_of
out["form"] = form_of(r.graph)  # the pipeline's own form where none was given
out["seconds"] = time.perf_counter() - t0
out["cpu_seconds"] = time.process_time() - c0  # steadier than the wall clock on a shared machine
out["peak_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
out["final"] = r.report.final.as_dict()
out["notes"] = [n for n in r.report.notes if "budget" in n or "substitute" in n or "max-ratio" in n]
out["stages"] = [s.as_dict() for s in r.report.stages]
if spec["verify"]:
    from reference import PinocchioReference
    ref = PinocchioReference(mech)
    Q = np.random.default_rng(5).uniform(-np.pi, np.pi, size=(spec["verify"], mech.n))
    arr = model_arrays(r.graph, Q)
    worst = 0.0
    for t in range(len(Q)):
        scale = 1.0
        for key, want in (("H", ref.H(Q[t])), ("C", ref.C(Q[t])), ("hG", ref.hG(Q[t]))):
            scale = max(scale, float(np.max(np.abs(want))))
            worst = max(worst, float(np.max(np.abs(arr[key][t] - want))) / scale)
    out["verify"] = worst
if spec["compile"]:
    from calcgraph.backends.c import emit_c
    files = emit_c(r.graph)
    with tempfile.TemporaryDirectory() as tmp:
        for name, text in files.items():
            (Path(tmp) / name).write_text(text)
        src = [n for n in files if n.endswith(".c")][0]
        out["c_bytes"] = len(files[src])
        t1 = time.perf_counter()
        try:
            p = subprocess.run(["gcc", "-O2", "-c", src, "-o", "m.o"], cwd=tmp, capture_output=True,
                               text=True, timeout=spec["compile_timeout"])
            if p.returncode:
                out["gcc_error"] = p.stderr.strip()[-300:]
        except subprocess.TimeoutExpired:
            out["gcc_error"] = f"timeout after {spec['compile_timeout']:g} s"
        out["gcc_seconds"] = time.perf_counter() - t1
        out["gcc_mb"] = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
if spec["casadi"]:
    import casadi as ca
    from bench_generic import casadi_count, derive
    t1 = time.perf_counter()
    q = ca.SX.sym("q", mech.n)
    outs, _ = derive(mech, q)
    counts, _ = casadi_count(outs, q)
    out["casadi"] = counts
    out["casadi_seconds"] = time.perf_counter() - t1
print(json.dumps(out))
"""


def run_one(name: str, pipeline: str, args: argparse.Namespace, form: str | None = None) -> dict:
    spec: dict = {"pipeline": pipeline, "form": form, "verify": args.verify, "compile": args.compile,
                  "compile_timeout": args.compile_timeout, "casadi": args.casadi}
    if name in RANDOM:
        spec["random"] = RANDOM[name]
    else:
        base = robots_dir()
        path = None if base is None else base / ROBOTS[name]
        if path is None or not path.is_file():
            return {"robot": name, "pipeline": pipeline, "form": form, "error": "not installed (example-robot-data)"}
        spec["path"] = str(path)
    cap = int(args.memory * (1 << 30))

    def limit() -> None:  # the child's address space: the cap plus what the interpreter maps
        resource.setrlimit(resource.RLIMIT_AS, (cap + (1 << 30), resource.RLIM_INFINITY))

    t0 = time.perf_counter()
    try:
        p = subprocess.run([sys.executable, "-c", CHILD, str(ROOT), json.dumps(spec)], capture_output=True,
                           text=True, timeout=args.timeout, preexec_fn=limit, cwd=ROOT)
    except subprocess.TimeoutExpired:
        return {"robot": name, "pipeline": pipeline, "form": form, "error": f"timeout after {args.timeout:g} s"}
    row = {"robot": name, "pipeline": pipeline, "form": form, "wall": time.perf_counter() - t0}
    if p.returncode != 0:
        last = (p.stderr.strip().splitlines() or [f"exit {p.returncode}"])[-1]
        return {**row, "error": last[:200]}
    row.update(json.loads(p.stdout.strip().splitlines()[-1]))
    return row


def _pipeline(r: dict) -> str:
    form = r.get("form") or "closed"
    return r["pipeline"] if form == "closed" else f"{r['pipeline']} (--form {form})"


def markdown(rows: list[dict]) -> str:
    head = ("| robot (DOF) | pipeline | final mult / add | time | peak RSS | C size | gcc -O2 | gcc RSS "
            "| vs Pinocchio | CasADi mult (time) | mult / CasADi |")
    lines = [head, "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['robot']} | {_pipeline(r)} | {r['error']} | | | | | | | | |")
            continue
        f = r["final"]
        c = r.get("casadi")
        cells = [f"{r['robot']} ({r['dof']})", _pipeline(r), f"{f['mult']:,} / {f['add']:,}",
                 f"{r['seconds']:.1f} s" + (f" ({r['cpu_seconds']:.1f} s CPU)" if "cpu_seconds" in r else ""),
                 f"{r['peak_mb']:.0f} MB"]
        if "gcc_seconds" in r:
            cells += [f"{r['c_bytes'] / 1e3:.0f} kB",
                      f"{r['gcc_seconds']:.1f} s" + (f" ({r['gcc_error'][:40]})" if "gcc_error" in r else ""),
                      f"{r['gcc_mb']:.0f} MB"]
        else:
            cells += ["", "", ""]
        cells.append(f"{r['verify']:.1e}" if "verify" in r else "")
        cells += ([f"{c['mult']:,} ({r['casadi_seconds']:.0f} s)", f"{100 * f['mult'] / max(c['mult'], 1):.1f} %"]
                  if c else ["", ""])
        lines.append("| " + " | ".join(cells) + " |")
        if r.get("notes"):
            lines[-1] += " " + "; ".join(n[:120] for n in r["notes"][:1])
    return "\n".join(lines)


def plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in rows if "error" not in r]
    fig, axes = plt.subplots(1, 3, figsize=(13, 4))
    for pipeline in sorted({_pipeline(r) for r in ok}):
        rs = sorted((r for r in ok if _pipeline(r) == pipeline), key=lambda r: r["dof"])
        dof = [r["dof"] for r in rs]
        for ax, key, label in ((axes[0], lambda r: r["final"]["mult"] + r["final"]["add"], "final mult + add"),
                               (axes[1], lambda r: r["seconds"], "seconds"),
                               (axes[2], lambda r: r["peak_mb"], "peak RSS (MB)")):
            ax.scatter(dof, [key(r) for r in rs], label=pipeline)
            for r in rs:
                ax.annotate(r["robot"], (r["dof"], key(r)), fontsize=7, alpha=0.7)
            ax.set_xlabel("DOF")
            ax.set_ylabel(label)
            ax.set_yscale("log")
    for r in ok:
        if r.get("casadi"):
            axes[0].scatter([r["dof"]], [r["casadi"]["mult"] + r["casadi"]["add"]], marker="x", color="k")
    axes[0].legend(title="pipeline (x: CasADi)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def output(rows: list[dict], args: argparse.Namespace) -> int:
    """Print the table of ``rows``, and write the JSON and the plot that ``args`` asks for."""
    print(markdown(rows))
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    if args.plot:
        plot(rows, args.plot)
    return 0


def show(args: argparse.Namespace) -> int:
    """``--rows``: the table (and plot, and merged JSON) of earlier runs' rows."""
    rows: list[dict] = []
    for path in args.rows:
        new = json.loads(path.read_text())
        again = {(r["robot"], r["pipeline"]) for r in new}
        rows = [r for r in rows if (r["robot"], r["pipeline"]) not in again] + new
    order = list(dict.fromkeys([*DEFAULT, *ROBOTS, *RANDOM]))  # the table's usual order of robots
    rows.sort(key=lambda r: order.index(r["robot"]) if r["robot"] in order else len(order))
    return output(rows, args)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--robots", nargs="+", default=DEFAULT, choices=sorted([*ROBOTS, *RANDOM]))
    p.add_argument("--pipelines", nargs="+", default=["scale"])
    p.add_argument("--forms", nargs="+", default=[None],
                   help="the forms of H, C and h^G to build (closed, closed-links; default: the "
                   "pipeline's own, closed-links for scale, else closed)")
    p.add_argument("--memory", type=float, default=2.5, help="memory cap of each run, GB (default 2.5)")
    p.add_argument("--timeout", type=float, default=900, help="seconds per run (default 900)")
    p.add_argument("--verify", type=int, default=3, metavar="N", help="configurations checked against Pinocchio")
    p.add_argument("--compile", action="store_true", help="emit the C and time gcc -O2 -c on it")
    p.add_argument("--compile-timeout", type=float, default=120, help="seconds gcc may take (default 120)")
    p.add_argument("--casadi", action="store_true", help="count CasADi's simplify + cse (slow on big robots)")
    p.add_argument("--json", type=Path, help="also write the rows as JSON")
    p.add_argument("--plot", type=Path, help="plot ops, time and memory against DOF into this PNG")
    p.add_argument("--rows", nargs="+", type=Path, metavar="FILE.json",
                   help="print (and plot) the rows of earlier --json runs instead of running; the rows of a "
                   "later file replace those of the same robot and pipeline in earlier ones")
    args = p.parse_args(argv)
    if args.rows:
        return show(args)
    rows = []
    for name in args.robots:
        for form in args.forms:
            for pipeline in args.pipelines:
                row = run_one(name, pipeline, args, form)
                rows.append(row)
            print(markdown([row]).splitlines()[-1], file=sys.stderr, flush=True)
    return output(rows, args)


if __name__ == "__main__":
    sys.exit(main())
