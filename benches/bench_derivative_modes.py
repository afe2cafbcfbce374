"""Which mode of differentiation gives the smaller graph: each derivative form's base graph
differentiated in reverse mode (with preaccumulation) and in forward mode, then reduced by
``zero-one,cse``; the final mult / add / sin / cos (+ div) and the seconds of both steps.

    python benches/bench_derivative_modes.py tests/fixtures/panda_arm.urdf
    python benches/bench_derivative_modes.py tests/fixtures/solo12.urdf --base floating --forms tau

compiler/forms/transformations.py's FORWARD says which mode each form uses; README's
"Derivatives" quotes this table. Benchmarks are not tests: nothing here asserts a count.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from calcgraph.compiler.counting import count
from calcgraph.compiler.forms import FORMS
from calcgraph.compiler.forms.transformations import DEFAULTS, FORWARD, differentiate
from calcgraph.compiler.loading import load_mechanism
from calcgraph.passes.cse import Cse
from calcgraph.passes.zero_one import ZeroOne


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("robots", nargs="+", type=Path, help="mechanism or URDF files")
    ap.add_argument("--base", choices=("fixed", "floating"), help="the base of a URDF's root link")
    ap.add_argument("--forms", default="tau,fd-crba", help=f"comma-separated, of {', '.join(DEFAULTS)}")
    args = ap.parse_args()
    print("| robot | derivatives of | mode | mult / add / sin / cos (+div) | seconds |")
    print("|---|---|---|---:|---:|")
    for path in args.robots:
        mech = load_mechanism(path, base=args.base)
        for base in args.forms.split(","):
            spec = DEFAULTS[base]
            for forward in (False, True):
                t0 = time.perf_counter()
                g = differentiate(FORMS[base].form(mech), spec.of, spec.wrt, forward=forward)
                ZeroOne().run(g)
                Cse().run(g)
                c = count(g)
                used = " (used)" if forward == (base in FORWARD) else ""
                ops = f"{c.mult} / {c.add} / {c.sin} / {c.cos}" + (f" +{c.div} div" if c.div else "")
                print(f"| {path.name} | {base} | {'forward' if forward else 'reverse'}{used} | {ops} | "
                      f"{time.perf_counter() - t0:.1f} |", flush=True)


if __name__ == "__main__":
    main()
