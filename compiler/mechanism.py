"""The mechanism description: joints and links with exact parameters, loaded from TOML.

The TOML schema is a contract that other tools write (see README, "The mechanism format"):

.. code-block:: toml

    name = "industrial-6dof"
    gravity = [0.0, 0.0, -9.81]

    [[joint]]
    name = "q1"              # also names the link it moves
    type = "revolute"        # or "prismatic", or "continuous" (a revolute joint without limits)
    parent = "base"          # "base" or an earlier joint (default: the previous joint)
    axis = [0.0, 0.0, 1.0]   # e_i, unit, in the link's frame
    from_parent = [0, 0, 0]  # parent CoM (base origin) -> this joint, parent's frame: r_{p,i}
    to_joint = [0, 0, 0.4]   # this link's CoM -> this joint, link's frame: r_ii
    mass = 0.0
    inertia = [0, 0, 0.2]    # principal moments, or a symmetric 3x3 (rows), about the CoM
    rpy = [0, 0, 0]          # optional: the link frame's constant rotation at q = 0

At q = 0 and without ``rpy`` every link frame is parallel to the base frame. Numbers are read as
exact decimals.

A closed chain (eqs. (7)-(11)) is cut at its end link; one ``[[loop]]`` table says where:

.. code-block:: toml

    [[loop]]
    end = "r_ankle"            # the end link m of the equivalent open chain (a joint's name)
    closes_on = "base"         # the link it closes onto: "base" or a joint's name
    end_point = [0.1, 0, -0.05]  # origin of frame Q: from the end link's CoM, in its frame
    end_axes = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]  # optional: Q_1, Q_2, Q_3 as rows, in its frame
    on_point = [0.3, -0.1, 0]  # origin of frame Q': from the CoM of ``closes_on`` (the base
                               # origin for "base"), in that link's frame
    on_axes = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]   # optional: Q'_1, Q'_2, Q'_3 as rows

The chain is closed where Q and Q' coincide. The axes default to the link's own axes and must be
orthonormal and right-handed. ``kind = "6d"`` (the default) welds Q to Q' (six reactions: the force
R* and the moment M* about ρ); ``"3d"`` holds the point ρ on ρ' (the three forces R*), ``"2d"`` the
point in the plane of Q'_1 and Q'_2 (R*_1, R*_2: a pin of a planar mechanism). A mechanism may
close any number of loops; a ``[[contact]]`` table closes a link on the world:

.. code-block:: toml

    [[contact]]
    link = "r_ankle"           # a joint's name, or "base" for a floating base's body
    point = [0.1, 0, -0.05]    # the contact point: from the link's CoM (from the base origin for
                               # "base"), in its frame
    axes = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]  # optional: the axes of Σ, rows, in the world frame
    kind = "3d"                # "6d" (default), "3d" or "2d", as for a loop

The reactions Σ are stacked in file order, the loops' first, then the contacts'
(:attr:`Mechanism.loops` holds both, in that order). A loop needs at least as many joints as it has
reactions, and its joints must move the closing frame in every direction its reactions act along
(:func:`check_closures`).

A free-floating mechanism (a legged robot, a humanoid) says so at the top level, and may give the
floating base's own body (its frame is the base frame the joints hang from as from ``"base"``):

.. code-block:: toml

    base = "floating"        # default "fixed"
    [base_body]
    mass = 10.0
    com = [0, 0, 0.02]       # the base's centre of mass, in the base frame
    inertia = [0.1, 0.2, 0.3]  # principal moments, or a symmetric 3x3, about the CoM

A floating base follows Pinocchio's free-flyer: q = [p, quaternion (x, y, z, w), joints] (nq = n + 7),
v = [linear, angular velocity of the base in the base frame, joints] (nv = n + 6), and τ's first six
entries are the force and moment on the base, in the base frame.
"""

from __future__ import annotations

import enum
import math
import re
import reprlib
import warnings
from fractions import Fraction
from typing import TYPE_CHECKING, Any, Callable, Iterator, Sequence, Union

import attrs

from .errors import InputError, InputWarning
from .numbers import IDENTITY, ZERO, Mat3, Vec3, exact, rotation_from_rpy

if TYPE_CHECKING:
    from .graph import CalculatingGraph

_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxlist, _REPR.maxstring, _REPR.maxother = 3, 4, 60, 60

BASE = -1
"""The parent index of a joint that sits on the base."""

DEFAULT_GRAVITY: Vec3 = (ZERO, ZERO, Fraction("-9.81"))


# --------------------------------------------------------------------------------------------
# symbolic scalars

_DECIMAL = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?\Z")
IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
GENERATED = re.compile(r"[A-Za-z][A-Za-z0-9]*(?:_m?[0-9]+)+\Z")
"""The shape of the codes calcgraph makes itself (``q_3``, ``H_1_2``, ``ZQ_2_3``, ``P_17``): a
symbol may have it only as the conventional code of its own parameter (``m_3`` for link 3's
mass)."""


@attrs.frozen
class Symbol:
    """A mechanism parameter without a value (symbolic modelling, section 2.2.1).

    It becomes the type-1 variable ``name`` of the calculating graph, with no value; the same name
    anywhere in a mechanism is the same parameter. ``origin`` says where it was written (for
    messages) and takes no part in equality.
    """

    name: str
    origin: str | None = attrs.field(default=None, eq=False, repr=False)

    def __str__(self) -> str:
        return self.name


Scalar = Union[Fraction, Symbol]
"""A mechanism number: an exact rational, or a :class:`Symbol` (a parameter without a value)."""


def scalar(value: object) -> Scalar:
    """A :class:`Symbol` as it is; anything else converted exactly (:func:`compiler.numbers.exact`:
    a float through its shortest repr, so ``0.1`` is 1/10)."""
    return value if isinstance(value, Symbol) else exact(value)


def _triple(convert: Callable[[object], Any]) -> Callable[[object], tuple]:
    def three(value: object) -> tuple:
        items = tuple(convert(v) for v in value)  # type: ignore[attr-defined]
        if len(items) != 3:
            raise ValueError(f"expected 3 items, got {len(items)}")
        return items
    return three


