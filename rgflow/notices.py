"""A one-time notice, for the Python API, that numba is compiling rgflow's kernels.

The first numeric call of a fresh installation (or after the kernels changed) compiles the
numba kernels it needs, about a minute on a quiet 2-core machine.  The numerics never print:
this module, at the edge of the package (installed when ``rgflow`` is imported), listens to
numba's documented compile events (:mod:`numba.core.event`, ``"numba:compile"``, fired only
for a real compile, never for a kernel loaded from the cache) and, at the first compile of
an rgflow kernel in a process, issues one :class:`CompileNotice` through :mod:`warnings`,
attributed to the caller's line.  Spawned worker processes say nothing (their parent does);
the ``rgflow`` command announces its compiles itself and switches this off.

Silence it with ``warnings.filterwarnings("ignore", category=rgflow.CompileNotice)`` or the
environment variable ``RGFLOW_COMPILE_NOTICE=0``.
"""

from __future__ import annotations

import multiprocessing
import os
import sys
import warnings

from numba.core import event

MESSAGE = (
    "rgflow: compiling the numba kernels of this call first (first run on this machine, or "
    "the kernels changed; about 1 minute on a quiet 2-core machine, up to 3 while other jobs "
    "share it); later calls and sessions load them from the cache"
)
#: Top-level modules whose frames are skipped when the notice is attributed to a line (numba
#: triggers its events inside a context manager).
_INTERNAL = frozenset({"numba", "rgflow", "llvmlite", "contextlib"})


class CompileNotice(UserWarning):
    """Issued once per process when rgflow's numba kernels are being compiled."""


_state = {"installed": False, "said": False}


def _caller_stacklevel() -> int:
    """``stacklevel`` that names the first frame outside numba and rgflow (the user's)."""
    frame, level = sys._getframe(1), 1
    while frame is not None:
        name = str(frame.f_globals.get("__name__", ""))
        if name.split(".")[0] not in _INTERNAL:
            return level
        frame, level = frame.f_back, level + 1
    return 1


class _Listener(event.Listener):
    def on_start(self, ev) -> None:
        if _state["said"]:
            return
        dispatcher = ev.data.get("dispatcher") if isinstance(ev.data, dict) else None
        module = getattr(getattr(dispatcher, "py_func", None), "__module__", "") or ""
        if not module.startswith("rgflow."):
            return
        _state["said"] = True
        warnings.warn(MESSAGE, CompileNotice, stacklevel=_caller_stacklevel())

    def on_end(self, ev) -> None:
        pass


def install() -> None:
    """Listen for compiles (once; not in spawned workers, nor with RGFLOW_COMPILE_NOTICE=0)."""
    if _state["installed"] or multiprocessing.parent_process() is not None:
        return
    if os.environ.get("RGFLOW_COMPILE_NOTICE", "1").strip().lower() in {"0", "false", "no"}:
        return
    event.register("numba:compile", _Listener())
    _state["installed"] = True


def silence() -> None:
    """No notice from this process (the ``rgflow`` command says so in its own words)."""
    _state["said"] = True
