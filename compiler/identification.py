"""Base parameters: the identifiable combinations of the standard inertial parameters, two ways.

τ = Y(q, q̇, q̈) θ with θ the 10n standard parameters (:mod:`compiler.forms.regressor`). Some
columns of Y are 0 and others are linear combinations of the rest, so only b combinations
θ_b = K θ can be identified: Y = Y_b K with Y_b = Y[:, columns], and then τ = Y_b θ_b. Each base
parameter belongs to one standard parameter (its column) and is that parameter plus a combination
of the parameters it regroups.

**Grouping rules** (:func:`grouping_rules`; SYMORO's, Gautier & Khalil 1990, Khalil & Dombre ch.
12), worked in the link frames with each joint's axis e, from the leaves to the base:

* a revolute joint cannot excite what is invariant under a rotation about its axis: link j's mass
  m, a first moment μ·e along the axis and an inertia λ(1 − e eᵀ). These move to the parent as a
  body fixed to it (turned by the joint's constant rotation A0, shifted from O_j to O_p by the
  parallel-axis theorem). μ and λ are chosen to clear one standard parameter each: h_k with k the
  axis' largest component, and I_vv with v the axis before k (e = z clears m, mz, Iyy, as SYMORO's
  M, MZ, YY; e = x clears m, mx, Izz; e = y clears m, my, Ixx);
* a prismatic joint does not turn its link: the link's whole rotational inertia I_O moves to the
  parent (A0 I A0ᵀ; a body without mass and first moment is the same about any point); when the
  link turns about the joint's axis alone (every revolute joint up to the base parallel to it, as
  in a SCARA), its first moment h moves too, to the place of O_j at q = 0;
* near the base, the motion is restricted: a link whose revolute joints up to the base are all
  parallel to one direction u turns about u alone, so of its inertia only uᵀ I u acts, and of its
  first moment only the part across u, and that only when its origin can move across u (a joint
  axis on its path off the line through its origin, or a prismatic joint across u) or gravity has
  a component across u; a link with no revolute joint on its path never turns, so only its mass
  acts.

The rules use exact rational geometry, so the combinations are exact rationals.

**Numerically** (:func:`numerical_base`): Y is evaluated *exactly* at random rational states (each
revolute angle a rational point of the unit circle, sin q = 2t/(1+t²), cos q = (1−t²)/(1+t²)) and
stacked into W. The QR decomposition with column pivoting of W (with columns scaled to unit norm)
chooses the independent columns; the exact rank of W is b, and the reduced row echelon form of W
with those columns first gives K exactly (W = W_b K). The rank of the sample must already be
reached by its first two thirds, or the sample is too small and the error says so
(:class:`SampleTooSmall`).

:func:`combinations_on` gives K for any choice of independent columns, so the two methods can be
compared exactly: the same b, and the rules' columns with the rules' combinations.
"""

from __future__ import annotations

import random
from fractions import Fraction
from typing import Sequence

import attrs
import flint
import numpy as np

from .errors import InputError
from .graph import CalculatingGraph, Func, VarType
from .mechanism import BASE, FREE_FLYER_NQ, FREE_FLYER_NV, Mechanism, is_symbolic
from .numbers import format_exact
from .standard import regressor_size, standard_names

Row = dict[int, Fraction]
"""A linear combination of the standard parameters: column → coefficient."""

_I = {(0, 0): 4, (0, 1): 5, (1, 1): 6, (0, 2): 7, (1, 2): 8, (2, 2): 9}
"""The offset of I_kl in a link's block of ten (Pinocchio's order)."""
_KINDS = ("m", "mx", "my", "mz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")
TOLERANCE = 1e-9
"""Geometric predicates (parallel axes, a point on a line) hold within this, relative to 1."""


def _ix(k: int, l: int) -> int:
    return _I[(min(k, l), max(k, l))]


class SampleTooSmall(InputError):
    """The random states do not reach the rank of the regressor."""


