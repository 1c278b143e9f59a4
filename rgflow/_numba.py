"""numba configuration shared by every kernel module.

Caching of compiled kernels is on by default and can be switched off with the environment
variable ``RGFLOW_NUMBA_CACHE=0``.  ``fastmath`` is never enabled: it lets LLVM assume that no
NaN occurs, which silently removes the NaN checks the kernels rely on.
"""

from __future__ import annotations

import os

import numba

CACHE: bool = os.environ.get("RGFLOW_NUMBA_CACHE", "1").strip().lower() not in {"0", "false", "no"}


def jit(*args, **kwargs):
    """``numba.njit`` with the project's defaults (``cache`` from the environment, no fastmath)."""
    kwargs.setdefault("cache", CACHE)
    if kwargs.get("fastmath"):
        raise ValueError("fastmath is forbidden in rgflow kernels (it breaks NaN checks)")
    return numba.njit(*args, **kwargs)
