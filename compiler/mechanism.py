"""The mechanism description: joints and links with exact parameters, loaded from TOML.

The TOML schema is a contract that other tools write (see README, "The mechanism format"):

.. code-block:: toml

    name = "industrial-6dof"
    gravity = [0.0, 0.0, -9.81]

    [[joint]]
    name = "q1"              # also names the link it moves
    type = "revolute"        # or "prismatic"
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
orthonormal and right-handed; the loop must hold at least six joints.
"""

from __future__ import annotations

import enum
import math
import tomllib
from decimal import Decimal
from fractions import Fraction
from pathlib import Path
from typing import Any, Sequence

import attrs

from .errors import InputError
from .numbers import IDENTITY, ZERO, Mat3, Vec3, exact, rotation_from_rpy

BASE = -1
"""The parent index of a joint that sits on the base."""

DEFAULT_GRAVITY: Vec3 = (ZERO, ZERO, Fraction("-9.81"))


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
    type: JointType
    parent: int
    axis: Vec3
    from_parent: Vec3
    to_joint: Vec3
    mass: Fraction
    inertia: Mat3
    rotation: Mat3 = IDENTITY

    @property
    def revolute(self) -> bool:
        return self.type is JointType.REVOLUTE


@attrs.frozen
class LoopClosure:
    """A closed chain cut at its end link (eqs. (7)-(11)).

    The equivalent open chain ends at link ``end``. Its frame Q (origin ``point`` from the end
    link's CoM and axes ``axes`` as rows, both in the end link's frame) must coincide with the
    frame Q' on link ``other`` (:data:`BASE` or a joint index; ``other_point`` from that link's CoM,
    or from the base origin, and ``other_axes``, in that link's frame).
    """

    end: int
    other: int
    point: Vec3
    axes: Mat3
    other_point: Vec3
    other_axes: Mat3


@attrs.frozen
class Mechanism:
    """A mechanism: named joints in parent-first order, gravity, and closing loops."""

    name: str
    joints: tuple[Joint, ...]
    gravity: Vec3 = DEFAULT_GRAVITY
    loops: tuple[LoopClosure, ...] = ()
    source: str | None = attrs.field(default=None, eq=False)

    @property
    def n(self) -> int:
        return len(self.joints)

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


# --------------------------------------------------------------------------------------------
# loading and validation

JOINT_KEYS = {"name", "type", "parent", "axis", "from_parent", "to_joint", "mass", "inertia", "rpy"}
JOINT_REQUIRED = ("name", "axis", "from_parent", "to_joint", "mass", "inertia")
TOP_KEYS = {"name", "gravity", "joint", "loop"}
LOOP_KEYS = {"end", "closes_on", "end_point", "end_axes", "on_point", "on_axes"}
LOOP_REQUIRED = ("end", "closes_on", "end_point", "on_point")
UNIT_TOLERANCE = 1e-9


class _Where:
    """The place in a file that an error refers to."""

    def __init__(self, file: str, element: str | None = None):
        self.file = file
        self.element = element

    def error(self, message: str, key: str | None = None) -> InputError:
        return InputError(message, file=self.file, element=self.element, key=key)


def _number(where: _Where, key: str, value: Any) -> Fraction:
    try:
        return exact(value)
    except TypeError:
        raise where.error(f"expected a number, got {value!r}", key) from None
    except ValueError as exc:
        raise where.error(str(exc), key) from None


def _vector(where: _Where, key: str, value: Any) -> Vec3:
    if not isinstance(value, list):
        raise where.error(f"expected a list of 3 numbers, got {value!r}", key)
    if len(value) != 3:
        raise where.error(f"expected 3 numbers, got {len(value)}", key)
    return tuple(_number(where, key, v) for v in value)  # type: ignore[return-value]


def _matrix(where: _Where, key: str, value: Any) -> Mat3:
    if not isinstance(value, list) or len(value) != 3 or not all(isinstance(r, list) for r in value):
        raise where.error("expected 3 rows of 3 numbers", key)
    return tuple(_vector(where, key, r) for r in value)  # type: ignore[return-value]