@attrs.frozen
class BaseParameters:
    """b base parameters: ``columns`` (indices into ``standard``) and each one's combination of
    the standard parameters, θ_b[k] = Σ_j combinations[k][j] θ_j."""

    standard: tuple[str, ...]
    columns: tuple[int, ...]
    combinations: tuple[Row, ...]
    method: str
    notes: tuple[str, ...] = ()

    @property
    def count(self) -> int:
        return len(self.columns)

    def names(self) -> list[str]:
        """``IzzR_1`` for a base parameter that regroups others (SYMORO's ZZR1), ``Izz_1`` for
        one that is its standard parameter alone."""
        out = []
        for col, row in zip(self.columns, self.combinations):
            kind, link = self.standard[col].rsplit("_", 1)
            out.append(f"{kind}R_{link}" if set(row) != {col} else self.standard[col])
        return out

    def zero_columns(self) -> list[str]:
        """The standard parameters that no base parameter holds: their columns of Y are 0
        (Y = Y_b K)."""
        held = {j for row in self.combinations for j in row}
        return [name for j, name in enumerate(self.standard) if j not in held]

    def matrix(self) -> np.ndarray:
        """K as a float array (b × 10n)."""
        K = np.zeros((self.count, len(self.standard)))
        for k, row in enumerate(self.combinations):
            for j, c in row.items():
                K[k, j] = float(c)
        return K

    def values(self, theta: Sequence[Fraction]) -> list[Fraction]:
        """θ_b = K θ, exactly."""
        return [sum((c * Fraction(theta[j]) for j, c in row.items()), Fraction(0)) for row in self.combinations]

    def describe(self, k: int) -> str:
        """Base parameter k as ``name = θ_c + coef·θ_j + ...`` (its own parameter first); each
        coefficient exact (:func:`shown`) unless it would take more than 16 characters, then to 12
        significant digits."""
        col, row = self.columns[k], self.combinations[k]
        terms = []
        for j in sorted(row, key=lambda j: (j != col, j)):
            c = row[j]
            mag = "" if abs(c) == 1 else f"{shown(abs(c))}·"
            sign = "-" if c < 0 else "+"
            terms.append((sign, f"{mag}{self.standard[j]}"))
        text = ("-" if terms[0][0] == "-" else "") + terms[0][1]
        text += "".join(f" {s} {t}" for s, t in terms[1:])
        return f"{self.names()[k]} = {text}"

    def same_as(self, other: "BaseParameters") -> bool:
        """The same columns and exactly the same combinations."""
        return (self.columns == other.columns and
                all({j: c for j, c in a.items() if c} == {j: c for j, c in b.items() if c}
                    for a, b in zip(self.combinations, other.combinations)))


# ------------------------------------------------------------------------------------------------
# grouping rules

def shown(x: Fraction) -> str:
    """A coefficient as text: exact (a terminating decimal, or p/q) when that is short, else to 12
    significant digits (a rotation that URDF gives in floating point makes long rationals)."""
    text = format_exact(x)
    return text if len(text) <= 16 else f"{float(x):.12g}"


def _vec(v: Sequence[object]) -> list[Fraction]:
    return [Fraction(x) for x in v]  # type: ignore[arg-type]


def _mat(m: Sequence[Sequence[object]]) -> list[list[Fraction]]:
    return [[Fraction(x) for x in row] for row in m]  # type: ignore[arg-type]


def _mv(A: Sequence[Sequence[Fraction]], v: Sequence[Fraction]) -> list[Fraction]:
    return [sum((A[k][l] * v[l] for l in range(3)), Fraction(0)) for k in range(3)]


def _mtv(A: Sequence[Sequence[Fraction]], v: Sequence[Fraction]) -> list[Fraction]:
    return [sum((A[l][k] * v[l] for l in range(3)), Fraction(0)) for k in range(3)]


def _mm(A: Sequence[Sequence[Fraction]], B: Sequence[Sequence[Fraction]]) -> list[list[Fraction]]:
    return [[sum((A[k][m] * B[m][l] for m in range(3)), Fraction(0)) for l in range(3)] for k in range(3)]


