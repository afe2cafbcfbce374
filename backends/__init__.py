"""Printers of the calculating graph: text, C, Python and NumPy.

What the command line and the library use of them beyond one target's module is public here: the
functions a program target may emit (:data:`FUNCTIONS`), the printer they share
(:class:`CodePrinter`), and the naming and provenance of the emitted files."""

from ._code import FUNCTIONS, CodePrinter, module_name, origin, read_origin

__all__ = ["FUNCTIONS", "CodePrinter", "module_name", "origin", "read_origin"]