_scalars = _triple(scalar)
_numbers = _triple(exact)
_scalar_rows = _triple(_scalars)
_number_rows = _triple(_numbers)


def is_symbolic(value: object) -> bool:
    """Whether a scalar, or any entry of a vector or matrix of scalars, is a :class:`Symbol`."""
    if isinstance(value, Symbol):
        return True
    if isinstance(value, (tuple, list)):
        return any(is_symbolic(v) for v in value)
    return False


def show(value: Scalar) -> str:
    """A scalar as a message writes it: the symbol's name, or the number as a float."""
    return value.name if isinstance(value, Symbol) else f"{float(value):.6g}"


AXES = "xyz"

# The conventional codes of the mechanism numbers that may be symbols (1-based link numbers). A
# number keeps its conventional code as a type-1 variable with a value; --symbolic makes the same
# code a symbol.


def gravity_code(k: int) -> str:
    """g_x, g_y, g_z: gravity in the base frame."""
    return f"g_{AXES[k]}"


def mass_code(i: int) -> str:
    """m_i: the mass of link i."""
    return f"m_{i}"


def inertia_code(i: int, k: int, l: int) -> str:
    """J_i_xx, J_i_xy, ..., J_i_zz: link i's inertia tensor about its CoM, in its frame (k, l
    0-based; J_i_yx is J_i_xy)."""
    a, b = sorted((k, l))
    return f"J_{i}_{AXES[a]}{AXES[b]}"


def to_joint_code(i: int, k: int) -> str:
    """r_i_x, r_i_y, r_i_z: r_ii, from link i's CoM to joint i, in link i's frame."""
    return f"r_{i}_{AXES[k]}"


def from_parent_code(i: int, k: int) -> str:
    """p_i_x, p_i_y, p_i_z: r_{p,i}, from the parent's CoM (the base origin) to joint i."""
    return f"p_{i}_{AXES[k]}"


class JointType(str, enum.Enum):
    REVOLUTE = "revolute"
    PRISMATIC = "prismatic"


@attrs.frozen
class Joint:
    """Joint i and the link i it moves.

    ``parent`` is the index of the parent joint (its link), or :data:`BASE`. ``rotation`` is the
    constant rotation of this link's frame relative to its parent's frame at q = 0.
    """

    name: str
    type: JointType = attrs.field(converter=JointType)
    parent: int = attrs.field(converter=int)
    axis: Vec3 = attrs.field(converter=_numbers)
    from_parent: tuple[Scalar, Scalar, Scalar] = attrs.field(converter=_scalars)
    to_joint: tuple[Scalar, Scalar, Scalar] = attrs.field(converter=_scalars)
    mass: Scalar = attrs.field(converter=scalar)
    inertia: tuple[tuple[Scalar, ...], ...] = attrs.field(converter=_scalar_rows)
    rotation: Mat3 = attrs.field(default=IDENTITY, converter=_number_rows)
    continuous: bool = False
    """A revolute joint without limits (URDF's ``continuous``): one angle here, as every revolute
    joint; two coordinates (cos θ, sin θ) in Pinocchio (:mod:`compiler.configuration`)."""

    @property
    def revolute(self) -> bool:
        return self.type is JointType.REVOLUTE


WORLD = -2
"""The link a contact closes onto: the world (for a fixed base, the base frame)."""

KINDS = {"6d": 6, "3d": 3, "2d": 2}
"""The kinds of closure and their reactions: a weld (R* and M*), a point (R*) and a point of a planar
mechanism (R* along the first two axes of Q')."""


@attrs.frozen
class LoopClosure:
    """A closed chain cut at its end link (eqs. (7)-(11)), or a contact of a link on the world.

    The equivalent open chain ends at link ``end``. Its frame Q (origin ``point`` from the end
    link's CoM and axes ``axes`` as rows, both in the end link's frame) must coincide with the
    frame Q' on link ``other`` (:data:`BASE` or a joint index; ``other_point`` from that link's CoM,
    or from the base origin, and ``other_axes``, in that link's frame). A contact has ``other`` =
    :data:`WORLD`: Q' is fixed in the world, ``other_axes`` in the world frame; its ``end`` may be
    :data:`BASE` (the body of a floating base; ``point`` then from the base origin). ``kind``
    (:data:`KINDS`) says which reactions close it.
    """

    end: int
    other: int
    point: Vec3 = attrs.field(converter=_numbers)
    axes: Mat3 = attrs.field(converter=_number_rows)
    other_point: Vec3 = attrs.field(converter=_numbers)
    other_axes: Mat3 = attrs.field(converter=_number_rows)
    kind: str = attrs.field(default="6d", validator=attrs.validators.in_(tuple(KINDS)))

    @property
    def reactions(self) -> int:
        """The length of this closure's part of Σ."""
        return KINDS[self.kind]

    @property
    def contact(self) -> bool:
        return self.other == WORLD


BASES = ("fixed", "floating")
"""The kinds of base: bolted to the world, or free (Pinocchio's free-flyer)."""

FREE_FLYER_NQ, FREE_FLYER_NV = 7, 6
"""The free-flyer's coordinates (position, unit quaternion x, y, z, w) and velocities (linear,
angular, in the base frame)."""


@attrs.frozen
class BaseBody:
    """The body of a floating base, in the base frame: its mass, ``to_origin`` (r_0, from its
    centre of mass to the base frame's origin, as ``to_joint`` of a link) and its inertia about the
    centre of mass. Its numbers have the conventional codes of link 0 (``m_0``, ``J_0_xx``,
    ``r_0_x``)."""

    mass: Scalar = attrs.field(default=ZERO, converter=scalar)
    to_origin: tuple[Scalar, Scalar, Scalar] = attrs.field(default=(ZERO, ZERO, ZERO), converter=_scalars)
    inertia: tuple[tuple[Scalar, ...], ...] = attrs.field(default=((ZERO,) * 3,) * 3, converter=_scalar_rows)


