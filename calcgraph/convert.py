"""``calcgraph convert``: write the mechanism file (TOML) equivalent to a URDF file.

The TOML file loads back to the same model. Every number is written exactly when it is a
terminating decimal, which covers every number read from a URDF file and everything derived from
them through quarter-turn rotations. Two things cannot be written exactly, and are said so in the
file's header when they occur:

* a number that does not terminate as a decimal (an inertia tensor or a centre of mass turned by a
  fixed joint's or an inertial frame's non-quarter-turn rotation) is written to 40 significant
  digits;
* a joint rotation composed of several non-quarter-turn rotations (a rotated fixed joint between
  two movable ones) is written as the float rpy of the composed matrix, which loads back as an
  exactly orthogonal rotation within about 1e-15 of it.

A joint rotation that is one URDF origin rpy is written as those very numbers, so it loads back
exactly (``compiler.numbers.rotation_from_rpy`` of the same values).
"""

from __future__ import annotations

import argparse
import itertools
import math
from decimal import Context, Decimal
from fractions import Fraction
from pathlib import Path
from typing import Sequence

from calcgraph.compiler.errors import InputError
from calcgraph.compiler.mechanism import BASE, Mechanism, Symbol, make_symbolic
from calcgraph.compiler.loading import load_mechanism, with_constraints
from calcgraph.compiler.numbers import IDENTITY, Mat3, Vec3, format_exact, rotation_from_rpy

from .io import atomic_write

DIGITS = 40
QUARTER_TURNS = (0.0, math.pi / 2, math.pi, -math.pi / 2)


_ESCAPES = {'"': '\\"', "\\": "\\\\", "\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f", "\r": "\\r"}


def toml_string(text: str) -> str:
    """``text`` as a TOML basic string: quotes, backslashes and every control character (U+0000 to
    U+001F, U+007F, which TOML allows neither in strings nor in comments) escaped, the rest as it
    is. Safe in a comment too: it holds no line break."""
    out = []
    for ch in text:
        if ch in _ESCAPES:
            out.append(_ESCAPES[ch])
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04X}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


class _Numbers:
    """Formats exact numbers as TOML numbers and remembers which could not be exact."""

    def __init__(self) -> None:
        self.rounded = 0

    def __call__(self, x: Fraction | Symbol) -> str:
        if isinstance(x, Symbol):  # a parameter without a value: its name, as a string
            return toml_string(x.name)
        s = format_exact(x)
        if "/" not in s:
            return s
        self.rounded += 1
        d = Context(prec=DIGITS).divide(Decimal(x.numerator), Decimal(x.denominator))
        return f"{d:.{DIGITS - 1}e}"

    def vector(self, v: Sequence[Fraction]) -> str:
        return "[" + ", ".join(self(x) for x in v) + "]"


def quarter_turn_rpy(rotation: Mat3) -> tuple[float, float, float] | None:
    """Quarter-turn angles whose :func:`rotation_from_rpy` is exactly ``rotation``, if any."""
    for rpy in itertools.product(QUARTER_TURNS, repeat=3):
        if rotation_from_rpy(rpy) == rotation:
            return rpy
    return None


def float_rpy(rotation: Mat3) -> tuple[float, float, float]:
    """The rpy angles of R = Rz(yaw)·Ry(pitch)·Rx(roll), from the floating-point matrix."""
    R = [[float(x) for x in row] for row in rotation]
    pitch = math.asin(max(-1.0, min(1.0, -R[2][0])))
    if abs(R[2][0]) < 1 - 1e-12:
        return math.atan2(R[2][1], R[2][2]), pitch, math.atan2(R[1][0], R[0][0])
    return 0.0, pitch, math.atan2(-R[0][1], R[1][1])  # gimbal lock: put all of it into yaw


def mechanism_to_toml(mech: Mechanism, rpy: Sequence[Vec3 | None] | None = None,
                      comments: Sequence[str] = (), joint_comments: Sequence[str] | None = None) -> str:
    """The TOML mechanism file of ``mech`` (schema: :mod:`compiler.mechanism`).

    ``rpy[i]``, when given, holds exact rpy angles known to produce joint i's rotation; otherwise
    the angles are found from the matrix (see the module docstring).
    """
    num = _Numbers()
    body: list[str] = []
    approximate_rotations = []
    for i, jt in enumerate(mech.joints):
        if jt.name == "base":
            raise InputError("the joint name 'base' is reserved in mechanism files for the fixed "
                             "base; rename the joint", file=mech.source, element="joint 'base'")
        body.append("")
        if joint_comments:
            body.append(f"# {joint_comments[i]}")
        body.append("[[joint]]")
        body.append(f"name = {toml_string(jt.name)}")
        body.append(f"type = \"{'continuous' if jt.continuous else jt.type.value}\"")
        parent = "base" if jt.parent == BASE else mech.joints[jt.parent].name
        body.append(f"parent = {toml_string(parent)}")
        body.append(f"axis = {num.vector(jt.axis)}")
        body.append(f"from_parent = {num.vector(jt.from_parent)}")
        body.append(f"to_joint = {num.vector(jt.to_joint)}")
        body.append(f"mass = {num(jt.mass)}")
        body.append(f"inertia = {_inertia(num, jt.inertia)}")
        if jt.rotation != IDENTITY:
            known = rpy[i] if rpy is not None else None
            if known is not None and rotation_from_rpy(known) == jt.rotation:
                text = num.vector(known)
            else:
                angles = quarter_turn_rpy(jt.rotation)
                if angles is None:
                    angles = float_rpy(jt.rotation)
                    approximate_rotations.append(jt.name)
                text = "[" + ", ".join(repr(a) for a in angles) + "]"
            body.append(f"rpy = {text}")
    head = [f"# {c}" for c in comments]
    if num.rounded:
        head.append(f"# {num.rounded} numbers do not terminate as decimals and are written to "
                    f"{DIGITS} significant digits.")
    if approximate_rotations:
        head.append("# The rotations of " + ", ".join(approximate_rotations) + " are written as "
                    "float rpy angles (within about 1e-15).")
    head.append(f"name = {toml_string(mech.name)}")
    head.append(f"gravity = {num.vector(mech.gravity)}")
    if mech.base is not None:
        b = mech.base
        if any(isinstance(x, Symbol) for x in b.to_origin):
            raise InputError("a mechanism file gives the floating base's centre of mass as numbers "
                             "(com); it cannot be a symbol", file=mech.source, element="base_body",
                             key="com")
        head += ['base = "floating"', "", "[base_body]", f"mass = {num(b.mass)}",
                 f"com = {num.vector([-x for x in b.to_origin])}",
                 f"inertia = {_inertia(num, b.inertia)}"]
    return "\n".join(head + body + _closures(mech, num)) + "\n"


