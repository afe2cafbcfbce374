"""Reading the TOML files calcgraph takes (mechanisms, pipelines, studies, parameter values): one
place that turns every way reading (:mod:`compiler.files`: regular files within the input limit)
or parsing can fail into an :class:`InputError` naming the file."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any, Callable

from .errors import InputError
from .files import read_text


def parse_toml(text: str, file: str, option: str | None = None,
               parse_float: Callable[[str], Any] = float) -> dict[str, Any]:
    """The tables of a TOML text; ``file`` names it in errors."""
    try:
        return tomllib.loads(text, parse_float=parse_float)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"not valid TOML: {exc}", file=file, option=option) from None
    except RecursionError:  # tomllib parses nested arrays and tables recursively
        raise InputError("nested too deeply (arrays or tables within each other hundreds of levels deep)",
                         file=file, option=option) from None


def read_toml(path: str | Path, what: str = "a file", option: str | None = None,
              parse_float: Callable[[str], Any] = float) -> dict[str, Any]:
    """The tables of the TOML file ``path`` (:func:`compiler.files.read_text`, then
    :func:`parse_toml`); ``option`` is the command-line option that named it, if one did."""
    return parse_toml(read_text(path, what, option), str(path), option, parse_float)
