"""Writing a point-load response (:mod:`rgflow.response`) to a folder: arrays and metadata,
atomically, with provenance.

``response.npz`` holds the stress ``(H + 1, L, 2, 2)``, the cell types, ``M2`` and the row
sums; ``response.json`` the load, the method, the scheme's details, the caller's ``meta`` and
the code state (:func:`rgflow.files.provenance.code_state`).  Each file is written atomically
(:func:`rgflow.files.atomic.atomic_write`): a reader sees the old file or the complete new one.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Final

import numpy as np

from rgflow.files.atomic import atomic_write
from rgflow.files.provenance import code_state

ARRAYS_NAME: Final = "response.npz"
META_NAME: Final = "response.json"


def write_response(folder: str | os.PathLike, result, meta: Mapping[str, Any] | None = None
                   ) -> Path:
    """Write ``result`` (a :class:`rgflow.response.Response`) into ``folder``; return the
    arrays' path."""
    out = Path(folder)
    arrays = {"stress": result.stress, "types": result.types, "m2": result.m2,
              "row_sums": result.row_sums}  # fmt: skip
    atomic_write(out / ARRAYS_NAME, lambda f: np.savez_compressed(f, **arrays))
    record = {
        "width": result.width, "depth": result.depth, "x0": result.x0,
        "force": list(result.force), "method": result.method, "details": result.details,
        **dict(meta or {}), **code_state(),
        "finished_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }  # fmt: skip
    data = (json.dumps(record, indent=1) + "\n").encode()
    atomic_write(out / META_NAME, lambda f: f.write(data))
    return out / ARRAYS_NAME