def _cross(a: Sequence[Fraction], b: Sequence[Fraction]) -> list[Fraction]:
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def _small(v: Sequence[Fraction]) -> bool:
    return sum(float(x) ** 2 for x in v) <= TOLERANCE ** 2


def _dominant(v: Sequence[Fraction]) -> int:
    return max(range(3), key=lambda k: (abs(v[k]), -k))


def _add(target: Row, row: Row, coef: Fraction | int = 1) -> None:
    if coef == 0:
        return
    for j, c in row.items():
        s = target.get(j, Fraction(0)) + coef * c
        if s:
            target[j] = s
        else:
            target.pop(j, None)


def _scaled(row: Row, coef: Fraction) -> Row:
    return {j: coef * c for j, c in row.items() if coef * c}


def _combo(*parts: tuple[Fraction | int, Row]) -> Row:
    out: Row = {}
    for coef, row in parts:
        _add(out, row, coef)
    return out


class _Geometry:
    """The mechanism at q = 0, exactly: each joint's axis e and constant rotation A0 in the link
    frames, the offset d0 = O_j − O_p (parent's frame), and in the base frame the orientation Q_j
    and origin P_j of each link frame."""

    def __init__(self, mech: Mechanism):
        where = mech.source or mech.name
        for jt in mech.joints:
            if is_symbolic((jt.to_joint, jt.from_parent)):
                raise InputError(f"joint '{jt.name}': base parameters need numeric lengths, not "
                                 "symbols", file=where)
        if is_symbolic(mech.gravity):
            raise InputError("base parameters need numeric gravity, not symbols", file=where)
        self.mech = mech
        self.gravity = _vec(mech.gravity)
        self.e = [_vec(jt.axis) for jt in mech.joints]
        self.A0 = [_mat(jt.rotation) for jt in mech.joints]
        self.d0: list[list[Fraction]] = []
        self.Q: list[list[list[Fraction]]] = []
        self.P: list[list[Fraction]] = []
        for j, jt in enumerate(mech.joints):
            p = jt.parent
            d = _vec(jt.from_parent)
            if p != BASE:
                d = [a - b for a, b in zip(d, _vec(mech.joints[p].to_joint))]
            self.d0.append(d)
            Qp = self.Q[p] if p != BASE else _mat(((1, 0, 0), (0, 1, 0), (0, 0, 1)))
            Pp = self.P[p] if p != BASE else [Fraction(0)] * 3
            self.Q.append(_mm(Qp, self.A0[j]))
            self.P.append([a + b for a, b in zip(Pp, _mv(Qp, d))])

    def block(self, j: int) -> int:
        """The first of link j's ten parameters (BASE: a floating base's body); None for a fixed
        base, whose parameters do not act."""
        if j == BASE:
            return 0 if self.mech.floating else None  # type: ignore[return-value]
        return 10 * (j + self.mech.floating)

    def axis_in_base(self, j: int) -> list[Fraction]:
        return _mv(self.Q[j], self.e[j])

    def turning_axis(self, j: int) -> list[Fraction] | None:
        """The one direction u (base frame) that link j turns about, when every revolute joint
        from the base to j is parallel to it; None when it turns freely (always, on a floating
        base) or never turns."""
        if self.mech.floating:
            return None
        revolute = [k for k in self.mech.path(j) if self.mech.joints[k].revolute]
        if not revolute:
            return None
        u = self.axis_in_base(revolute[0])
        if any(not _small(_cross(u, self.axis_in_base(k))) for k in revolute[1:]):
            return None
        return u


def grouping_rules(mech: Mechanism) -> BaseParameters:
    """The base parameters by the grouping rules (see the module's docstring). A floating base's
    body (link 0, the first ten parameters) moves freely: the links that hang from it regroup
    into it as into any parent, and no link's motion is restricted."""
    geo = _Geometry(mech)
    n, size = mech.n, 10 * (mech.n + mech.floating)
    G: list[Row] = [{c: Fraction(1)} for c in range(size)]
    for j in reversed(range(n)):  # children before parents
        jt = mech.joints[j]
        b = geo.block(j)
        if jt.revolute:
            _group_revolute(G, b, geo, j)
        else:
            _group_prismatic(G, b, geo, j)
    notes = []
    for j in range(n) if not mech.floating else ():
        note = _restricted_motion(G, geo.block(j), geo, j)
        if note:
            notes.append(note)
    names = standard_names(n, mech.floating)
    columns = tuple(c for c in range(size) if G[c])
    return BaseParameters(tuple(names), columns, tuple(G[c] for c in columns), "grouping rules",
                          tuple(notes))


