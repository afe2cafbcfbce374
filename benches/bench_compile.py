"""Compile time and memory of the emitted C, whole functions against functions split into parts,
side by side in one run.

    python benches/bench_compile.py [--joints 6 8 10] [--pipeline zero-one] [--part-size 16000 0]
                                    [--mechanism FILE ...] [--cpu 1200] [--run]

For each mechanism (random serial chains of --joints joints, seed 1, as in tests/mechanisms.py, and
any --mechanism files) after --pipeline (default: the default pipeline, zero-one, which leaves the
largest code), the C target is emitted with each --part-size (characters of C per function at
most, :attr:`calcgraph.backends.c.CPrinter.PART_SIZE`; 0 means one function each, unsplit) and
compiled with ``gcc -std=c99 -O2 -Wall -Wextra -Werror -pedantic -c``. Printed: the size of the C,
the CPU seconds and peak memory (max RSS) of gcc, per MB of C too, and, with --run, the ns per
call of NAME_model (CPU time, best of 7, q changing every call; the model in its own object file).
The compilations run one after the other, each under --cpu CPU seconds and a 4 GB address-space
cap; a compile over either is shown as such.
"""

from __future__ import annotations

import argparse
import os
import resource
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

from calcgraph.api import build  # noqa: E402
from calcgraph.backends.c import CPrinter  # noqa: E402
from calcgraph.compiler.counting import count  # noqa: E402
from mechanisms import random_mechanism  # noqa: E402

GCC = ["gcc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic"]
CAP = 4 << 30

DRIVER = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "NAME.h"
#define N NAME_DOF
static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
    return t.tv_sec * 1e9 + t.tv_nsec;
}
int main(int argc, char **argv)
{
    static double q[N], H[N * N], C[N * N * N], hG[N];
    double acc = 0.0, best = 1e300;
    long it, iters = argc > 1 ? atol(argv[1]) : 1000;
    int i, rep;
    for (i = 0; i < N; i++) q[i] = 0.3 * i - 1.0;
    for (rep = 0; rep < 7; rep++) {
        double t0 = now(), t;
        for (it = 0; it < iters; it++) {
            for (i = 0; i < N; i++) q[i] += 1e-6;
            NAME_model(q, H, C, hG);
            acc += H[0] + C[N] + hG[N - 1];
        }
        t = (now() - t0) / iters;
        if (t < best) best = t;
    }
    printf("%.1f %.17g\n", best, acc);
    return 0;
}
"""


def compile_once(cmd: list[str], cpu_seconds: float) -> tuple[float, float, int, str]:
    """(CPU seconds, max RSS in MB, exit status, end of stderr) of one compile, gcc and the cc1 it
    runs, under the memory cap and a CPU-time cap (RLIMIT_CPU, which cc1 inherits: a compile over
    it is killed by SIGXCPU, status -24); the rusage is gcc's own from os.wait4, which holds the
    children it waited for."""
    def caps() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (CAP, CAP))
        resource.setrlimit(resource.RLIMIT_CPU, (int(cpu_seconds), int(cpu_seconds) + 5))

    with tempfile.TemporaryFile() as err:
        proc = subprocess.Popen(cmd, stderr=err, preexec_fn=caps, start_new_session=True)
        try:
            _, status, usage = os.wait4(proc.pid, 0)
        finally:
            try:
                os.killpg(proc.pid, signal.SIGKILL)  # a cc1 left behind
            except ProcessLookupError:
                pass
        proc.returncode = code = os.waitstatus_to_exitcode(status)
        err.seek(0)
        return usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024, code, err.read().decode()[-400:]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--joints", type=int, nargs="*", default=[6, 8, 10])
    ap.add_argument("--mechanism", nargs="*", default=[])
    ap.add_argument("--pipeline", default="zero-one")
    ap.add_argument("--part-size", type=int, nargs="*", default=[CPrinter.PART_SIZE, 0])
    ap.add_argument("--cpu", type=float, default=1200, help="CPU seconds a compile may take")
    ap.add_argument("--run", action="store_true", help="also time NAME_model of each")
    args = ap.parse_args(argv)

    cases = [(f"random chain ({n})", random_mechanism(1, n)) for n in args.joints]
    cases += [(Path(m).stem, m) for m in args.mechanism]
    print(f"gcc -O2 of the emitted C, pipeline {args.pipeline}; part size 0 = unsplit")
    print(f"{'mechanism':<18} {'count':>24} {'part size':>9} {'C (MB)':>7} {'gcc CPU s':>9} "
          f"{'s/MB':>5} {'peak MB':>8}" + (f" {'model ns':>9}" if args.run else ""))
    with tempfile.TemporaryDirectory(prefix="bench_compile_") as tmp:
        for label, mech in cases:
            graph = build(mech, args.pipeline).graph
            for size in args.part_size:
                d = Path(tmp) / f"{label}-{size}".replace(" ", "_").replace("(", "").replace(")", "")
                d.mkdir()
                p = CPrinter(graph, "model", part_size=size or 1 << 62)
                (d / "model.h").write_text(p.header())
                (d / "model.c").write_text(p.source())
                mb = (d / "model.c").stat().st_size / 1e6
                cpu, rss, code, err = compile_once([*GCC, "-c", str(d / "model.c"), "-o", str(d / "model.o")],
                                                   args.cpu)
                if code != 0:
                    result = (f"over {args.cpu:.0f} CPU s" if code in (-signal.SIGXCPU, -signal.SIGKILL)
                              else f"failed ({code}): {err.strip().splitlines()[-1:]}")
                    print(f"{label:<18} {str(count(graph)):>24} {size:>9} {mb:>7.2f} {result} "
                          f"after {cpu:.0f} s at {rss:.0f} MB")
                    continue
                line = (f"{label:<18} {str(count(graph)):>24} {size:>9} {mb:>7.2f} {cpu:>9.1f} "
                        f"{cpu / mb:>5.1f} {rss:>8.0f}")
                if args.run:
                    (d / "driver.c").write_text(DRIVER.replace("NAME_DOF", "MODEL_DOF").replace("NAME", "model"))
                    subprocess.run(["gcc", "-O2", "-I", str(d), str(d / "driver.c"), str(d / "model.o"),
                                    "-o", str(d / "run"), "-lm"], check=True)
                    out = subprocess.run([str(d / "run"), "200"], capture_output=True, text=True, check=True)
                    line += f" {float(out.stdout.split()[0]):>9.0f}"
                print(line, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
