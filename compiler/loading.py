"""Reading a mechanism from a file: a mechanism file (TOML, :mod:`compiler.mechanism`) or a URDF
(:mod:`compiler.urdf`), by the file's suffix."""

from __future__ import annotations

from decimal import Decimal
from pathlib import Path

from .mechanism import Mechanism, mechanism_from_dict, with_base
from .tomlfile import read_toml
from .urdf import load_urdf


def load_mechanism(path: str | Path, base: str | None = None) -> Mechanism:
    """Read and validate a mechanism file (TOML, or URDF by its ``.urdf`` suffix). ``base``
    ("fixed" or "floating") chooses the base of a URDF's root link (fixed by default) and
    overrides a mechanism file's own ``base``."""
    path = Path(path)
    if path.suffix.lower() == ".urdf":
        return load_urdf(path, base or "fixed")
    data = read_toml(path, "a mechanism file", parse_float=Decimal)
    return with_base(mechanism_from_dict(data, str(path)), base)