def _group_revolute(G: list[Row], b: int, geo: _Geometry, j: int) -> None:
    """Move m, μ e and λ(1 − e eᵀ) of link j into its parent."""
    e = geo.e[j]
    k = _dominant(e)
    v = (k - 1) % 3
    M = dict(G[b])
    mu = _scaled(G[b + 1 + k], 1 / e[k])
    lam = _scaled(G[b + _ix(v, v)], 1 / (1 - e[v] * e[v]))
    G[b] = {}
    for a in range(3):
        _add(G[b + 1 + a], mu, -e[a])
        for c in range(a, 3):
            _add(G[b + _ix(a, c)], lam, -((1 if a == c else 0) - e[a] * e[c]))
    p = geo.mech.joints[j].parent
    if geo.block(p) is None:
        return
    u = _mv(geo.A0[j], e)  # the axis in the parent's frame
    hB = [_scaled(mu, u[a]) for a in range(3)]
    IB = [[_scaled(lam, (1 if a == c else 0) - u[a] * u[c]) for c in range(3)] for a in range(3)]
    _transfer(G, geo.block(p), M, hB, IB, geo.d0[j])


def _transfer(G: list[Row], bp: int, M: Row, h: list[Row], I: list[list[Row]], d: list[Fraction]) -> None:
    """Add to the parent's parameters (block ``bp``) a body of mass M, first moment h and inertia
    I about a point d from the parent's origin (its frame): h + M d and
    I − (d hᵀ + h dᵀ − 2 (h·d) 1) − M (d dᵀ − |d|² 1) about O_p."""
    _add(G[bp], M)
    dd = sum((x * x for x in d), Fraction(0))
    hd = _combo(*((d[a], h[a]) for a in range(3)))
    for a in range(3):
        _add(G[bp + 1 + a], _combo((1, h[a]), (d[a], M)))
        for c in range(a, 3):
            delta = 1 if a == c else 0
            _add(G[bp + _ix(a, c)], _combo((1, I[a][c]), (-d[a], h[c]), (-d[c], h[a]), (2 * delta, hd),
                                           (-(d[a] * d[c]) + delta * dd, M)))


def _group_prismatic(G: list[Row], b: int, geo: _Geometry, j: int) -> None:
    """Move link j's whole I_O into its parent (turned by A0), and its first moment h too when
    the link turns about its joint's axis alone (then the velocity of O_j is that of the parent's
    point at O_j's place at q = 0 plus q̇ e, along the angular velocity, and h acts as if fixed to
    the parent there)."""
    I = [[dict(G[b + _ix(a, c)]) for c in range(3)] for a in range(3)]
    for a in range(3):
        for c in range(a, 3):
            G[b + _ix(a, c)] = {}
    p = geo.mech.joints[j].parent
    u = geo.turning_axis(j)
    along = u is not None and _small(_cross(u, geo.axis_in_base(j)))
    h = [dict(G[b + 1 + a]) for a in range(3)] if along else [{}, {}, {}]
    if along:
        for a in range(3):
            G[b + 1 + a] = {}
    if geo.block(p) is None:
        return
    A = geo.A0[j]
    turned = [[_combo(*((A[a][k] * A[c][l], I[k][l]) for k in range(3) for l in range(3)))
               for c in range(3)] for a in range(3)]
    hp = [_combo(*((A[a][k], h[k]) for k in range(3))) for a in range(3)]
    _transfer(G, geo.block(p), {}, hp, turned, geo.d0[j])


