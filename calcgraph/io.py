"""Atomic file output: write to a temporary file beside the target, then rename.

A writer replaces only a regular file: a target that is a symbolic link, a directory, a device, a
FIFO or a socket is refused (:func:`check_target`), so that ``-o /dev/full`` or a link into
another place never becomes a regular file in its stead. An interrupted write (an error, Ctrl-C,
SIGTERM: see :func:`calcgraph.cli.main`) removes its temporaries; the target keeps its old
content."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Mapping

from calcgraph.compiler.errors import InputError


_UMASK = os.umask(0)
os.umask(_UMASK)


def check_target(path: Path, option: str | None = None) -> None:
    """Refuse (an InputError naming it, and the ``option`` that gave it if given) to write over
    what is not a regular file."""
    path = Path(path)
    if path.is_symlink():
        raise InputError("is a symbolic link: not replaced (name the file itself, or remove the "
                         "link)", file=str(path), option=option)
    if path.is_dir():
        raise InputError("is a directory", file=str(path), option=option)
    if path.exists() and not path.is_file():
        raise InputError("is not a regular file (a device, a FIFO or a socket): not replaced; "
                         "write to stdout instead (-o - or no -o)", file=str(path), option=option)


def make_directory(path: Path, option: str | None = None) -> Path:
    """The directory ``path``, made (one level) if it does not exist; an InputError naming it (and
    the ``option`` that gave it) if it cannot be."""
    path = Path(path)
    if path.is_dir():
        return path
    if path.exists() or path.is_symlink():
        raise InputError("is not a directory", file=str(path), option=option)
    try:
        path.mkdir()
    except OSError as exc:
        raise InputError(f"cannot make the directory: {exc.strerror}", file=str(path), option=option) from None
    return path


def atomic_write(path: Path, text: str) -> None:
    atomic_write_many({path: text})


def atomic_write_many(files: Mapping[Path, str]) -> None:
    """Write every file, or none: each goes to a temporary name first; only when all are written
    are they renamed into place. A failure removes the temporaries and names the path."""
    for path in files:
        check_target(Path(path))
    temps: list[tuple[str, Path]] = []
    try:
        for path, text in files.items():
            path = Path(path)
            parent = path.parent if str(path.parent) else Path(".")
            if not parent.is_dir():
                raise InputError("the output directory does not exist", file=str(parent))
            try:
                fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=parent)
            except OSError as exc:
                raise InputError(f"cannot write here: {exc.strerror}", file=str(parent)) from None
            temps.append((tmp, path))
            os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp makes 0600; a written file gets the usual mode
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                f.write(text)
        for tmp, path in temps:
            os.replace(tmp, path)
        temps = []
    except OSError as exc:
        raise InputError(f"cannot write: {exc.strerror}", file=str(exc.filename or "")) from None
    finally:
        for tmp, _ in temps:
            try:
                os.unlink(tmp)
            except OSError:
                pass
