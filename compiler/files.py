"""Reading the files calcgraph takes: mechanisms, URDFs, pipelines, parameter files, study files
and databases.

An input is a regular file (a symbolic link to one is followed): a FIFO, a device, a socket or a
directory is refused before it is opened for reading, so that ``/dev/zero`` or a FIFO nobody
writes to never hangs a command; and it holds at most :func:`max_input` bytes
(:data:`DEFAULT_MAX_INPUT` unless ``--max-input`` or :func:`input_limit` says otherwise). Every
refusal is an :class:`InputError` naming the file (and the option it came from, if given).
"""

from __future__ import annotations

import contextlib
import os
import stat
from pathlib import Path
from typing import Iterator

from .errors import InputError

DEFAULT_MAX_INPUT = 64 << 20
"""The largest input file read by default: 64 MB (the largest URDF of example-robot-data is
under 1 MB, a stored model of 70,000 multiplications about 10 MB)."""

_limit = DEFAULT_MAX_INPUT

_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
          (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
          (stat.S_ISSOCK, "a socket"))


def max_input() -> int:
    """The largest number of bytes an input file may hold now."""
    return _limit


@contextlib.contextmanager
def input_limit(limit: int | None) -> Iterator[int]:
    """Read input files of at most ``limit`` bytes while the block runs (None: the limit as it is)."""
    global _limit
    previous = _limit
    if limit is not None:
        if limit < 1:
            raise ValueError(f"an input limit is a positive number of bytes, not {limit}")
        _limit = limit
    try:
        yield _limit
    finally:
        _limit = previous


def format_size(n: int) -> str:
    """``64 MB``, ``1.5 GB``, ``812 bytes`` (binary units)."""
    for unit, size in (("GB", 1 << 30), ("MB", 1 << 20), ("kB", 1 << 10)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n} bytes"


def _refuse(mode: int, what: str, file: str, option: str | None) -> None:
    for test, kind in _KINDS:
        if test(mode):
            raise InputError(f"is {kind}, not {what}: calcgraph reads only regular files", file=file,
                             option=option)
    if not stat.S_ISREG(mode):
        raise InputError(f"is not a regular file, not {what}", file=file, option=option)


def _too_large(size: int, file: str, option: str | None) -> InputError:
    return InputError(f"holds {format_size(size)}, more than the input limit of {format_size(_limit)} "
                      "(raise it with --max-input)", file=file, option=option)


def check_input(path: str | Path, what: str = "a file", option: str | None = None) -> os.stat_result:
    """The status of ``path``, an existing regular file within the input limit (else an
    InputError naming it): for readers that open the file themselves, such as SQLite."""
    file = str(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise InputError("no such file", file=file, option=option) from None
    except OSError as exc:
        raise InputError(f"cannot read: {exc.strerror}", file=file, option=option) from None
    _refuse(st.st_mode, what, file, option)
    if st.st_size > _limit:
        raise _too_large(st.st_size, file, option)
    return st


def read_bytes(path: str | Path, what: str = "a file", option: str | None = None) -> bytes:
    """The content of the regular file ``path``, at most :func:`max_input` bytes; ``what`` names
    the kind of file in errors ("a mechanism file")."""
    file = str(path)
    check_input(path, what, option)
    try:
        # O_NONBLOCK: should the path have become a FIFO since the check, opening it does not wait
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise InputError(f"cannot read: {exc.strerror}", file=file, option=option) from None
    try:
        _refuse(os.fstat(fd).st_mode, what, file, option)
        chunks: list[bytes] = []
        left = _limit + 1
        while left > 0:
            chunk = os.read(fd, min(left, 1 << 20))
            if not chunk:
                break
            chunks.append(chunk)
            left -= len(chunk)
    except OSError as exc:
        raise InputError(f"cannot read: {exc.strerror}", file=file, option=option) from None
    finally:
        os.close(fd)
    data = b"".join(chunks)
    if len(data) > _limit:
        raise _too_large(len(data), file, option)
    return data


def read_text(path: str | Path, what: str = "a file", option: str | None = None) -> str:
    """The text (UTF-8) of the regular file ``path`` (see :func:`read_bytes`)."""
    data = read_bytes(path, what, option)
    try:  # newlines as Path.read_text reads them (universal newlines)
        return data.decode("utf-8").replace("\r\n", "\n").replace("\r", "\n")
    except UnicodeDecodeError:
        raise InputError("not a text file (not UTF-8)", file=str(path), option=option) from None
