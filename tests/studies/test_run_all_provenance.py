"""``studies/run_all.py --full`` runs from one clean commit, and every study records it.

The two scripts are copied into a throw-away git repository, so the checks see a tree whose
state the test sets (clean, then with an uncommitted change).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

STUB = """import sys
from _common import Study
study = Study("stub")
study.write({}, {"ok": True})
"""


def _git(repo: Path, *args: str) -> str:
    env = dict(
        os.environ,
        GIT_AUTHOR_NAME="t",
        GIT_AUTHOR_EMAIL="t@t",
        GIT_COMMITTER_NAME="t",
        GIT_COMMITTER_EMAIL="t@t",
    )
    return subprocess.run(
        ["git", *args], cwd=repo, env=env, check=True, capture_output=True, text=True
    ).stdout.strip()


@pytest.fixture
def repo(tmp_path):
    if shutil.which("git") is None:
        pytest.skip("git not installed")
    studies = tmp_path / "studies"
    studies.mkdir()
    for name in ("run_all.py", "_common.py"):
        shutil.copy(ROOT / "studies" / name, studies / name)
    (studies / "stub.py").write_text(STUB)
    (studies / "make_claims.py").write_text("")
    _git(tmp_path, "init", "-q")
    _git(tmp_path, "add", "-A")
    _git(tmp_path, "commit", "-qm", "base")
    return tmp_path


def _run_all(repo: Path, *extra: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    env.pop("RGFLOW_STUDIES_OUT", None)
    return subprocess.run(
        [sys.executable, str(repo / "studies" / "run_all.py"), "--full", "--only", "stub", *extra],
        cwd=repo,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_full_run_records_one_clean_commit(repo):
    proc = _run_all(repo)
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((repo / "studies" / "results" / "full" / "stub.json").read_text())
    head = _git(repo, "rev-parse", "HEAD")
    assert doc["provenance"]["git_commit"] == head
    assert doc["provenance"]["run_all_commit"] == head
    assert doc["provenance"]["git_dirty"] is False  # its own output does not count


def test_full_run_refuses_a_dirty_tree_unless_told(repo):
    (repo / "studies" / "stub.py").write_text(STUB + "# edited\n")
    proc = _run_all(repo)
    assert proc.returncode == 2 and "uncommitted changes" in proc.stderr
    assert not (repo / "studies" / "results" / "full" / "stub.json").exists()
    proc = _run_all(repo, "--allow-dirty")
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((repo / "studies" / "results" / "full" / "stub.json").read_text())
    assert doc["provenance"]["git_dirty"] is True