@attrs.frozen
class Mechanism:
    """A mechanism: named joints in parent-first order, gravity, closing loops and contacts (the
    loops first, in the order of Σ), and the body of its floating base (None for a fixed base)."""

    name: str
    joints: tuple[Joint, ...] = attrs.field(converter=tuple)
    gravity: tuple[Scalar, Scalar, Scalar] = attrs.field(default=DEFAULT_GRAVITY, converter=_scalars)
    loops: tuple[LoopClosure, ...] = attrs.field(default=(), converter=tuple)
    source: str | None = attrs.field(default=None, eq=False)
    base: BaseBody | None = None

    @property
    def n(self) -> int:
        return len(self.joints)

    @property
    def floating(self) -> bool:
        return self.base is not None

    @property
    def nq(self) -> int:
        """The length of q: the joints, and the free-flyer's 7 coordinates first."""
        return self.n + (FREE_FLYER_NQ if self.floating else 0)

    @property
    def nv(self) -> int:
        """The length of v (and of q̈, τ): the joints, and the free-flyer's 6 velocities first."""
        return self.n + (FREE_FLYER_NV if self.floating else 0)

    @property
    def reactions(self) -> int:
        """The length of Σ: the reactions of every loop and contact."""
        return sum(lp.reactions for lp in self.loops)

    def reaction_offsets(self) -> list[int]:
        """Where each loop's (and contact's) reactions start in Σ (0-based), in the order of ``loops``."""
        out, at = [], 0
        for lp in self.loops:
            out.append(at)
            at += lp.reactions
        return out

    def closure_names(self) -> list[str]:
        """``loop #k`` and ``contact #k`` (1-based, as the file numbers its tables), in the order
        of ``loops``."""
        count = {False: 0, True: 0}
        out = []
        for lp in self.loops:
            count[lp.contact] += 1
            out.append(f"{'contact' if lp.contact else 'loop'} #{count[lp.contact]}")
        return out

    def index(self, name: str) -> int:
        for i, j in enumerate(self.joints):
            if j.name == name:
                return i
        raise KeyError(name)

    def path(self, j: int) -> list[int]:
        """The series of "+" joints of link j (Figure 1): the joints from the base to j, in order."""
        out = []
        while j != BASE:
            out.append(j)
            j = self.joints[j].parent
        return out[::-1]

    def children(self, i: int) -> list[int]:
        return [c for c, j in enumerate(self.joints) if j.parent == i]

    def with_parameters(self, **changes: Any) -> "Mechanism":
        return attrs.evolve(self, **changes)

    def numbers(self) -> Iterator[tuple[str, Scalar]]:
        """Every number that may be a symbol, with its conventional code, in the order of the
        parameter vector θ: gravity, then per link its mass, inertia (xx, xy, xz, yy, yz, zz),
        r_ii (to_joint) and r_{p,i} (from_parent)."""
        for k in range(3):
            yield gravity_code(k), self.gravity[k]
        if self.base is not None:  # link 0, the floating base
            yield from self._body_numbers(0, self.base.mass, self.base.inertia, self.base.to_origin)
        for i, jt in enumerate(self.joints, start=1):
            yield from self._body_numbers(i, jt.mass, jt.inertia, jt.to_joint)
            for k in range(3):
                yield from_parent_code(i, k), jt.from_parent[k]

    @staticmethod
    def _body_numbers(i: int, mass: Scalar, inertia: Sequence[Sequence[Scalar]],
                      to_joint: Sequence[Scalar]) -> Iterator[tuple[str, Scalar]]:
        yield mass_code(i), mass
        for k in range(3):
            for l in range(k, 3):
                yield inertia_code(i, k, l), inertia[k][l]
        for k in range(3):
            yield to_joint_code(i, k), to_joint[k]

    def symbols(self) -> tuple[str, ...]:
        """The names of the mechanism's symbols in the order of θ (first occurrence)."""
        return tuple(dict.fromkeys(v.name for _, v in self.numbers() if isinstance(v, Symbol)))


# --------------------------------------------------------------------------------------------
# loading and validation

JOINT_KEYS = {"name", "type", "parent", "axis", "from_parent", "to_joint", "mass", "inertia", "rpy"}
JOINT_REQUIRED = ("name", "axis", "from_parent", "to_joint", "mass", "inertia")
TOP_KEYS = {"name", "gravity", "joint", "loop", "contact", "base", "base_body"}
BASE_BODY_KEYS = {"mass", "com", "inertia"}
LOOP_KEYS = {"end", "closes_on", "end_point", "end_axes", "on_point", "on_axes", "kind"}
LOOP_REQUIRED = ("end", "closes_on", "end_point", "on_point")
CONTACT_KEYS = {"link", "point", "axes", "kind"}
CONTACT_REQUIRED = ("link", "point")
CONSTRAINT_KEYS = {"loop", "contact"}
"""The tables of a constraints file (``--constraints``): the closures of a URDF's mechanism."""
UNIT_TOLERANCE = 1e-9


class Where:
    """The place in a file that an error refers to."""

    def __init__(self, file: str, element: str | None = None):
        self.file = file
        self.element = element

    def error(self, message: str, key: str | None = None) -> InputError:
        return InputError(message, file=self.file, element=self.element, key=key)

    def check_keys(self, table: dict[str, Any], known: set[str], required: Sequence[str] = ()) -> None:
        """Every key of ``table`` is ``known`` and every ``required`` one is there."""
        for key in table:
            if key not in known:
                raise self.error(f"unknown key (expected one of {', '.join(sorted(known))})", key)
        for key in required:
            if key not in table:
                raise self.error("missing key", key)

    def describe(self, key: str | None = None) -> str:
        """``file: element: key 'k'``, as an error message starts."""
        parts = [self.file] + ([self.element] if self.element else []) + ([f"key '{key}'"] if key else [])
        return ": ".join(parts)


def _brief(value: Any) -> str:
    """A value as a message quotes it: at most a few levels and about 60 characters."""
    return _REPR.repr(value)


def _number(where: Where, key: str, value: Any) -> Fraction:
    try:
        return exact(value)
    except TypeError:
        raise where.error(f"expected a number, got {_brief(value)}", key) from None
    except ValueError as exc:
        raise where.error(str(exc), key) from None


