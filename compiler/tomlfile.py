"""Reading the TOML files calcgraph takes (mechanisms, pipelines, studies, parameter values): one
place that turns every way reading or parsing can fail into an :class:`InputError` naming the file."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any, Callable

from .errors import InputError


def read_bytes(path: str | Path, what: str = "file", key: str | None = None, limit: int | None = None) -> bytes:
    """The bytes of ``path``; ``what`` names the kind of file in errors ("a mechanism file"), and
    a file of more than ``limit`` bytes is refused."""
    file = str(path)
    try:
        with open(path, "rb") as f:
            data = f.read() if limit is None else f.read(limit + 1)
    except FileNotFoundError:
        raise InputError("no such file", file=file, key=key) from None
    except IsADirectoryError:
        raise InputError(f"is a directory, not {what}", file=file, key=key) from None
    except OSError as exc:
        raise InputError(f"cannot read: {exc.strerror}", file=file, key=key) from None
    if limit is not None and len(data) > limit:
        raise InputError(f"larger than {limit >> 20} MB, the limit of {what}", file=file, key=key)
    return data


def read_text(path: str | Path, what: str = "file", key: str | None = None) -> str:
    """The text of ``path`` (UTF-8, its line ends as newlines); ``what`` names the kind of file in
    errors ("a mechanism file")."""
    try:
        text = read_bytes(path, what, key).decode("utf-8")
    except UnicodeDecodeError:
        raise InputError("not a text file", file=str(path), key=key) from None
    return text.replace("\r\n", "\n").replace("\r", "\n")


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
