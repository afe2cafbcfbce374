"""Transformations of forms' graphs, registered as forms: derivatives for optimal control.

A transformation is a function from a form's calculating graph to a new graph (as JAX's
transformations of jaxprs): the result has the invariants of every graph, so that every pass,
``--verify``, the store and the code targets apply to it, and it is registered beside the forms,
as the form ``BASE-derivatives`` of its base form. That one interface, ``--form``, is what every
command already takes (``build``, ``eval``, ``print``, ``emit``, ``compare``, studies), so a
derivative is chosen, stored, compared and emitted as any other model is; a ``--derivatives``
option would have had to be added, and kept consistent, on each of them.

``BASE-derivatives`` differentiates every output of the base form with respect to its inputs q and
q̇ (and τ for forward dynamics); ``BASE-derivatives:OF/WRT`` chooses, ``+`` between kinds, e.g.
``tau-derivatives:tau/q`` (∂τ/∂q alone) or ``coriolis-derivatives:c/q+qd``. A kind of output the
base form does not give, or of input it does not take, is an input error naming both and listing
what there is.

========================= ============================================== =======================
form                      what its graph computes                        outputs (arrays)
========================= ============================================== =======================
tau-derivatives           ∂τ/∂q, ∂τ/∂q̇ of the Newton-Euler graph          ``dtau_dq``, ``dtau_dqd``
                          (∂τ/∂q̈ = H: ``tau-derivatives:tau/qdd``)       (n × n)
gravity-derivatives       ∂h^G/∂q                                        ``dhG_dq``
inertia-derivatives       ∂H/∂q_k                                        ``dH_dq`` (n × n × n)
coriolis-derivatives      ∂C(q, q̇)/∂q, ∂C/∂q̇ (and ∂c/∂q, ∂c/∂q̇ with     ``dCmat_dq``,
                          ``:c+Cmat/q+qd``)                               ``dCmat_dqd``
fd-derivatives            ∂q̈/∂q, ∂q̈/∂q̇ of the articulated-body graph,     ``dqdd_dq``,
                          and ∂q̈/∂τ = H⁻¹                                 ``dqdd_dqd``, ``Minv``
fd-crba-derivatives       the same of the ``fd-crba`` graph               (the same)
fd-implicit-derivatives   −H⁻¹ ∂τ/∂(q, q̇) at q̈ = FD(q, q̇, τ), and H⁻¹     (the same)
========================= ============================================== =======================

Array ``dK_dX`` holds ∂K/∂X with the index of X last: dtau_dq[i, k] = ∂τ_i/∂q_k, dH_dq[i, j, k] =
∂H_ij/∂q_k, row-major, n the length of v; the output codes are ``dK_dX_<indices>`` (1-based),
declared in ``meta["arrays"]``. ∂τ/∂q̈ is H and ∂q̈/∂τ is H⁻¹: those are the outputs ``H_i_k`` and
``Minv_i_k`` (i ≤ k, as the forms ``inertia`` and ``minv`` give them).

**A floating base** (Pinocchio's free-flyer): ∂/∂q is with respect to the tangent space, as
Pinocchio's ``computeRNEADerivatives``: column k of ∂f/∂q is the derivative along
q ⊕ δ = ``pinocchio.integrate(q, δ e_k)``, δ a velocity of length nv. The first three columns
(the base's position, moved along the base's axes by SE(3)'s exponential) are 0, since no dynamic
quantity depends on where the base is; the next three turn the orientation, quat ⊗ exp(δθ/2)
with δθ in the base frame, so that

    ∂f/∂δθ_k = Σ_j ∂f/∂quat_j · (½ quat ⊗ (e_k, 0))_j,

a 4 × 3 matrix linear in the quaternion (x, y, z, w): its columns are ½(w, z, −y, −x),
½(−z, w, x, −y), ½(y, −x, w, −z). Forward mode seeds q_4..q_7 with a column of it; reverse mode
combines the quaternion's four adjoints with it (``dq_h<k>`` is ½ q_k). The joints' columns
follow, as in v.

**Which mode.** Each form is differentiated in the mode that gave the cheaper reduced graph
(README, "Derivatives"; measured after ``zero-one,cse`` on the paper robot, the UR5 and the
Panda): reverse (one sweep per output, preaccumulating each joint's rotation, which depends on its
own q alone) for τ, h^G and the Coriolis matrix, whose sweeps share the adjoints of q and q̇;
forward (one sweep per column) for H's composite bodies and for forward dynamics, whose outputs
are many or whose τ enters last.

``fd-implicit-derivatives`` is the derivative by the implicit function theorem, as Pinocchio's
``computeABADerivatives`` is: τ(q, q̇, FD(q, q̇, τ)) = τ gives ∂q̈/∂x = −H⁻¹ ∂τ/∂x at q̈ = FD, so its
graph is the composition of the graphs of ``fd-crba`` (q̈), ``minv`` (H⁻¹, which shares H and its
factorisation with ``fd-crba``: ``cse`` finds them) and ``tau-derivatives`` with its input q̈ bound
to FD's output, then the products −H⁻¹·∂τ/∂q and −H⁻¹·∂τ/∂q̇ (:func:`compose`).
"""

