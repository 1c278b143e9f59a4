"""Provenance by content: a result is stale exactly when its study script or a project module
it imported (transitively) changed; ``run_all.py --stale`` names exactly those, and
``--rerun-stale`` reruns only them.

Everything runs in a throw-away git repository holding copies of ``run_all.py`` and
``_common.py`` and small stub studies, never on the committed results.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from tests.studies.conftest import ROOT, git

# stub modules: _leaf is imported by _mid (transitively by a and ab), _other by b and ab;
# _lazy is imported inside a function (only when the study calls it)
MODULES = {
    "_leaf.py": "VALUE = 1\n",
    "_mid.py": "from _leaf import VALUE\n\ndef value():\n    return VALUE\n",
    "_other.py": "OTHER = 2\n",
    "_lazy.py": "LAZY = 3\n",
    "_unused.py": "UNUSED = 4\n",
}
STUDIES = {
    "s_a": "from _mid import value\nx = value()\n",
    "s_b": "from _other import OTHER\nx = OTHER\n",
    "s_ab": "from _mid import value\nfrom _other import OTHER\nx = value() + OTHER\n",
    "s_lazy": "def f():\n    from _lazy import LAZY\n    return LAZY\nx = f()\n",
}
WRITE = ("from _common import Study\nstudy = Study({name!r})\n{body}"
         "study.write({{'x': x}}, {{'x': x}})\n")


@pytest.fixture
def repo(study_repo):
    return study_repo(MODULES | {f"{name}.py": WRITE.format(name=name, body=body)
                                 for name, body in STUDIES.items()})


def _run_all(repo, *args):
    env = {k: v for k, v in os.environ.items() if k != "RGFLOW_STUDIES_OUT"}
    env["PYTHONPATH"] = str(ROOT)
    return subprocess.run([sys.executable, str(repo / "studies" / "run_all.py"), "--full",
                           "--only", *STUDIES, *args], cwd=repo, env=env, capture_output=True,
                          text=True, timeout=300)


def _listed(proc) -> set[str]:
    return {line.split(".json:")[0] for line in proc.stdout.splitlines() if ".json:" in line}


def _doc(repo, name):
    return json.loads((repo / "studies" / "results" / "full" / f"{name}.json").read_text())


def test_results_record_the_modules_they_imported(repo):
    assert _run_all(repo).returncode == 0
    inputs = _doc(repo, "s_a")["provenance"]["inputs"]
    assert {"studies/s_a.py", "studies/_mid.py", "studies/_leaf.py",
            "studies/_common.py"} <= set(inputs)
    assert "studies/_other.py" not in inputs and "studies/_unused.py" not in inputs
    assert "studies/_lazy.py" in _doc(repo, "s_lazy")["provenance"]["inputs"]
    # blobs as git names them
    assert inputs["studies/_leaf.py"] == git(repo, "rev-parse", "HEAD:studies/_leaf.py")
    assert len(_doc(repo, "s_a")["provenance"]["content_hash"]) == 64


def test_changing_one_module_makes_exactly_its_dependents_stale(repo):
    assert _run_all(repo).returncode == 0
    proc = _run_all(repo, "--stale")
    assert proc.returncode == 0 and proc.stdout == ""  # all current: silent, exit 0
    (repo / "studies" / "_leaf.py").write_text("VALUE = 5\n")
    (repo / "studies" / "_unused.py").write_text("UNUSED = 5\n")
    # uncommitted: HEAD is unchanged, so nothing is stale yet
    assert _run_all(repo, "--stale").stdout == ""
    git(repo, "commit", "-qam", "change a leaf module")
    proc = _run_all(repo, "--stale")
    assert proc.returncode == 1
    assert _listed(proc) == {"s_a", "s_ab"}  # transitive through _mid; not s_b, not s_lazy
    assert "studies/_leaf.py" in proc.stdout
    (repo / "studies" / "_lazy.py").write_text("LAZY = 6\n")
    git(repo, "commit", "-qam", "change the lazily imported module")
    assert _listed(_run_all(repo, "--stale")) == {"s_a", "s_ab", "s_lazy"}


def test_rerun_stale_reruns_only_the_stale(repo):
    assert _run_all(repo).returncode == 0
    before = {name: _doc(repo, name)["provenance"]["finished_utc"] for name in STUDIES}
    b_doc = (repo / "studies" / "results" / "full" / "s_b.json").read_text()
    (repo / "studies" / "_other.py").write_text("OTHER = 7\n")
    git(repo, "commit", "-qam", "change _other")
    proc = _run_all(repo, "--rerun-stale")
    assert proc.returncode == 0, proc.stderr
    ran = {line.split()[1] for line in proc.stdout.splitlines()
           if line.startswith("== s_") and "(full)" in line}
    assert ran == {"s_b", "s_ab"}
    assert (repo / "studies" / "results" / "full" / "s_b.json").read_text() != b_doc
    assert _doc(repo, "s_a")["provenance"]["finished_utc"] == before["s_a"]
    assert _run_all(repo, "--stale").stdout == ""


def test_a_result_without_a_content_hash_is_stale(repo):
    assert _run_all(repo).returncode == 0
    path = repo / "studies" / "results" / "full" / "s_b.json"
    doc = json.loads(path.read_text())
    for key in ("inputs", "content_hash", "parameters_hash"):
        doc["provenance"].pop(key)
    path.write_text(json.dumps(doc))
    proc = _run_all(repo, "--stale")
    assert _listed(proc) == {"s_b"} and "no content hash" in proc.stdout
    path.unlink()
    assert "s_b.json: missing" in _run_all(repo, "--stale").stdout


RESUMING = ("import json\nfrom _common import Study\nfrom _leaf import VALUE\n"
            "study = Study('s_resume')\nprevious = study.out / 's_resume.json'\n"
            "x = json.loads(previous.read_text())['results']['x'] if previous.exists() else VALUE\n"
            "if VALUE == 99:\n    raise SystemExit(3)\n"
            "study.write({'x': x}, {'x': x})\n")


def test_rerun_stale_does_not_resume_from_the_stale_result(repo):
    # a study that resumes from its own previous file (as trust_calibration does) must not
    # carry the old code's numbers into a result that then looks current
    (repo / "studies" / "s_resume.py").write_text(RESUMING)
    git(repo, "add", "-A")
    git(repo, "commit", "-qm", "a resuming study")
    env_only = ("--only", "s_resume")

    def run(*args):
        env = {k: v for k, v in os.environ.items() if k != "RGFLOW_STUDIES_OUT"}
        env["PYTHONPATH"] = str(ROOT)
        return subprocess.run([sys.executable, str(repo / "studies" / "run_all.py"), "--full",
                               *env_only, *args], cwd=repo, env=env, capture_output=True,
                              text=True, timeout=300)

    assert run().returncode == 0
    assert _doc(repo, "s_resume")["results"]["x"] == 1
    (repo / "studies" / "_leaf.py").write_text("VALUE = 5\n")
    git(repo, "commit", "-qam", "new leaf")
    assert run("--rerun-stale").returncode == 0
    assert _doc(repo, "s_resume")["results"]["x"] == 5  # recomputed, not resumed
    assert run("--stale").stdout == ""
    # a failing rerun leaves the stale result where it was
    (repo / "studies" / "_leaf.py").write_text("VALUE = 99\n")
    git(repo, "commit", "-qam", "failing leaf")
    assert run("--rerun-stale").returncode == 1
    assert _doc(repo, "s_resume")["results"]["x"] == 5
    assert not list((repo / "studies" / "results" / "full").glob("*.stale"))


def test_a_full_run_resumes_only_from_a_current_result(repo):
    # an interrupted run of the same code may be resumed; a result of other code may not
    (repo / "studies" / "s_resume.py").write_text(RESUMING)
    git(repo, "add", "-A")
    git(repo, "commit", "-qm", "a resuming study")
    env = {k: v for k, v in os.environ.items() if k != "RGFLOW_STUDIES_OUT"}
    env["PYTHONPATH"] = str(ROOT)

    def run():
        return subprocess.run([sys.executable, str(repo / "studies" / "run_all.py"), "--full",
                               "--only", "s_resume"], cwd=repo, env=env, capture_output=True,
                              text=True, timeout=300)

    assert run().returncode == 0
    path = repo / "studies" / "results" / "full" / "s_resume.json"
    doc = json.loads(path.read_text())
    doc["results"]["x"] = 42  # as if an interrupted run had left its cases
    path.write_text(json.dumps(doc))
    assert run().returncode == 0 and _doc(repo, "s_resume")["results"]["x"] == 42
    (repo / "studies" / "_leaf.py").write_text("VALUE = 5\n")
    git(repo, "commit", "-qam", "new leaf")
    assert run().returncode == 0 and _doc(repo, "s_resume")["results"]["x"] == 5


def test_previous_result_is_offered_only_when_current(repo):
    study = ("from _common import Study\nfrom _leaf import VALUE\nstudy = Study('s_prev')\n"
             "prev = study.previous_result()\nx = prev['results']['x'] + 1 if prev else VALUE\n"
             "study.write({}, {'x': x})\n")
    (repo / "studies" / "s_prev.py").write_text(study)
    git(repo, "add", "-A")
    git(repo, "commit", "-qm", "s_prev")
    env = {k: v for k, v in os.environ.items() if k != "RGFLOW_STUDIES_OUT"}
    env["PYTHONPATH"] = str(ROOT)

    def run():
        subprocess.run([sys.executable, str(repo / "studies" / "s_prev.py"), "--full"],
                       cwd=repo / "studies", env=env, check=True, capture_output=True,
                       timeout=300)
        return _doc(repo, "s_prev")["results"]["x"]

    assert run() == 1 and run() == 2  # the same code: offered
    (repo / "studies" / "_leaf.py").write_text("VALUE = 7\n")  # uncommitted counts here
    assert run() == 7
