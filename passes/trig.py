"""``trig``: trigonometric identities on the analytical expressions (section 2.2.2).

Two identities, used wherever they lower the count:

* **Angle sums.** Replacing an angle b by φ = b ± a (sin b = sin φ cos a ∓ cos φ sin a, …) makes φ a
  new basic quantity, as the Appendix does with ZQ_23 = q2 + q3. The pass searches greedily: it
  tries every such move over the angles in use, keeps the one that lowers the cost most, and
  repeats. Each new angle costs one addition (φ = b ± a from existing angle variables) and its
  sine and cosine are counted (``trig-cost`` multiplications each, for the search). An angle whose
  negation is at hand is not made: sin(−x) = −sin x and cos(−x) = cos x are free.
* **s² + c² = 1.** Every expression is reduced to the normal form modulo sᵢ² + cᵢ² − 1, choosing
  per angle whether s² or c² is eliminated (``squares``: auto picks the cheaper).

The pass works only from the expressions; it never looks at the mechanism. It never raises the cost
mult + add + ``trig-cost``·(sin + cos) of the expressions: if nothing lowers it, nothing changes.
"""

from __future__ import annotations

from typing import Literal

import attrs

from calcgraph.compiler import budget
from calcgraph.compiler.graph import Addend, CalculatingGraph, Func, VarType
from calcgraph.compiler.pipeline import Pass, PassResult
from calcgraph.compiler.poly import Poly, Ring, reduce_squares

Combo = tuple[tuple[int, int], ...]  # ((coordinate index, multiplicity), ...), sorted, nonzero


def angle_combo(graph: CalculatingGraph, code: str) -> Combo | None:
    """The angle variable ``code`` as an integer combination of coordinates, or None if it is
    not a plain sum of coordinates."""
    var = graph[code]
    if var.func is Func.COORDINATE:
        return ((var.index, 1),)
    if var.type != VarType.FORMULA or code in graph.analytic:
        return None
    acc: dict[int, int] = {}
    for a in var.formula:
        if len(a.factors) != 1 or a.factors[0][1] != 1 or a.coef.denominator != 1:
            return None
        sub = angle_combo(graph, a.factors[0][0])
        if sub is None:
            return None
        for i, k in sub:
            acc[i] = acc.get(i, 0) + int(a.coef) * k
    return tuple(sorted((i, k) for i, k in acc.items() if k))


def combo_name(combo: Combo) -> str:
    parts = []
    for i, k in combo:
        parts += [("m" if k < 0 else "") + str(i + 1)] * abs(k)
    return "_".join(parts)


def combo_text(combo: Combo) -> str:
    """The angle as the reader writes it: ``q2+q3``, ``2q2+q3``, ``-q2-q3``."""
    out = ""
    for i, k in combo:
        sign = "-" if k < 0 else ("+" if out else "")
        out += f"{sign}{abs(k) if abs(k) != 1 else ''}q{i + 1}"
    return out


def _negated(x: Combo) -> Combo:
    return tuple((i, -k) for i, k in x)


def _add(x: Combo, y: Combo, sign: int) -> Combo:
    acc = dict(x)
    for i, k in y:
        acc[i] = acc.get(i, 0) + sign * k
    return tuple(sorted((i, k) for i, k in acc.items() if k))


@attrs.frozen
class _Angle:
    """An angle of the basis: its combination, its variable (existing or to be made from
    ``b + sign·a``), and the codes of its sine and cosine."""

    combo: Combo
    var: str
    sin: str
    cos: str
    recipe: tuple[str, int, str, int] | None = None
    """(b, sign, a, outer): var = outer·(b + sign·a), to be created."""


class _State:
    """A basis of angles and every expression written in it, with each expression's cost and
    variables cached (moves touch only the expressions that hold the replaced angle)."""

    def __init__(self, angles: list[_Angle], polys: dict[str, Poly], made: dict[str, _Angle],
                 choice: dict[Combo, str], costs: dict[str, int] | None = None,
                 used: dict[str, frozenset[str]] | None = None):
        self.angles = angles
        self.polys = polys
        self.made = made  # every angle created by a move, by its variable
        self.choice = choice  # which square each angle eliminates
        self.costs = costs if costs is not None else {c: sum(p.cost()) for c, p in polys.items()}
        self.used = used if used is not None else {c: frozenset(p.variables()) for c, p in polys.items()}

    def replace(self, new: dict[str, Poly], angles: list[_Angle] | None = None,
                made: dict[str, _Angle] | None = None, choice: dict[Combo, str] | None = None) -> "_State":
        new = {c: p for c, p in new.items() if p is not self.polys[c]}
        polys = {**self.polys, **new}
        costs = {**self.costs, **{c: sum(p.cost()) for c, p in new.items()}}
        used = {**self.used, **{c: frozenset(p.variables()) for c, p in new.items()}}
        return _State(self.angles if angles is None else angles, polys,
                      self.made if made is None else made, self.choice if choice is None else choice,
                      costs, used)

    def holding(self, names: set[str]) -> list[str]:
        return [c for c, u in self.used.items() if u & names]


