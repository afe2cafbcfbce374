"""What a study found: the best row per mechanism and form, and the Pareto front of cost
(mult + add + sin + cos + div of the final model) against generation time (forming and every pass)."""

from __future__ import annotations

from collections import Counter
from typing import Any, Iterable

from .db import ResultsDB

SUMMARY_KEYS = ("id", "mechanism", "form", "pipeline", "n_mult", "n_add", "n_sin", "n_cos", "n_div", "cost",
                "seconds", "peak_memory", "spec")


def groups(rows: Iterable[dict[str, Any]]) -> dict[tuple[str, str], list[dict[str, Any]]]:
    """The finished (ok) rows by (mechanism, form), in the order they first appear."""
    out: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in rows:
        if r["status"] == "ok":
            out.setdefault((r["mechanism"], r["form"]), []).append(r)
    return out


def best(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The row of lowest cost; of equal cost, the fastest."""
    return min(rows, key=lambda r: (r["cost"], r["seconds"], r["pipeline"]))


def pareto(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The rows that no other row beats in both cost and generation time, fastest first."""
    front: list[dict[str, Any]] = []
    for r in sorted(rows, key=lambda r: (r["seconds"], r["cost"], r["pipeline"])):
        if not front or r["cost"] < front[-1]["cost"]:
            front.append(r)
    return front


def summary(db: ResultsDB) -> dict[str, Any]:
    """The study's summary as plain data (``study show --json``)."""
    rows = db.rows()
    g = groups(rows)
    pick = lambda r: {k: r.get(k) for k in SUMMARY_KEYS}  # noqa: E731  (n_div: not in schema 1)
    failed = [r for r in rows if r["status"] != "ok"]
    meta = db.meta()
    return {
        "study": meta.get("study"), "file": meta.get("file"),
        "rows": len(rows), "ok": len(rows) - len(failed), "errors": len(failed),
        "error_kinds": dict(Counter(r["error_kind"] for r in failed)),
        "best": [{**pick(best(rs)), "of": len(rs)} for rs in g.values()],
        "pareto": [{"mechanism": m, "form": f, "rows": [pick(r) for r in pareto(rs)]}
                   for (m, f), rs in g.items()],
        "failed": [{k: r[k] for k in ("id", "mechanism", "form", "pipeline", "error_kind", "error", "spec")}
                   for r in failed],
    }


def table(head: list[str], rows: list[list[Any]], right: set[int]) -> list[str]:
    cells = [head] + [[("" if v is None else str(v)) for v in r] for r in rows]
    widths = [max(len(c[i]) for c in cells) for i in range(len(head))]
    return ["  ".join(c[i].rjust(widths[i]) if i in right else c[i].ljust(widths[i])
                      for i in range(len(head))).rstrip() for c in cells]


def _mb(v: Any) -> str:
    return f"{v / 1e6:.0f}" if v else ""


def format_summary(s: dict[str, Any], all_errors: bool = False) -> str:
    kinds = ", ".join(f"{n} {k}" for k, n in sorted(s["error_kinds"].items()))
    lines = [f"study '{s['study']}': {s['rows']} rows, {s['ok']} ok, {s['errors']} errors"
             + (f" ({kinds})" if kinds else ""), "",
             "best row per mechanism and form (lowest mult + add + sin + cos + div; of equal cost, the fastest)"]
    div = any(b.get("n_div") for b in s["best"])  # a div column only where a row divides
    lines += table(["mechanism", "form", "mult", "add", "sin", "cos", *(["div"] if div else []), "cost", "seconds",
                    "MB", "of", "pipeline"],
                    [[b["mechanism"], b["form"], b["n_mult"], b["n_add"], b["n_sin"], b["n_cos"],
                      *([b.get("n_div") or 0] if div else []), b["cost"],
                      f"{b['seconds']:.2f}", _mb(b["peak_memory"]), b["of"], b["pipeline"]] for b in s["best"]],
                    set(range(2, 10 + div)))
    lines += ["", "Pareto front of cost against generation time (no other row is both cheaper and faster)"]
    body = [[p["mechanism"], p["form"], r["cost"], f"{r['seconds']:.2f}", r["pipeline"]]
            for p in s["pareto"] for r in p["rows"]]
    lines += table(["mechanism", "form", "cost", "seconds", "pipeline"], body, {2, 3})
    if s["failed"]:
        shown = s["failed"] if all_errors else s["failed"][:10]
        lines += ["", "errors" + ("" if len(shown) == len(s["failed"]) else f" (first {len(shown)}; --errors for all)")]
        lines += table(["mechanism", "form", "pipeline", "kind", "reason"],
                        [[f["mechanism"], f["form"], f["pipeline"], f["error_kind"], str(f["error"])[:120]]
                         for f in shown], set())
    return "\n".join(lines)