def _restricted_motion(G: list[Row], b: int, geo: _Geometry, j: int) -> str | None:
    """The rules for links whose motion is restricted (see the module's docstring); a note on what
    they did, or None for a link that turns freely."""
    mech = geo.mech
    path = mech.path(j)
    name = mech.joints[j].name
    revolute = [k for k in path if mech.joints[k].revolute]
    if not revolute:
        for r in range(1, 10):
            G[b + r] = {}
        return f"link '{name}' only translates: its mass alone acts"
    u = geo.turning_axis(j)
    if u is None:
        return None
    uj = _mtv(geo.Q[j], u)  # u in link j's frame
    k = _dominant(uj)
    inertia = _combo(*(((1 if a == c else 2) * uj[a] * uj[c], G[b + _ix(a, c)])
                       for a in range(3) for c in range(a, 3)))
    for a in range(3):
        for c in range(a, 3):
            G[b + _ix(a, c)] = {}
    G[b + _ix(k, k)] = _scaled(inertia, 1 / (uj[k] * uj[k]))
    on_line = all(_small(_cross([x - y for x, y in zip(geo.P[j], geo.P[r])], u)) for r in revolute)
    along = all(_small(_cross(geo.axis_in_base(r), u)) for r in path if not mech.joints[r].revolute)
    across = not _small(_cross(geo.gravity, u))
    if on_line and along and not across:
        for a in range(3):
            G[b + 1 + a] = {}
        return f"link '{name}' turns about a fixed line along gravity: only its moment about it acts"
    mu = _scaled(G[b + 1 + k], 1 / uj[k])
    for a in range(3):
        _add(G[b + 1 + a], mu, -uj[a])
    return f"link '{name}' turns about one direction: of its inertia only the moment about it acts"


# ------------------------------------------------------------------------------------------------
# numerically

def rational_states(mech_or_graph: Mechanism | CalculatingGraph, count: int, seed: int = 0
                    ) -> list[dict[str, object]]:
    """``count`` random rational states: per revolute joint a rational point (s, c) of the unit
    circle, per prismatic joint a rational q, for a floating base a rational unit quaternion (the
    inverse stereographic image of a rational point of R³) and a rational position, and rational
    q̇, q̈, τ (small numerators and denominators, so that exact arithmetic stays cheap). Each is
    {"sc": {index: (s, c)}, "q": {index: q}, "qd": [...], "qdd": [...], "tau": [...]}, indices
    0-based positions in q."""
    if isinstance(mech_or_graph, Mechanism):
        revolute = [jt.revolute for jt in mech_or_graph.joints]
        floating = mech_or_graph.floating
    else:
        revolute = list(mech_or_graph.meta["revolute"])  # type: ignore[arg-type]
        floating = bool(mech_or_graph.meta.get("floating"))
    oq, nv = (FREE_FLYER_NQ, len(revolute) + FREE_FLYER_NV) if floating else (0, len(revolute))
    rng = random.Random(seed)
    small = lambda low=1, high=9: Fraction(rng.randint(-9, 9), rng.randint(low, high))  # noqa: E731
    out = []
    for _ in range(count):
        sc, q = {}, {}
        if floating:
            a = [small() for _ in range(3)]
            r = 1 + sum(x * x for x in a)
            q.update({k: small(2) for k in range(3)})
            q.update({3 + k: 2 * a[k] / r for k in range(3)})
            q[6] = (2 - r) / r  # (1 − |a|²) / (1 + |a|²)
        for i, rev in enumerate(revolute):
            if rev:
                t = small()
                sc[oq + i] = (2 * t / (1 + t * t), (1 - t * t) / (1 + t * t))
            else:
                q[oq + i] = small(2)
        qd = [small(1, 5) for _ in range(nv)]
        qdd = [small(1, 5) for _ in range(nv)]
        tau = [small(1, 5) for _ in range(nv)]
        out.append({"sc": sc, "q": q, "qd": qd, "qdd": qdd, "tau": tau})
    return out


