"""Exception types of rgflow.

:class:`InputError` marks bad input from a user (an argument out of range, a file that is not
what it should be).  The command line reports it in one line with exit status 2; every other
exception is an internal error and is reported as such (``--debug`` shows its traceback).
It subclasses ``ValueError`` so that code catching ``ValueError`` keeps working.
"""

from __future__ import annotations


class InputError(ValueError):
    """Bad user input; the message names the argument (or file) and what is allowed."""


class OutputError(InputError):
    """A file that cannot be written (disk full, no permission); the message names the file.

    Reported like bad input (one line, exit status 2): the remedy is the user's (free space,
    choose another folder), and nothing finished is lost.
    """


class MalformedFileError(InputError):
    """A data file that cannot be parsed; the message names the file, line and column.

    Attributes ``path``, ``line`` (1-based) and ``column`` (1-based field number, or 0 when
    the whole line is at fault) say where.
    """

    def __init__(self, path, line: int, column: int, problem: str) -> None:
        self.path = str(path)
        self.line = int(line)
        self.column = int(column)
        where = f"line {self.line}" + (f", column {self.column}" if self.column else "")
        super().__init__(f"{self.path}: {where}: {problem}")