def _closures(mech: Mechanism, num: "_Numbers") -> list[str]:
    """The [[loop]] and [[contact]] tables of ``mech`` (points from the links' CoM, as loaded)."""
    name = lambda i: toml_string("base" if i == BASE else mech.joints[i].name)  # noqa: E731
    axes = lambda m: "[" + ", ".join(num.vector(row) for row in m) + "]"  # noqa: E731
    out: list[str] = []
    for lp in mech.loops:
        if lp.contact:
            out += ["", "[[contact]]", f"link = {name(lp.end)}", f"point = {num.vector(lp.point)}",
                    f"axes = {axes(lp.other_axes)}"]
        else:
            out += ["", "[[loop]]", f"end = {name(lp.end)}", f"closes_on = {name(lp.other)}",
                    f"end_point = {num.vector(lp.point)}", f"end_axes = {axes(lp.axes)}",
                    f"on_point = {num.vector(lp.other_point)}", f"on_axes = {axes(lp.other_axes)}"]
        out.append(f'kind = "{lp.kind}"')
    return out


def _inertia(num: "_Numbers", I) -> str:
    """An inertia tensor as a mechanism file writes it: principal moments when it is diagonal."""
    if all(I[a][b] == 0 for a in range(3) for b in range(3) if a != b):
        return num.vector([I[0][0], I[1][1], I[2][2]])
    return "[" + ", ".join(num.vector(row) for row in I) + "]"


def convert_text(path: str | Path, symbolic: str | None = None, base: str | None = None,
                 constraints: str | Path | None = None) -> str:
    """The TOML text of the mechanism in ``path`` (a URDF file or a mechanism file), with
    ``symbolic`` (see :func:`calcgraph.compiler.mechanism.make_symbolic`) numbers made symbols,
    ``base`` ("fixed" or "floating") its base, and a URDF's loops and contacts from the
    constraints file ``constraints``."""
    path = Path(path)
    if path.suffix.lower() != ".urdf":
        mech = load_mechanism(path, base, constraints)
        return mechanism_to_toml(make_symbolic(mech, symbolic) if symbolic else mech,
                                 comments=[f"normalised by calcgraph convert from {toml_string(path.name)}"])
    from calcgraph.compiler.urdf import read_urdf

    model = read_urdf(path, base or "fixed")
    mech = model.mechanism if constraints is None else with_constraints(model, constraints)
    mech = make_symbolic(mech, symbolic) if symbolic else mech
    comments = [f"converted by calcgraph convert from {toml_string(path.name)}: the base is link "
                f"{toml_string(model.root)};",
                "each link frame is its URDF joint frame; links on fixed joints are merged into",
                "the body that carries them. Continuous joints are revolute joints."]
    joint_comments = []
    for i, jt in enumerate(mech.joints):
        links = model.merged[i]
        kind = "continuous" if jt.name in model.continuous else jt.type.value
        text = f"URDF {kind} joint {toml_string(jt.name)}, link {toml_string(links[0])}"
        if len(links) > 1:
            text += " + fixed " + ", ".join(toml_string(n) for n in links[1:])
        joint_comments.append(text)
    return mechanism_to_toml(mech, model.rpy, comments, joint_comments)


def cmd_convert(args: argparse.Namespace) -> int:
    text = convert_text(args.mechanism, getattr(args, "symbolic", None), getattr(args, "base", None),
                        getattr(args, "constraints", None))
    if args.output is None or args.output == "-":
        print(text, end="")
        return 0
    out = Path(args.output)
    if out.suffix.lower() == ".urdf":
        raise InputError("the output is a mechanism file (TOML); give it another suffix, such as "
                         ".toml", file=args.output)
    if out.exists() and out.resolve() == Path(args.mechanism).resolve():
        raise InputError("the output would overwrite the input", file=args.output)
    atomic_write(out, text)
    return 0


def add_parser(subparsers) -> None:  # type: ignore[no-untyped-def]
    """Register the ``convert`` subcommand."""
    c = subparsers.add_parser("convert", help="write the mechanism file (TOML) equivalent to a "
                              "URDF file")
    c.add_argument("mechanism", help="URDF file (or a mechanism file, to normalise it; or the name of a "
                   "bundled example, such as ur5)")
    c.add_argument("-o", "--output", help="write to this file instead of stdout (- is stdout)")
    c.set_defaults(func=cmd_convert)
