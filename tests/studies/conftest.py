"""A throw-away git repository holding copies of ``studies/run_all.py`` and ``_common.py`` and
stub studies: the provenance tests run ``run_all`` there, never on the committed results."""

from __future__ import annotations

import os
import shutil
import subprocess
from collections.abc import Callable
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def git(repo: Path, *args: str) -> str:
    """Run git in ``repo`` with a fixed author (no user configuration needed)."""
    env = dict(os.environ, GIT_AUTHOR_NAME="t", GIT_AUTHOR_EMAIL="t@t",
               GIT_COMMITTER_NAME="t", GIT_COMMITTER_EMAIL="t@t")
    return subprocess.run(["git", *args], cwd=repo, env=env, check=True, capture_output=True,
                          text=True).stdout.strip()


@pytest.fixture
def study_repo(tmp_path) -> Callable[[dict[str, str]], Path]:
    """Factory: a committed repository whose ``studies/`` holds run_all, _common, an empty
    make_claims and the given files (name -> text)."""
    if shutil.which("git") is None:
        pytest.skip("git not installed")

    def make(files: dict[str, str]) -> Path:
        studies = tmp_path / "studies"
        studies.mkdir()
        for name in ("run_all.py", "_common.py"):
            shutil.copy(ROOT / "studies" / name, studies / name)
        for name, text in files.items():
            (studies / name).write_text(text)
        (studies / "make_claims.py").write_text("")
        git(tmp_path, "init", "-q")
        git(tmp_path, "add", "-A")
        git(tmp_path, "commit", "-qm", "base")
        return tmp_path

    return make
