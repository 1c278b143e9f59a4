"""Every exception type of rgflow, in one place.

:class:`InputError` marks bad input from a user (an argument out of range, a file that is not
what it should be).  The command line reports it in one line with exit status 2; every other
exception is an internal error and is reported as such (``--debug`` shows its traceback).
It subclasses ``ValueError`` so that code catching ``ValueError`` keeps working.  Callers
decide what to do by the type of an error, never by its text.
"""

from __future__ import annotations


class InputError(ValueError):
    """Bad user input; the message names the argument (or file) and what is allowed."""


class OutputError(InputError):
    """A file that cannot be written (disk full, no permission); the message names the file.

    Reported like bad input (one line, exit status 2): the remedy is the user's (free space,
    choose another folder), and nothing finished is lost.
    """


class UsageError(InputError):
    """Bad command-line input: reported in one line with exit status 2."""


class CheckpointMismatchError(InputError):
    """A checkpoint that belongs to other parameters or another version."""


class CheckpointDamagedError(CheckpointMismatchError):
    """A checkpoint that cannot be trusted: unreadable, truncated, or its arrays do not match
    their checksums or the run's parameters."""


class FigureUnavailable(InputError):
    """A figure kind that a results file has no data for (a d = 3 scan has no constraint
    plane, a scan without near-set points no moment flow).  Figure sets skip it and say why;
    asked for alone, it is bad input."""


class DegenerateJoinError(ValueError):
    """A join whose composite has a number of constraints other than ``c``."""


class PackingError(ValueError):
    """Inconsistent packing data; the message names the grain, contact or loop at fault."""


class MixedTypeFieldError(InputError):
    """A response field whose cells are not all of one propagation type (or some parabolic).

    Neither the depth march (hyperbolic) nor the boundary-value solve (elliptic) is well posed
    for such a field; the message names the offending cells and their types.
    """


class NearHorizontalCharacteristicError(InputError):
    """A hyperbolic field with characteristics so close to horizontal (``|q_xx|`` small) that
    the depth march would need more sub-steps per row than allowed; the message names the cells.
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


class EngineUnavailableError(InputError):
    """The LAMMPS engine (optional extra ``dem``) cannot be loaded; the message says why."""


class NotConvergedError(RuntimeError):
    """A packing protocol did not reach force balance at the target pressure within its
    step budget."""


class EngineError(NotConvergedError):
    """The simulation engine (LAMMPS) stopped a packing run: an unstable simulation
    (non-numeric coordinates, lost atoms) or another engine error; the message quotes it.

    A :class:`NotConvergedError`: the protocol produced no packing, and callers that record a
    failed replica and go on (``studies/real_packings.py``) treat both alike."""
