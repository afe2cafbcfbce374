"""Pictures of a study (matplotlib, PNG and SVG):

- ``stages``: the count after each stage for chosen rows, mult and add as bars (Table II as a chart);
- ``cost_time``: cost against generation time for every finished row, one panel per mechanism and
  form, the Pareto front drawn as a step line;
- ``heatmap`` (``heatmap-FORM`` for a study of several forms): the final cost of each pipeline on
  each mechanism, relative to the best row of that mechanism; error rows are grey, marked with
  their kind.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any, Sequence

from calcgraph.compiler.errors import InputError
from calcgraph.io import make_directory

from .db import ResultsDB
from .show import best, groups, pareto

MAX_STAGE_PANELS = 12
_KIND_MARK = {"memory": "M", "timeout": "T", "raised": "R", "died": "D", "verify": "V", "lost": "L"}


def natural(text: str) -> list:
    """A sort key that puts paper~2 before paper~10."""
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", text)]


def pyplot():
    """matplotlib's pyplot on the Agg backend, set up for the study's pictures (an InputError
    where matplotlib is not installed)."""
    try:
        import matplotlib
    except ImportError:
        raise InputError("needs matplotlib: pip install 'calcgraph[study]'", file="study plot") from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update({"svg.hashsalt": "calcgraph", "font.size": 9})
    return plt


def _plain_log(axis: Any) -> None:
    """Ticks of a log axis as plain numbers (1.5, 20, 3000), minor ticks unlabelled."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    axis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
    axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    axis.set_minor_formatter(NullFormatter())


def _save(fig: Any, out: Path, stem: str) -> list[Path]:
    files = [out / f"{stem}.png", out / f"{stem}.svg"]
    fig.savefig(files[0], dpi=110, bbox_inches="tight", metadata={"Software": None})
    fig.savefig(files[1], bbox_inches="tight", metadata={"Date": None, "Creator": None})
    return files


def chosen_rows(db: ResultsDB, ids: Sequence[str] | None) -> list[dict[str, Any]]:
    """The rows of the stage chart: those named (ids or unique id prefixes), else the best row of
    each mechanism and form."""
    rows = db.rows()
    if not ids:
        return [best(rs) for rs in groups(rows).values()][:MAX_STAGE_PANELS]
    out = []
    for i in ids:
        match = [r for r in rows if r["id"].startswith(i)]
        if len(match) != 1:
            raise InputError("matches no row" if not match else f"matches {len(match)} rows", file="--rows",
                             key=i)
        if match[0]["status"] != "ok":
            raise InputError(f"is an error row ({match[0]['error_kind']}), it has no stages", file="--rows", key=i)
        out.append(match[0])
    return out


def stage_chart(plt: Any, db: ResultsDB, rows: list[dict[str, Any]]) -> Any:
    n = max(len(rows), 1)
    cols = 1 if n == 1 else 2
    fig, axes = plt.subplots(math.ceil(n / cols), cols, figsize=(6.4 * cols, 3.3 * math.ceil(n / cols)),
                             squeeze=False)
    for ax, r in zip(axes.flat, rows):
        st = db.stages(r["id"])
        x = range(len(st))
        ax.bar([i - 0.2 for i in x], [s["n_mult"] for s in st], 0.4, label="mult", color="#3b6ea8")
        ax.bar([i + 0.2 for i in x], [s["n_add"] for s in st], 0.4, label="add", color="#e08a2c")
        ax.set_yscale("log")
        _plain_log(ax.yaxis)
        ax.set_xticks(list(x), [s["name"] if len(s["name"]) <= 22 else s["name"][:20] + "…" for s in st],
                      rotation=60, ha="right", fontsize=7)
        ax.set_title(f"{r['mechanism']} ({r['form']}): {r['pipeline']}", fontsize=8)
        ax.set_ylabel("operations after the stage")
        ax.grid(axis="y", alpha=0.3)
        ax.legend(fontsize=7)
    for ax in list(axes.flat)[len(rows):]:
        ax.axis("off")
    fig.suptitle("count after each stage (mult and add, log scale)")
    fig.tight_layout()
    return fig


