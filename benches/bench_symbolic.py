"""Symbolic modelling: the cost per configuration and per parameter set after ``hoist``, against the
numeric model, with wall time and peak memory.

Each row runs in a fresh process (forming included) under the pipeline's own budget. ``+hoist``
means the named pipeline with ``hoist`` inserted after its last ``trig`` (``best`` and ``large``
ship with it). The comparison rows:

* the numeric model of the same file (the robot's own numbers);
* the same robot with *generic* numbers (``--generic``: every non-zero mass and principal moment
  replaced by a random one), which has none of the coincidences of the paper's numbers
  (J_xx = J_zz on links 2 and 6, a spherical inertia on links 4 and 5) that the numeric model
  exploits and a model valid for every parameter value cannot.

``every`` makes every non-zero type-1 variable of the formed graph a symbol, the axes e_i and the
constant rotations included (59 for the paper robot), through the API: what issue 11 measured.

    python benches/bench_symbolic.py            # the README table
    python benches/bench_symbolic.py --rows paper-inertial-best
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PAPER = "examples/paper_6dof.toml"

# id: (mechanism, symbolic, pipeline)
ROWS = {
    "paper-numeric-paper": (PAPER, None, "paper"),
    "paper-numeric-best": (PAPER, None, "best"),
    "paper-generic-paper": (PAPER, "generic", "paper"),
    "paper-generic-best": (PAPER, "generic", "best"),
    "paper-inertial-paper": (PAPER, "inertial", "paper+hoist"),
    "paper-inertial-best": (PAPER, "inertial", "best"),
    "paper-all-paper": (PAPER, "all", "paper+hoist"),
    "paper-all-best": (PAPER, "all", "best"),
    "paper-every-paper": (PAPER, "every", "paper+hoist"),
    "paper-every-large": (PAPER, "every", "large"),
    "ur5-numeric-best": ("tests/fixtures/ur5.urdf", None, "best"),
    "ur5-inertial-paper": ("tests/fixtures/ur5.urdf", "inertial", "paper+hoist"),
    "ur5-inertial-best": ("tests/fixtures/ur5.urdf", "inertial", "best"),
    "panda-numeric-large": ("tests/fixtures/panda_arm.urdf", None, "large"),
    "panda-inertial-large": ("tests/fixtures/panda_arm.urdf", "inertial", "large"),
}



def generic_numbers(mech, seed: int = 1):
    """``mech`` with random inertias: every non-zero mass and each link's principal moments (a
    physical body: the largest is the sum of the other two less 0.01) drawn at random (exact
    thousandths), so that no two links and no two moments coincide by design."""
    import random
    from fractions import Fraction as F

    import attrs

    rng = random.Random(seed)
    joints = []
    for j in mech.joints:
        moments = sorted(F(rng.randint(100, 300), 1000) for _ in range(3))
        moments[2] = moments[0] + moments[1] - F(1, 100)
        rng.shuffle(moments)
        inertia = [[moments[k] if k == l else 0 for l in range(3)] for k in range(3)]
        joints.append(attrs.evolve(j, mass=F(rng.randint(500, 2000), 1000) if j.mass else 0, inertia=inertia))
    return attrs.evolve(mech, joints=tuple(joints))


CHILD = r"""
import json, resource, sys, time
import attrs
t0 = time.perf_counter()
sys.path.insert(0, "benches")
from bench_symbolic import generic_numbers
from calcgraph.api import build, named_pipelines, resolve_pipeline
from calcgraph.compiler.graph import VarType
from calcgraph.compiler.loading import load_mechanism
from calcgraph.compiler.pipeline import Pipeline
mech_path, symbolic, pipeline = sys.argv[1], sys.argv[2], sys.argv[3]
if pipeline.endswith("+hoist"):
    base = resolve_pipeline(pipeline[:-6])
    items = list(base.items)
    last = max(i for i, p in enumerate(items) if str(p).startswith("trig"))
    pipeline = attrs.evolve(base, items=tuple(items[:last + 1]) + tuple(resolve_pipeline("hoist").items) + tuple(items[last + 1:]))
else:
    pipeline = resolve_pipeline(pipeline)
mech = load_mechanism(mech_path)
instruments = []
if symbolic == "generic":
    mech, symbolic = generic_numbers(mech), None
if symbolic == "every":
    class Every:  # every non-zero type-1 variable of the formed graph a symbol
        def enter_pipeline(self, graph, pipeline):
            for v in list(graph.variables()):
                if v.type == VarType.PARAMETER and v.value:
                    graph.set_value(v.code, None)
    instruments, symbolic = [Every()], None
result = build(mech, pipeline, symbolic=None if symbolic in (None, "none") else symbolic,
               instruments=instruments)
seconds = time.perf_counter() - t0
last = result.report.stages[-1]
free = sum(1 for v in result.graph.variables() if v.type == VarType.PARAMETER and v.value is None)
out = {"pipeline": str(result.pipeline), "seconds": seconds, "symbols": free,
       "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
       "per_configuration": last.count.as_dict(),
       "per_parameter_set": last.per_parameter_set.as_dict() if last.per_parameter_set else None,
       "notes": result.report.notes[-3:]}
print(json.dumps(out))
"""


def run(row: str) -> dict:
    mech, symbolic, pipeline = ROWS[row]
    p = subprocess.run([sys.executable, "-c", CHILD, mech, symbolic or "none", pipeline],
                       capture_output=True, text=True, cwd=ROOT)
    if p.returncode != 0:
        last = p.stderr.strip().splitlines()[-1] if p.stderr.strip() else f"exit {p.returncode}"
        return {"error": last}
    return json.loads(p.stdout.strip().splitlines()[-1])


def fmt(c: dict | None) -> str:
    return "" if c is None else f"{c['mult']} / {c['add']} / {c['sin']} / {c['cos']}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rows", nargs="+", default=list(ROWS), choices=list(ROWS))
    args = ap.parse_args()
    print("| row | mechanism | parameters | pipeline | symbols | per configuration mult / add / sin / cos "
          "| per parameter set mult / add | seconds | peak MB |")
    print("|---|---|---|---|---:|---|---|---:|---:|")
    for row in args.rows:
        mech, symbolic, pipeline = ROWS[row]
        r = run(row)
        if "error" in r:
            print(f"| {row} | {Path(mech).name} | {symbolic or 'numeric'} | {pipeline} | | {r['error']} | | | |")
            continue
        k = r["per_parameter_set"]
        once = "" if k is None else f"{k['mult']} / {k['add']}"
        print(f"| {row} | {Path(mech).name} | {symbolic or 'numeric'} | {pipeline} | {r['symbols']} "
              f"| {fmt(r['per_configuration'])} | {once} | {r['seconds']:.2f} | {r['peak_mb']:.0f} |",
              flush=True)


if __name__ == "__main__":
    main()
