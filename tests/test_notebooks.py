"""Every study is also a notebook (jupytext percent format).

The derivation notebooks, which ``studies/run_all.py`` does not run, and one numerical study
are converted with jupytext and executed cell by cell by nbclient in a Jupyter kernel whose
working directory is ``studies/``, in fast mode, writing into a temporary folder.  The other
studies are run top to bottom as scripts, in fast mode, by ``tests/studies/test_studies.py``
(the same code, in one process); here each of them is converted to a notebook and every code
cell is compiled, so that a cell split that breaks the code fails (executing them again as
notebooks repeated that run and cost about a third of the suite).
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


#: Studies that are executed as notebooks here: the derivations (not in ``run_all``) and one
#: numerical study through the kernel (the cheapest that joins and plots).
EXECUTED = ("derivation_d2", "derivation_d3", "stability_analysis", "block_map")


@pytest.mark.parametrize("name", [n for n in _study_names() if n not in EXECUTED])
def test_study_converts_to_a_notebook_of_valid_cells(name):
    jupytext = pytest.importorskip("jupytext")
    notebook = jupytext.read(STUDIES / f"{name}.py")
    code = [cell.source for cell in notebook.cells if cell.cell_type == "code"]
    assert len(code) >= 2
    for i, source in enumerate(code):
        compile(source, f"{name}.py cell {i}", "exec")  # SyntaxError names the cell


@pytest.mark.parametrize("name", EXECUTED)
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
