"""Closed kinematic chains and contacts (eqs. (7)-(11)): the closing quantities added to a formed graph.

A closed chain is replaced by its equivalent open chain, cut at the end link m; the frame Q on m
and the frame Q' on the link it closes onto (the base or a link o) coincide when the chain is
closed. A contact closes m on the world: Q' is fixed in the world. A mechanism may have any number
of loops and contacts (:attr:`compiler.mechanism.Mechanism.loops`); each holds 6 reactions (a weld,
``kind`` "6d": R*, M*), 3 ("3d": R*) or 2 ("2d": R*_1, R*_2), and Σ stacks them in that order, so
that B has one column per reaction: loop l's reactions are the columns ``offset_l + 1 ..``.

J is the Jacobian of the closure at any configuration: the velocity of the closing point ρ (origin
of Q) against ρ' (origin of Q'), and the angular velocity of m against o, in Q' components. A joint
in one link's series only moves that link (s_i = +1 on m's side, −1 on o's); a joint both series
share (:func:`compiler.mechanism.shared_joints`) turns ρ and ρ' alike, and moves them apart by
e_i × (ρ − ρ') per unit rate, zero once closed; on a floating base the free-flyer is such a shared
joint of every loop, and a joint of m's side for a contact. The outputs are

* ``B_i_j`` = −J_ji (i = 1..nv, j = 1..total reactions): P = H q̈ + q̇ᵀ C q̇ + h^G + B Σ (eq. (11)),
  where Σ is the reaction that the closing link (or the world) exerts on the end link: force, and
  torque about ρ, in Q' components. B = −Jᵀ because a wrench Σ on the end link does the work JᵀΣ,
  which the driving torques need not supply.

The closed form (:func:`add_closure`, base-frame quantities of :mod:`.closed`) forms B with the
notation below; the recursive forms (:class:`LinkClosures`, link frames of :mod:`.links`) form the
same B, and the form ``tau`` applies Σ as wrenches in its backward recursion
(:func:`reaction_wrenches`). With one loop, codes are as follows; with several, each loop's codes
carry its number after the letters (``Cq2_1_3``, ``dE3_2``).

* ``dE`` = Q_m·p: from the CoM of m to the closing point ρ; ``dO`` likewise for ρ'.
* ``rQ_i`` = joint_i − ρ: from the closing point to joint i, the r_mi of eqs. (7)-(8); for a joint
  on o's side it is measured from ρ' (the point of o that meets ρ).
* ``vQ_i``: the velocity of the closing point per unit q̇_i, rQ_i × e_i (= −e_i × r_mi) for a
  revolute joint and e_i for a prismatic one. Its angular velocity per unit q̇_i is e_i (revolute)
  or 0 (prismatic). ``dQ`` = ρ − ρ' and ``vS_i`` = e_i × dQ for a shared revolute joint.
* ``Cq_j_k`` = Q'_j · (i, j, k)_k: the matrix C of eq. (8), rows the axes Q'_j in the base frame.

For one loop of kind "6d" (the paper's case) the closed form also gives the matrices of eq. (8):
``A_j_k`` = J_(S_k) linear, ``At_j_k`` (Ã) = J_(S_k) angular (j = 1..3, k = 1..6), and
``Bu_j_i`` (B of eq. (8)) = −J_(u_i) linear, ``Bt_j_i`` (B̃) = −J_(u_i) angular (i = 1..n−6), where
the supplementary set S is the last six joints of the loop (in the order of the equivalent open
chain from o to m) and the basic set u every other joint, so that relation (9) holds as printed,

    [A; Ã] ΔS = [B; B̃] Δu + [C; 0] Δρ + [0; C] Δσ,

with Δρ = ρ' − ρ and Δσ the small rotation (base frame) that carries the axes Q onto Q'. In the
paper's terms A_jk = −(e_k × r_mk)·Q'_j, Ã_jk = e_k·Q'_j as eq. (8) prints them, while
B_ji = (e_i × r_mi)·Q'_j and B̃_ji = −e_i·Q'_j carry the minus sign of the right-hand side of
eq. (7), which the printed eq. (8) lacks. With several loops, each has its own S, and they need
not be disjoint: the matrices are not formed (B holds every Jacobian).

Every entry is a formula of the graph's own quantities; no computer algebra.
"""

from __future__ import annotations

from typing import Iterable

