"""Reading a mechanism from a file: a mechanism file (TOML, :mod:`compiler.mechanism`) or a URDF
(:mod:`compiler.urdf`), by the file's suffix."""

from __future__ import annotations

from decimal import Decimal
from pathlib import Path

from .errors import InputError
from .mechanism import (BASE, CONSTRAINT_KEYS, Mechanism, Place, Where, mechanism_from_dict, with_base,
                        with_closures)
from .tomlfile import read_toml
from .urdf import UrdfModel, read_urdf


def load_mechanism(path: str | Path, base: str | None = None, constraints: str | Path | None = None) -> Mechanism:
    """Read and validate a mechanism file (TOML, or URDF by its ``.urdf`` suffix). ``base``
    ("fixed" or "floating") chooses the base of a URDF's root link (fixed by default) and
    overrides a mechanism file's own ``base``. ``constraints`` is a constraints file for a URDF,
    which cannot describe a closed chain: its ``[[loop]]`` and ``[[contact]]`` tables
    (:func:`with_constraints`)."""
    path = Path(path)
    if path.suffix.lower() == ".urdf":
        model = read_urdf(path, base or "fixed")
        return model.mechanism if constraints is None else with_constraints(model, constraints)
    if constraints is not None:
        raise InputError("a mechanism file holds its own [[loop]] and [[contact]] tables; "
                         "a constraints file is for a URDF", file="--constraints")
    data = read_toml(path, "a mechanism file", parse_float=Decimal)
    return with_base(mechanism_from_dict(data, str(path)), base)


def with_constraints(model: UrdfModel, path: str | Path) -> Mechanism:
    """The URDF's mechanism with the loops and contacts of the constraints file ``path``: TOML
    with ``[[loop]]`` and ``[[contact]]`` tables as a mechanism file has them, whose links are the
    URDF's links (the links merged into a body by fixed joints too; the root link is the base),
    and whose points and axes are given in those links' frames, from their origins."""
    file = str(path)
    data = read_toml(path, "a constraints file", option="--constraints", parse_float=Decimal)
    for key in data:
        if key not in CONSTRAINT_KEYS:
            raise Where(file).error(f"unknown key (a constraints file holds {', '.join(sorted(CONSTRAINT_KEYS))} "
                                    "tables)", key)
    if not data:
        raise Where(file).error("no [[loop]] or [[contact]] table")
    mech = model.mechanism
    places = {}
    for name, (body, frame) in model.frames.items():
        origin = frame.translation if body == BASE else tuple(
            t + r for t, r in zip(frame.translation, mech.joints[body].to_joint))
        places[name] = Place(body, frame.rotation, origin)
    return with_closures(mech, data, file, places)
