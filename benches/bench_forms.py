"""The model forms on real robots: op counts, generation time and peak memory, and the growth of τ's
count with the number of joints.

    python benches/bench_forms.py                      # the README tables
    python benches/bench_forms.py --robots paper,panda --forms tau
    python benches/bench_forms.py --growth-only

Table 1: for each robot and form, ``calcgraph build ROBOT --form F`` (its default pipeline,
``recursive`` for the recursive forms) in a fresh process: the final mult / add / sin / cos, the
whole build's wall seconds (Python's start and the import of calcgraph included) and its peak
resident memory; and ``calcgraph emit ROBOT --form tau,inertia,gravity --target c`` the same way,
which generates the C of τ, H and h^G together (each function from the cheapest form built).

Table 2: the count of τ (form ``tau``, pipeline ``recursive``) on random chains and trees of growing
n (``compiler.random_mechanisms``, random axes and full inertias: no zero to drop), per joint.

Benchmarks are not tests: nothing here asserts a time.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
ERD = "cmeel.prefix/share/example-robot-data/robots"


def example_robot(rel: str) -> str:
    import site

    for base in site.getsitepackages():
        path = Path(base) / ERD / rel
        if path.is_file():
            return str(path)
    raise SystemExit(f"bench_forms: {rel} not found (pip install example-robot-data)")


ROBOTS = {
    "paper": lambda: str(ROOT / "examples/paper_6dof.toml"),
    "ur5": lambda: str(ROOT / "tests/fixtures/ur5.urdf"),
    "panda": lambda: str(ROOT / "tests/fixtures/panda_arm.urdf"),
    "xarm7": lambda: example_robot("xarm_description/urdf/xarm7.urdf"),
    "talos": lambda: example_robot("talos_data/robots/talos_reduced.urdf"),
}

CHILD = r"""
import json, resource, sys, time
t0 = time.perf_counter()
from calcgraph.api import build
r = build(sys.argv[1], form=sys.argv[2])
print(json.dumps({"n": r.mechanism.n, "pipeline": str(r.pipeline), "final": r.report.final.as_dict(),
                  "seconds": time.perf_counter() - t0,
                  "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""

EMIT = r"""
import json, resource, sys, time
t0 = time.perf_counter()
from calcgraph.cli import main
code = main(["emit", sys.argv[1], "--form", sys.argv[2], "--target", "c", "-o", sys.argv[3]])
print(json.dumps({"code": code, "seconds": time.perf_counter() - t0,
                  "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""

GROWTH = r"""
import json, sys, time
from calcgraph.api import build
from calcgraph.compiler.random_mechanisms import random_mechanism
n, tree = int(sys.argv[1]), sys.argv[2] == "tree"
t0 = time.perf_counter()
r = build(random_mechanism(1, n, tree=tree, prismatic=0.2), form="tau")
print(json.dumps({"final": r.report.final.as_dict(), "seconds": time.perf_counter() - t0}))
"""


def child(script: str, *args: str) -> dict:
    p = subprocess.run([sys.executable, "-c", script, *args], capture_output=True, text=True, cwd=ROOT)
    if p.returncode != 0:
        raise SystemExit(f"bench_forms: {' '.join(args)}: {p.stderr.strip()[-2000:]}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def robots_table(robots: list[str], forms: list[str], emit: bool) -> list[dict]:
    rows = []
    print("| robot | n | form | mult / add / sin / cos | build s | peak MB |")
    print("|---|---:|---|---|---:|---:|")
    for name in robots:
        path = ROBOTS[name]()
        for form in forms:
            r = child(CHILD, path, form)
            c = r["final"]
            rows.append({"robot": name, "form": form, **r})
            print(f"| {name} | {r['n']} | {form} | {c['mult']} / {c['add']} / {c['sin']} / {c['cos']} "
                  f"| {r['seconds']:.2f} | {r['peak_mb']:.0f} |", flush=True)
        if emit:
            with tempfile.TemporaryDirectory() as out:
                r = child(EMIT, path, ",".join(forms), out)
            rows.append({"robot": name, "form": "emit " + ",".join(forms), **r})
            print(f"| {name} | | emit C of {', '.join(forms)} | | {r['seconds']:.2f} | {r['peak_mb']:.0f} |",
                  flush=True)
    return rows


def growth_table(sizes: list[int]) -> list[dict]:
    rows = []
    print("\n| mechanism | n | τ mult / add | (mult + add) / n | build s |")
    print("|---|---:|---|---:|---:|")
    for kind in ("chain", "tree"):
        for n in sizes:
            r = child(GROWTH, str(n), kind)
            c = r["final"]
            rows.append({"kind": kind, "n": n, **r})
            print(f"| random {kind} | {n} | {c['mult']} / {c['add']} | {(c['mult'] + c['add']) / n:.1f} "
                  f"| {r['seconds']:.2f} |", flush=True)
    return rows


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--robots", default=",".join(ROBOTS), help=f"comma list of {', '.join(ROBOTS)}")
    p.add_argument("--forms", default="tau,inertia,gravity")
    p.add_argument("--sizes", default="4,8,16,32,64", help="n of the growth table")
    p.add_argument("--no-emit", action="store_true", help="skip the emit rows")
    p.add_argument("--growth-only", action="store_true")
    p.add_argument("--json", help="also write the rows to this file")
    args = p.parse_args(argv)
    rows: dict[str, list[dict]] = {}
    if not args.growth_only:
        rows["robots"] = robots_table(args.robots.split(","), args.forms.split(","), not args.no_emit)
    rows["growth"] = growth_table([int(x) for x in args.sizes.split(",")])
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
