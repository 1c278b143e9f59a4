"""``studies/run_all.py --full`` runs from one clean commit, and every study records it.

The two scripts are copied into a throw-away git repository, so the checks see a tree whose
state the test sets (clean, then with an uncommitted change).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.studies.conftest import ROOT, git

STUB = """import sys
from _common import Study
study = Study("stub")
study.write({}, {"ok": True})
"""


@pytest.fixture
def repo(study_repo):
    return study_repo({"stub.py": STUB})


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
    head = git(repo, "rev-parse", "HEAD")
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
