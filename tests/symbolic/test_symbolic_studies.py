"""The derivation notebooks run top to bottom as plain scripts."""

from __future__ import annotations

import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
STUDIES = ["derivation_d2.py", "derivation_d3.py", "stability_analysis.py"]


@pytest.mark.slow
@pytest.mark.parametrize("script", STUDIES)
def test_study_runs_as_script(script: str) -> None:
    result = subprocess.run(
        [sys.executable, str(ROOT / "studies" / script)],
        cwd=ROOT, capture_output=True, text=True, timeout=120, check=False,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    assert "finished in" in result.stdout


@pytest.mark.parametrize("script", STUDIES)
def test_study_is_jupytext_percent(script: str) -> None:
    jupytext = pytest.importorskip("jupytext")
    notebook = jupytext.read(ROOT / "studies" / script)
    kinds = {cell.cell_type for cell in notebook.cells}
    assert kinds == {"code", "markdown"}
    assert len(notebook.cells) >= 4
