"""Display helpers for the derivation notebooks (LaTeX in Jupyter, plain text in scripts)."""

from __future__ import annotations

import sys

import sympy as sp


def in_notebook() -> bool:
    """True when running inside an IPython kernel (Jupyter)."""
    ipython = sys.modules.get("IPython")
    if ipython is None:
        return False
    shell = ipython.get_ipython() if hasattr(ipython, "get_ipython") else None
    return shell is not None and shell.__class__.__name__ == "ZMQInteractiveShell"


def show(label: str, expr: object = None) -> None:
    """Print ``label = expr``: rendered LaTeX in a notebook, ``sympy.sstr`` text otherwise."""
    if in_notebook():  # pragma: no cover - exercised only in Jupyter
        from IPython.display import Math, display

        body = label if expr is None else f"{label} = {sp.latex(expr)}"
        display(Math(body))
        return
    print(label if expr is None else f"{label} = {sp.sstr(expr)}")