def symbol(where: Where, key: str | None, name: str, code: str) -> Symbol:
    """The symbol ``name`` written where the number of conventional code ``code`` goes: an
    identifier, and not of the shape of calcgraph's own codes unless it is ``code`` itself."""
    if not IDENTIFIER.match(name):
        raise where.error(f"a string names a symbol, and {_brief(name)} is not an identifier (letters, "
                          "digits and _, not starting with a digit); write a number without "
                          "quotes", key)
    if GENERATED.match(name) and name != code:
        raise where.error(f"the symbol name {name!r} has the shape of calcgraph's own codes "
                          f"(q_3, H_1_2, P_17) and could collide with a formed quantity; here "
                          f"only {code!r} may have it, or choose a name such as "
                          f"{name.replace('_', '')!r}", key)
    return Symbol(name, where.describe(key))


def _scalar(where: Where, key: str, value: Any, code: str) -> Scalar:
    """A number, or a string naming a symbol (symbolic modelling). A string that reads as a
    decimal number (``"0.25"``) is that number."""
    if isinstance(value, str) and not _DECIMAL.match(value.strip()):
        return symbol(where, key, value, code)
    return _number(where, key, value)


def _vector(where: Where, key: str, value: Any,
            codes: Sequence[str] | None = None) -> tuple[Scalar, Scalar, Scalar]:
    """Three numbers; with ``codes`` (their conventional codes) any of them may be a symbol."""
    if not isinstance(value, list):
        raise where.error(f"expected a list of 3 numbers, got {_brief(value)}", key)
    if len(value) != 3:
        raise where.error(f"expected 3 numbers, got {len(value)}", key)
    if codes is None:
        return tuple(_number(where, key, v) for v in value)  # type: ignore[return-value]
    return tuple(_scalar(where, key, v, c) for v, c in zip(value, codes))  # type: ignore[return-value]


def _matrix(where: Where, key: str, value: Any,
            codes: Sequence[Sequence[str]] | None = None) -> tuple[tuple[Scalar, ...], ...]:
    if not isinstance(value, list) or len(value) != 3 or not all(isinstance(r, list) for r in value):
        raise where.error("expected 3 rows of 3 numbers", key)
    return tuple(_vector(where, key, r, None if codes is None else codes[i])
                 for i, r in enumerate(value))


INERTIA_TOLERANCE = 1e-12
"""The relative part of the tolerance of the physicality check (of the largest moment)."""
INERTIA_ABSOLUTE_TOLERANCE = 1e-15
"""Its absolute part, in kg·m², so that round-off around an all-zero tensor is accepted."""


def inertia_tensor(where: Where, key: str | None, value: Any,
                   link: int | None = None) -> tuple[tuple[Scalar, ...], ...]:
    """3 principal moments or a full symmetric 3x3 (rows), as a 3x3 tensor. With ``link`` (its
    1-based number) an entry may be a symbol (conventional code J_link_ab). Checks the shape and
    the symmetry; :func:`check_physical` checks the moments."""
    codes = None if link is None else [[inertia_code(link, k, l) for l in range(3)] for k in range(3)]
    if isinstance(value, list) and value and all(isinstance(r, list) for r in value):
        m = _matrix(where, key or "inertia", value, codes)
        for i in range(3):
            for j in range(i + 1, 3):
                if m[i][j] != m[j][i]:
                    raise where.error(f"inertia is not symmetric: element ({i + 1},{j + 1}) = "
                                      f"{show(m[i][j])} but ({j + 1},{i + 1}) = {show(m[j][i])}", key)
        return m
    v = _vector(where, key or "inertia", value, None if codes is None else [codes[k][k] for k in range(3)])
    return ((v[0], ZERO, ZERO), (ZERO, v[1], ZERO), (ZERO, ZERO, v[2]))


def physical_defect(m: Sequence[Sequence[Scalar]]) -> str | None:
    """What makes the numeric inertia tensor ``m`` one that no rigid body has (a negative
    principal moment, or J1 + J2 < J3), beyond the tolerance; None when it is physical or not all
    numeric (a symbolic tensor is not checked)."""
    if is_symbolic(m):
        return None
    import numpy as np

    moments = sorted(float(x) for x in np.linalg.eigvalsh(np.array(m, dtype=float)))
    tol = INERTIA_TOLERANCE * max(abs(x) for x in moments) + INERTIA_ABSOLUTE_TOLERANCE
    a, b, c = moments
    text = ", ".join(f"{x:.6g}" for x in moments)
    if a < -tol:
        return f"principal moments {text}: a negative moment"
    if a + b < c - tol:
        return f"principal moments {text} break the triangle inequality (J1 + J2 >= J3)"
    return None


def check_physical(where: Where, key: str | None, m: Sequence[Sequence[Scalar]]) -> None:
    """Warn (:class:`~compiler.errors.InputWarning`; an error under ``--strict``) when the
    inertia tensor ``m`` is not physical. Real robot files carry such placeholders, and the
    model can still be formed from them."""
    defect = physical_defect(m)
    if defect is not None:
        warnings.warn(InputWarning(f"inertia is not physical: {defect}; the model is formed with "
                                   "it as it is", file=where.file, element=where.element, key=key),
                      stacklevel=2)


def validate_inertia(where: Where, key: str | None, value: Any,
                     link: int | None = None) -> tuple[tuple[Scalar, ...], ...]:
    """:func:`inertia_tensor`, then :func:`check_physical`."""
    m = inertia_tensor(where, key, value, link)
    check_physical(where, key, m)
    return m


def _unit_axis(where: Where, key: str, value: Any) -> Vec3:
    v = _vector(where, key, value)
    norm = math.sqrt(sum(float(x) ** 2 for x in v))
    if abs(norm - 1.0) > UNIT_TOLERANCE:
        raise where.error(f"axis must have unit length (within {UNIT_TOLERANCE:g}), its length is "
                          f"{norm:.12g}", key)
    return v


