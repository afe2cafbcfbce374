"""Pipelines on mechanisms: starting and final op counts, wall time and peak memory.

Each (mechanism, pipeline) runs in a fresh process, ``--repeat`` times; the table gives the final
count, the best and the median wall time of the whole build (forming included), the largest
peak resident memory, and how far H, C and h^G are from Pinocchio's at 5 random configurations
(relative to their size; Pinocchio's own URDF parser for a URDF; a closed chain's tree). Benchmarks
are not tests: nothing here asserts a time.

    python benches/bench_pipelines.py                       # the default table (README)
    python benches/bench_pipelines.py --json docs/pipelines.json   # ... and keep its rows
    python benches/bench_pipelines.py --rows docs/pipelines.json   # the table of kept rows
    python benches/bench_pipelines.py --pipelines paper best --mechanisms examples/paper_6dof.toml
    python benches/bench_pipelines.py --stages examples/paper_6dof.toml paper   # one run, per stage
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_RUNS = [
    ("examples/paper_6dof.toml", ["paper", "best", "large"]),
    ("tests/fixtures/ur5.urdf", ["paper", "best"]),
    ("tests/fixtures/solo12.urdf", ["paper", "best"]),
    ("tests/fixtures/panda_arm.urdf", ["large"]),
    ("examples/locomotion_8dof.toml", ["paper", "large", "best"]),
]
LABELS = {"examples/paper_6dof.toml": "paper 6-DOF", "tests/fixtures/ur5.urdf": "UR5 (URDF)",
          "tests/fixtures/solo12.urdf": "Solo 12 (URDF, a tree of 4 legs)",
          "tests/fixtures/panda_arm.urdf": "Panda arm (URDF, 7 joints)",
          "examples/locomotion_8dof.toml": "locomotion 8-DOF (closed chain)"}
"""README's names of the default mechanisms (another mechanism is named by its file's name)."""

CHILD = r"""
import json, resource, sys, time
t0 = time.perf_counter()
from calcgraph.api import build
r = build(sys.argv[1], sys.argv[2])
seconds = time.perf_counter() - t0
st = r.report.stages
out = {"mechanism": r.mechanism.name, "pipeline": str(r.pipeline), "seconds": seconds,
       "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
       "formed": st[0].count.as_dict(), "zero_one": st[1].count.as_dict() if len(st) > 1 else None,
       "final": r.report.final.as_dict(),
       "stages": [s.as_dict() for s in st]}
sys.path.insert(0, "tests")
from reference import PinocchioReference, PinocchioUrdfReference, largest_difference
mech = r.mechanism
ref = PinocchioUrdfReference(sys.argv[1], mech) if sys.argv[1].endswith(".urdf") else PinocchioReference(mech)
out["vs_pinocchio"] = largest_difference(r.graph, ref, samples=5)
print(json.dumps(out))
"""


def run_once(mechanism: str, pipeline: str) -> dict:
    p = subprocess.run([sys.executable, "-c", CHILD, mechanism, pipeline], capture_output=True,
                       text=True, cwd=ROOT)
    if p.returncode != 0:
        raise SystemExit(f"{mechanism} {pipeline}: {p.stderr.strip().splitlines()[-1] if p.stderr else p.returncode}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def fmt(c: dict) -> str:
    return f"{c['mult']} / {c['add']} / {c['sin']} / {c['cos']}"


def measure(runs: list[tuple[str, list[str]]], repeat: int) -> list[dict]:
    """One row per (mechanism, pipeline): the first run's counts and check, every run's time and
    peak memory. Printed as it goes."""
    rows = []
    print(HEAD, flush=True)
    for mech, pipelines in runs:
        for pl in pipelines:
            results = [run_once(mech, pl) for _ in range(repeat)]
            row = {"path": mech, "name": pl, **results[0], "seconds": [x["seconds"] for x in results],
                   "peak_mb": max(x["peak_mb"] for x in results)}
            row.pop("stages")
            rows.append(row)
            print(line(row), flush=True)
    return rows


HEAD = ("| mechanism | pipeline | formed | zero-one (starting graph) | final mult / add / sin / cos "
        "| final / zero-one | best s | median s | peak MB | vs Pinocchio |\n"
        "|---|---|---|---|---|---|---:|---:|---:|---:|")


def line(row: dict) -> str:
    """The table's line of one row of :func:`measure`."""
    z, f = row["zero_one"], row["final"]
    ratio = (f["mult"] + f["add"]) / (z["mult"] + z["add"]) if z else float("nan")
    times = row["seconds"]
    return (f"| {LABELS.get(row['path'], row['mechanism'])} | {row['name']} | {row['formed']['mult']} / {row['formed']['add']} "
            f"| {z['mult']} / {z['add']} | {fmt(f)} | {100 * ratio:.1f} % "
            f"| {min(times):.2f} | {statistics.median(times):.2f} | {row['peak_mb']:.0f} "
            f"| {row['vs_pinocchio']:.1e} |")


def stages(mechanism: str, pipeline: str) -> None:
    r = run_once(mechanism, pipeline)
    print(f"{r['mechanism']}, pipeline {r['pipeline']}")
    print("| stage | mult | add | sin | cos | seconds | subgraph mult | subgraph add |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for s in r["stages"]:
        sub = s.get("subgraph")
        print(f"| `{s['name']}` | {s['mult']} | {s['add']} | {s['sin']} | {s['cos']} | {s['seconds']:.3f} "
              f"| {sub['mult'] if sub else ''} | {sub['add'] if sub else ''} |")
    print(f"whole build, forming included: {r['seconds']:.2f} s, peak {r['peak_mb']:.0f} MB")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--mechanisms", nargs="+")
    ap.add_argument("--pipelines", nargs="+")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--stages", nargs=2, metavar=("MECH", "PIPELINE"))
    ap.add_argument("--json", type=Path, help="also write the table's rows as JSON")
    ap.add_argument("--rows", type=Path, metavar="FILE.json", help="print the table of the rows of an "
                    "earlier --json run instead of running (README's table is docs/pipelines.json's)")
    a = ap.parse_args()
    if a.stages:
        stages(*a.stages)
        return
    if a.rows:
        print(HEAD)
        for row in json.loads(a.rows.read_text()):
            print(line(row))
        return
    runs = DEFAULT_RUNS
    if a.mechanisms:
        runs = [(m, a.pipelines or ["paper"]) for m in a.mechanisms]
    elif a.pipelines:
        runs = [(m, a.pipelines) for m, _ in DEFAULT_RUNS]
    rows = measure(runs, a.repeat)
    if a.json:
        a.json.write_text(json.dumps(rows, indent=1) + "\n")


if __name__ == "__main__":
    main()