from .vectors import CROSS, Term, Terms, Vec, cross, dot, formula, matvec, plus, terms_of
from ..graph import CalculatingGraph, Func
from ..mechanism import (BASE, LoopClosure, Mechanism, loop_chain, moves_base,
                         shared_joints)

SUPPLEMENTARY = 6
"""The size of the supplementary set S: closing a chain removes six degrees of freedom."""


def loop_sets(mech: Mechanism, loop: LoopClosure) -> tuple[list[int], list[int]]:
    """(u, S): the basic and the supplementary joints (0-based), S in the order of the
    equivalent open chain (its last six joints), u every other joint in joint order."""
    chain = [j for j, _ in loop_chain(mech, loop)]
    supplementary = chain[-SUPPLEMENTARY:]
    basic = [j for j in range(mech.n) if j not in supplementary]
    return basic, supplementary


def has_eq8(mech: Mechanism) -> bool:
    """Whether the closed form gives the matrices of eq. (8): one loop (no contact) of kind 6d."""
    return len(mech.loops) == 1 and mech.loops[0].kind == "6d" and not mech.loops[0].contact


def tag(mech: Mechanism, l: int) -> str:
    """What loop l's codes carry after their letters: nothing for a mechanism with one closure."""
    return "" if len(mech.loops) == 1 else str(l + 1)


def closure_meta(graph: CalculatingGraph, mech: Mechanism) -> None:
    """``meta["reactions"]`` (the length of Σ, B's columns) and ``meta["closures"]``: each loop's
    and contact's name, kind, links and columns of B."""
    names = mech.closure_names()
    link = lambda i: "base" if i == BASE else ("world" if i < 0 else mech.joints[i].name)  # noqa: E731
    graph.meta["reactions"] = mech.reactions
    graph.meta["closures"] = [
        {"name": name, "kind": lp.kind, "end": link(lp.end), "closes_on": link(lp.other),
         "columns": [o + 1, o + lp.reactions]}
        for name, lp, o in zip(names, mech.loops, mech.reaction_offsets())]


def reaction_rows(loop: LoopClosure) -> list[tuple[bool, int]]:
    """The rows of J that Σ of ``loop`` holds, in order: (angular, axis 0..2) for R*_1.. then M*_1.."""
    return [(r >= 3, r % 3) for r in range(loop.reactions)]