def _frame_axes(where: Where, key: str, value: Any) -> Mat3:
    """Three axes as rows: orthonormal (within UNIT_TOLERANCE) and right-handed."""
    m = _matrix(where, key, value)
    for i in range(3):
        for j in range(3):
            d = sum(float(m[i][k]) * float(m[j][k]) for k in range(3))
            if abs(d - (1.0 if i == j else 0.0)) > UNIT_TOLERANCE:
                what = f"row {i + 1} has length {math.sqrt(d):.12g}" if i == j else \
                    f"rows {i + 1} and {j + 1} have dot product {d:.6g}"
                raise where.error(f"the axes are not orthonormal (within {UNIT_TOLERANCE:g}): {what}",
                                  key)
    f = [[float(x) for x in row] for row in m]
    det = (f[0][0] * (f[1][1] * f[2][2] - f[1][2] * f[2][1])
           - f[0][1] * (f[1][0] * f[2][2] - f[1][2] * f[2][0])
           + f[0][2] * (f[1][0] * f[2][1] - f[1][1] * f[2][0]))
    if det < 0:
        raise where.error("the axes form a left-handed frame; row 3 must be row 1 × row 2", key)
    return m


def mechanism_from_dict(data: dict[str, Any], file: str = "<mechanism>") -> Mechanism:
    """Validate the parsed TOML tables of a mechanism file and build the :class:`Mechanism`."""
    top = Where(file)
    for key in data:
        if key not in TOP_KEYS:
            raise top.error(f"unknown key (expected one of {', '.join(sorted(TOP_KEYS))})", key)
    if "name" not in data:
        raise top.error("missing key", "name")
    if not isinstance(data["name"], str) or not data["name"].strip():
        raise top.error("expected a non-empty string", "name")
    gravity = (_vector(top, "gravity", data["gravity"], [gravity_code(k) for k in range(3)])
               if "gravity" in data else DEFAULT_GRAVITY)
    tables = data.get("joint")
    if tables is None:
        raise top.error("missing key: a mechanism needs at least one [[joint]] table", "joint")
    if not isinstance(tables, list) or not tables or not all(isinstance(t, dict) for t in tables):
        raise top.error("expected one or more [[joint]] tables", "joint")
    joints: list[Joint] = []
    names: dict[str, int] = {}
    for i, t in enumerate(tables):
        label = t.get("name") if isinstance(t.get("name"), str) else None
        where = Where(file, f"joint '{label}'" if label else f"joint #{i + 1}")
        where.check_keys(t, JOINT_KEYS, JOINT_REQUIRED)
        name = t["name"]
        if not isinstance(name, str) or not name.strip():
            raise where.error("expected a non-empty string", "name")
        if name == "base":
            raise where.error("'base' is reserved for the fixed base", "name")
        if name in names:
            raise where.error(f"duplicate joint name (joint #{names[name] + 1} has it too)", "name")
        kind = t.get("type", "revolute")
        continuous = kind == "continuous"
        try:
            jtype = JointType("revolute" if continuous else kind)
        except ValueError:
            raise where.error(f"unknown joint type {_brief(kind)} (expected 'revolute', 'continuous' "
                              "or 'prismatic')", "type") from None
        if "parent" in t:
            pname = t["parent"]
            if not isinstance(pname, str):
                raise where.error(f"expected a joint name or 'base', got {_brief(pname)}", "parent")
            if pname == "base":
                parent = BASE
            elif pname in names:
                parent = names[pname]
            elif any(isinstance(u.get("name"), str) and u.get("name") == pname for u in tables[i:]):
                raise where.error(f"parent '{pname}' comes later in the file; a parent must come "
                                  "before its children", "parent")
            else:
                raise where.error(f"unknown parent '{pname}'", "parent")
        else:
            parent = i - 1 if i > 0 else BASE
        axis = _unit_axis(where, "axis", t["axis"])
        link = i + 1
        from_parent = _vector(where, "from_parent", t["from_parent"],
                              [from_parent_code(link, k) for k in range(3)])
        to_joint = _vector(where, "to_joint", t["to_joint"], [to_joint_code(link, k) for k in range(3)])
        mass = _scalar(where, "mass", t["mass"], mass_code(link))
        if isinstance(mass, Fraction) and mass < 0:
            raise where.error(f"mass must not be negative, got {float(mass):g}", "mass")
        inertia = validate_inertia(where, "inertia", t["inertia"], link)
        rotation = IDENTITY
        if "rpy" in t:
            rpy = _vector(where, "rpy", t["rpy"])
            rotation = rotation_from_rpy(rpy)
        names[name] = i
        joints.append(Joint(name, jtype, parent, axis, from_parent, to_joint, mass, inertia, rotation,
                            continuous))
    mech = Mechanism(data["name"], tuple(joints), gravity, (), file, _base_body(top, data))
    check_symbols(mech)
    return with_closures(mech, data, file)


def _base_body(top: Where, data: dict[str, Any]) -> BaseBody | None:
    """The body of a floating base (``base = "floating"`` and an optional ``[base_body]``), or None."""
    kind = data.get("base", "fixed")
    if kind not in BASES:
        raise top.error(f"expected 'fixed' or 'floating', got {_brief(kind)}", "base")
    table = data.get("base_body")
    if kind == "fixed":
        if table is not None:
            raise top.error("a [base_body] table needs base = \"floating\" (a fixed base's body "
                            "does not move)", "base_body")
        return None
    if table is None:
        return BaseBody()
    where = Where(top.file, "base_body")
    if not isinstance(table, dict):
        raise top.error("expected a [base_body] table", "base_body")
    where.check_keys(table, BASE_BODY_KEYS)
    mass = _scalar(where, "mass", table.get("mass", 0), mass_code(0))
    if isinstance(mass, Fraction) and mass < 0:
        raise where.error(f"mass must not be negative, got {float(mass):g}", "mass")
    com = _vector(where, "com", table.get("com", [0, 0, 0]))
    inertia = validate_inertia(where, "inertia", table.get("inertia", [0, 0, 0]), 0)
    return BaseBody(mass, tuple(-c for c in com), inertia)  # type: ignore[arg-type]


