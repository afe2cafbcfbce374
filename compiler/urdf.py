"""Reading URDF robot descriptions into a :class:`~compiler.mechanism.Mechanism`.

Only the standard library's XML parser is used; meshes, visuals and collisions are never read.

How URDF maps onto the mechanism model:

* The root link (the one link that is no joint's child) is the base: fixed (its mass is ignored),
  or, with ``base="floating"``, the floating base (Pinocchio's free-flyer), whose body is the root
  link with the links fixed to it merged in.
* Revolute and continuous joints become revolute joints, prismatic joints prismatic ones. Fixed
  joints disappear: the child link's mass and inertia are merged into the body of its parent
  (parallel-axis theorem), and the child's own children hang from that body with the composed
  transform. Floating and planar joints are refused. A ``<mimic>`` on a fixed joint is ignored,
  as urdfdom ignores it; on a movable joint it is ignored with a warning (an error under
  ``--strict``), and the joint keeps its own coordinate, as ``pinocchio.buildModelFromUrdf``
  gives it by default (``mimic=False``).
* An axis is normalised, as Pinocchio does: to an exactly unit rational vector, with a warning
  when its length is off 1 by more than 1e-9; a zero axis is an error.
* An inertia that no rigid body can have is a warning naming the link (an error under
  ``--strict``), except on the root link and the links fixed to it under a fixed base, which cannot
  affect the model.
* Each movable joint's link frame is its URDF joint frame (= the child link's frame at q = 0).
  ``rotation`` is the joint origin's rpy rotation, composed with the rotations of the fixed joints
  between it and its parent body; ``axis`` is the URDF axis, in that frame.
* ``to_joint`` = −(CoM of the body in its frame); ``from_parent`` = (joint origin in the parent
  body's frame) − (the parent body's CoM); for a joint on the base, the origin in the root frame.
* Movable joints are numbered as ``pinocchio.buildModelFromUrdf`` numbers them: depth first from
  the root, the joints leaving one link taken in the byte order of their names (urdfdom keeps a
  link's child joints in a name-sorted map). In a serial chain this is the chain order.

Numbers stay exact: decimal strings become Fractions, rpy rotations are exact (quarter turns as
exact signed permutations, see :func:`compiler.numbers.rotation_from_rpy`), and transforms and
inertia tensors are composed with exact arithmetic.
"""

from __future__ import annotations

import math
import warnings
import xml.etree.ElementTree as ET
from fractions import Fraction
from pathlib import Path
from typing import Sequence

import attrs

from .errors import InputError, InputWarning
from .files import read_bytes
from .mechanism import (BASE, DEFAULT_GRAVITY, UNIT_TOLERANCE, BaseBody, Joint, JointType, Mechanism,
                        Where, check_physical, inertia_tensor, with_base)
from .numbers import IDENTITY, ZERO, Mat3, TooLarge, Vec3, exact, matmul, matvec, rotation_from_rpy, transpose

MOVABLE = {"revolute": JointType.REVOLUTE, "continuous": JointType.REVOLUTE,
           "prismatic": JointType.PRISMATIC}
UNSUPPORTED = ("floating", "planar")
ORIGIN = (ZERO, ZERO, ZERO)


@attrs.frozen
class Transform:
    """A rigid transform: a frame with axes ``rotation`` (columns, in the outer frame) at
    ``translation``."""

    rotation: Mat3 = IDENTITY
    translation: Vec3 = ORIGIN

    def then(self, inner: "Transform") -> "Transform":
        """This transform followed by ``inner`` (given in this transform's frame)."""
        p = matvec(self.rotation, inner.translation)
        return Transform(matmul(self.rotation, inner.rotation),
                         tuple(a + b for a, b in zip(p, self.translation)))  # type: ignore[arg-type]


@attrs.frozen
class MassPart:
    """A rigid body's mass, centre of mass and inertia tensor about the CoM, in one frame."""

    mass: Fraction
    com: Vec3
    inertia: Mat3

    def moved(self, t: Transform) -> "MassPart":
        """The same body seen from the outer frame of ``t``: c' = R c + p, I' = R I Rᵀ."""
        R = t.rotation
        com = tuple(a + b for a, b in zip(matvec(R, self.com), t.translation))
        return MassPart(self.mass, com, matmul(matmul(R, self.inertia), transpose(R)))  # type: ignore


