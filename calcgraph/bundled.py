"""The examples shipped with calcgraph (package data ``calcgraph.examples``, the repository's
``examples/``), found by name where a command or :func:`calcgraph.load` takes a file.

A name that is no existing path and has no directory part (``paper_6dof``, ``ur5.urdf``,
``orderings``) is looked up among the bundled examples: a mechanism in ``examples/`` or
``examples/robots/`` (with or without its ``.toml`` or ``.urdf`` suffix), a study in
``examples/studies/``, a polynomial system in ``examples/systems/`` (``quickstart.poly``). So README's main job, ``calcgraph build paper_6dof --pipeline paper``,
runs the same from a clone and from an installed wheel. A file of that name in the working
directory comes first.
"""

from __future__ import annotations

from pathlib import Path

MECHANISM_PLACES = ("", "robots")
"""Where bundled mechanisms lie, relative to the examples' folder."""
STUDY_PLACES = ("studies",)
SYSTEM_PLACES = ("systems",)
SUFFIXES = {"mechanism": (".toml", ".urdf"), "study": (".toml",), "system": (".poly",)}


def folder() -> Path:
    """The bundled examples' folder (package data of ``calcgraph.examples``)."""
    from importlib import resources

    return Path(str(resources.files("calcgraph.examples")))


def examples() -> dict[str, tuple[str, Path]]:
    """Every bundled example: its name (the file's stem) → (``mechanism``, ``study`` or
    ``system``, path)."""
    out: dict[str, tuple[str, Path]] = {}
    root = folder()
    for kind, places in (("mechanism", MECHANISM_PLACES), ("study", STUDY_PLACES), ("system", SYSTEM_PLACES)):
        for place in places:
            for path in sorted((root / place).glob("*")):
                if path.suffix in SUFFIXES[kind] and path.is_file():
                    out.setdefault(path.stem, (kind, path))
    return out


def find(text: str | Path, kind: str = "mechanism") -> str | Path:
    """``text`` as it is where it names an existing path or has a directory part; else the
    bundled example of that name and ``kind`` (``mechanism``, ``study`` or ``system``), if there is
    one."""
    name = str(text)
    try:
        if Path(name).exists() or Path(name).name != name or not name:
            return text
    except OSError:  # a name too long for the file system: the reader says so
        return text
    stem = Path(name).stem if Path(name).suffix in SUFFIXES[kind] else name
    found = examples().get(stem)
    if found is None or found[0] != kind or (stem != name and found[1].name != name):
        return text
    return found[1]