def with_base(mech: Mechanism, base: str | None, where: str = "--base") -> Mechanism:
    """``mech`` with the base ``base`` ("fixed" or "floating"; None keeps the mechanism's own): a
    fixed base drops the base's body, a floating one keeps it (a massless body for a mechanism
    that had none)."""
    if base is None:
        return mech
    if base not in BASES:
        raise InputError(f"expected 'fixed' or 'floating', got {_brief(base)}", file=where)
    if base == "fixed":
        fixed = attrs.evolve(mech, base=None)
        check_closures(fixed, where)
        return fixed
    return mech if mech.floating else attrs.evolve(mech, base=BaseBody())


@attrs.frozen
class Place:
    """Where a named frame of a closure's table is: on link ``link`` (a joint index or
    :data:`BASE`), its axes ``rotation`` (columns, in the link's frame) and its origin ``origin``
    (from the link's CoM, or from the base origin for the base), so that a point p given in the
    frame is ``rotation``·p + ``origin`` in the link's terms. A mechanism file names its links
    (joints' names, points from the CoM: the identity); a URDF's constraints file names the URDF's
    links, whose frames :func:`compiler.urdf.read_urdf` places on the bodies they are merged into."""

    link: int
    rotation: Mat3 = attrs.field(default=IDENTITY, converter=_number_rows)
    origin: Vec3 = attrs.field(default=(ZERO, ZERO, ZERO), converter=_numbers)

    def point(self, p: Sequence[Fraction]) -> Vec3:
        return tuple(sum((self.rotation[k][l] * p[l] for l in range(3)), self.origin[k])  # type: ignore[misc]
                     for k in range(3))

    def axes(self, rows: Mat3) -> Mat3:
        """Axes given as rows in the frame, as rows in the link's frame."""
        return tuple(tuple(sum((self.rotation[k][l] * row[l] for l in range(3)), ZERO) for k in range(3))
                     for row in rows)  # type: ignore[return-value]


def _place(where: Where, key: str, value: Any, mech: Mechanism, places: dict[str, Place] | None,
           allow_base: bool) -> Place:
    """The link named ``value`` (``places`` names them; None: the mechanism's joints and "base")."""
    if not isinstance(value, str):
        raise where.error(f"expected a link name or 'base', got {_brief(value)}", key)
    if places is not None and value in places:
        place = places[value]
    elif value == "base":
        place = Place(BASE)
    elif places is None and any(j.name == value for j in mech.joints):
        place = Place(mech.index(value))
    else:
        raise where.error(f"unknown link '{value}'", key)
    if place.link == BASE and not allow_base:
        raise where.error("the end link cannot be the base", key)
    return place


def with_closures(mech: Mechanism, data: dict[str, Any], file: str,
                  places: dict[str, Place] | None = None) -> Mechanism:
    """``mech`` with the ``[[loop]]`` and ``[[contact]]`` tables of ``data`` (a mechanism file's or
    a constraints file's), validated (:func:`check_closures`)."""
    loops: list[LoopClosure] = []
    for what, keys, required, build in (("loop", LOOP_KEYS, LOOP_REQUIRED, _loop),
                                        ("contact", CONTACT_KEYS, CONTACT_REQUIRED, _contact)):
        tables = data.get(what)
        if tables is None:
            continue
        if not isinstance(tables, list) or not tables or not all(isinstance(t, dict) for t in tables):
            raise InputError(f"expected [[{what}]] tables", file=file, key=what)
        for i, t in enumerate(tables):
            where = Where(file, f"{what} #{i + 1}")
            where.check_keys(t, keys, required)
            kind = t.get("kind", "6d")
            if kind not in KINDS:
                raise where.error(f"expected one of {', '.join(repr(k) for k in KINDS)}, got {_brief(kind)}",
                                  "kind")
            loops.append(build(where, t, mech, places, kind))
    if not loops:
        return mech
    out = attrs.evolve(mech, loops=tuple(mech.loops) + tuple(loops))
    check_closures(out, file)
    return out


def _loop(where: Where, t: dict[str, Any], mech: Mechanism, places: dict[str, Place] | None,
          kind: str) -> LoopClosure:
    end = _place(where, "end", t["end"], mech, places, allow_base=False)
    other = _place(where, "closes_on", t["closes_on"], mech, places, allow_base=True)
    if other.link == end.link:
        raise where.error(f"the end link '{t['end']}' cannot close onto itself (a loop joins two links)",
                          "closes_on")
    point = end.point(_vector(where, "end_point", t["end_point"]))  # type: ignore[arg-type]
    other_point = other.point(_vector(where, "on_point", t["on_point"]))  # type: ignore[arg-type]
    axes = end.axes(_frame_axes(where, "end_axes", t["end_axes"]) if "end_axes" in t else IDENTITY)
    other_axes = other.axes(_frame_axes(where, "on_axes", t["on_axes"]) if "on_axes" in t else IDENTITY)
    return LoopClosure(end.link, other.link, point, axes, other_point, other_axes, kind)


def _contact(where: Where, t: dict[str, Any], mech: Mechanism, places: dict[str, Place] | None,
             kind: str) -> LoopClosure:
    link = _place(where, "link", t["link"], mech, places, allow_base=True)
    point = link.point(_vector(where, "point", t["point"]))  # type: ignore[arg-type]
    axes = _frame_axes(where, "axes", t["axes"]) if "axes" in t else IDENTITY
    return LoopClosure(link.link, WORLD, point, IDENTITY, (ZERO, ZERO, ZERO), axes, kind)


def loop_chain(mech: Mechanism, loop: LoopClosure) -> list[tuple[int, int]]:
    """The joints of the closed chain in the order of the equivalent open chain, from the link
    ``loop.other`` to the end link, each with its side: ``(joint, +1)`` for a joint in the end link's
    series of "+" joints, ``(joint, -1)`` for one in the other link's series. Joints that both
    series share move the two closing frames alike once the chain is closed and are not in the
    loop (:func:`shared_joints`). A contact's chain is its link's series (on a floating base the
    free-flyer too moves the link against the world: :func:`moves_base`)."""
    to_end = mech.path(loop.end)
    to_other = mech.path(loop.other) if loop.other >= 0 else []
    shared = set(to_end) & set(to_other)
    return ([(j, -1) for j in reversed(to_other) if j not in shared]
            + [(j, +1) for j in to_end if j not in shared])