class _Closer:
    """Adds the closing quantities of one loop to the starting graph formed by closed.py."""

    def __init__(self, graph: CalculatingGraph, mech: Mechanism, l: int):
        self.g, self.m, self.loop = graph, mech, mech.loops[l]
        self.t = tag(mech, l)
        self.offset = mech.reaction_offsets()[l]

    def formula(self, code: str, terms: Iterable[Term]) -> str:
        return formula(self.g, code, terms)

    def params(self) -> None:
        lp, t = self.loop, self.t
        for k in range(3):
            self.g.add_parameter(f"lpE{t}_{k + 1}", lp.point[k])
            self.g.add_parameter(f"lpO{t}_{k + 1}", lp.other_point[k])
            for l in range(3):
                self.g.add_parameter(f"laO{t}_{k + 1}_{l + 1}", lp.other_axes[k][l])

    def closing_points(self) -> None:
        """dE = Q_m·p and, when o is a link, dO = Q_o·p'."""
        m, o, t = self.loop.end + 1, self.loop.other + 1, self.t
        for k in (1, 2, 3):
            self.formula(f"dE{t}_{k}", [(1, [f"Q_{m}_{k}_{l}", f"lpE{t}_{l}"]) for l in (1, 2, 3)])
            if self.loop.other >= 0:
                self.formula(f"dO{t}_{k}", [(1, [f"Q_{o}_{k}_{l}", f"lpO{t}_{l}"]) for l in (1, 2, 3)])

    def axes(self) -> None:
        """Cq_j_k, the matrix C of eq. (8): Q'_j = Q_o · (row j of the on_axes)."""
        o, t = self.loop.other + 1, self.t
        for j in (1, 2, 3):
            for k in (1, 2, 3):
                if self.loop.other < 0:
                    terms: list[Term] = [(1, [f"laO{t}_{j}_{k}"])]
                else:
                    terms = [(1, [f"Q_{o}_{k}_{l}", f"laO{t}_{j}_{l}"]) for l in (1, 2, 3)]
                self.formula(f"Cq{t}_{j}_{k}", terms)

    def velocities(self, chain: list[tuple[int, int]]) -> None:
        """rQ_i = r_(side link),i − d and vQ_i = rQ_i × e_i for each revolute joint of the loop,
        and vS_i = e_i × dQ for each revolute joint that both sides share."""
        t = self.t
        for j0, side in chain:
            if not self.m.joints[j0].revolute:
                continue
            i = j0 + 1
            link, d = (self.loop.end + 1, f"dE{t}") if side > 0 else (self.loop.other + 1, f"dO{t}")
            for k in (1, 2, 3):
                self.formula(f"rQ{t}_{i}_{k}", [(1, [f"r_{link}_{i}_{k}"]), (-1, [f"{d}_{k}"])])
            r = [f"rQ{t}_{i}_{k}" for k in (1, 2, 3)]
            e = [f"e_{i}_{k}" for k in (1, 2, 3)]
            for c, (y, z) in enumerate(CROSS, start=1):
                self.formula(f"vQ{t}_{i}_{c}", [(1, [r[y], e[z]]), (-1, [r[z], e[y]])])
        shared = [j for j in shared_joints(self.m, self.loop) if self.m.joints[j].revolute]
        if not shared:
            return
        top = shared_joints(self.m, self.loop)[-1] + 1  # ρ − ρ' = (joint − ρ') − (joint − ρ)
        m, o = self.loop.end + 1, self.loop.other + 1
        dq = [self.formula(f"dQ{t}_{k}", [(1, [f"r_{o}_{top}_{k}"]), (-1, [f"dO{t}_{k}"]),
                                          (-1, [f"r_{m}_{top}_{k}"]), (1, [f"dE{t}_{k}"])]) for k in (1, 2, 3)]
        for j0 in shared:
            e = [f"e_{j0 + 1}_{k}" for k in (1, 2, 3)]
            for c, (y, z) in enumerate(CROSS, start=1):
                self.formula(f"vS{t}_{j0 + 1}_{c}", [(1, [e[y], dq[z]]), (-1, [e[z], dq[y]])])

    def outputs(self, chain: list[tuple[int, int]]) -> list[str]:
        """B_i_j (eq. (11)) for this loop's columns, and for one 6d loop the matrices of eq. (8)
        as copies of its entries."""
        t = self.t
        side = dict(chain)
        shared = set(shared_joints(self.m, self.loop))
        outs: list[str] = []
        for i in range(1, self.m.n + 1):
            s = side.get(i - 1, 0)
            revolute = self.m.joints[i - 1].revolute
            v = [f"vQ{t}_{i}_{k}" if revolute else f"e_{i}_{k}" for k in (1, 2, 3)]
            for col, (angular, j0) in enumerate(reaction_rows(self.loop), start=self.offset + 1):
                j = j0 + 1
                if s and not angular:
                    terms = [(-s, [f"Cq{t}_{j}_{k}", v[k - 1]]) for k in (1, 2, 3)]
                elif s and revolute:
                    terms = [(-s, [f"Cq{t}_{j}_{k}", f"e_{i}_{k}"]) for k in (1, 2, 3)]
                elif i - 1 in shared and revolute and not angular:
                    terms = [(-1, [f"Cq{t}_{j}_{k}", f"vS{t}_{i}_{k}"]) for k in (1, 2, 3)]
                else:
                    terms = []
                outs.append(self.formula(f"B_{i}_{col}", terms))
        if not has_eq8(self.m):
            return outs
        outs += [f"Cq_{j}_{k}" for j in (1, 2, 3) for k in (1, 2, 3)]
        basic, supplementary = loop_sets(self.m, self.loop)
        for name, joints, sign, offset in (("A", supplementary, -1, 0), ("At", supplementary, -1, 3),
                                           ("Bu", basic, 1, 0), ("Bt", basic, 1, 3)):
            for j in (1, 2, 3):
                for k, joint in enumerate(joints, start=1):
                    outs.append(self.formula(f"{name}_{j}_{k}", [(sign, [f"B_{joint + 1}_{j + offset}"])]))
        return outs

    def run(self) -> list[str]:
        chain = loop_chain(self.m, self.loop)
        self.params()
        self.closing_points()
        self.axes()
        self.velocities(chain)
        if has_eq8(self.m):
            basic, supplementary = loop_sets(self.m, self.loop)
            self.g.meta.update(loop={
                "end": self.m.joints[self.loop.end].name,
                "closes_on": "base" if self.loop.other == BASE else self.m.joints[self.loop.other].name,
                "chain": [j + 1 for j, _ in chain],
                "supplementary": [j + 1 for j in supplementary],
                "basic": [j + 1 for j in basic],
            })
        return self.outputs(chain)