from __future__ import annotations

import itertools
from fractions import Fraction
from typing import Callable, Mapping, Sequence

import attrs

from ..derivatives import ONE, Column, jacobian
from ..errors import GraphError, InputError
from ..evaluate import parse_output
from ..graph import Addend, CalculatingGraph, Func, VarType
from ..mechanism import Mechanism
from .registry import FORMS, Form, register_form

KINDS: dict[str, Func] = {"q": Func.COORDINATE, "qd": Func.VELOCITY, "qdd": Func.ACCELERATION,
                          "tau": Func.TORQUE, "sigma": Func.REACTION}
"""The kinds of input a derivative may be taken with respect to, by their keyword."""

TAKES: dict[str, tuple[str, ...]] = {"tau": ("q", "qd", "qdd"), "gravity": ("q",), "inertia": ("q",),
                                     "coriolis": ("q", "qd"), "fd": ("q", "qd", "tau"),
                                     "fd-crba": ("q", "qd", "tau"), "minv": ("q",)}
"""The inputs each differentiated form's graph takes (a closed chain's τ takes Σ too)."""

SPECIAL: dict[tuple[str, str], str] = {("tau", "qdd"): "H", ("qdd", "tau"): "Minv"}
"""Derivatives that are quantities of their own: ∂τ/∂q̈ = H, ∂q̈/∂τ = H⁻¹ (symmetric; their outputs
H_i_k and Minv_i_k, i ≤ k)."""

FORWARD = frozenset({"inertia", "fd", "fd-crba", "minv"})
"""The forms differentiated in forward mode (the others in reverse; see the module's docstring)."""


@attrs.frozen
class Derivatives:
    """∂(the outputs of kinds ``of``)/∂(the inputs of kinds ``wrt``) of the form ``base``."""

    base: str
    of: tuple[str, ...]
    wrt: tuple[str, ...]

    @property
    def spec(self) -> str:
        return f"{'+'.join(self.of)}/{'+'.join(self.wrt)}"


def array_name(of: str, wrt: str) -> str:
    """The array of ∂(outputs of kind ``of``)/∂(inputs of kind ``wrt``): ``dtau_dq``, ..."""
    return SPECIAL.get((of, wrt), f"d{of}_d{wrt}")


# ------------------------------------------------------------------------------------------------
# the transformation


def _kinds_of(graph: CalculatingGraph) -> dict[str, list[tuple[tuple[int, ...], str]]]:
    """The graph's outputs by kind: kind → [(0-based index, code)] in the outputs' order."""
    out: dict[str, list[tuple[tuple[int, ...], str]]] = {}
    for code in graph.outputs:
        parsed = parse_output(code)
        if parsed is not None:
            out.setdefault(parsed[0], []).append((parsed[1], code))
    return out


SYMMETRIC = {"H": (1, 0), "Minv": (1, 0)}