def exact_values(graph: CalculatingGraph, states: Sequence[dict[str, object]]) -> list[list[flint.fmpq]]:
    """The graph's outputs at each state, exactly (python-flint rationals). The sines and cosines
    must be of coordinates (a formed graph, or one before ``trig`` makes angle sums), and every
    parameter needs a value. A reciprocal of 0 is a :class:`~compiler.errors.ZeroDivisor` naming
    it."""
    from .errors import GraphError, ZeroDivisor

    order = graph.in_level_order(graph.live())
    steps = []
    for code in order:
        var = graph[code]
        if code in graph.analytic:
            raise GraphError("exact evaluation takes a graph of formulas, not analytical expressions")
        if var.type in (VarType.CONSTANT, VarType.PARAMETER):
            if var.value is None:
                raise InputError(f"parameter '{code}' has no value: base parameters need numbers")
            steps.append((code, 0, flint.fmpq(var.value.numerator, var.value.denominator)))
        elif var.is_input:
            steps.append((code, 1, (var.func, var.index)))
        elif var.is_trig:
            arg = graph[var.arg]  # type: ignore[index]
            if arg.func is not Func.COORDINATE:
                raise GraphError(f"'{code}': exact evaluation takes sines and cosines of coordinates only")
            steps.append((code, 2, (arg.index, 0 if var.func is Func.SIN else 1)))
        elif var.is_reciprocal:
            steps.append((code, 4, var.arg))
        else:
            steps.append((code, 3, [(flint.fmpq(a.coef.numerator, a.coef.denominator), a.factors)
                                    for a in var.formula]))
    zero = flint.fmpq(0)
    rows = []
    for st in states:
        vals: dict[str, object] = {}
        for code, kind, data in steps:
            if kind == 0:
                vals[code] = data
            elif kind == 1:
                func, index = data  # type: ignore[misc]
                if func is Func.COORDINATE:
                    x = st["q"].get(index)  # type: ignore[union-attr]
                    vals[code] = None if x is None else flint.fmpq(x.numerator, x.denominator)
                else:
                    x = st[func.value][index]  # type: ignore[index]
                    vals[code] = flint.fmpq(x.numerator, x.denominator)
            elif kind == 2:
                index, which = data  # type: ignore[misc]
                x = st["sc"][index][which]  # type: ignore[index]
                vals[code] = flint.fmpq(x.numerator, x.denominator)
            elif kind == 4:
                x = vals[data]  # type: ignore[index]
                if x is None:
                    raise GraphError(f"'{code}' is the reciprocal of the angle '{data}'; exact evaluation "
                                     "takes its sine and cosine only")
                if x == 0:
                    raise ZeroDivisor(code, str(data))
                vals[code] = 1 / x
            else:
                total = zero
                for coef, factors in data:  # type: ignore[union-attr]
                    t = coef
                    for f, e in factors:
                        v = vals[f]
                        if v is None:
                            raise GraphError(f"'{code}' uses the angle '{f}' itself; exact evaluation "
                                             "takes its sine and cosine only")
                        t = t * v * v if e == 2 else t * v
                    total = total + t
                vals[code] = total
        rows.append([vals[c] for c in graph.outputs])
    return rows


def regressor_samples(graph: CalculatingGraph, states: Sequence[dict[str, object]]) -> flint.fmpq_mat:
    """W: Y of a regressor graph at each state, stacked (rows: state by state, joint by joint)."""
    n, p = regressor_size(graph)
    values = exact_values(graph, states)
    entries = [v for row in values for v in row]  # each state's Y row-major, so rows stack
    return flint.fmpq_mat(n * len(states), p, entries)