def validate_inertia(where: _Where, key: str, value: Any) -> Mat3:
    """3 principal moments or a full symmetric 3x3, physical: positive semidefinite and obeying
    the triangle inequality of its principal moments."""
    if isinstance(value, list) and value and all(isinstance(r, list) for r in value):
        m = _matrix(where, key, value)
        for i in range(3):
            for j in range(i + 1, 3):
                if m[i][j] != m[j][i]:
                    raise where.error(f"inertia is not symmetric: element ({i + 1},{j + 1}) = "
                                      f"{float(m[i][j])} but ({j + 1},{i + 1}) = {float(m[j][i])}", key)
        import numpy as np

        moments = [float(v) for v in np.linalg.eigvalsh(np.array(m, dtype=float))]
    else:
        v = _vector(where, key, value)
        m = ((v[0], ZERO, ZERO), (ZERO, v[1], ZERO), (ZERO, ZERO, v[2]))
        moments = [float(x) for x in v]
    scale = max([abs(x) for x in moments] + [1e-300])
    tol = 1e-12 * scale
    if any(x < -tol for x in moments):
        raise where.error(f"inertia is not physical: negative principal moment "
                          f"{min(moments):.6g}", key)
    a, b, c = sorted(moments)
    if a + b < c - tol:
        raise where.error(f"inertia is not physical: principal moments {a:.6g}, {b:.6g}, {c:.6g} "
                          f"break the triangle inequality", key)
    return m


def _unit_axis(where: _Where, key: str, value: Any) -> Vec3:
    v = _vector(where, key, value)
    norm = math.sqrt(sum(float(x) ** 2 for x in v))
    if abs(norm - 1.0) > UNIT_TOLERANCE:
        raise where.error(f"axis must have unit length (within {UNIT_TOLERANCE:g}), its length is "
                          f"{norm:.12g}", key)
    return v


def _frame_axes(where: _Where, key: str, value: Any) -> Mat3:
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


def load_mechanism(path: str | Path) -> Mechanism:
    """Read and validate a mechanism file (TOML, or URDF by its ``.urdf`` suffix)."""
    path = Path(path)
    if path.suffix.lower() == ".urdf":
        from .urdf import load_urdf

        return load_urdf(path)
    file = str(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"), parse_float=Decimal)
    except FileNotFoundError:
        raise InputError("no such file", file=file) from None
    except IsADirectoryError:
        raise InputError("is a directory, not a mechanism file", file=file) from None
    except UnicodeDecodeError:
        raise InputError("not a text file", file=file) from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"not valid TOML: {exc}", file=file) from None
    return mechanism_from_dict(data, file)


def mechanism_from_dict(data: dict[str, Any], file: str = "<mechanism>") -> Mechanism:
    """Validate the parsed TOML tables of a mechanism file and build the :class:`Mechanism`."""
    top = _Where(file)
    for key in data:
        if key not in TOP_KEYS:
            raise top.error(f"unknown key (expected one of {', '.join(sorted(TOP_KEYS))})", key)
    if "name" not in data:
        raise top.error("missing key", "name")
    if not isinstance(data["name"], str) or not data["name"].strip():
        raise top.error("expected a non-empty string", "name")
    gravity = _vector(top, "gravity", data["gravity"]) if "gravity" in data else DEFAULT_GRAVITY
    tables = data.get("joint")
    if tables is None:
        raise top.error("missing key: a mechanism needs at least one [[joint]] table", "joint")
    if not isinstance(tables, list) or not tables or not all(isinstance(t, dict) for t in tables):
        raise top.error("expected one or more [[joint]] tables", "joint")
    joints: list[Joint] = []
    names: dict[str, int] = {}
    for i, t in enumerate(tables):
        label = t.get("name") if isinstance(t.get("name"), str) else None
        where = _Where(file, f"joint '{label}'" if label else f"joint #{i + 1}")
        for key in t:
            if key not in JOINT_KEYS:
                raise where.error(f"unknown key (expected one of {', '.join(sorted(JOINT_KEYS))})", key)
        for key in JOINT_REQUIRED:
            if key not in t:
                raise where.error("missing key", key)
        name = t["name"]
        if not isinstance(name, str) or not name.strip():
            raise where.error("expected a non-empty string", "name")
        if name == "base":
            raise where.error("'base' is reserved for the fixed base", "name")
        if name in names:
            raise where.error(f"duplicate joint name (joint #{names[name] + 1} has it too)", "name")
        kind = t.get("type", "revolute")
        try:
            jtype = JointType(kind)
        except ValueError:
            raise where.error(f"unknown joint type {kind!r} (expected 'revolute' or 'prismatic')",
                              "type") from None
        if "parent" in t:
            pname = t["parent"]
            if not isinstance(pname, str):
                raise where.error(f"expected a joint name or 'base', got {pname!r}", "parent")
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
        from_parent = _vector(where, "from_parent", t["from_parent"])
        to_joint = _vector(where, "to_joint", t["to_joint"])
        mass = _number(where, "mass", t["mass"])
        if mass < 0:
            raise where.error(f"mass must not be negative, got {float(mass):g}", "mass")
        inertia = validate_inertia(where, "inertia", t["inertia"])
        rotation = IDENTITY
        if "rpy" in t:
            rpy = _vector(where, "rpy", t["rpy"])
            rotation = rotation_from_rpy(rpy)
        names[name] = i
        joints.append(Joint(name, jtype, parent, axis, from_parent, to_joint, mass, inertia, rotation))
    mech = Mechanism(data["name"], tuple(joints), gravity, (), file)
    if "loop" in data:
        mech = attrs.evolve(mech, loops=_loops(data["loop"], mech, file))
    return mech