def shared_joints(mech: Mechanism, loop: LoopClosure) -> list[int]:
    """The joints in both links' series (base first): each turns ρ and ρ' alike, which moves ρ
    against ρ' only while they are apart (e × (ρ − ρ') per unit rate, zero once closed)."""
    to_other = set(mech.path(loop.other)) if loop.other >= 0 else set()
    return [j for j in mech.path(loop.end) if j in to_other]


def moves_base(mech: Mechanism, loop: LoopClosure) -> bool:
    """Whether the free-flyer is in the loop: a contact of a floating mechanism (its base moves
    the link against the world). A loop between two bodies of a floating mechanism shares it."""
    return mech.floating and loop.contact


def check_closures(mech: Mechanism, file: str | None = None) -> None:
    """Every loop and contact of ``mech`` can hold its reactions: a contact on the base needs a
    floating base (a fixed base is the world), and a loop needs at least as many joints as it has
    reactions, which must move its closing frame independently in the directions of its reactions
    at a generic configuration (the rank of its Jacobian, at random configurations): otherwise some
    reaction could take any value, and no model determines it (with parallel axes, a planar
    mechanism's point moves in its plane only: a planar loop is ``kind = "2d"``)."""
    names = mech.closure_names()
    for name, loop in zip(names, mech.loops):  # what the tables say, before what the joints allow
        if loop.contact and loop.end == BASE and not mech.floating:
            raise Where(file or mech.source or mech.name, name).error(
                "a contact on the base needs a floating base (a fixed base is the world already)", "link")
    for name, loop in zip(names, mech.loops):
        where = Where(file or mech.source or mech.name, name)
        dof = len(loop_chain(mech, loop)) + (FREE_FLYER_NV if moves_base(mech, loop) else 0)
        key = "link" if loop.contact else "end"
        reactions = f"its {loop.reactions} reactions (kind '{loop.kind}')"
        if dof < loop.reactions:
            between = "the link and the world" if loop.contact else "its two links"
            raise where.error(f"{between} are joined by {dof} joint{'s' if dof != 1 else ''}; {reactions} "
                              f"need at least {loop.reactions} (a loop needs as many joints as the "
                              "reactions it makes independent)", key)
        rank = generic_rank(mech, loop)
        if rank is not None and rank < loop.reactions:
            planar = "; a planar loop is kind = \"2d\"" if loop.kind == "3d" and rank == 2 else ""
            raise where.error(f"{reactions} are not independent: its joints move the closing frame in "
                              f"only {rank} of those {loop.reactions} directions at any configuration "
                              f"(its Jacobian's rank at random configurations){planar}", "kind")


RANK_SAMPLES = 3
"""How many random configurations :func:`generic_rank` tries."""


def generic_rank(mech: Mechanism, loop: LoopClosure) -> int | None:
    """The rank of the loop's Jacobian over its own joints (:func:`chain_jacobian`) at random
    configurations: the rank it has almost everywhere. None when its geometry holds symbols."""
    if is_symbolic([[jt.from_parent, jt.to_joint] for jt in mech.joints]):
        return None
    import numpy as np

    rng = np.random.default_rng(0)
    best = 0
    for _ in range(RANK_SAMPLES):
        J = chain_jacobian(mech, loop, rng.uniform(-np.pi, np.pi, mech.n))
        scale = max(1.0, float(np.abs(J).max()))
        best = max(best, int(np.linalg.matrix_rank(J, tol=1e-9 * scale)))
    return best


def chain_jacobian(mech: Mechanism, loop: LoopClosure, q) -> Any:
    """The loop's Jacobian at the joint coordinates ``q`` (floats; a floating base at rest in the
    world's axes), over its chain (:func:`loop_chain`) and, for a contact of a floating base, the
    free-flyer's six velocities: the rows of Σ (:attr:`LoopClosure.kind`), the velocity of ρ
    against ρ' and the angular velocity of m against o in Q' components; one column per joint of
    the chain (free-flyer first). Used to check the loop (:func:`check_closures`); the forms
    (:mod:`compiler.forms.closing`) form it exactly."""
    import numpy as np

    def arr(v: Any) -> Any:
        return np.array([[float(x) for x in r] for r in v] if isinstance(v[0], (tuple, list)) else
                        [float(x) for x in v])

    R: list[Any] = []
    O: list[Any] = []
    for i, jt in enumerate(mech.joints):
        p = jt.parent
        Rp, Op = (np.eye(3), np.zeros(3)) if p == BASE else (R[p], O[p])
        e, A0 = arr(jt.axis), arr(jt.rotation)
        d = arr(jt.from_parent) - (arr(mech.joints[p].to_joint) if p != BASE else 0)
        if jt.revolute:
            K = np.array([[0, -e[2], e[1]], [e[2], 0, -e[0]], [-e[1], e[0], 0]])
            R.append(Rp @ A0 @ (np.eye(3) + np.sin(q[i]) * K + (1 - np.cos(q[i])) * K @ K))
        else:
            R.append(Rp @ A0)
            d = d + q[i] * (A0 @ e)
        O.append(Op + Rp @ d)

    def where(link: int, point: Any) -> Any:
        if link < 0:
            return arr(point)
        return O[link] + R[link] @ (arr(point) - arr(mech.joints[link].to_joint))

    rho, rho_o = where(loop.end, loop.point), where(loop.other, loop.other_point)
    C = arr(loop.other_axes) @ (R[loop.other].T if loop.other >= 0 else np.eye(3))  # rows: Q' in the world
    cols = []
    if moves_base(mech, loop):
        cols += [np.concatenate([C @ e, np.zeros(3)]) for e in np.eye(3)]
        cols += [np.concatenate([C @ np.cross(e, rho), C @ e]) for e in np.eye(3)]
    for j, side in loop_chain(mech, loop):
        jt = mech.joints[j]
        e = R[j] @ arr(jt.axis)
        if jt.revolute:
            cols.append(side * np.concatenate([C @ np.cross(e, (rho if side > 0 else rho_o) - O[j]), C @ e]))
        else:
            cols.append(side * np.concatenate([C @ e, np.zeros(3)]))
    J = np.array(cols).T if cols else np.zeros((6, 0))
    return J[:loop.reactions]


