"""Errors that calcgraph reports to its users.

Every error about bad input names the file, the element and the key, so that the CLI can print one
clear line and exit with status 2.
"""

from __future__ import annotations


class CalcgraphError(Exception):
    """Base class of every error calcgraph reports to its users."""


class InputError(CalcgraphError):
    """Bad input: a mechanism file, a URDF file, a pipeline spec, a command-line value.

    ``file`` is the path (or a description such as ``--q``), ``element`` the table, joint or tag
    that is wrong, ``key`` the key or attribute within it; ``option`` the command-line option that
    gave the file, if one did (``-o DIR: not a directory``).
    """

    def __init__(self, message: str, *, file: str | None = None, element: str | None = None,
                 key: str | None = None, option: str | None = None):
        super().__init__(message)
        self.message = message
        self.file = file
        self.element = element
        self.key = key
        self.option = option

    def __str__(self) -> str:
        where = []
        if self.option:
            where.append(f"{self.option} {self.file}" if self.file else self.option)
        elif self.file:
            where.append(str(self.file))
        if self.element:
            where.append(self.element)
        if self.key:
            where.append(f"key '{self.key}'")
        return ": ".join(where + [self.message])


class InputWarning(InputError, UserWarning):
    """Input that calcgraph accepts but doubts, such as an inertia that no rigid body can have.

    It is issued with :func:`warnings.warn`: the build goes on, and the CLI prints it as one line.
    Under ``--strict`` (a warnings filter of ``"error"`` for this category) it is raised instead,
    and, being an :class:`InputError`, ends the command with exit status 2.
    """


class GraphError(CalcgraphError):
    """A calculating graph broke one of its invariants (see ``CalculatingGraph.verify``)."""


class PassError(CalcgraphError):
    """A pass could not run on the graph it was given (for example a refused starting set)."""


class VerificationError(CalcgraphError):
    """A pass changed the value of an output (raised by the ``--verify`` instrument)."""


class ZeroDivisor(CalcgraphError):
    """A reciprocal 1/x whose divisor x is exactly 0 (evaluated exactly, or folded by ``zero-one``):
    ``code`` the reciprocal, ``divisor`` x."""

    def __init__(self, code: str, divisor: str):
        super().__init__(f"the divisor '{divisor}' of the reciprocal '{code}' is exactly 0")
        self.code = code
        self.divisor = divisor