def _link(where: _Where, key: str, value: Any, mech: Mechanism, allow_base: bool) -> int:
    if not isinstance(value, str):
        raise where.error(f"expected a link (joint) name or 'base', got {value!r}", key)
    if value == "base":
        if allow_base:
            return BASE
        raise where.error("the end link cannot be the base", key)
    try:
        return mech.index(value)
    except KeyError:
        raise where.error(f"unknown link '{value}'", key) from None


def _loops(tables: Any, mech: Mechanism, file: str) -> tuple[LoopClosure, ...]:
    if not isinstance(tables, list) or not tables or not all(isinstance(t, dict) for t in tables):
        raise InputError("expected a [[loop]] table", file=file, key="loop")
    if len(tables) > 1:
        raise InputError(f"{len(tables)} [[loop]] tables; calcgraph closes one chain per mechanism",
                         file=file, element="loop #2", key="loop")
    loops = []
    for i, t in enumerate(tables):
        where = _Where(file, f"loop #{i + 1}")
        for key in t:
            if key not in LOOP_KEYS:
                raise where.error(f"unknown key (expected one of {', '.join(sorted(LOOP_KEYS))})", key)
        for key in LOOP_REQUIRED:
            if key not in t:
                raise where.error("missing key", key)
        end = _link(where, "end", t["end"], mech, allow_base=False)
        other = _link(where, "closes_on", t["closes_on"], mech, allow_base=True)
        if other == end:
            raise where.error(f"the end link '{t['end']}' cannot close onto itself", "closes_on")
        point = _vector(where, "end_point", t["end_point"])
        other_point = _vector(where, "on_point", t["on_point"])
        axes = _frame_axes(where, "end_axes", t["end_axes"]) if "end_axes" in t else IDENTITY
        other_axes = _frame_axes(where, "on_axes", t["on_axes"]) if "on_axes" in t else IDENTITY
        loop = LoopClosure(end, other, point, axes, other_point, other_axes)
        count = len(loop_chain(mech, loop))
        if count < 6:
            raise where.error(f"the closed chain from '{t['closes_on']}' to '{t['end']}' has {count} "
                              f"joint{'s' if count != 1 else ''}; closing a chain takes at least six "
                              "(the supplementary set of eq. (7))", "end")
        loops.append(loop)
    return tuple(loops)


def loop_chain(mech: Mechanism, loop: LoopClosure) -> list[tuple[int, int]]:
    """The joints of the closed chain in the order of the equivalent open chain, from the link
    ``loop.other`` to the end link, each with its side: ``(joint, +1)`` for a joint in the end link's
    series of "+" joints, ``(joint, -1)`` for one in the other link's series. Joints that both
    series share move the two closing frames alike and are not in the loop."""
    to_end = mech.path(loop.end)
    to_other = mech.path(loop.other) if loop.other != BASE else []
    shared = set(to_end) & set(to_other)
    return ([(j, -1) for j in reversed(to_other) if j not in shared]
            + [(j, +1) for j in to_end if j not in shared])


def principal(values: Sequence[Fraction]) -> Mat3:
    """A diagonal inertia tensor from three principal moments."""
    a, b, c = (exact(v) for v in values)
    return ((a, ZERO, ZERO), (ZERO, b, ZERO), (ZERO, ZERO, c))
