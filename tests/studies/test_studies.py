"""Every study runs in fast mode, and the exact rows of CLAIMS.md do not depend on the mode.

The studies write into a temporary folder (``RGFLOW_STUDIES_OUT``), never into the committed
``studies/results``.  One module-scoped fixture runs ``studies/run_all.py --fast`` once.
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
STUDIES = ROOT / "studies"

pytestmark = pytest.mark.slow


def _load(name: str):
    spec = importlib.util.spec_from_file_location(f"studies_{name}", STUDIES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def fast_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("studies_out")
    env = dict(os.environ, RGFLOW_STUDIES_OUT=str(out), RGFLOW_STUDIES_MODE="fast",
               MPLBACKEND="Agg")
    proc = subprocess.run([sys.executable, str(STUDIES / "run_all.py"), "--fast"], env=env,
                          capture_output=True, text=True, timeout=900, cwd=ROOT)
    return out / "fast", proc


def test_every_study_runs_in_fast_mode(fast_run):
    folder, proc = fast_run
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-4000:]
    for name in _load("run_all").STUDIES:
        doc = json.loads((folder / f"{name}.json").read_text())
        assert doc["provenance"]["mode"] == "fast"
        assert doc["provenance"]["machine"]
        for fig in doc["figures"]:
            assert (folder / fig).stat().st_size < 300_000


def test_exact_claim_rows_do_not_depend_on_mode(fast_run):
    folder, proc = fast_run
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-4000:]
    make_claims = _load("make_claims")
    fast_text = (folder / "CLAIMS.md").read_text()
    committed = (STUDIES / "CLAIMS.md").read_text()
    fast_rows = make_claims.exact_rows(fast_text)
    committed_rows = make_claims.exact_rows(committed)
    assert committed_rows, "the committed CLAIMS.md has no exact rows"
    assert set(fast_rows) == set(committed_rows)
    for key, row in committed_rows.items():
        assert fast_rows[key] == row, f"exact row {key} changed:\n{row}\n{fast_rows[key]}"


def test_committed_results_are_small():
    # the scan-based studies store the per-generation quantile series every verdict rests on
    # (so that a reader can re-derive it), written compactly: 1.4 MB for the largest
    # (fpa_axes_drift, 22 scan cases), below the 2 MiB of a tracked file; figures stay small
    total = 0
    for path in (STUDIES / "results").rglob("*"):
        if path.is_file():
            limit = 2 * 1024**2 if path.suffix == ".json" else 300_000
            assert path.stat().st_size < limit, path
            total += path.stat().st_size
    assert total < 5_000_000
