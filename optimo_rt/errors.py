"""Errors that reach the user as one line: which file, which place, what is wrong."""

from __future__ import annotations


class InputError(Exception):
    """Bad input from a file or the command line.

    ``source`` names the file (or ``--option``), ``place`` the position inside it
    (a JSON path such as ``joints.children[2].rot_z.curve[3]``, or ``line 12``).
    """

    def __init__(self, source: str, place: str, message: str) -> None:
        self.source = source
        self.place = place
        self.message = message
        super().__init__(self.line())

    def line(self) -> str:
        where = f"{self.source}: {self.place}" if self.place else self.source
        return f"{where}: {self.message}"


class SolverError(Exception):
    """An error raised inside the optimization worker, carried back to the caller."""


class ExportError(Exception):
    """A valid scene that a chosen output format cannot hold (two roots for OptiMo or BVH, ...); the
    command line reports it as one line naming the output file."""