def tangent_columns(graph: CalculatingGraph, wrt: str) -> list[Column]:
    """The nv directions of ``wrt``'s tangent space, as seeds of the graph's inputs: unit vectors
    of q̇, q̈, τ (and of a fixed base's q); for a floating base's q, none for its position (no
    dynamic quantity depends on it: refused if one does), the 4 × 3 map of the quaternion for its
    orientation (module docstring), then the joints'."""
    func = KINDS[wrt]
    by_index = {graph[c].index: c for c in graph.inputs(func)}
    size = 6 if func is Func.REACTION else graph.nv
    if func is not Func.COORDINATE or not graph.meta.get("floating"):
        return [{by_index[t]: ONE} if t in by_index else {} for t in range(size)]
    if any(t in by_index for t in range(3)):
        raise GraphError("the graph depends on the floating base's position; its derivative in the "
                         "tangent space is not formed")
    quat = [by_index.get(t) for t in range(3, 7)]  # x, y, z, w
    half = []
    for t, code in zip(range(3, 7), quat):
        if code is None:
            half.append(None)
            continue
        h = f"dq_h{t + 1}"
        if h not in graph:
            graph.add_formula(h, [Addend(Fraction(1, 2), [(code, 1)])])
        half.append(h)
    x, y, z, w = range(4)
    maps = [((w, 1), (z, 1), (y, -1), (x, -1)), ((z, -1), (w, 1), (x, 1), (y, -1)),
            ((y, 1), (x, -1), (w, 1), (z, -1))]  # row j of column k: sign · ½ quat[m]
    columns: list[Column] = [{}, {}, {}]
    for k in range(3):
        col = {}
        for j, (m, sign) in enumerate(maps[k]):
            if quat[j] is not None and half[m] is not None:
                col[quat[j]] = (Fraction(sign), half[m])
        columns.append(col)
    columns += [{by_index[t + 1]: ONE} if t + 1 in by_index else {} for t in range(6, graph.nv)]
    return columns


def differentiate(graph: CalculatingGraph, of: Sequence[str], wrt: Sequence[str],
                  forward: bool = False) -> CalculatingGraph:
    """The graph of ∂(the outputs of kinds ``of``)/∂(the inputs of kinds ``wrt``) of ``graph`` (a
    form's graph, changed in place and returned): outputs ``dK_dX_<indices>`` in the arrays
    ``dK_dX`` of ``meta["arrays"]`` (or H, Minv: :data:`SPECIAL`), by forward mode with
    ``forward``, else by reverse mode."""
    n = graph.nv
    kinds = _kinds_of(graph)
    rows = [(k, idx) for k in of for idx, _ in kinds.get(k, [])]
    outputs = [code for k in of for _, code in kinds.get(k, [])]
    arrays: dict[str, dict] = {}
    names: dict[tuple[int, int], str] = {}
    order: list[str] = []
    columns: list[Column] = []
    for x in wrt:
        first = len(columns)
        columns += tangent_columns(graph, x)
        width = len(columns) - first
        for kind in of:
            special = SPECIAL.get((kind, x))
            mine = {idx: i for i, (k, idx) in enumerate(rows) if k == kind}
            for idx, i in mine.items():
                for t in range(width):
                    if special is None:
                        names[i, first + t] = f"d{kind}_d{x}_" + "_".join(str(v + 1) for v in (*idx, t))
                    elif idx[0] <= t:
                        names[i, first + t] = f"{special}_{idx[0] + 1}_{t + 1}"
            if special is not None:
                order += [names[mine[(i,)], first + t] for i in range(n) for t in range(i, width) if (i,) in mine]
                continue
            dims = len(next(iter(mine))) if mine else 1
            entries: list[str | None] = []
            for idx in itertools.product(*(range(n) for _ in range(dims))):
                i = mine.get(idx)
                if i is None and kind in SYMMETRIC:
                    i = mine.get(tuple(idx[k] for k in SYMMETRIC[kind]))
                entries += [None if i is None else names[i, first + t] for t in range(width)]
            arrays[array_name(kind, x)] = {"shape": [n] * dims + [width], "entries": entries}
            order += [c for c in dict.fromkeys(entries) if c is not None]
    jacobian(graph, outputs, columns, lambda i, j: names.get((i, j)), mode="forward" if forward else "reverse")
    graph.outputs = list(dict.fromkeys(order))
    graph.prune()
    graph.relevel()
    graph.meta["arrays"] = arrays
    return graph


# ------------------------------------------------------------------------------------------------
# composition


