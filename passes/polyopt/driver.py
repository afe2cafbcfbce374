"""The driver: :func:`optimize_system` runs one of :data:`METHODS` on a System with an effort
preset (:data:`PRESETS`): a portfolio of greedy runs with different ranking biases, the pilot
method with the best biases, then polishing; every stage stops when the budget is spent
(:mod:`calcgraph.compiler.budget`), keeping the best program found."""

from __future__ import annotations

import time

from calcgraph.compiler import budget

from .cleanup import cleanup, scored_program
from .fast_extract import BIASES, fast_extract
from .paper import divide_products, extract_monomials
from .search import pilot_extract, polish
from .system import System, dedupe_outputs

def _prepare_system(S, method):
    """A copy of ``S`` with outputs deduplicated as the method expects."""
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}")
    S = S.copy()
    # the paper merges outputs equal up to sign only
    dedupe_outputs(S, up_to_scale=method not in ("monomials", "paper"))
    return S


def _run_method(base, method, *, seed=None, wm=1, wa=1, add_bias=1):
    """One run of ``method`` on a copy of ``base`` -> System."""
    S = base.copy()
    if method == "monomials":  # the paper's eqs. (14)-(15)
        extract_monomials(S, wm=wm, wa=wa)
    elif method == "paper":  # the paper's sequence: eq. (16), then eqs. (14)-(15)
        divide_products(S, wm=wm, wa=wa)
        extract_monomials(S, wm=wm, wa=wa)
    elif method == "fx":
        fast_extract(S, wm=wm, wa=wa, add_bias=add_bias, seed=seed)
    elif method == "monomials-fx":  # monomial and coefficient cubes only
        fast_extract(S, wm=wm, wa=wa, add_bias=add_bias, seed=seed, kinds="LK")
    cleanup(S, wm=wm, wa=wa)
    return S


METHODS = ("fx", "monomials-fx", "monomials", "paper")
"""``fx``: the FX extraction with every kind of candidate (``factor``); ``monomials-fx``: its
monomial and coefficient cubes alone (``monomials``); ``monomials``: the paper's monomial
extraction (``monomials{algorithm=paper}``); ``paper``: the paper's product division then monomial
extraction (for comparison, in the tests)."""
RANDOMISED = ("fx", "monomials-fx")


#: effort presets: portfolio runs, pilot (width, steps), number of best
#: biases the pilot is run with, polish iterations
PRESETS = {
    "fast": dict(runs=1, pilot=None, pilot_biases=0, polish_iters=0),
    "default": dict(runs=4, pilot=(3, 2), pilot_biases=1, polish_iters=4),
    "high": dict(runs=7, pilot=(5, 10), pilot_biases=2, polish_iters=50),
    "max": dict(runs=7, pilot=(5, 40), pilot_biases=4, polish_iters=200),
}


def optimize_system(S: System, *, seed=0, effort="default", method="fx",
                    runs=None, pilot=..., pilot_biases=None, polish_iters=None,
                    wm=1, wa=1, split2=True, time_budget=None):
    """Build a cheap straight-line program for the outputs of ``S`` (which is not changed).

    ``method``: one of :data:`METHODS` (default ``"fx"``, the best).
    ``effort``: a key of :data:`PRESETS` ("fast", "default", "high",
    "max") or an int (= ``runs`` with the default preset otherwise);
    ``runs``/``pilot``/``pilot_biases``/``polish_iters`` override it.

    For the randomised methods the search is:

    1. a portfolio of ``runs`` greedy runs: the first ``len(BIASES)`` are
       deterministic with ranking bias ``BIASES[i]`` (see
       :func:`fast_extract`), later ones use random tie-breaking seeded
       from ``seed``;
    2. (``"fx"`` only) the pilot method :func:`pilot_extract` with
       ``pilot = (width, steps)``, once for each of the ``pilot_biases``
       best biases of step 1;
    3. (``"fx"`` only) ``polish_iters`` iterations of :func:`polish` on the
       best program so far.

    ``time_budget`` (seconds) skips remaining stages/iterations once spent
    (results then depend on machine speed; without it the result is
    deterministic for a given ``seed``).  Objective: ``wm*mult + wa*add``,
    ties -> fewer multiplications.  ``split2``: rewrite ``2*P`` as
    ``P + P`` when additions are not dearer.  Returns the program (a list of
    :class:`Assignment`) and the optimised System."""
    t0 = time.perf_counter()
    if isinstance(effort, int):
        cfg = dict(PRESETS["default"], runs=effort)
    else:
        cfg = dict(PRESETS[effort])
    if runs is not None:
        cfg["runs"] = runs
    if pilot is not ...:
        cfg["pilot"] = pilot
    if pilot_biases is not None:
        cfg["pilot_biases"] = pilot_biases
    if polish_iters is not None:
        cfg["polish_iters"] = polish_iters

    def out_of_time():
        return budget.spent() or (time_budget is not None
                                  and time.perf_counter() - t0 > time_budget)

    randomised = method in RANDOMISED
    n_runs = max(cfg["runs"], 1) if randomised else 1
    best = None
    by_bias = {}
    base = _prepare_system(S, method)
    for i in range(n_runs):
        bias = BIASES[i % len(BIASES)]
        rs = None if i < len(BIASES) else seed * 1000003 + i
        S = _run_method(base, method, seed=rs, wm=wm, wa=wa, add_bias=bias)
        sc, prog = scored_program(S, wm, wa, split2)
        if bias not in by_bias or sc < by_bias[bias]:
            by_bias[bias] = sc
        if best is None or sc < best[0]:
            best = (sc, prog, S)
        if out_of_time():
            break
    pl = cfg["pilot"]
    if method == "fx" and pl and pl[0] > 0 and pl[1] > 0:
        order = sorted(by_bias, key=lambda b: by_bias[b])
        for bias in order[:max(cfg["pilot_biases"], 0)]:
            if out_of_time():
                break
            S = pilot_extract(base, width=pl[0], steps=pl[1], wm=wm, wa=wa,
                              add_bias=bias, split2=split2,
                              deadline=None if time_budget is None
                              else t0 + time_budget)
            sc, prog = scored_program(S, wm, wa, split2)
            if sc < best[0]:
                best = (sc, prog, S)
    if method == "fx" and cfg["polish_iters"] > 0 and not out_of_time():
        rest = None
        if time_budget is not None:
            rest = max(time_budget - (time.perf_counter() - t0), 0.0)
        S = polish(best[2], iters=cfg["polish_iters"], seed=seed, wm=wm,
                   wa=wa, split2=split2, time_budget=rest)
        sc, prog = scored_program(S, wm, wa, split2)
        if sc <= best[0]:
            best = (sc, prog, S)
    return best[1], best[2]
