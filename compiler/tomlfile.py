"""Reading the TOML files calcgraph takes (mechanisms, pipelines, studies, parameter values): one
place that turns every way reading or parsing can fail into an :class:`InputError` naming the file."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any, Callable

from .errors import InputError


def read_text(path: str | Path, what: str = "file", key: str | None = None) -> str:
    """The text of ``path`` (UTF-8); ``what`` names the kind of file in errors ("a mechanism file")."""
    file = str(path)
    try:
        return Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError("no such file", file=file, key=key) from None
    except IsADirectoryError:
        raise InputError(f"is a directory, not {what}", file=file, key=key) from None
    except UnicodeDecodeError:
        raise InputError("not a text file", file=file, key=key) from None
    except OSError as exc:
        raise InputError(f"cannot read: {exc.strerror}", file=file, key=key) from None


def parse_toml(text: str, file: str, key: str | None = None,
               parse_float: Callable[[str], Any] = float) -> dict[str, Any]:
    """The tables of a TOML text; ``file`` names it in errors."""
    try:
        return tomllib.loads(text, parse_float=parse_float)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"not valid TOML: {exc}", file=file, key=key) from None
    except RecursionError:  # tomllib parses nested arrays and tables recursively
        raise InputError("nested too deeply (arrays or tables within each other hundreds of levels deep)",
                         file=file, key=key) from None


def read_toml(path: str | Path, what: str = "file", key: str | None = None,
              parse_float: Callable[[str], Any] = float) -> dict[str, Any]:
    """The tables of the TOML file ``path`` (:func:`read_text`, then :func:`parse_toml`)."""
    return parse_toml(read_text(path, what, key), str(path), key, parse_float)
