"""``calcgraph study report DIR -o report.html``: one self-contained HTML page (no script, no
external resource; the pictures are inlined as SVG data URIs) with the study's tables and pictures."""

from __future__ import annotations

import base64
import html
import io
from pathlib import Path
from typing import Any, Iterable, Sequence

from calcgraph.io import atomic_write

from .db import ResultsDB
from .plot import figures, pyplot
from .show import summary

_CSS = """
body { font: 14px/1.45 system-ui, sans-serif; margin: 2em auto; max-width: 72em; color: #222; padding: 0 1em; }
h1 { font-size: 1.6em; margin-bottom: 0.2em; } h2 { font-size: 1.2em; margin-top: 2em; border-bottom: 1px solid #ccc; }
table { border-collapse: collapse; margin: 0.5em 0; font-size: 12px; }
th, td { border: 1px solid #ddd; padding: 2px 6px; text-align: left; vertical-align: top; }
th { background: #f2f2f2; } td.n { text-align: right; font-variant-numeric: tabular-nums; }
code { font-size: 11px; word-break: break-all; } .err { color: #a40000; }
figure { margin: 1em 0; } figure img { max-width: 100%; height: auto; border: 1px solid #eee; }
figcaption { font-size: 12px; color: #555; } .meta { color: #555; }
"""


def _svg(fig: Any) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="svg", bbox_inches="tight", metadata={"Date": None, "Creator": None})
    return "data:image/svg+xml;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def _table(head: Sequence[str], rows: Iterable[Sequence[Any]], numeric: set[int] = frozenset()) -> str:
    e = html.escape
    out = ["<table><thead><tr>" + "".join(f"<th>{e(h)}</th>" for h in head) + "</tr></thead><tbody>"]
    for r in rows:
        cells = []
        for i, v in enumerate(r):
            text = "" if v is None else str(v)
            if i in numeric:
                cells.append(f'<td class="n">{e(text)}</td>')
            elif head[i] == "spec":
                cells.append(f"<td><code>{e(text)}</code></td>")
            else:
                cells.append(f"<td>{e(text)}</td>")
        out.append("<tr>" + "".join(cells) + "</tr>")
    return "\n".join(out) + "</tbody></table>"


def _f(v: Any, digits: int = 2) -> str:
    return "" if v is None else f"{v:.{digits}f}"


_CAPTIONS = {
    "stages": "The count after each stage of the chosen rows (Table II as a chart), mult and add, log scale.",
    "cost_time": "Cost against generation time for every finished row, per mechanism and form; the red "
                 "step line is the Pareto front, the star the best row.",
    "heatmap": "The final cost of each pipeline on each robot, relative to that robot's best row; grey "
               "cells are error rows (M memory, T time, R raised, D died).",
}


def render(db: ResultsDB, rows: Sequence[str] | None = None) -> str:
    """The report's HTML text."""
    plt = pyplot()
    s = summary(db)
    meta = db.meta()
    all_rows = db.rows()
    versions = sorted({r["version"] for r in all_rows})
    e = html.escape
    parts = [f"<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
             f"<title>calcgraph study {e(str(s['study']))}</title><style>{_CSS}</style></head><body>",
             f"<h1>Study “{e(str(s['study']))}”</h1>",
             f"<p class=\"meta\">{s['rows']} rows: {s['ok']} finished, {s['errors']} errors"
             + (" (" + ", ".join(f"{n} {e(str(k))}" for k, n in sorted(s["error_kinds"].items())) + ")"
                if s["error_kinds"] else "")
             + f". Study file {e(str(meta.get('file')))}, created {e(str(meta.get('created')))}; "
             f"calcgraph {e(', '.join(versions))}. Cost is mult + add + sin + cos + div of the final model; "
             "seconds are the generation time (forming and every pass).</p>",
             "<h2>Best row per mechanism and form</h2>",
             _table(["mechanism", "form", "mult", "add", "sin", "cos", "cost", "seconds", "peak MB", "of",
                     "pipeline", "spec"],
                    [[b["mechanism"], b["form"], b["n_mult"], b["n_add"], b["n_sin"], b["n_cos"], b["cost"],
                      _f(b["seconds"]), _f((b["peak_memory"] or 0) / 1e6, 0), b["of"], b["pipeline"], b["spec"]]
                     for b in s["best"]], {2, 3, 4, 5, 6, 7, 8, 9}),
             "<h2>Pareto front of cost against generation time</h2>",
             _table(["mechanism", "form", "cost", "seconds", "pipeline", "spec"],
                    [[p["mechanism"], p["form"], r["cost"], _f(r["seconds"]), r["pipeline"], r["spec"]]
                     for p in s["pareto"] for r in p["rows"]], {2, 3}),
             "<h2>Pictures</h2>"]
    for stem, fig in figures(plt, db, rows):
        cap = _CAPTIONS.get(stem.split("-")[0], "")
        parts.append(f'<figure><img alt="{e(stem)}" src="{_svg(fig)}"><figcaption>{e(cap)}</figcaption></figure>')
        plt.close(fig)
    if s["failed"]:
        parts += ["<h2>Error rows</h2>",
                  _table(["mechanism", "form", "pipeline", "kind", "reason"],
                         [[f["mechanism"], f["form"], f["pipeline"], f["error_kind"], f["error"]] for f in s["failed"]])]
    parts += [f"<h2>Every row ({len(all_rows)})</h2>",
              _table(["id", "mechanism", "form", "pipeline", "status", "mult", "add", "sin", "cos", "seconds",
                      "wall", "peak MB", "verify", "spec"],
                     [[r["id"], r["mechanism"], r["form"], r["pipeline"], r["status"], r["n_mult"], r["n_add"],
                       r["n_sin"], r["n_cos"], _f(r["seconds"]), _f(r["wall"]),
                       _f((r["peak_memory"] or 0) / 1e6, 0), r["verify"], r["spec"]] for r in all_rows],
                     {5, 6, 7, 8, 9, 10, 11}),
              "</body></html>\n"]
    return "\n".join(parts)


def write_report(db: ResultsDB, path: Path, rows: Sequence[str] | None = None) -> None:
    """Write the report to ``path`` (through a temporary file; nothing is left half-written)."""
    atomic_write(path, render(db, rows))