@attrs.frozen
class Trig(Pass):
    """Apply s² + c² = 1 and angle-sum identities to every analytical expression."""

    name = "trig"
    sums: bool = True
    squares: Literal["auto", "sin", "cos"] = "auto"
    trig_cost: int = 4
    max_rounds: int = 12
    candidates: int = 8

    def run(self, graph: CalculatingGraph) -> PassResult:
        if not graph.analytic:
            return PassResult()
        codes = sorted(graph.analytic)
        start = self._start(graph, codes)
        state = self._reduce(start, start.angles)
        if self.sums:
            state = self._search(graph, state)
        if self._total(state) >= self._total(start) or all(start.polys[c] == state.polys[c] for c in codes):
            return PassResult(notes=budget.stop_note())  # never raise the cost: keep them as they were
        self._commit(graph, state)
        return PassResult(changed=sum(1 for c in codes if start.polys[c] != state.polys[c]),
                          created=sum(1 for a in state.angles if a.recipe),
                          notes=("trig: the expressions' angles are "
                                 + ", ".join(combo_text(a.combo) for a in state.angles),)
                          + budget.stop_note())

    def _start(self, graph: CalculatingGraph, codes: list[str]) -> _State:
        """The analytical expressions ``codes`` and the basis of the angles they hold."""
        names: set[str] = set()
        for c in codes:
            names.update(graph.analytic[c].variables())
        angles: dict[Combo, _Angle] = {}
        for n in sorted(names):
            var = graph[n]
            if not var.is_trig:
                continue
            combo = angle_combo(graph, var.arg)
            if combo is not None and combo not in angles:
                angles[combo] = _Angle(combo, var.arg, *self._trig_codes(graph, var.arg, combo))
        basis = [angles[c] for c in sorted(angles)]
        polys = {}
        for c in codes:  # every expression's ring holds both the sine and cosine of its angles
            p = graph.analytic[c]
            own = set(p.variables())
            extra = {t for a in basis if {a.sin, a.cos} & own for t in (a.sin, a.cos)}
            polys[c] = p.convert(Ring.get(tuple(sorted(own | extra))))
        return _State(basis, polys, {}, {})

    # -- cost -------------------------------------------------------------------------------------
    def _total(self, state: _State) -> int:
        used: set[str] = set().union(*state.used.values()) if state.used else set()
        trig_calls = sum(1 for ang in state.angles for t in (ang.sin, ang.cos) if t in used)
        sums = sum(1 for ang in state.angles if ang.recipe and (ang.sin in used or ang.cos in used))
        return sum(state.costs.values()) + sums + self.trig_cost * trig_calls

    # -- s² + c² = 1 ------------------------------------------------------------------------------
    def _reduce_with(self, state: _State, angles: list[_Angle], choice: dict[Combo, str],
                     codes: list[str]) -> _State:
        """Reduce ``codes`` modulo s² + c² − 1 for ``angles``, eliminating the square ``choice``
        names."""
        pairs = [(a.sin, a.cos) if choice[a.combo] == "sin" else (a.cos, a.sin) for a in angles]
        reduced = {}
        for c in codes:  # each expression alone: where the budget is spent, the rest stay as they are
            if budget.spent():
                break
            reduced[c] = reduce_squares([state.polys[c]], pairs)[0]
        return state.replace(reduced, choice=choice)

    def _reduce(self, state: _State, angles: list[_Angle]) -> _State:
        """Reduce for ``angles``, choosing for each the square to eliminate (unless fixed)."""
        choice = dict(state.choice)
        for a in angles:
            choice.setdefault(a.combo, "cos" if self.squares == "cos" else "sin")
        codes = state.holding({t for a in angles for t in (a.sin, a.cos)})
        best = self._reduce_with(state, angles, choice, codes)
        if self.squares != "auto":
            return best
        best_cost = self._total(best)
        for a in angles:
            if budget.spent():  # keep the best choice of squares so far
                break
            flipped = dict(best.choice)
            flipped[a.combo] = "cos" if flipped[a.combo] == "sin" else "sin"
            trial = self._reduce_with(state, angles, flipped, codes)
            cost = self._total(trial)
            if cost < best_cost:
                best, best_cost = trial, cost
        return best

    # -- angle sums -------------------------------------------------------------------------------
    def _search(self, graph: CalculatingGraph, state: _State) -> _State:
        current = self._total(state)
        for _ in range(self.max_rounds):
            if budget.spent():  # keep the best angles so far
                break
            best: tuple[int, _State] | None = None
            used = set().union(*state.used.values()) if state.used else set()
            live = [a for a in state.angles if a.sin in used or a.cos in used]
            for _, a, b, sign in self._candidates(state, live)[: self.candidates]:
                if budget.spent():
                    break
                trial = self._move(graph, state, a, b, sign, choose=False)
                if trial is None:
                    continue
                cost = self._total(trial)
                if best is None or cost < best[0]:
                    best = (cost, trial, (a, b, sign))
            if best is None:
                break
            a, b, sign = best[2]
            trial = self._move(graph, state, a, b, sign, choose=True)  # now choose its squares
            cost = self._total(trial)
            if cost >= current:
                break
            current, state = cost, trial
        return state

    @staticmethod
    def _candidates(state: _State, angles: list[_Angle]) -> list[tuple[int, _Angle, _Angle, int]]:
        """Moves worth trying, most promising first: (score, a, b, sign) for replacing b by
        b + sign·a, scored by the pairs of terms that the angle-sum identities would merge:
        m·cos a·cos b with m·sin a·sin b (cos(a ± b)) and m·sin b·cos a with m·cos b·sin a
        (sin(b ± a))."""
        score: dict[tuple[int, int, int], int] = {}
        for code, p in state.polys.items():
            if budget.spent():  # fewer candidates: still valid moves
                break
            names = p.ring.names
            pos = {n: i for i, n in enumerate(names)}
            here = [k for k, a in enumerate(angles) if a.sin in pos and a.cos in pos]
            if len(here) < 2:
                continue
            terms = p.to_dict()
            for mono in terms:
                for x in range(len(here)):
                    a = angles[here[x]]
                    sa, ca = pos[a.sin], pos[a.cos]
                    for y in range(len(here)):
                        if x == y:
                            continue
                        b = angles[here[y]]
                        sb, cb = pos[b.sin], pos[b.cos]
                        if x < y and mono[ca] and mono[cb]:  # cos a cos b ~ sin a sin b
                            m = list(mono)
                            m[ca] -= 1; m[cb] -= 1; m[sa] += 1; m[sb] += 1  # noqa: E702
                            partner = tuple(m)
                            if partner in terms:
                                sign = 1 if terms[partner] * terms[mono] < 0 else -1
                                for key in ((here[x], here[y], sign), (here[y], here[x], sign)):
                                    score[key] = score.get(key, 0) + 1
                        if mono[sb] and mono[ca]:  # sin b cos a ~ cos b sin a
                            m = list(mono)
                            m[sb] -= 1; m[ca] -= 1; m[cb] += 1; m[sa] += 1  # noqa: E702
                            partner = tuple(m)
                            if partner in terms:
                                sign = 1 if terms[partner] * terms[mono] > 0 else -1
                                key = (here[x], here[y], sign)
                                score[key] = score.get(key, 0) + 1
        ranked = sorted(((-v, k) for k, v in score.items()))
        return [(-v, angles[i], angles[j], sign) for v, (i, j, sign) in ranked]

    def _move(self, graph: CalculatingGraph, state: _State, a: _Angle, b: _Angle, sign: int,
              choose: bool) -> _State | None:
        """Replace angle b by φ = b + sign·a, so that b = φ − sign·a. An angle −φ already at
        hand serves for φ, with sin φ = −sin(−φ) and cos φ = cos(−φ) (no new angle, no addition);
        a new angle is made with a positive first coordinate (q2 − q3, not −q2 + q3), its sine
        negated where φ is the other way round. Without ``choose`` the new angle keeps b's choice
        of square (a quick estimate for comparing moves)."""
        combo = _add(b.combo, a.combo, sign)
        if not combo:
            return None
        made = state.made

        def at_hand(c: Combo) -> tuple[_Angle | None, str | None]:
            in_basis = next((x for x in state.angles if x.combo == c), None)
            if in_basis is not None:
                return in_basis, None
            return None, self._find_angle(graph, c) or next((v for v, x in made.items() if x.combo == c), None)

        flip = 1
        in_basis, existing = at_hand(combo)
        if in_basis is None and existing is None:
            other = at_hand(_negated(combo))
            if other != (None, None) or combo[0][1] < 0:
                (in_basis, existing), combo, flip = other, _negated(combo), -1
        if in_basis is not None:  # b is redundant beside an angle already in the basis
            phi = in_basis
            angles = [x for x in state.angles if x is not b]
        else:
            if existing is not None:
                phi = made.get(existing) or _Angle(combo, existing, *self._trig_codes(graph, existing, combo))
            else:
                code = f"ZQ_{combo_name(combo)}"
                phi = _Angle(combo, code, *self._trig_codes(graph, code, combo), recipe=(b.var, sign, a.var, flip))
                made = {**made, code: phi}
            angles = [phi if x is b else x for x in state.angles]
        new = {}
        for code in state.holding({b.sin, b.cos}):
            p = state.polys[code]
            ring = Ring.get(tuple(sorted((set(p.ring.names) - {b.sin, b.cos}) | {phi.sin, phi.cos, a.sin, a.cos})))
            sp, cp, sa, ca = flip * ring.gen(phi.sin), ring.gen(phi.cos), ring.gen(a.sin), ring.gen(a.cos)
            new[code] = p.compose({b.sin: sp * ca - sign * (cp * sa), b.cos: cp * ca + sign * (sp * sa)}, ring)
        choice = {k: v for k, v in state.choice.items() if k != b.combo}
        if in_basis is None:
            choice[phi.combo] = state.choice[b.combo]
        moved = state.replace(new, angles=angles, made=made, choice=choice)
        if not choose:
            return self._reduce_with(moved, [a, phi], choice, moved.holding({a.sin, a.cos, phi.sin, phi.cos}))
        return self._reduce(moved, [a, phi])

    @staticmethod
    def _find_angle(graph: CalculatingGraph, combo: Combo) -> str | None:
        if len(combo) == 1 and combo[0][1] == 1:
            for c in graph.coordinates():
                if graph[c].index == combo[0][0]:
                    return c
        code = f"ZQ_{combo_name(combo)}"
        if code in graph and angle_combo(graph, code) == combo:
            return code
        return None

    @staticmethod
    def _trig_codes(graph: CalculatingGraph, angle: str, combo: Combo) -> tuple[str, str]:
        """The sine and cosine of ``angle``: existing variables if any, else new codes."""
        found = {Func.SIN: None, Func.COS: None}
        if angle in graph:
            for u in graph.users(angle):
                var = graph[u]
                if var.is_trig and var.arg == angle:
                    found[var.func] = u
        if len(combo) == 1 and combo[0][1] == 1:
            default = (f"SQ_{combo[0][0] + 1}", f"CQ_{combo[0][0] + 1}")
        else:
            default = (f"SZ_{combo_name(combo)}", f"CZ_{combo_name(combo)}")
        return found[Func.SIN] or default[0], found[Func.COS] or default[1]

    # -- write back -------------------------------------------------------------------------------
    def _commit(self, graph: CalculatingGraph, state: _State) -> None:
        used = set(n for p in state.polys.values() for n in p.variables())
        for ang in state.angles:
            if not (ang.sin in used or ang.cos in used):
                continue
            self._ensure_angle(graph, ang, state)
            for code, func in ((ang.sin, Func.SIN), (ang.cos, Func.COS)):
                if code in used and code not in graph:
                    graph.add_trig(func, ang.var, code)
        for code, p in state.polys.items():
            graph.set_analytic(code, p)

    def _ensure_angle(self, graph: CalculatingGraph, ang: _Angle, state: _State) -> None:
        if ang.var in graph or ang.recipe is None:
            return
        b, sign, a, outer = ang.recipe
        for dep in (a, b):
            if dep not in graph:
                self._ensure_angle(graph, state.made[dep], state)
        graph.add_formula(ang.var, [Addend(outer, [(b, 1)]), Addend(outer * sign, [(a, 1)])])
