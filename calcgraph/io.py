"""Atomic file output: write to a temporary file beside the target, then rename."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Mapping

from calcgraph.compiler.errors import InputError


_UMASK = os.umask(0)
os.umask(_UMASK)


def atomic_write(path: Path, text: str) -> None:
    atomic_write_many({path: text})


def atomic_write_many(files: Mapping[Path, str]) -> None:
    """Write every file, or none: each goes to a temporary name first; only when all are written
    are they renamed into place. A failure removes the temporaries and names the path."""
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
            if path.is_dir():
                raise InputError("is a directory", file=str(path))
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