ZERO_BODY = MassPart(ZERO, ORIGIN, ((ZERO,) * 3,) * 3)  # type: ignore[arg-type]


def combine(parts: Sequence[MassPart]) -> MassPart:
    """One rigid body from several in the same frame: total mass, mass-weighted CoM and the
    inertia about it by the parallel-axis theorem, I = Σ I_k + m_k ((d·d)E − d dᵀ), d = c_k − c."""
    mass = sum((p.mass for p in parts), ZERO)
    if mass == 0:
        com = ORIGIN
    else:
        com = tuple(sum((p.mass * p.com[k] for p in parts), ZERO) / mass for k in range(3))
    inertia = [[ZERO] * 3 for _ in range(3)]
    for p in parts:
        d = [p.com[k] - com[k] for k in range(3)]
        dd = sum((x * x for x in d), ZERO)
        for a in range(3):
            for b in range(3):
                inertia[a][b] += p.inertia[a][b] + p.mass * ((dd if a == b else ZERO) - d[a] * d[b])
    return MassPart(mass, com, tuple(tuple(r) for r in inertia))  # type: ignore[arg-type]


@attrs.frozen
class UrdfJoint:
    """One ``<joint>`` element, checked but not yet placed in the tree."""

    name: str
    type: str
    parent: str
    child: str
    rpy: Vec3
    xyz: Vec3
    axis: Vec3 | None


@attrs.frozen
class _Placed:
    """A movable joint placed in the tree: its parent body and its frame in that body's frame;
    ``rpy`` as in :class:`UrdfModel`."""

    joint: UrdfJoint
    parent: int
    placement: Transform
    rpy: Vec3 | None


@attrs.frozen
class UrdfModel:
    """A URDF file read into a mechanism, with what a converter needs besides.

    ``rpy[i]`` is an exact rpy triple whose :func:`rotation_from_rpy` is joint i's ``rotation``
    (its URDF origin rpy, when no rotated fixed joint lies between it and its parent body), or
    None. ``merged[i]`` names the links whose masses make up body i (the child link first).
    """

    mechanism: Mechanism
    rpy: tuple[Vec3 | None, ...]
    merged: tuple[tuple[str, ...], ...]
    continuous: frozenset[str]
    root: str
    frames: dict[str, tuple[int, Transform]] = attrs.field(factory=dict)
    """Every URDF link: the body it is part of (a joint index, or BASE) and its frame in that
    body's frame (the joint frame; the root link's frame for the base)."""


# --------------------------------------------------------------------------------------------
# reading elements


def _numbers(where: Where, key: str, text: str | None, count: int, default: Vec3 | None = None) -> Vec3:
    if text is None:
        if default is None:
            raise where.error("missing attribute", key)
        return default
    parts = text.split()
    if len(parts) != count:
        raise where.error(f"expected {count} numbers, got {text!r}", key)
    out = []
    for s in parts:
        try:
            out.append(exact(s))
        except TooLarge as exc:  # beyond the magnitude of any mechanism's
            raise where.error(str(exc), key) from None
        except (TypeError, ValueError):
            raise where.error(f"malformed number {s!r}", key) from None
    return tuple(out)  # type: ignore[return-value]


def _number(where: Where, key: str, text: str | None) -> Fraction:
    return _numbers(where, key, text, 1)[0]


def _origin(file: str, owner: str, element: ET.Element) -> tuple[Vec3, Vec3]:
    """The (rpy, xyz) of the ``<origin>`` child of ``element`` (identity when there is none)."""
    origin = element.find("origin")
    if origin is None:
        return ORIGIN, ORIGIN
    where = Where(file, f"{owner} <origin>")
    return (_numbers(where, "rpy", origin.get("rpy"), 3, ORIGIN),
            _numbers(where, "xyz", origin.get("xyz"), 3, ORIGIN))


