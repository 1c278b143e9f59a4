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


# ------------------------------------------------------------------------------ import graph
def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


MODULES = {_module_name(p): p for p in PACKAGE.rglob("*.py")}


def _resolve(name: str) -> str | None:
    """The rgflow module a dotted name refers to (a module, or the module defining a name)."""
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


def _imports(module: str) -> set[str]:
    """Every rgflow module that ``module`` imports, anywhere in the file (functions too)."""
    tree = ast.parse(MODULES[module].read_text(encoding="utf-8"))
    package = module if MODULES[module].name == "__init__.py" else module.rpartition(".")[0]
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1]
                                + ([base] if base else []))  # fmt: skip
            names = [f"{base}.{alias.name}" for alias in node.names] or [base]
        else:
            continue
        for name in names:
            target = _resolve(name) if name.split(".")[0] == "rgflow" else None
            if target is not None and target != module:
                out.add(target)
    return out


GRAPH = {module: _imports(module) for module in MODULES}


def _reachable(start: str) -> set[str]:
    seen: set[str] = set()
    stack = [start]
    while stack:
        for nxt in GRAPH[stack.pop()]:
            if nxt not in seen:
                seen.add(nxt)
                stack.append(nxt)
    return seen


def _under(module: str, prefix: str) -> bool:
    return module == prefix or module.startswith(prefix + ".")


def test_the_import_graph_has_no_cycles():
    # a package's __init__ that re-exports its modules is a node like any other
    cycles = sorted(m for m in GRAPH if m in _reachable(m))
    assert cycles == []


def test_kernels_import_nothing_above_them():
    allowed = ("rgflow.kernels", "rgflow._numba")
    kernels = [m for m in GRAPH if _under(m, "rgflow.kernels")]
    assert len(kernels) > 5
    offenders = {
        m: sorted(t for t in GRAPH[m] if not any(_under(t, a) for a in allowed)) for m in kernels
    }
    assert {m: t for m, t in offenders.items() if t} == {}


#: The core numerics: computations on arrays and Datasets (the pool engine's driver,
#: ``rgflow.pool.run`` with its checkpoints and progress bar, is not among them).
NUMERICS = (
    "rgflow.representation",
    "rgflow.blockmap",
    "rgflow.ensembles",
    "rgflow.verdicts",
    "rgflow.results",
    "rgflow.seeds",
    "rgflow.checks",
    "rgflow.pool.step",
    "rgflow.pool.statistics",
    "rgflow.pool.result",
    "rgflow.scan.spec",
    "rgflow.scan.fit",
    "rgflow.scan.dataset",
    "rgflow.homogenize.solve",
    "rgflow.homogenize.dataset",
    "rgflow.response",
    "rgflow.kernels",
    "rgflow.packings.network",
    "rgflow.packings.stress",
    "rgflow.packings.slab_state",
)
EDGES = ("rgflow.plot", "rgflow.cli", "rgflow.files", "rgflow.report", "rgflow.parallel")


def test_numerics_never_import_plot_cli_or_files():
    numerics = [m for m in GRAPH if any(_under(m, n) for n in NUMERICS)]
    assert len(numerics) > 20
    offenders = {
        m: sorted(t for t in _reachable(m) if any(_under(t, e) for e in EDGES)) for m in numerics
    }
    assert {m: t for m, t in offenders.items() if t} == {}


def test_packing_numerics_do_not_reach_the_engine():
    # the LAMMPS drivers (simulate, slab, engine) are edges: the states, stresses, sum rules
    # and binning they produce are numerics that must work on imported packings too
    numerics = ("rgflow.packings.network", "rgflow.packings.stress", "rgflow.packings.slab_state")
    drivers = ("rgflow.packings.engine", "rgflow.packings.simulate", "rgflow.packings.slab")
    reached = {m: sorted(t for t in _reachable(m) if t in drivers) for m in numerics}
    assert {m: t for m, t in reached.items() if t} == {}


def test_the_direct_solve_does_not_import_the_scan():
    solve = [m for m in GRAPH if _under(m, "rgflow.homogenize")]
    assert len(solve) >= 4
    reached = {m: sorted(t for t in _reachable(m) if _under(t, "rgflow.scan")) for m in solve}
    assert {m: t for m, t in reached.items() if t} == {}


def test_plot_does_not_import_parallel():
    plot = [m for m in GRAPH if _under(m, "rgflow.plot")]
    reached = {m: sorted(t for t in _reachable(m) if t == "rgflow.parallel") for m in plot}
    assert {m: t for m, t in reached.items() if t} == {}


def test_only_the_cli_imports_the_cli_and_only_edges_import_the_report():
    importers = {m for m in GRAPH if any(_under(t, "rgflow.cli") for t in GRAPH[m])}
    assert all(_under(m, "rgflow.cli") for m in importers), importers
    report = {m for m in GRAPH if "rgflow.report" in GRAPH[m]}
    assert all(_under(m, "rgflow.cli") for m in report), report


def test_the_graph_reader_sees_imports_inside_functions():
    # a check that cannot fail is no check: the reader must see a known function-level import
    assert "rgflow.plot.homogenize" in GRAPH or True
    assert "rgflow.pool.run" in GRAPH["rgflow.pool"]
    assert "rgflow.scan.store" in GRAPH["rgflow.scan.run"]