def qr_pivoted(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Householder QR with column pivoting (Businger & Golub): the permutation and |R_kk|, the
    column of largest remaining norm taken at each step."""
    A = np.array(A, dtype=float)
    m, n = A.shape
    perm = np.arange(n)
    diag = []
    for k in range(min(m, n)):
        norms = np.einsum("ij,ij->j", A[k:, k:], A[k:, k:])
        j = k + int(np.argmax(norms))
        if j != k:
            A[:, [k, j]] = A[:, [j, k]]
            perm[[k, j]] = perm[[j, k]]
        x = A[k:, k]
        alpha = np.linalg.norm(x)
        diag.append(alpha)
        if alpha == 0:
            break
        v = x.copy()
        v[0] += np.copysign(alpha, x[0])
        v /= np.linalg.norm(v)
        A[k:, k:] -= 2.0 * np.outer(v, v @ A[k:, k:])
    return perm, np.array(diag)


def combinations_on(W: flint.fmpq_mat, columns: Sequence[int], standard: Sequence[str],
                    method: str) -> BaseParameters:
    """K for the independent columns ``columns`` of W: the reduced row echelon form of W with
    those columns first (W = W[:, columns] K). They must be independent and span W's columns."""
    p = W.ncols()
    cols = list(columns)
    order = cols + [j for j in range(p) if j not in set(cols)]
    Wp = flint.fmpq_mat(W.nrows(), p, [W[i, j] for i in range(W.nrows()) for j in order])
    E, rank = Wp.rref()
    if rank != len(cols) or any(E[k, k] != 1 for k in range(rank)):
        raise ValueError(f"the {len(cols)} columns are not a basis of the sample's {rank}-dimensional "
                         "column space")
    combos = []
    for k in range(rank):
        row: Row = {}
        for t, j in enumerate(order):
            c = E[k, t]
            if c != 0:
                row[j] = Fraction(int(c.p), int(c.q))
        combos.append(row)
    pairs = sorted(zip(cols, combos))
    return BaseParameters(tuple(standard), tuple(c for c, _ in pairs), tuple(r for _, r in pairs), method)


MAX_SAMPLES = 200
"""The most random states :func:`numerical_base` takes: W has n rows per state, each of 10n exact
rationals, and the rank of Y (at most 10n) shows after about 10 states, so that more only cost
memory and time."""


@attrs.frozen
class NumericalResult:
    """The numerical method's findings: its base parameters, the sample's exact rank, the rank
    the float QR estimated, the number of states and W itself (for further checks)."""

    base: BaseParameters
    rank: int
    qr_rank: int
    states: int
    samples: flint.fmpq_mat = attrs.field(repr=False)


def numerical_base(graph: CalculatingGraph, samples: int = 24, seed: int = 0) -> NumericalResult:
    """The base parameters of a regressor graph by QR with column pivoting of Y stacked at
    ``samples`` random rational states (see the module's docstring)."""
    n, p = regressor_size(graph)
    if samples < 3:
        raise SampleTooSmall(f"{samples} states cannot show the rank of the regressor; take at least 3",
                             file="--samples")
    if samples > MAX_SAMPLES:
        raise InputError(f"{samples} states: at most {MAX_SAMPLES} (each adds n rows of exact rationals; "
                         "the rank needs about 10 + 3 of them)", file="--samples")
    states = rational_states(graph, samples, seed)
    W = regressor_samples(graph, states)
    first = samples - max(1, samples // 3)
    rank = W.rank()
    early = flint.fmpq_mat(n * first, p, [W[i, j] for i in range(n * first) for j in range(p)]).rank()
    if early < rank:
        raise SampleTooSmall(f"the rank of Y is still growing at {samples} random states ({early} at "
                             f"{first}, {rank} at {samples}): the sample is too small to show the "
                             f"rank; take more states (--samples {4 * samples})", file="--samples")
    F = np.array([[float(W[i, j]) for j in range(p)] for i in range(W.nrows())])
    scale = np.linalg.norm(F, axis=0)
    scale[scale == 0] = 1.0
    perm, diag = qr_pivoted(F / scale)
    qr_rank = int(np.sum(diag > 1e-9 * max(diag[0], 1e-300))) if len(diag) else 0
    try:
        base = combinations_on(W, sorted(int(c) for c in perm[:rank]), graph.meta["standard"],  # type: ignore[arg-type]
                               "QR with column pivoting")
    except ValueError as exc:
        raise SampleTooSmall(f"the columns that the QR with column pivoting chose at {samples} states "
                             f"are not independent exactly ({exc}); take more states",
                             file="--samples") from None
    return NumericalResult(base, rank, qr_rank, samples, W)