def _inertial(file: str, link: ET.Element, name: str) -> MassPart:
    """A link's ``<inertial>`` in the link frame; a link without one has zero mass."""
    inertial = link.find("inertial")
    if inertial is None:
        return ZERO_BODY
    owner = f"link '{name}' <inertial>"
    rpy, xyz = _origin(file, owner, inertial)
    mass_el = inertial.find("mass")
    if mass_el is None:
        raise InputError("missing <mass>", file=file, element=owner)
    mass = _number(Where(file, f"{owner} <mass>"), "value", mass_el.get("value"))
    if mass < 0:
        raise InputError(f"mass must not be negative, got {float(mass):g}", file=file,
                         element=f"{owner} <mass>", key="value")
    inertia_el = inertial.find("inertia")
    if inertia_el is None:
        raise InputError("missing <inertia>", file=file, element=owner)
    where = Where(file, f"{owner} <inertia>")
    v = {k: _number(where, k, inertia_el.get(k)) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
    rows = [[v["ixx"], v["ixy"], v["ixz"]], [v["ixy"], v["iyy"], v["iyz"]], [v["ixz"], v["iyz"], v["izz"]]]
    tensor = inertia_tensor(where, None, rows)
    return MassPart(mass, ORIGIN, tensor).moved(Transform(rotation_from_rpy(rpy), xyz))  # type: ignore[arg-type]


def _joint(file: str, element: ET.Element, index: int) -> UrdfJoint:
    name = element.get("name")
    if not name:
        raise InputError("missing attribute", file=file, element=f"joint #{index + 1}", key="name")
    label = f"joint '{name}'"
    kind = element.get("type")
    if kind is None:
        raise InputError("missing attribute", file=file, element=label, key="type")
    if kind == "floating":
        raise InputError("a floating joint is not supported: give the URDF without its world link "
                         "and read it with --base floating (the root link becomes the free-flyer)",
                         file=file, element=label, key="type")
    if kind in UNSUPPORTED:
        raise InputError(f"{kind} joints are not supported (only revolute, continuous, prismatic "
                         "and fixed)", file=file, element=label, key="type")
    if kind not in MOVABLE and kind != "fixed":
        raise InputError(f"unknown joint type {kind!r} (expected revolute, continuous, prismatic "
                         "or fixed)", file=file, element=label, key="type")
    mimic = element.find("mimic")
    if mimic is not None and kind != "fixed":  # urdfdom ignores it on a fixed joint
        warnings.warn(InputWarning(  # as pinocchio.buildModelFromUrdf does by default (mimic=False)
            f"the mimic relation to joint '{mimic.get('joint')}' is ignored: the joint gets its own "
            "coordinate, as Pinocchio's URDF parser gives it by default", file=file,
            element=f"{label} <mimic>"), stacklevel=2)
    links = []
    for tag in ("parent", "child"):
        el = element.find(tag)
        if el is None:
            raise InputError(f"missing <{tag}>", file=file, element=label)
        link = el.get("link")
        if not link:
            raise InputError("missing attribute", file=file, element=f"{label} <{tag}>", key="link")
        links.append(link)
    rpy, xyz = _origin(file, label, element)
    axis = None
    if kind in MOVABLE:
        axis_el = element.find("axis")
        where = Where(file, f"{label} <axis>")
        axis = (_numbers(where, "xyz", axis_el.get("xyz"), 3) if axis_el is not None
                else (Fraction(1), ZERO, ZERO))  # URDF's default axis
        axis = unit_axis(where, axis)
    return UrdfJoint(name, kind, links[0], links[1], rpy, xyz, axis)


def unit_axis(where: Where, axis: Vec3) -> Vec3:
    """The axis itself when it is exactly unit; else an exactly unit rational vector within about
    1e-24 of its direction. Pinocchio normalises every URDF axis, so calcgraph does too; an axis
    whose length is off 1 by more than the unit tolerance (real files write 0.9999998) is a warning
    (an error under ``--strict``), and a zero axis is an error."""
    square = sum((a * a for a in axis), ZERO)
    if square == 1:
        return axis
    norm = math.sqrt(float(square))
    if norm < 1e-6:
        raise where.error(f"axis must not be zero, its length is {norm:.3g}", "xyz")
    if abs(norm - 1.0) > UNIT_TOLERANCE:
        warnings.warn(InputWarning(f"axis has length {norm:.12g}; it is normalised, as Pinocchio does",
                                   file=where.file, element=where.element, key="xyz"), stacklevel=2)
    return rational_unit(tuple(float(a) / norm for a in axis))  # type: ignore[arg-type]


def rational_unit(d: Sequence[float], max_denominator: int = 10**12) -> Vec3:
    """An exactly unit rational vector near the unit vector ``d``, by the inverse stereographic
    projection of a rational point (exact zeros of ``d`` stay exact zeros)."""
    x, y, z = d
    sign = 1 if z >= 0 else -1  # project from the pole opposite to d
    u = Fraction(x / (1 + sign * z)).limit_denominator(max_denominator)
    v = Fraction(y / (1 + sign * z)).limit_denominator(max_denominator)
    s = 1 + u * u + v * v
    return (2 * u / s, 2 * v / s, sign * (1 - u * u - v * v) / s)


# --------------------------------------------------------------------------------------------
# the tree


def _parse(path: Path) -> ET.Element:
    file = str(path)
    data = read_bytes(path, "a URDF file")
    try:
        root = ET.fromstring(data)
    except ET.ParseError as exc:
        raise InputError(f"not valid XML: {exc}", file=file) from None
    if root.tag != "robot":
        raise InputError(f"the root element is <{root.tag}>, expected <robot>", file=file,
                         element=f"<{root.tag}>")
    return root


def _links(file: str, robot: ET.Element) -> dict[str, MassPart]:
    links: dict[str, MassPart] = {}
    for k, el in enumerate(robot.findall("link")):
        name = el.get("name")
        if not name:
            raise InputError("missing attribute", file=file, element=f"link #{k + 1}", key="name")
        if name in links:
            raise InputError("duplicate link name", file=file, element=f"link '{name}'", key="name")
        links[name] = _inertial(file, el, name)
    if not links:
        raise InputError("no <link> elements", file=file, element="<robot>")
    return links


def _joints(file: str, robot: ET.Element, links: dict[str, MassPart]) -> dict[str, UrdfJoint]:
    """The joints by their child link. Only the <joint> elements directly under <robot> count:
    those nested in <transmission> are not joints."""
    by_child: dict[str, UrdfJoint] = {}
    names: set[str] = set()
    for k, el in enumerate(robot.findall("joint")):
        j = _joint(file, el, k)
        label = f"joint '{j.name}'"
        if j.name in names:
            raise InputError("duplicate joint name", file=file, element=label, key="name")
        names.add(j.name)
        for tag, link in (("parent", j.parent), ("child", j.child)):
            if link not in links:
                raise InputError(f"{tag} link '{link}' is not defined", file=file,
                                 element=f"{label} <{tag}>", key="link")
        if j.child in by_child:
            raise InputError(f"link '{j.child}' is already the child of joint "
                             f"'{by_child[j.child].name}'; a link has one parent joint",
                             file=file, element=f"{label} <child>", key="link")
        if j.parent == j.child:
            raise InputError(f"link '{j.child}' is its own parent (a cycle)", file=file,
                             element=label)
        by_child[j.child] = j
    return by_child


def _cycle_error(file: str, by_child: dict[str, UrdfJoint], start: str) -> InputError:
    """The error naming the cycle reached by walking up the parents from link ``start``."""
    seen: list[str] = []
    link = start
    while link not in seen:
        seen.append(link)
        link = by_child[link].parent
    cycle = [by_child[child].name for child in reversed(seen[seen.index(link):])]
    return InputError(f"the joints {', '.join(cycle)} form a cycle; a URDF is a tree", file=file,
                      element=f"joint '{cycle[0]}'")


def _root(file: str, links: dict[str, MassPart], by_child: dict[str, UrdfJoint]) -> str:
    roots = [name for name in links if name not in by_child]
    if not roots:
        raise _cycle_error(file, by_child, next(iter(links)))
    if len(roots) > 1:
        raise InputError(f"more than one root link ({', '.join(repr(r) for r in roots)}); every "
                         "link but the base must be a joint's child", file=file,
                         element=f"link '{roots[1]}'")
    return roots[0]


def read_urdf(path: str | Path, base: str = "fixed") -> UrdfModel:
    """Read a URDF file into a :class:`UrdfModel` (see the module docstring for the mapping), with
    a ``base`` "fixed" or "floating"."""
    with_base(Mechanism("", ()), base)  # an unknown base is refused before the file is read
    path = Path(path)
    file = str(path)
    robot = _parse(path)
    links = _links(file, robot)
    by_child = _joints(file, robot, links)
    root = _root(file, links, by_child)
    children: dict[str, list[UrdfJoint]] = {name: [] for name in links}
    for j in by_child.values():
        children[j.parent].append(j)
    for js in children.values():
        js.sort(key=lambda j: j.name.encode("utf-8"))  # urdfdom's std::map order

    # depth first from the root, as pinocchio adds the joints
    built: list[_Placed] = []
    parts: dict[int, list[tuple[str, MassPart]]] = {BASE: [(root, links[root])]}
    frames: dict[str, tuple[int, Transform]] = {root: (BASE, Transform())}
    reached = {root}
    # stack items: (joint, body that carries its parent link, parent link frame in the body
    # frame, the non-identity rpy rotations on the way from the body frame)
    stack: list[tuple[UrdfJoint, int, Transform, list[Vec3]]] = [
        (j, BASE, Transform(), []) for j in reversed(children[root])]
    while stack:
        j, body, frame, rpys = stack.pop()
        rot = rotation_from_rpy(j.rpy)
        here = frame.then(Transform(rot, j.xyz))
        chain = rpys + ([j.rpy] if rot != IDENTITY else [])
        reached.add(j.child)
        if j.type == "fixed":
            parts[body].append((j.child, links[j.child].moved(here)))
            frames[j.child] = (body, here)
            below = (body, here, chain)
        else:
            index = len(built)
            rpy = chain[0] if len(chain) == 1 else (ORIGIN if not chain else None)
            built.append(_Placed(j, body, here, rpy))
            parts[index] = [(j.child, links[j.child])]
            frames[j.child] = (index, Transform())
            below = (index, Transform(), [])
        stack.extend((c, *below) for c in reversed(children[j.child]))
    if len(reached) < len(links):
        raise _cycle_error(file, by_child, next(name for name in links if name not in reached))
    if not built:
        raise InputError("the robot has no movable joint (revolute, continuous or prismatic)",
                         file=file, element="<robot>")

    floating = base == "floating"
    for b, ps in parts.items():  # a fixed base's links cannot affect the model: not checked
        for name, part in ps if b != BASE or floating else ():
            check_physical(Where(file, f"link '{name}' <inertial> <inertia>"), None, part.inertia)
    bodies = {b: combine([p for _, p in ps]) for b, ps in parts.items()}
    mech_joints = []
    for i, b in enumerate(built):
        body = bodies[i]
        parent_com = bodies[b.parent].com if b.parent != BASE else ORIGIN
        mech_joints.append(Joint(
            name=b.joint.name, type=MOVABLE[b.joint.type], parent=b.parent,
            axis=b.joint.axis,  # type: ignore[arg-type]
            from_parent=tuple(p - c for p, c in zip(b.placement.translation, parent_com)),  # type: ignore
            to_joint=tuple(-c for c in body.com),  # type: ignore[arg-type]
            mass=body.mass, inertia=body.inertia, rotation=b.placement.rotation,
            continuous=b.joint.type == "continuous"))
    body = None
    if floating:
        root_body = bodies[BASE]
        body = BaseBody(root_body.mass, tuple(-c for c in root_body.com), root_body.inertia)
    mech = Mechanism(robot.get("name") or path.stem, tuple(mech_joints), DEFAULT_GRAVITY, (), file, body)
    return UrdfModel(mech, tuple(b.rpy for b in built),
                     tuple(tuple(n for n, _ in parts[i]) for i in range(len(built))),
                     frozenset(b.joint.name for b in built if b.joint.type == "continuous"), root, frames)


def load_urdf(path: str | Path, base: str = "fixed") -> Mechanism:
    """Read a URDF file as a :class:`Mechanism` (``compiler.loading.load_mechanism`` calls this
    for ``.urdf`` paths), with a ``base`` "fixed" or "floating"."""
    return read_urdf(path, base).mechanism
