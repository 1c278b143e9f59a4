"""Every study also runs top to bottom as a notebook (jupytext percent format, real kernel).

The scripts are converted with jupytext and executed cell by cell by nbclient in a Jupyter
kernel whose working directory is ``studies/``, in fast mode, writing into a temporary folder.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
STUDIES = ROOT / "studies"

pytestmark = pytest.mark.slow


def _study_names() -> list[str]:
    spec = importlib.util.spec_from_file_location("studies_run_all", STUDIES / "run_all.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return ["derivation_d2", "derivation_d3", "stability_analysis", *module.STUDIES]


@pytest.mark.parametrize("name", _study_names())
def test_study_runs_as_notebook(name, tmp_path, monkeypatch):
    jupytext = pytest.importorskip("jupytext")
    nbclient = pytest.importorskip("nbclient")
    monkeypatch.setenv("RGFLOW_STUDIES_MODE", "fast")
    monkeypatch.setenv("RGFLOW_STUDIES_OUT", str(tmp_path))
    monkeypatch.setenv("MPLBACKEND", "Agg")
    notebook = jupytext.read(STUDIES / f"{name}.py")
    assert sum(cell.cell_type == "code" for cell in notebook.cells) >= 2
    client = nbclient.NotebookClient(notebook, timeout=600, kernel_name="python3",
                                     resources={"metadata": {"path": str(STUDIES)}})
    client.execute()  # raises CellExecutionError with the failing cell's traceback
    errors = [out for cell in notebook.cells if cell.cell_type == "code"
              for out in cell.get("outputs", []) if out.get("output_type") == "error"]
    assert not errors
