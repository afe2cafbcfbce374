"""The op count of the model after every stage of one or more pipelines, as a picture.

    python benches/plot_stages.py                                   # docs/paper_stages.png
    python benches/plot_stages.py MECH --pipelines paper best -o stages.png

One line per pipeline: mult + add of the whole model (log scale) after each pass, forming first;
for the paper's 6-DOF robot the rows of the paper's Table II are drawn beside them. Each pipeline
runs once, in this process; the counts are exact, so one run is the figure. Needs matplotlib
(``pip install matplotlib``); benchmarks and plots are not tests.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from calcgraph.api import build  # noqa: E402

TABLE_II = [("starting graph", 10268 + 6166), ("new graph", 9544 + 5798),
            ("analytical expressions", 931 + 310), ("simplified expressions", 442 + 174),
            ("dividing into products", 328 + 138), ("final graph", 140 + 107)]
"""The paper's Table II rows for the complete graph (mult + add)."""


def align(names: list[str], first: list[str]) -> list[float]:
    """x positions of a pipeline's stages on the first pipeline's axis: a stage that the first
    pipeline also has (in order) at its place, another one (``factor`` for ``products,monomials``)
    just before the next stage that matches, or at the end."""
    import difflib

    xs: list[float | None] = [None] * len(names)
    for block in difflib.SequenceMatcher(a=names, b=first, autojunk=False).get_matching_blocks():
        for k in range(block.size):
            xs[block.a + k] = block.b + k
    out: list[float] = []
    for i, x in enumerate(xs):
        if x is None:
            nxt = next((v for v in xs[i + 1:] if v is not None), None)
            x = nxt - 1 if nxt is not None else len(first) - 1
        out.append(float(x))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("mechanism", nargs="?", default=str(ROOT / "examples" / "paper_6dof.toml"))
    ap.add_argument("--pipelines", nargs="+", default=["paper", "best"])
    ap.add_argument("-o", "--output", default=str(ROOT / "docs" / "paper_stages.png"))
    args = ap.parse_args(argv)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 4.8), dpi=110)
    name = ""
    first: list[str] = []
    for pl in args.pipelines:
        r = build(args.mechanism, pl)
        name = r.name
        stages = r.report.stages
        names = [s.name for s in stages]
        y = [s.count.mult + s.count.add for s in stages]
        if not first:
            first = names
            ax.set_xticks(range(len(y)), [n.split("{")[0] for n in names], rotation=45, ha="right")
        ax.plot(align(names, first), y, marker="o", label=f"calcgraph --pipeline {pl}: final "
                f"{stages[-1].count.mult} mult + {stages[-1].count.add} add")
        print(pl, " ".join(f"{n}={v}" for n, v in zip(names, y)))
    if name == "industrial-6dof" and args.pipelines[0] == "paper":
        # the paper's complete-graph rows, placed at the stages of the paper pipeline they match
        at = [1, 8, 9, 11, 12, 13]
        ax.plot(at, [v for _, v in TABLE_II], marker="s", linestyle="--", color="gray",
                label="paper, Table II (complete graph): 10268 + 6166 → 140 + 107")
    ax.set_yscale("log")
    ax.set_ylabel("mult + add of the whole model")
    ax.set_title(f"{name}: the op count after each stage")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    out = Path(args.output)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