def cost_time_chart(plt: Any, db: ResultsDB) -> Any:
    g = groups(db.rows())
    n = max(len(g), 1)
    cols = min(n, 3)
    fig, axes = plt.subplots(math.ceil(n / cols), cols, figsize=(4.2 * cols, 3.4 * math.ceil(n / cols)),
                             squeeze=False)
    for ax, ((mech, form), rs) in zip(axes.flat, g.items()):
        ax.scatter([r["seconds"] for r in rs], [r["cost"] for r in rs], s=14, alpha=0.6, color="#3b6ea8",
                   label=f"{len(rs)} rows")
        front = pareto(rs)
        ax.step([r["seconds"] for r in front], [r["cost"] for r in front], where="post", color="#c0392b",
                label="Pareto front")
        b = best(rs)
        ax.scatter([b["seconds"]], [b["cost"]], s=60, marker="*", color="#c0392b", zorder=3,
                   label=f"best: {b['cost']}")
        ax.set_xscale("log")
        ax.set_yscale("log")
        _plain_log(ax.xaxis)
        _plain_log(ax.yaxis)
        ax.set_title(f"{mech} ({form})", fontsize=8)
        ax.set_xlabel("generation time, s")
        ax.set_ylabel("final cost (mult + add + sin + cos)")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    for ax in list(axes.flat)[len(g):]:
        ax.axis("off")
    fig.tight_layout()
    return fig


def heatmap(plt: Any, rows: list[dict[str, Any]], form: str) -> Any:
    import numpy as np
    from matplotlib.colors import LogNorm

    rows = [r for r in rows if r["form"] == form]
    mechs = list(dict.fromkeys(r["mechanism"] for r in rows))
    pipes = sorted(dict.fromkeys(r["pipeline"] for r in rows), key=natural)
    cell = {(r["pipeline"], r["mechanism"]): r for r in rows}
    low = {m: min((r["cost"] for r in rows if r["mechanism"] == m and r["status"] == "ok"), default=None)
           for m in mechs}
    ratio = np.full((len(pipes), len(mechs)), np.nan)
    for i, p in enumerate(pipes):
        for j, m in enumerate(mechs):
            r = cell.get((p, m))
            if r is not None and r["status"] == "ok" and low[m]:
                ratio[i, j] = r["cost"] / low[m]
    fig, ax = plt.subplots(figsize=(2.0 + 1.25 * len(mechs), 1.2 + 0.28 * len(pipes)))
    cmap = plt.get_cmap("viridis_r").with_extremes(bad="#d0d0d0")
    top = float(np.nanmax(ratio)) if np.isfinite(ratio).any() else 2.0
    im = ax.imshow(np.ma.masked_invalid(ratio), cmap=cmap, aspect="auto",
                   norm=LogNorm(vmin=1.0, vmax=max(top, 1.01)))
    for i, p in enumerate(pipes):
        for j, m in enumerate(mechs):
            r = cell.get((p, m))
            if r is None:
                text = ""
            elif r["status"] != "ok":
                text = _KIND_MARK.get(r["error_kind"], "E")
            else:
                text = f"{ratio[i, j]:.2f}" if ratio[i, j] < 100 else f"{ratio[i, j]:.0f}"
            ax.text(j, i, text, ha="center", va="center", fontsize=6,
                    color="white" if np.isfinite(ratio[i, j]) and ratio[i, j] > math.sqrt(max(top, 1.01)) else "black")
    ax.set_xticks(range(len(mechs)), [f"{m}\nbest {low[m]}" for m in mechs], rotation=30, ha="right", fontsize=7)
    ax.set_yticks(range(len(pipes)), pipes, fontsize=7)
    from matplotlib.ticker import FuncFormatter

    bar = fig.colorbar(im, ax=ax, label="final cost / the mechanism's best")
    bar.ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    bar.ax.yaxis.set_minor_formatter(FuncFormatter(lambda v, _: ""))
    ax.set_title(f"final cost per pipeline across robots ({form})\ngrey: error row "
                 "(M memory, T time, R raised, D died)", fontsize=8)
    fig.tight_layout()
    return fig


def write_plots(db: ResultsDB, out: Path, rows: Sequence[str] | None = None) -> list[Path]:
    """Write every picture of the study as PNG and SVG into ``out`` (made if it does not exist);
    returns the files."""
    plt = pyplot()
    all_rows = db.rows()
    if not any(r["status"] == "ok" for r in all_rows):
        raise InputError("the study has no finished row to draw", file=str(db.path))
    make_directory(out, "-o")
    files: list[Path] = []
    try:
        for stem, fig in figures(plt, db, rows):
            files += _save(fig, out, stem)
            plt.close(fig)
    except OSError as exc:
        raise InputError(f"cannot write: {exc.strerror}", file=str(exc.filename or out)) from None
    return files


def figures(plt: Any, db: ResultsDB, rows: Sequence[str] | None = None) -> list[tuple[str, Any]]:
    """(stem, figure) of every picture."""
    all_rows = db.rows()
    forms = list(dict.fromkeys(r["form"] for r in all_rows))
    out = [("stages", stage_chart(plt, db, chosen_rows(db, rows))), ("cost_time", cost_time_chart(plt, db))]
    for form in forms:
        out.append(("heatmap" if len(forms) == 1 else f"heatmap-{form}", heatmap(plt, all_rows, form)))
    return out
