"""Atomic writes and the processes that own temporaries (an edge: no physics here).

Temporary files of an atomic write are named ``.NAME.HOST.PID.RANDOM.tmp`` next to the target
``NAME``: :func:`clean_stale_temporaries` removes those of processes on this host that are no
longer alive (a write interrupted by a kill), never those of a live writer or of another host.
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import socket
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any, BinaryIO

from rgflow.errors import OutputError


# ------------------------------------------------------------------------------ processes
def host_name() -> str:
    """This host's name as it appears in temporaries and claims (letters, digits, ``-``)."""
    return re.sub(r"[^A-Za-z0-9-]", "-", socket.gethostname())[:40] or "host"


def process_start_time(pid: int) -> str | None:
    """Start time of process ``pid`` (Linux ``/proc``; None where unknown), which tells a live
    process from a later one that reuses its pid."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return stat.rsplit(")", 1)[-1].split()[19]


def pid_alive(pid: int, start_time: str | None = None) -> bool:
    """Whether process ``pid`` of this host is alive (zombies count as dead); with
    ``start_time``, whether it is still the process that started then."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except FileNotFoundError:
        return not Path("/proc/self/stat").exists()  # no /proc: trust os.kill
    except OSError:
        return True
    fields = stat.rsplit(")", 1)[-1].split()
    if fields[0] in ("Z", "X"):
        return False
    return start_time is None or fields[19] == start_time



# ------------------------------------------------------------------------------ writes
def temporary_prefix(target: Path) -> str:
    """Name prefix of this process's temporaries for ``target``."""
    return f".{target.name}.{host_name()}.{os.getpid()}."


_TEMPORARY = re.compile(r"^\.(?P<name>.+)\.(?P<host>[A-Za-z0-9-]+)\.(?P<pid>\d+)\.[^.]+\.tmp$")


def clean_stale_temporaries(folder: str | os.PathLike, name: str | None = None) -> list[Path]:
    """Remove temporaries of interrupted atomic writes in ``folder`` and return them.

    Only files named as :func:`atomic_write` names them, written by a process of this host
    that is no longer alive; with ``name``, only the temporaries of that target file.  A live
    writer's temporary (another run writing into the same folder) is never touched.
    """
    removed: list[Path] = []
    directory = Path(folder)
    if not directory.is_dir():
        return removed
    host = host_name()
    for path in directory.glob(".*.tmp"):
        match = _TEMPORARY.match(path.name)
        if match is None or match["host"] != host or (name is not None and match["name"] != name):
            continue
        pid = int(match["pid"])
        if pid == os.getpid() or pid_alive(pid):
            continue
        with contextlib.suppress(FileNotFoundError):
            path.unlink()
            removed.append(path)
    return removed


def write_error(path: str | os.PathLike, exc: OSError) -> OutputError:
    """The one-line error of a failed write of ``path`` (disk full, permissions, ...)."""
    reason = exc.strerror or str(exc)
    if exc.errno in (errno.ENOSPC, errno.EDQUOT):
        return OutputError(
            f"cannot write {path}: {reason} (disk full); nothing finished is lost: free some "
            "space and run the same command again to resume"
        )
    return OutputError(f"cannot write {path}: {reason}")


def atomic_write(path: str | os.PathLike, write: Callable[[BinaryIO], Any]) -> None:
    """Write a file atomically: ``write(fileobj)`` into a temporary file, fsync, rename.

    A reader (or a resumed run) sees either the old file or the complete new one, never a
    partial file, even if the process is killed at any point.  The temporary sits next to
    the target (name: :func:`temporary_prefix`); it is removed on any error, and a failed
    write (``OSError``: disk full, ...) raises :class:`~rgflow.errors.OutputError` naming the
    file, with the old file intact.
    """
    target = Path(path)
    tmp = None
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(
            prefix=temporary_prefix(target), suffix=".tmp", dir=target.parent
        )
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except OSError as exc:
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        raise write_error(target, exc) from None
    except BaseException:
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        raise