def add_closure(graph: CalculatingGraph, mech: Mechanism) -> None:
    """Add B (eq. (11)), stacked over the mechanism's loops and contacts, and for one 6d loop the
    matrices A, Ã, B, B̃, C of eq. (8), to ``graph``, the starting graph that
    :func:`compiler.forms.closed.form_closed` formed for its open chain (fixed base)."""
    outs: list[str] = []
    for l in range(len(mech.loops)):
        outs += _Closer(graph, mech, l).run()
    if not has_eq8(mech):  # B row by row, as one loop gives it
        width = mech.reactions
        outs = sorted(outs, key=lambda c: tuple(int(x) for x in c.split("_")[1:]))
        assert len(outs) == mech.n * width
    graph.outputs = list(graph.outputs) + outs
    closure_meta(graph, mech)
    graph.relevel()


# -------------------------------------------------------------------------------- link frames

class LinkClosures:
    """The loops and contacts over a :class:`~.links.LinkFrames` graph: B in link frames
    (:meth:`outputs`) and Σ as wrenches for the backward recursion of Newton-Euler
    (:meth:`wrenches`). For loop l (tag t, :func:`tag`) and a link k (0: the base):

    * ``QA{t}_k_j_c``: component c of the axis Q'_j in link k's frame, carried from o's frame (the
      ``on_axes`` rows, ``laO``; the base frame's for the base and a fixed base's world, and
      ``QA{t}_0`` = Rbᵀ times the world's rows for a contact of a floating base) along the
      chain: up o's series to the deepest link both sides share (the base, if none), then down
      m's series;
    * ``QP{t}_k_c`` = ρ − O_k in frame k, from m up its series to that link (``QO`` for ρ' and o's
      series): the points are given from each link's CoM (from the base origin, for the base),
      and P_parent = R_k P_k + d_k;
    * ``QD{t}_c`` = ρ − ρ' there, and ``QW{t}_k_j_c`` = (ρ − ρ') × Q'_j in the frames of the
      shared series up to the base, when a shared joint or a floating base needs them;
    * ``QV{t}_k_c`` = e_k × (ρ − O_k) (or ρ' − O_k) for a revolute joint of the chain.

    B_(v(k))_(offset + j) is −s_k Q'_j·QV_k (linear rows; Q'_j·e_k for a prismatic joint) and
    −s_k Q'_j·e_k (angular rows, revolute joints) for a joint of the chain, −e_k·QW_k_j (linear
    rows) for a shared revolute joint, and on the free-flyer's rows (its linear velocity, then
    its angular velocity, base frame): −Q'_j and −(ρ − O_0) × Q'_j, −Q'_j for a contact, and
    0 and −QW_0_j for a loop (whose two sides the base moves alike)."""

    def __init__(self, lf):
        self.lf = lf
        self.m: Mechanism = lf.m
        self.axes: list[dict[int, list[Vec]]] = []
        """Per loop: link (BASE for the base) → the three axes Q'_j in its frame."""
        self.ends: list[dict[int, Vec]] = []
        """Per loop: link of m's series (and the shared link at its top) → ρ − O_k, in its frame."""
        self.others: list[dict[int, Vec]] = []
        """Per loop: likewise for ρ' and o's series (empty when Q' does not move)."""
        self.moments: list[dict[int, list[Vec]]] = []
        """Per loop: link of the shared series (and the base) → (ρ − ρ') × Q'_j, in its frame."""
        self.top: list[int] = []
        """Per loop: the deepest link both sides share, or BASE."""
        self.given: list[list[Vec]] = []
        """Per loop: Q'’s axes as given (``laO``), in o's frame (the world's for a contact)."""
        for l in range(len(self.m.loops)):
            self._loop(l)

    @staticmethod
    def number(k: int) -> int:
        return 0 if k == BASE else k + 1

    def _loop(self, l: int) -> None:
        lf, m, loop, t = self.lf, self.m, self.m.loops[l], tag(self.m, l)
        shared = shared_joints(m, loop)
        top = shared[-1] if shared else BASE
        # the axes: where they are given, then along the chain
        rows = lf.params.matrix(f"laO{t}", loop.other_axes)
        self.given.append(rows)
        frame = loop.other if loop.other >= 0 else BASE
        if loop.contact and lf.floating:  # world components -> base frame: Rbᵀ a
            R = lf.base.R
            rows = [lf.vector(f"QA{t}_0_{j + 1}", [[(1, [R[c][k], rows[j][c]]) for c in range(3)] for k in range(3)])
                    for j in range(3)]
        axes: dict[int, list[Vec]] = {frame: rows}
        chain = loop_chain(m, loop)
        for j, side in chain:  # o's series upwards, then m's downwards
            if side < 0:
                up = lf.parent[j]
                axes[up] = [lf.vector(f"QA{t}_{self.number(up)}_{a + 1}", lf.up(j, axes[j][a])) for a in range(3)]
            else:
                axes[j] = [lf.vector(f"QA{t}_{j + 1}_{a + 1}", lf.down(j, axes[lf.parent[j]][a])) for a in range(3)]
        moving_other = loop.other >= 0 or (loop.other == BASE and lf.floating)
        ends = self._carry(f"lpE{t}", loop.point, loop.end, top, f"QP{t}")
        others = self._carry(f"lpO{t}", loop.other_point, loop.other, top, f"QO{t}") if moving_other else {}
        moments: dict[int, list[Vec]] = {}
        if moving_other and (lf.floating or any(lf.rev[j] for j in shared)):
            gap = lf.vector(f"QD{t}", plus(terms_of(ends[top]), terms_of(others[top], -1)))
            moments[top] = [lf.vector(f"QW{t}_{self.number(top)}_{j + 1}", cross(gap, axes[top][j]))
                            for j in range(3)]
            for k in reversed(shared):
                up = lf.parent[k]
                moments[up] = [lf.vector(f"QW{t}_{self.number(up)}_{j + 1}", lf.up(k, moments[k][j]))
                               for j in range(3)]
        self.top.append(top)
        self.axes.append(axes)
        self.ends.append(ends)
        self.others.append(others)
        self.moments.append(moments)

    def _carry(self, code: str, point, link: int, top: int, prefix: str) -> dict[int, Vec]:
        """A closing point (``code``, from ``link``'s CoM or the base origin) from ``link``'s
        frame up to ``top``'s: P − O_k in each frame k on the way."""
        lf = self.lf
        p = terms_of(lf.params.vector(code, point))
        out = {link: lf.vector(f"{prefix}_{self.number(link)}", p if link == BASE else plus(p, terms_of(lf.rl[link], -1)))}
        at = link
        while at != top:
            up = lf.parent[at]
            out[up] = lf.vector(f"{prefix}_{self.number(up)}", plus(lf.up(at, out[at]), terms_of(lf.d[at])))
            at = up
        return out

    def _vector(self, code: str, comps: list[Terms]) -> Vec:
        """``code_1..3`` (:meth:`LinkFrames.vector`), formed once however often it is asked for."""
        if any(f"{code}_{k}" in self.lf.g for k in (1, 2, 3)):
            return [f"{code}_{k}" if f"{code}_{k}" in self.lf.g else None for k in (1, 2, 3)]
        return self.lf.vector(code, comps)

    def columns(self, l: int, rows: list[tuple[bool, int]] | None = None) -> dict[int, list[Terms]]:
        """Loop l's entries of B: v index (0-based) → the terms of each of its reactions' columns
        (``rows``: (angular, axis) of J's rows, by default those of the loop's kind)."""
        lf, loop, t = self.lf, self.m.loops[l], tag(self.m, l)
        rows = reaction_rows(loop) if rows is None else rows
        axes = self.axes[l]
        out: dict[int, list[Terms]] = {}
        for j, side in loop_chain(self.m, loop):
            e = lf.el[j]
            c = axes[j]
            if lf.rev[j]:
                P = (self.ends if side > 0 else self.others)[l][j]
                v = self._vector(f"QV{t}_{j + 1}", cross(e, P))
                out[lf.v_index(j)] = [dot(c[a], e, -side) if angular else dot(c[a], v, -side) for angular, a in rows]
            else:
                out[lf.v_index(j)] = [[] if angular else dot(c[a], e, -side) for angular, a in rows]
        W = self.moments[l]
        for j in shared_joints(self.m, loop):
            if lf.rev[j]:
                out[lf.v_index(j)] = [[] if angular else dot(lf.el[j], W[j][a], -1) for angular, a in rows]
        if lf.floating:
            c = axes[BASE] if BASE in axes else None
            for r in range(3):  # the free-flyer's linear velocity, then angular, along base axis r
                if moves_base(self.m, loop):
                    arm = [self._vector(f"QX{t}_{a + 1}", cross(self.ends[l][BASE], c[a]))[r] for a in range(3)]
                    out[r] = [[] if angular else [(-1, [c[a][r]])] for angular, a in rows]
                    out[3 + r] = [[(-1, [c[a][r]])] if angular else [(-1, [arm[a]])] if arm[a] else []
                                  for angular, a in rows]
                elif BASE in W:
                    out[3 + r] = [[] if angular else [(-1, [W[BASE][a][r]])] for angular, a in rows]
        return out

    def _terms(self) -> dict[tuple[int, int], Terms]:
        """B's entries that are not 0 by construction: (v index, column) → terms (0-based)."""
        out: dict[tuple[int, int], Terms] = {}
        for l, offset in enumerate(self.m.reaction_offsets()):
            for row, cols in self.columns(l).items():
                for j, terms in enumerate(cols):
                    kept = [x for x in terms if all(f is not None for f in x[1])]
                    if kept:
                        out[row, offset + j] = kept
        return out

    def outputs(self) -> list[str]:
        """``B_i_j``, row by row over v (nv rows) and Σ (its total columns)."""
        entries = self._terms()
        return [self.lf.formula(f"B_{i + 1}_{j + 1}", entries.get((i, j), []))
                for i in range(self.m.nv) for j in range(self.m.reactions)]

    def entries(self) -> dict[tuple[int, int], str]:
        """B's entries that are not 0 by construction as formulas ``B_i_j``: (v index, column) →
        code (0-based), for a form that computes with B rather than giving it."""
        return {(i, j): self.lf.formula(f"B_{i + 1}_{j + 1}", t) for (i, j), t in sorted(self._terms().items())}

    def bias(self, motion, gravity: bool = False) -> list[str]:
        """J̇q̇ of every reaction (codes ``Cb_j``, j = 1..total), the time derivative of J along
        q̇ applied to q̇, for the acceleration constraint J q̈ + J̇q̇ = 0 of the constrained
        dynamics. ``motion`` is the forward recursion of Newton-Euler over the same link frames
        at q̈ = 0 and without gravity (:class:`~.tau.Rnea`: ω, α, the origins' classical
        accelerations a and U = [ω]ײ + [α]× of each link, and of a floating base).

        With x = J q̇ over all six rows (the velocity of ρ against ρ' and of m's rotation against
        o's, Q' components), the accelerations of the closing points at q̈ = 0, a_ρ = a_m + U_m
        (ρ − O_m) in m's frame (``Qa``) and likewise a_ρ' in o's (``Qb``), and ω_o in Q'
        components (``Qw``): J̇q̇ = Q'·(a_ρ − a_ρ') − ω_o × x for the linear rows and
        Q'·(α_m − α_o) − ω_o × x_angular for the angular ones (Q' turns with o). For a
        velocity that keeps the closure (x = 0 in the rows of its kind, and for a planar 2d loop
        in all three linear rows) the last term vanishes.

        With ``gravity`` the recursion's accelerations hold −g (the base accelerating at −g, as
        Newton-Euler takes it): the same uniform field on both sides of a loop, whose Q'·a_ρ −
        Q'·a_ρ' it leaves as it is, and where Q' is fixed in the world it is taken back, + Q'·g."""
        lf, out = self.lf, []
        qd = ([*lf.base.v, *lf.base.w] if lf.floating else []) + list(lf.qd)

        def frame(link: int) -> tuple[Vec, Vec, Vec, list]:
            if link == BASE:
                return motion.base_w, motion.base_dw, motion.base_a, motion.base_U
            return motion.w[link], motion.dw[link], motion.a[link], motion.U[link]

        for l, loop in enumerate(self.m.loops):
            t = tag(self.m, l)
            axes = self.axes[l]
            _, dw_m, a_m, U_m = frame(loop.end)
            acc = self._vector(f"Qa{t}", plus(terms_of(a_m), matvec(U_m, self.ends[l][loop.end])))
            lin = [dot(axes[loop.end][j], acc) for j in range(3)]
            ang = [dot(axes[loop.end][j], dw_m) for j in range(3)]
            if self.others[l]:
                w_o, dw_o, a_o, U_o = frame(loop.other)
                acc_o = self._vector(f"Qb{t}", plus(terms_of(a_o), matvec(U_o, self.others[l][loop.other])))
                lin = [lin[j] + dot(axes[loop.other][j], acc_o, -1) for j in range(3)]
                ang = [ang[j] + dot(axes[loop.other][j], dw_o, -1) for j in range(3)]
                W = self._vector(f"Qw{t}", [dot(axes[loop.other][j], w_o) for j in range(3)])
                every = [(angular, a) for angular in (False, True) for a in range(3)]
                x: list[Terms] = [[] for _ in every]
                for v, cols in self.columns(l, every).items():
                    for r, terms in enumerate(cols):
                        x[r] += [(-c, [qd[v], *f]) for c, f in terms if all(f)]
                x_lin, x_ang = self._vector(f"Qx{t}", x[:3]), self._vector(f"Qr{t}", x[3:])
                lin = plus(lin, cross(W, x_lin, -1))
                ang = plus(ang, cross(W, x_ang, -1))
            elif gravity:
                lin = [lin[j] + dot(self.given[l][j], lf.gravity) for j in range(3)]
            at = self.m.reaction_offsets()[l]
            for r, (angular, a) in enumerate(reaction_rows(loop)):
                out.append(lf.formula(f"Cb_{at + r + 1}", (ang if angular else lin)[a]))
        return out

    def wrenches(self) -> dict[int, tuple[list, list]]:
        """For the form ``tau`` (:mod:`.tau`): the reactions Σ (inputs ``sigma_1..``: each loop's R*
        then M*, in Q' components, M* about the closing point) as external wrenches in link
        frames, for the backward recursion of the Newton-Euler algorithm: −Σ on the end link m (it
        is what the closing link exerts there, which the drives need not supply) and +Σ on the
        link o it closes onto (on the base of a floating mechanism too; the world, and a fixed
        base, take it). Returned as {link: (force terms, moment terms about its frame's origin)},
        BASE for a floating base.

        Σ is carried from the frame its axes are given in to m's frame along the loop's joints
        (:func:`compiler.mechanism.loop_chain`): up from o to the links both sides share, then
        down to m; codes ``ZF``/``ZM`` there and ``ZF_i``/``ZM_i`` in frame i on the way."""
        lf, g = self.lf, self.lf.g
        out: dict[int, tuple[list, list]] = {}

        def act(link: int, force: list, moment: list) -> None:
            if link in out:  # a link in several loops takes every wrench
                force, moment = plus(out[link][0], force), plus(out[link][1], moment)
            out[link] = (force, moment)

        for l, (loop, offset) in enumerate(zip(self.m.loops, self.m.reaction_offsets())):
            t = tag(self.m, l)
            sigma: list[str | None] = [None] * 6
            for r, (angular, a) in enumerate(reaction_rows(loop)):
                code = f"sigma_{offset + r + 1}"
                g.add_input(code, Func.REACTION, offset + r)
                sigma[3 * angular + a] = code
            frame = loop.other if loop.other >= 0 else BASE
            axes = self.axes[l][frame]
            axes_t = [[axes[a][k] for a in range(3)] for k in range(3)]  # Q' components -> the frame's
            F = lf.vector(f"ZF{t}", matvec(axes_t, sigma[:3]))
            M = lf.vector(f"ZM{t}", matvec(axes_t, sigma[3:]))
            if frame in self.others[l]:
                act(frame, terms_of(F), plus(terms_of(M), cross(self.others[l][frame], F)))
            for j, side in loop_chain(self.m, loop):
                step = lf.up if side < 0 else lf.down
                F, M = lf.vector(f"ZF{t}_{j + 1}", step(j, F)), lf.vector(f"ZM{t}_{j + 1}", step(j, M))
            arm = self.ends[l][loop.end]
            act(loop.end, terms_of(F, -1), plus(terms_of(M, -1), cross(arm, F, -1)))
        return out