SYMBOLIC_CHOICES = ("inertial", "all")
"""What ``--symbolic`` makes symbols: ``inertial`` (the default) every non-zero mass and inertia
entry; ``all`` also every non-zero length (r_ii, r_{p,i}) and gravity."""


def make_symbolic(mech: Mechanism, which: str = "inertial") -> Mechanism:
    """The mechanism with every non-zero number of the kind ``which`` (:data:`SYMBOLIC_CHOICES`)
    replaced by a symbol named by its conventional code (``m_3``, ``J_3_xx``, ``r_3_z``,
    ``p_3_y``, ``g_z``): symbolic modelling, in which only the zero values are prescribed
    (section 2.2.1). Numbers that are already symbols stay as they are."""
    if which not in SYMBOLIC_CHOICES:
        raise InputError(f"expected one of {', '.join(SYMBOLIC_CHOICES)}, got {_brief(which)}",
                         file="--symbolic")
    origin = f"{mech.source or mech.name}: --symbolic"

    def sym(code: str, value: Scalar) -> Scalar:
        return value if isinstance(value, Symbol) or value == 0 else Symbol(code, origin)

    joints = []
    for i, jt in enumerate(mech.joints, start=1):
        changes: dict[str, Any] = {
            "mass": sym(mass_code(i), jt.mass),
            "inertia": [[sym(inertia_code(i, k, l), jt.inertia[k][l]) for l in range(3)] for k in range(3)]}
        if which == "all":
            changes["to_joint"] = [sym(to_joint_code(i, k), jt.to_joint[k]) for k in range(3)]
            changes["from_parent"] = [sym(from_parent_code(i, k), jt.from_parent[k]) for k in range(3)]
        joints.append(attrs.evolve(jt, **changes))
    gravity = mech.gravity
    if which == "all":
        gravity = tuple(sym(gravity_code(k), g) for k, g in enumerate(mech.gravity))  # type: ignore
    base = mech.base
    if base is not None:
        base = BaseBody(sym(mass_code(0), base.mass),
                        [sym(to_joint_code(0, k), x) for k, x in enumerate(base.to_origin)]
                        if which == "all" else base.to_origin,
                        [[sym(inertia_code(0, k, l), base.inertia[k][l]) for l in range(3)] for k in range(3)])
    out = attrs.evolve(mech, joints=tuple(joints), gravity=gravity, base=base)
    check_symbols(out)
    return out


def with_values(mech: Mechanism, values: Any) -> Mechanism:
    """The numeric mechanism with each symbol replaced by its value in ``values`` (a mapping of
    names to numbers, converted exactly). Every symbol needs a value."""
    missing = [n for n in mech.symbols() if n not in values]
    if missing:
        raise InputError(f"no value for {', '.join(missing)}", file=mech.source or mech.name)

    def num(x: Scalar) -> Scalar:
        return exact(values[x.name]) if isinstance(x, Symbol) else x

    joints = tuple(attrs.evolve(jt, mass=num(jt.mass), inertia=[[num(x) for x in r] for r in jt.inertia],
                                to_joint=[num(x) for x in jt.to_joint],
                                from_parent=[num(x) for x in jt.from_parent]) for jt in mech.joints)
    base = mech.base
    if base is not None:
        base = BaseBody(num(base.mass), [num(x) for x in base.to_origin],
                        [[num(x) for x in r] for r in base.inertia])
    return attrs.evolve(mech, joints=joints, gravity=[num(g) for g in mech.gravity], base=base)


def check_symbols(mech: Mechanism) -> None:
    """A symbol named like the conventional code of another number (``J_2_xx`` written as link
    3's mass) is that number's parameter: allowed when that number is the same symbol, refused
    otherwise, naming where the symbol was written."""
    slots = dict(mech.numbers())
    for code, value in mech.numbers():
        if not isinstance(value, Symbol) or value.name == code or value.name not in slots:
            continue
        other = slots[value.name]
        if other != value:
            what = f"the number {show(other)}" if not isinstance(other, Symbol) else f"the symbol '{other.name}'"
            raise InputError(f"the symbol '{value.name}' is the conventional code of another "
                             f"parameter, which is {what}; choose another name",
                             file=value.origin or mech.source or "<mechanism>")


def add_parameter(graph: "CalculatingGraph", code: str, value: Scalar) -> str:
    """Add one mechanism number to ``graph`` as a type-1 variable (section 3) and return the code
    that formulas use for it.

    A number becomes the variable ``code`` (its conventional code, e.g. from :func:`mass_code`)
    with its exact value (numeric-symbolic modelling). A :class:`Symbol` becomes the variable
    named by the symbol, without a value (symbolic modelling), added once however often the
    symbol occurs. Every form creates every mechanism number through this function.
    """
    from .graph import VarType

    if isinstance(value, Symbol):
        if value.name in graph:
            var = graph[value.name]
            if var.type == VarType.PARAMETER and var.value is None:
                return value.name
            raise InputError(f"the symbol '{value.name}' has the name of a formed quantity; "
                             "choose another name", file=value.origin or "<mechanism>")
        graph.add_parameter(value.name, None)
        return value.name
    if code in graph:
        raise InputError(f"the parameter '{code}' is already in the model (a symbol of that name?)")
    graph.add_parameter(code, exact(value))
    return code


def principal(values: Sequence[Fraction]) -> Mat3:
    """A diagonal inertia tensor from three principal moments."""
    a, b, c = (exact(v) for v in values)
    return ((a, ZERO, ZERO), (ZERO, b, ZERO), (ZERO, ZERO, c))
