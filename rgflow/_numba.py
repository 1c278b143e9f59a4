"""numba configuration shared by every kernel module.

Caching of compiled kernels is on by default and can be switched off with the environment
variable ``RGFLOW_NUMBA_CACHE=0``.  numba invalidates a cached kernel only when its own source
file changes, not when an inlined helper from another module does; the cache therefore lives in
a directory keyed by a hash of all kernel sources (unless ``NUMBA_CACHE_DIR`` is set).
``fastmath`` is never enabled: it lets LLVM assume that no NaN occurs, which silently removes
the NaN checks the kernels rely on.  ``error_model="numpy"`` is the default: floating-point
division follows IEEE (inf/NaN) instead of raising ``ZeroDivisionError``, whose per-division
checks block SIMD vectorisation; the kernels guard every division whose divisor can vanish.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numba

CACHE: bool = os.environ.get("RGFLOW_NUMBA_CACHE", "1").strip().lower() not in {"0", "false", "no"}


def _kernel_source_hash() -> str:
    digest = hashlib.sha256()
    here = Path(__file__).resolve().parent
    for path in sorted([here / "_numba.py", *(here / "kernels").glob("*.py")]):
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


if CACHE and not os.environ.get("NUMBA_CACHE_DIR"):
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    numba.config.CACHE_DIR = str(base / "rgflow" / f"numba-{_kernel_source_hash()}")


def jit(*args, **kwargs):
    """``numba.njit`` with the project's defaults (``cache`` from the environment, no fastmath)."""
    kwargs.setdefault("cache", CACHE)
    kwargs.setdefault("error_model", "numpy")
    if kwargs.get("fastmath"):
        raise ValueError("fastmath is forbidden in rgflow kernels (it breaks NaN checks)")
    return numba.njit(*args, **kwargs)
