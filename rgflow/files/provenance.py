"""The code a result came from: package version and, in a git checkout, the commit.

An edge (it runs ``git``): the core's results carry ``rgflow_version``; the command line adds
the commit and whether the working tree had uncommitted changes.
"""

from __future__ import annotations

import subprocess
from pathlib import Path
from typing import Any

from rgflow._version import __version__

_PACKAGE = Path(__file__).resolve().parents[1]


def _git(*args: str) -> str | None:
    try:
        out = subprocess.run(["git", "-C", str(_PACKAGE), *args], capture_output=True,
                             text=True, timeout=10, check=True)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip()


def code_state() -> dict[str, Any]:
    """``rgflow_version``, ``git_commit`` (``""`` outside a git checkout) and ``git_dirty``
    (uncommitted changes to tracked files; ``False`` outside a checkout)."""
    commit = _git("rev-parse", "HEAD") or ""
    status = _git("status", "--porcelain", "--untracked-files=no") if commit else ""
    return {"rgflow_version": __version__, "git_commit": commit,
            "git_dirty": int(bool(status))}