def compose(into: CalculatingGraph, graph: CalculatingGraph, prefix: str,
            bind: Mapping[str, str] | None = None) -> dict[str, str]:
    """Copy ``graph``'s variables into ``into``: its inputs, parameters and constants are shared by
    code (they must agree where both have them), the sine or cosine of a shared angle too, and so
    is a formula equal to one that ``into`` has (the same addends of shared variables: the two
    forms of one mechanism build H, its factorisation and the rotations alike); every other
    variable is renamed ``prefix`` + its code. ``bind`` maps codes of ``graph`` (an input) to
    variables of ``into`` that take their place. Returns every code of ``graph`` → its code in
    ``into``."""
    code_of = dict(bind or {})
    known = {tuple(into[c].formula): c for c in into if into[c].type == VarType.FORMULA and into[c].formula}
    recips = {into[c].arg: c for c in into if into[c].is_reciprocal}
    for code in graph.in_level_order():
        if code in code_of:
            continue
        var = graph[code]
        if var.type in (VarType.CONSTANT, VarType.PARAMETER) or var.is_input:
            if code in into:
                other = into[code]
                if (other.type, other.value, other.func, other.index) != (var.type, var.value, var.func, var.index):
                    raise GraphError(f"cannot compose: '{code}' differs between the two graphs")
            elif var.type == VarType.CONSTANT:
                into.add_constant(code, var.value)  # type: ignore[arg-type]
            elif var.type == VarType.PARAMETER:
                into.add_parameter(code, var.value)
            else:
                into.add_input(code, var.func, var.index)  # type: ignore[arg-type]
            code_of[code] = code
            continue
        new = prefix + code
        if new in into:
            raise GraphError(f"cannot compose: '{new}' exists")
        if var.is_trig:
            arg = code_of[var.arg]  # type: ignore[index]
            same = [u for u in into.users(arg) if into[u].func is var.func]
            if same:
                code_of[code] = same[0]
                continue
            target = code if code not in into else new
            into.add_trig(var.func, arg, target)  # type: ignore[arg-type]
            code_of[code] = target
        elif var.is_reciprocal:
            arg = code_of[var.arg]  # type: ignore[index]
            if arg not in recips:
                into.add_reciprocal(arg, new)
                recips[arg] = new
            code_of[code] = recips[arg]
        else:
            formula = tuple(Addend(a.coef, [(code_of[f], e) for f, e in a.factors]) for a in var.formula)
            if formula in known:
                code_of[code] = known[formula]
                continue
            into.add_formula(new, formula)
            code_of[code] = new
            if formula:
                known[formula] = new
    return code_of


def implicit_fd_derivatives(mech: Mechanism, wrt: Sequence[str]) -> CalculatingGraph:
    """∂q̈/∂x = −H⁻¹ ∂τ/∂x at q̈ = FD(q, q̇, τ) for x in ``wrt`` (q, qd; tau gives H⁻¹ itself):
    the graphs of ``fd-crba``, ``minv`` and ``tau-derivatives`` composed (module docstring)."""
    fd = FORMS["fd-crba"].form(mech)
    minv = FORMS["minv"].form(mech)
    tau_wrt = [x for x in wrt if x != "tau"]
    n = fd.nv
    out = CalculatingGraph(fd.name)
    out.meta.update({k: v for k, v in fd.meta.items() if k not in ("form", "arrays")})
    qdd = compose(out, fd, "F_")
    inv = compose(out, minv, "M_")
    M = {(i, k): inv[f"Minv_{min(i, k) + 1}_{max(i, k) + 1}"] for i in range(n) for k in range(n)}
    arrays: dict[str, dict] = {}
    order: list[str] = []
    if tau_wrt:
        dtau = differentiate(FORMS["tau"].form(mech), ["tau"], tau_wrt)
        bind = {c: qdd[f"qdd_{dtau[c].index + 1}"] for c in dtau.inputs(Func.ACCELERATION)}
        d = compose(out, dtau, "T_", bind)
        for x in tau_wrt:
            source = dtau.meta["arrays"][array_name("tau", x)]["entries"]
            entries = []
            for i in range(n):
                for t in range(n):
                    code = f"dqdd_d{x}_{i + 1}_{t + 1}"
                    terms = [Addend(-1, [(M[i, k], 1), (d[source[k * n + t]], 1)]) for k in range(n)
                             if source[k * n + t] is not None]
                    out.add_formula(code, terms)
                    entries.append(code)
            arrays[array_name("qdd", x)] = {"shape": [n, n], "entries": entries}
            order += entries
    if "tau" in wrt:
        for i in range(n):
            for k in range(i, n):
                out.add_formula(f"Minv_{i + 1}_{k + 1}", [Addend(1, [(M[i, k], 1)])])
                order.append(f"Minv_{i + 1}_{k + 1}")
    out.outputs = order
    out.prune()
    out.relevel()
    out.meta["arrays"] = arrays
    return out


# ------------------------------------------------------------------------------------------------
# the forms


