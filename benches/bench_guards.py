"""The guards of ``scale`` and ``auto`` on robots that no threshold was fitted on.

``scale``'s limits (``expand{max-growth=50}``, ``factor{max-ratio=5}``, the ``select{start=auto}``
budgets of 30, 300 and 3000 terms that ``auto`` shares) were measured on the robots README
reports. Here they meet random robots of other seeds and shapes (tests/mechanisms.py): arms whose
axes are coordinate axes, each parallel to the one before or a quarter turn from it (like the
arms the limits were fitted on), chains and trees with random skew axes and prismatic joints.

For each robot, each in a fresh process under a time limit: ``zero-one,cse`` (the model the
stages start from) in each form, ``scale`` and the same passes without its guards
(``max-growth=0``, ``max-ratio=0``), and on the closed form ``paper`` and ``auto``. Each row gives
the final count, mult + add against ``zero-one,cse`` of its form and against ``paper``, the wall
time, what the guards decided (the notes: a stage whose expansion would grow over 50×, skipped; a
subgraph whose monomial extraction stayed over 5× what it replaced, kept without the two-term
divisors; the largest ratio it measured), and the largest difference of H, C and h^G from
Pinocchio's at 3 random configurations (relative to their size). Guarded and unguarded side by
side say whether a guard threw away a stage that would have paid (the unguarded count is lower)
or only time (the same count, more seconds).

    python benches/bench_guards.py                           # README's table ("Scale")
    python benches/bench_guards.py --json docs/guards.json   # ... and keep its rows
    python benches/bench_guards.py --rows docs/guards.json   # the table of kept rows
    python benches/bench_guards.py --robots arm-1 chain-5-201 --timeout 120
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

ROBOTS = {  # name -> (kind, seed, n)
    "arm-1": ("arm", 1, 6), "arm-2": ("arm", 2, 6), "arm-3": ("arm", 3, 6),
    "chain-5-201": ("chain", 201, 5), "chain-5-202": ("chain", 202, 5), "tree-6-201": ("tree", 201, 6),
}
"""Held-out robots: seeds that no README figure uses (the Scale table's random chains are seed 1)."""


def unguarded(spec: str) -> str:
    """``spec`` with its growth and ratio guards off (the term budgets of select stay)."""
    return re.sub(r"max-ratio=[\d.]+", "max-ratio=0", re.sub(r"max-growth=[\d.]+", "max-growth=0", spec))


def pipelines() -> list[tuple[str, str, str, str]]:
    """(label, spec, form, the named pipeline whose budget the row runs under) of each row of a
    robot: the unguarded ``scale`` has ``scale``'s 120 s and 2 GB."""
    from calcgraph.api import resolve_pipeline

    scale = str(resolve_pipeline("scale"))
    return [("zero-one,cse", "zero-one,cse", "closed-links", ""), ("scale", "scale", "closed-links", "scale"),
            ("scale, unguarded", unguarded(scale), "closed-links", "scale"),
            ("zero-one,cse", "zero-one,cse", "closed", ""), ("paper", "paper", "closed", "paper"),
            ("auto", "auto", "closed", "auto")]


CHILD = r"""
import json, resource, sys, time
root, kind, seed, n, spec, form, budget = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), *sys.argv[5:8]
sys.path.insert(0, root + "/tests")
from calcgraph.api import build, resolve_pipeline
from mechanisms import random_arm, random_mechanism
from reference import PinocchioReference, largest_difference
mech = random_arm(seed, n) if kind == "arm" else random_mechanism(seed, n, tree=kind == "tree", prismatic=0.2)
t0 = time.perf_counter()
r = build(mech, spec, form=form, budget=resolve_pipeline(budget).budget if budget else None)
out = {"seconds": time.perf_counter() - t0, "dof": mech.n,
       "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
       "final": r.report.final.as_dict(), "notes": list(r.report.notes)}
out["vs_pinocchio"] = largest_difference(r.graph, PinocchioReference(mech), samples=3)
print(json.dumps(out))
"""


def run_one(robot: str, label: str, spec: str, form: str, budget: str, timeout: float) -> dict:
    kind, seed, n = ROBOTS[robot]
    row = {"robot": robot, "pipeline": label, "form": form}
    try:
        p = subprocess.run([sys.executable, "-c", CHILD, str(ROOT), kind, str(seed), str(n), spec, form, budget],
                           capture_output=True, text=True, timeout=timeout, cwd=ROOT)
    except subprocess.TimeoutExpired:
        return {**row, "error": f"over {timeout:g} s"}
    if p.returncode:
        return {**row, "error": (p.stderr.strip().splitlines() or [f"exit {p.returncode}"])[-1][:160]}
    return {**row, **json.loads(p.stdout.strip().splitlines()[-1])}


def guards(notes: list[str]) -> str:
    """What the guards decided, from a run's notes."""
    skipped, ratios, stopped = [], [], 0
    for note in notes:
        stage = m[1] if (m := re.match(r"stage (\d+)", note)) else "?"
        if m := re.search(r"expansions would cost (\d+) mult \+ add, more than [\d.]+ times the (\d+)", note):
            skipped.append(f"stage {stage} {int(m[1]) / max(int(m[2]), 1):.0f}×")
        if m := (re.search(r"costs ([\d.]+) times what it cost when chosen", note)
                 or re.search(r"mult \+ add, ([\d.]+) times the \d+ it cost when chosen", note)):
            ratios.append(float(m[1]))
        stopped += "without the two-term divisors" in note
    parts = []
    if skipped:
        parts.append("growth over the limit, skipped: " + ", ".join(skipped))
    if ratios:
        parts.append(f"largest ratio {max(ratios):.2f}" + (f" ({stopped} over the limit)" if stopped else ""))
    if any("budget" in note for note in notes):
        parts.append("budget spent")
    return "; ".join(parts)


HEAD = ("| robot (DOF) | pipeline (form) | final mult / add / sin / cos | vs zero-one,cse | vs paper | s "
        "| guards | vs Pinocchio |\n|---|---|---|---:|---:|---:|---|---:|")


def _key(row: dict) -> tuple[str, str, str]:
    return row["robot"], row["pipeline"], row["form"]


def lines(rows: list[dict]) -> list[str]:
    def total(r):
        return r["final"]["mult"] + r["final"]["add"]

    out = []
    for r in rows:
        same = [x for x in rows if x["robot"] == r["robot"] and "error" not in x]
        base = next((x for x in same if x["pipeline"] == "zero-one,cse" and x["form"] == r["form"]), None)
        paper = next((x for x in same if x["pipeline"] == "paper"), None)
        dof = next((x["dof"] for x in same), "?")
        head = f"| {r['robot']} ({dof}) | {r['pipeline']} ({r['form']}) "
        if "error" in r:
            out.append(head + f"| {r['error']} | | | | | |")
            continue
        f = r["final"]
        out.append(head + f"| {f['mult']} / {f['add']} / {f['sin']} / {f['cos']} "
                   + (f"| {100 * total(r) / total(base):.1f} % | " if base else "| | ")
                   + (f"{total(r) / total(paper):.2f}" if paper else "")
                   + f" | {r['seconds']:.1f} | {guards(r['notes'])} | {r['vs_pinocchio']:.1e} |")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--robots", nargs="+", choices=list(ROBOTS), default=list(ROBOTS))
    ap.add_argument("--timeout", type=float, default=330, help="seconds per row (auto's budget is 300)")
    ap.add_argument("--pipelines", nargs="+", metavar="LABEL", help="only these rows of each robot "
                    "(their labels: 'zero-one,cse', scale, 'scale, unguarded', paper, auto)")
    ap.add_argument("--json", type=Path, help="also write the rows as JSON")
    ap.add_argument("--rows", nargs="+", type=Path, metavar="FILE.json", help="print the table of earlier "
                    "--json runs instead of running (with --json, write them merged): the rows of a later "
                    "file replace those of the same robot, pipeline and form in earlier ones")
    a = ap.parse_args(argv)
    if a.rows:
        rows: list[dict] = []
        for path in a.rows:
            new = {_key(r): r for r in json.loads(path.read_text())}
            rows = [new.pop(_key(r), r) for r in rows] + list(new.values())
        print(HEAD)
        print("\n".join(lines(rows)))
        if a.json:
            a.json.write_text(json.dumps(rows, indent=1) + "\n")
        return 0
    print(HEAD, flush=True)
    rows = []
    t0 = time.perf_counter()
    for robot in a.robots:
        mine: list[dict] = []
        for label, spec, form, budget in pipelines():
            if not a.pipelines or label in a.pipelines:
                mine.append(run_one(robot, label, spec, form, budget, a.timeout))
        rows += mine
        print("\n".join(lines(mine)), flush=True)
    print(f"({time.perf_counter() - t0:.0f} s in all)")
    if a.json:
        a.json.write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
