"""Between the calculating graph and the optimiser of the optimiser (:mod:`calcgraph.passes.polyopt`).

:func:`gather` turns the pending analytical expressions of a graph into a
:class:`~calcgraph.passes.polyopt.System`; :func:`install_analytic` writes a System back as analytical
expressions (after product division), and :func:`install_program` writes an optimised program
back as formulas of the calculating graph (the new calculating graph of monomial extraction).
"""

from __future__ import annotations

from fractions import Fraction

from calcgraph.compiler import budget
from calcgraph.compiler.graph import Addend, CalculatingGraph
from calcgraph.compiler.pipeline import PassResult
from calcgraph.compiler.poly import poly_from_factors

from .polyopt import Assignment, System, optimize_system, split_large

PREFIX = "P"


def pending(graph: CalculatingGraph) -> list[str]:
    """The analytical expressions the model needs, each after the ones it uses."""
    live = graph.live()
    codes = [c for c in graph.analytic if c in live]
    return graph.in_level_order(codes)


def pairs(n: int) -> int:
    """The pairs of terms of an expression of ``n`` terms, in terms of the term budget: the
    two-term divisors' table holds one entry for each."""
    return budget.PAIR_TERMS * (n * (n - 1) // 2)


def batches(graph: CalculatingGraph, max_terms: int, max_expression: int, split: int = 0
            ) -> list[tuple[list[str], bool]]:
    """The pending expressions in groups of at most ``max_terms`` terms (each group after the ones
    it uses), so that the optimiser's work and memory stay bounded; a group's pairs of terms also
    stay within the term budget (:mod:`compiler.budget`). An expression of more than
    ``max_expression`` terms, or whose pairs alone pass the term budget, goes in a group of its
    own, flagged: the two-term divisors of the optimiser are quadratic in its size. With
    ``split`` (:mod:`.polyopt.split`), an expression of more terms is counted as the parts of at
    most ``split`` terms it will be split into, and is never flagged for its size."""
    out: list[tuple[list[str], bool]] = []
    group: list[str] = []
    size = held = 0
    for code in pending(graph):
        n = len(graph.analytic[code])
        if split and n > split:
            if group and size + n > max_terms:
                out.append((group, False))
                group, size, held = [], 0, 0
            group.append(code)
            size += n
            held += (n // split + 1) * pairs(split)
            continue
        if n > max_expression or not budget.fits(pairs(n)):
            out.append(([code], True))
            continue
        if group and (size + n > max_terms or not budget.fits(held + pairs(n))):
            out.append((group, False))
            group, size, held = [], 0, 0
        group.append(code)
        size += n
        held += pairs(n)
    if group:
        out.append((group, False))
    return out


def gather(graph: CalculatingGraph, codes: list[str] | None = None) -> tuple[System, list[str]]:
    """A System whose targets are the pending analytical expressions (or ``codes``), all of them
    outputs of the System, and whose inputs are every other variable they use."""
    codes = pending(graph) if codes is None else codes
    targets = set(codes)
    inputs = sorted({n for c in codes for n in graph.analytic[c].variables()} - targets)
    S = System(inputs)
    ids = {n: i for i, n in enumerate(inputs)}
    for code in codes:
        poly = graph.analytic[code]
        names = poly.ring.names
        expr: dict[tuple[int, ...], Fraction] = {}
        for mono, c in poly.terms():
            m: list[int] = []
            for i, e in enumerate(mono):
                if e:
                    m.extend([ids[names[i]]] * e)
            expr[tuple(sorted(m))] = c
        ids[code] = S.new_var(expr, name=code)
        S.outputs.append(ids[code])
    return S, codes


def _renamer(graph: CalculatingGraph, names: list[str]):
    fresh: dict[str, str] = {}

    def rename(name: str) -> str:
        if name in graph or name in fresh.values():
            return fresh.get(name, name)
        if name not in fresh:
            fresh[name] = graph.fresh(PREFIX)
        return fresh[name]

    return rename, fresh


def install_analytic(graph: CalculatingGraph, S: System, codes: list[str]) -> int:
    """Write every live definition of ``S`` back as an analytical expression; definitions that
    are new (the products' factors) become new variables. Returns how many were created."""
    rename, fresh = _renamer(graph, S.names)
    created = 0
    for v in S.live():
        name = S.names[v]
        target = name if name in codes else None
        code = target or rename(name)
        terms = []
        for mono, c in S.defs[v].items():
            counts: dict[str, int] = {}
            for u in mono:
                n = S.names[u] if u < S.n_inputs or S.names[u] in codes else rename(S.names[u])
                counts[n] = counts.get(n, 0) + 1
            terms.append((c, list(counts.items())))
        if code not in graph:
            graph.add_formula(code, [])
            created += 1
        graph.set_analytic(code, poly_from_factors(terms))
    return created


def install_program(graph: CalculatingGraph, program: list[Assignment], codes: list[str]) -> int:
    """Write an optimised program back as formulas: each pending analytical expression gets its
    formula (and loses the analytical expression); the program's temporaries become new
    variables. A power above 2 is computed through a square (the paper's exponents are 1 or 2).
    Returns how many variables were created."""
    rename, fresh = _renamer(graph, [a.target for a in program])
    squares: dict[str, str] = {}
    created = 0
    targets = set(codes)

    def square_of(name: str) -> str:
        nonlocal created
        if name not in squares:
            code = graph.fresh("K")
            graph.add_formula(code, [Addend(1, [(name, 2)])])
            squares[name] = code
            created += 1
        return squares[name]

    def power(name: str, e: int) -> list[tuple[str, int]]:
        """x^e as factors with exponents 1 or 2: x^(2q+r) = (x²)^q · x^r."""
        if e <= 2:
            return [(name, e)]
        q, r = divmod(e, 2)
        return power(square_of(name), q) + ([(name, r)] if r else [])

    for a in program:
        code = a.target if a.target in targets else rename(a.target)
        addends = []
        for coef, factors in a.addends:
            counts: dict[str, int] = {}
            for n, e in factors:
                n = n if (n in graph or n in targets) and n not in fresh else rename(n)
                counts[n] = counts.get(n, 0) + e
            merged: dict[str, int] = {}
            for n, e in counts.items():
                for f, k in power(n, e):
                    merged[f] = merged.get(f, 0) + k
            addends.append(Addend(coef, tuple((n, e) for n, e in merged.items() if e)))
        if code in graph:
            graph.drop_analytic(code)
            graph.set_formula(code, addends)
        else:
            graph.add_formula(code, addends)
            created += 1
    return created


def programs_in_groups(graph: CalculatingGraph, name: str, max_terms: int, max_expression: int,
                       method: str, effort: str, split: int = 0, **options
                       ) -> tuple[list[tuple[list[Assignment], list[str]]], list[str]]:
    """The optimiser's programs for every pending analytical expression, in bounded groups
    (:func:`batches`; an expression too large for ``method`` is formed alone by the fast monomial
    extraction, unless ``split`` splits it first: :mod:`.polyopt.split`), with the pass's notes;
    the graph is not changed. A group only uses the codes of earlier groups as inputs, so the
    programs may be installed afterwards, in order."""
    notes = []
    groups = batches(graph, max_terms, max_expression, split)
    if len(groups) > 1:
        notes.append(f"{name}: {sum(len(g) for g, _ in groups)} expressions in {len(groups)} "
                     f"groups of at most {max_terms} terms")
    done: list[tuple[list[Assignment], list[str]]] = []
    for codes, big in groups:
        if budget.spent():  # the expressions left keep their analytical expressions
            notes.extend(budget.stop_note())
            break
        S, codes = gather(graph, codes)
        if split and split_large(S, split):
            notes.append(f"{name}: expressions of more than {split} terms split by their most held "
                         f"variables (e.g. {codes[0]})")
        program, _ = optimize_system(S, method="monomials-fx" if big and method == "fx" else method,
                                     effort="fast" if big else effort, **options)
        done.append((program, codes))
        if budget.spent():
            notes.extend(budget.stop_note())
            break
    return done, notes


def install_programs(graph: CalculatingGraph, done: list[tuple[list[Assignment], list[str]]],
                     notes: list[str]) -> PassResult:
    """Install the programs of :func:`programs_in_groups` and drop what no output needs."""
    created = changed = 0
    for program, codes in done:
        created += install_program(graph, program, codes)
        changed += len(codes)
    removed = graph.prune() if changed else []
    return PassResult(changed=changed, created=created, removed=len(removed), notes=tuple(notes))


def extract_in_groups(graph: CalculatingGraph, name: str, max_terms: int, max_expression: int,
                      method: str, effort: str, split: int = 0, **options) -> PassResult:
    """Form the calculating graph of every pending analytical expression with the optimiser's
    ``method``, in bounded groups (:func:`batches`); an expression too large for ``method`` is
    formed alone by the fast monomial extraction. What ``factor`` and ``monomials`` share."""
    done, notes = programs_in_groups(graph, name, max_terms, max_expression, method, effort, split, **options)
    return install_programs(graph, done, notes)
