"""Study targets (issue 15), measured side by side in one run; prints tables.

1. Scaling: a study of 200 small rows (random chains of 2-3 joints under four short pipelines) on a
   Dask LocalCluster of 1 worker, then of 2 workers. The target: the 2-worker run within 1.2x of
   the ideal 2x over one worker, i.e. a speed-up of at least 2 / 1.2 = 1.67.
2. Surviving faults: a study with one row that runs out of memory (the complete expansion of a
   random 6-joint skew-axis chain, without a term limit, under a 300 MB cap), one that exceeds its time (the locomotion mechanism's paper
   pipeline under a 3 s cap), one that raises (a starting set that breaks the paper's condition)
   and 12 ordinary rows. Target: every other row finishes and the three are error rows.

    python benches/bench_study.py [--rows 200] [--skip-scaling] [--skip-faults] [--executor dask|local]

The machine is shared: compare the two runs of one invocation, not runs across invocations.
"""

from __future__ import annotations

import argparse
import io
import sqlite3
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PIPELINES = ["zero-one", "zero-one,cse", "zero-one,trig", "zero-one,trig,cse"]


def scaling_study(rows: int) -> str:
    per = len(PIPELINES)
    lines = ['name = "scaling"', "[limits]", 'memory = "1GB"', "seconds = 120"]
    for i in range(rows // per):
        lines += ["[[mechanism]]", f'random = {{kind = "chain", n = {2 + i % 2}, seed = {i}}}']
    for p in PIPELINES:
        lines += ["[[pipeline]]", f'spec = "{p}"']
    return "\n".join(lines) + "\n"


def faults_study() -> tuple[str, str, str]:
    """Three study files of one study (one results database): the paper robot's rows (one
    raises), the locomotion mechanism's (one runs over its time) and a random chain's (it runs out
    of memory)."""
    paper = ROOT / "examples" / "paper_6dof.toml"
    loco = ROOT / "examples" / "locomotion_8dof.toml"
    lines = ['name = "faults"', "[limits]", 'memory = "1GB"', "seconds = 120",
             "[[mechanism]]", f'path = "{paper}"', 'name = "paper"']
    for spec in ["zero-one", "zero-one,cse", "zero-one,trig", "paper", "best", "zero-one,expand,trig,cse",
                 "large", "zero-one,factor"]:
        lines += ["[[pipeline]]", f"spec = '{spec}'"]
    lines += ["[[pipeline]]", "spec = 'zero-one,select{start=\"H*\"}'", 'label = "raises"']
    return "\n".join(lines) + "\n", "\n".join([
        'name = "faults"', "[limits]", 'memory = "1GB"', "seconds = 120",
        "[[mechanism]]", f'path = "{loco}"', 'name = "locomotion"',
        "[[pipeline]]", "spec = 'zero-one'", "[[pipeline]]", "spec = 'zero-one,cse'",
        "[[pipeline]]", "spec = 'zero-one,trig'",
        "[[pipeline]]", "spec = 'paper'", 'label = "over time"', "limits = {seconds = 3}"]) + "\n", "\n".join([
        'name = "faults"', "[limits]", 'memory = "300MB"', "seconds = 120",
        "[[mechanism]]", 'random = {kind = "chain", n = 6, seed = 3}',
        "[[pipeline]]", "spec = 'zero-one,expand{max-terms=100000000}'", 'label = "out of memory"']) + "\n"


def executor(kind: str, workers: int):
    from calcgraph.study.executors import DaskExecutor, LocalExecutor

    return DaskExecutor(None, workers) if kind == "dask" else LocalExecutor(workers)


def quiet():
    from calcgraph.study.run import Progress

    return Progress(io.StringIO(), tty=False)


def run_scaling(rows: int, kind: str) -> None:
    from calcgraph.study.run import run_study
    from calcgraph.study.spec import load_study

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "scaling.toml"
        path.write_text(scaling_study(rows))
        study = load_study(path)
        results = []
        for workers in (1, 2):
            t0 = time.perf_counter()
            ex = executor(kind, workers)
            start = time.perf_counter() - t0
            try:
                t1 = time.perf_counter()
                counts = run_study(study, Path(tmp) / f"out{workers}", ex, progress=quiet())
                wall = time.perf_counter() - t1
            finally:
                ex.close()
            busy = sqlite3.connect(Path(tmp) / f"out{workers}" / "results.db").execute(
                "SELECT SUM(wall) FROM row").fetchone()[0]
            results.append((workers, len(study.rows), counts["failed"], start, wall, busy))
    print(f"\nscaling: {len(study.rows)} rows on {kind}, one run each, side by side")
    print("| workers | rows | failed | executor start s | study wall s | sum of row walls s | speed-up |")
    print("|---:|---:|---:|---:|---:|---:|---:|")
    base = results[0][4]
    for w, n, f, start, wall, busy in results:
        print(f"| {w} | {n} | {f} | {start:.1f} | {wall:.1f} | {busy:.1f} | {base / wall:.2f} |")
    speedup = base / results[1][4]
    print(f"speed-up {speedup:.2f} of the ideal 2 (ratio to ideal {2 / speedup:.2f}; target <= 1.2): "
          + ("met" if 2 / speedup <= 1.2 else "NOT met"))


def run_faults(kind: str) -> None:
    from calcgraph.study.run import run_study
    from calcgraph.study.spec import load_study

    files = faults_study()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out"
        ex = executor(kind, 2)
        try:
            t0 = time.perf_counter()
            total = {"run": 0, "failed": 0}
            for i, text in enumerate(files):
                path = Path(tmp) / f"faults{i}.toml"
                path.write_text(text)
                c = run_study(load_study(path), out, ex, progress=quiet())
                total = {k: total[k] + c[k] for k in total}
            wall = time.perf_counter() - t0
        finally:
            ex.close()
        rows = sqlite3.connect(out / "results.db").execute(
            "SELECT mechanism, pipeline, status, error_kind, error, cost, wall FROM row "
            "ORDER BY status DESC, mechanism, pipeline").fetchall()
    print(f"\nsurviving faults on {kind} (2 workers): {total['run']} rows in {wall:.1f} s, {total['failed']} errors")
    print("| mechanism | pipeline | status | kind | cost | row wall s | reason |")
    print("|---|---|---|---|---:|---:|---|")
    for m, p, st, kind_, err, cost, w in rows:
        print(f"| {m} | {p} | {st} | {kind_ or ''} | {cost if cost is not None else ''} | {w:.1f} | "
              f"{(err or '')[:90]} |")
    by = {p: (st, k) for _, p, st, k, *_ in rows}
    ok = (by.get("out of memory") == ("error", "memory") and by.get("over time") == ("error", "timeout")
          and by.get("raises") == ("error", "raised")
          and sum(1 for r in rows if r[2] == "ok") == len(rows) - 3)
    print("target (every other row finishes; the three recorded as errors): " + ("met" if ok else "NOT met"))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rows", type=int, default=200)
    ap.add_argument("--executor", choices=("dask", "local"), default="dask")
    ap.add_argument("--skip-scaling", action="store_true")
    ap.add_argument("--skip-faults", action="store_true")
    args = ap.parse_args()
    if not args.skip_faults:
        run_faults(args.executor)
    if not args.skip_scaling:
        run_scaling(args.rows, args.executor)
    return 0


if __name__ == "__main__":
    sys.exit(main())
