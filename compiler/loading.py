"""Reading a mechanism from a file: a mechanism file (TOML, :mod:`compiler.mechanism`) or a URDF
(:mod:`compiler.urdf`), by the file's suffix."""

from __future__ import annotations

from decimal import Decimal
from pathlib import Path

from .mechanism import Mechanism, mechanism_from_dict
from .tomlfile import read_toml
from .urdf import load_urdf


def load_mechanism(path: str | Path) -> Mechanism:
    """Read and validate a mechanism file (TOML, or URDF by its ``.urdf`` suffix)."""
    path = Path(path)
    if path.suffix.lower() == ".urdf":
        return load_urdf(path)
    data = read_toml(path, "a mechanism file", parse_float=Decimal)
    return mechanism_from_dict(data, str(path))
