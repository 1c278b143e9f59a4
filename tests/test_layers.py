"""The layering of the package: the core computes, only ``rgflow.plot`` draws.

``rgflow.moments`` and ``rgflow.results`` (the analysis behind the figures) must be usable
without matplotlib, and no core module may import matplotlib when it is imported.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "rgflow"


@pytest.mark.parametrize("module", ["rgflow.moments", "rgflow.results"])
def test_analysis_modules_do_not_import_matplotlib(module):
    # a fresh interpreter: this test process has matplotlib loaded by other tests
    code = (
        f"import sys, {module}\n"
        "loaded = sorted(m for m in sys.modules if m.split('.')[0] == 'matplotlib')\n"
        "print(','.join(loaded))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=300
    )
    assert out.stdout.strip() == "", f"{module} imports {out.stdout.strip()}"


def _module_level_imports(tree: ast.Module) -> set[str]:
    """Top-level names imported by statements outside functions (incl. under if / try)."""
    names: set[str] = set()
    stack: list[ast.AST] = list(tree.body)
    while stack:
        node = stack.pop()
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            continue
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
        else:
            stack.extend(ast.iter_child_nodes(node))
    return names


def test_no_core_module_imports_matplotlib_at_module_level():
    core = [p for p in PACKAGE.rglob("*.py") if "plot" not in p.relative_to(PACKAGE).parts]
    assert any(p.name == "moments.py" for p in core)
    offenders = [
        str(p.relative_to(PACKAGE.parent))
        for p in core
        if "matplotlib" in _module_level_imports(ast.parse(p.read_text(encoding="utf-8")))
    ]
    assert offenders == []