DEFAULTS: dict[str, Derivatives] = {
    "tau": Derivatives("tau", ("tau",), ("q", "qd")),
    "gravity": Derivatives("gravity", ("hG",), ("q",)),
    "inertia": Derivatives("inertia", ("H",), ("q",)),
    "coriolis": Derivatives("coriolis", ("Cmat",), ("q", "qd")),
    "fd": Derivatives("fd", ("qdd",), ("q", "qd", "tau")),
    "fd-crba": Derivatives("fd-crba", ("qdd",), ("q", "qd", "tau")),
}
"""The derivative forms ``BASE-derivatives`` and what each gives without an argument."""


def _parse(name: str, default: Derivatives, arg: str) -> Derivatives:
    """``OF/WRT`` of the form ``name`` (``+`` between kinds), checked against what its base gives
    and takes."""
    base = FORMS[default.base]
    gives, takes = base.gives, TAKES[default.base]
    of_text, sep, wrt_text = arg.partition("/")
    of = tuple(dict.fromkeys(k.strip() for k in of_text.split("+")))
    wrt = tuple(dict.fromkeys(k.strip() for k in wrt_text.split("+")))
    if not sep or not all(of) or not all(wrt):
        raise InputError(f"expected {name}:OF/WRT, the kinds of output and of input joined by '+' "
                         f"(such as {name}:{default.spec}), got '{name}:{arg}'", file="--form")
    for k in of:
        if k not in gives:
            raise InputError(f"the derivative of '{k}' with respect to {'+'.join(wrt)}: the form {base.name} "
                             f"gives no output '{k}' (it gives: {', '.join(gives)})", file="--form")
    for x in wrt:
        if x not in takes:
            raise InputError(f"the derivative of {'+'.join(of)} with respect to '{x}': the form {base.name} "
                             f"takes no input '{x}' (it takes: {', '.join(takes)})", file="--form")
    return Derivatives(default.base, of, wrt)


def _former(spec: Derivatives, implicit: bool = False) -> Callable[[Mechanism], CalculatingGraph]:
    def form(mech: Mechanism) -> CalculatingGraph:
        if implicit:
            graph = implicit_fd_derivatives(mech, spec.wrt)
        else:
            graph = differentiate(FORMS[spec.base].form(mech), spec.of, spec.wrt, forward=spec.base in FORWARD)
        graph.meta["derivatives"] = {"base": spec.base, "of": list(spec.of), "wrt": list(spec.wrt)}
        return graph
    return form


def _gives(spec: Derivatives) -> tuple[str, ...]:
    return tuple(array_name(k, x) for x in spec.wrt for k in spec.of)


def _register(name: str, spec: Derivatives, summary: str, implicit: bool = False) -> None:
    base = FORMS[spec.base]

    def specialise(arg: str) -> Form:
        chosen = _parse(name, spec, arg)
        if implicit and chosen.of != ("qdd",):
            raise InputError(f"the form {name} gives the derivatives of qdd only", file="--form")
        return attrs.evolve(made, name=f"{name}:{chosen.spec}", gives=_gives(chosen),
                            former=_former(chosen, implicit), specialise=None)

    made = Form(name, summary, _gives(spec), _former(spec, implicit), floating=base.floating,
                base=spec.base, specialise=specialise)
    register_form(made)


_register("tau-derivatives", DEFAULTS["tau"], "∂τ/∂q and ∂τ/∂q̇ of the Newton-Euler graph (reverse mode)")
_register("gravity-derivatives", DEFAULTS["gravity"], "∂h^G/∂q (reverse mode)")
_register("inertia-derivatives", DEFAULTS["inertia"], "∂H/∂q_k of the composite bodies (forward mode)")
_register("coriolis-derivatives", DEFAULTS["coriolis"], "∂C(q, q̇)/∂q and ∂C/∂q̇ of the Coriolis matrix "
          "(reverse mode)")
_register("fd-derivatives", DEFAULTS["fd"], "∂q̈/∂q, ∂q̈/∂q̇ and ∂q̈/∂τ = H⁻¹ of the articulated-body graph "
          "(forward mode)")
_register("fd-crba-derivatives", DEFAULTS["fd-crba"], "∂q̈/∂q, ∂q̈/∂q̇ and ∂q̈/∂τ = H⁻¹ of the fd-crba graph "
          "(forward mode)")
_register("fd-implicit-derivatives", Derivatives("fd-crba", ("qdd",), ("q", "qd", "tau")),
          "∂q̈/∂q = −H⁻¹ ∂τ/∂q, ∂q̈/∂q̇ = −H⁻¹ ∂τ/∂q̇ at q̈ = FD, and H⁻¹ (fd-crba, minv and "
          "tau-derivatives composed)", implicit=True)
