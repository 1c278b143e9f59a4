"""A stability run in a folder: the table's rows checkpointed and resumed, the result written
with its provenance (what ``rgflow stability`` calls; the command only parses and prints).

* :func:`table_in` -- :func:`rgflow.stability.stability_table` whose finished rows are kept in
  ``rows.json`` (atomically, after each row): the same call resumes an interrupted run and
  loses no finished row; a folder holding a run with other parameters is refused.
* :func:`write_result` -- ``stability.nc``: the Dataset with its provenance (parameters, code
  state, start and end times), written atomically.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, Final

from rgflow.errors import InputError
from rgflow.files.atomic import atomic_write
from rgflow.files.netcdf import write_netcdf
from rgflow.files.provenance import code_state
from rgflow.stability.table import stability_table

CHECKPOINT_NAME: Final = "rows.json"
RESULTS_NAME: Final = "stability.nc"
#: The parameters of a table run (keys of ``parameters``), as :func:`stability_table` takes them.
TABLE_PARAMETERS: Final = ("dims", "n", "generations", "replicas", "seed", "tree_generations",
                           "tree_members")  # fmt: skip


def prepare_folder(folder: str | os.PathLike) -> Path:
    """``folder``, created if missing (InputError naming ``--out`` if it cannot be)."""
    out = Path(folder)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"--out: cannot create {out} ({exc.strerror})") from None
    return out


def load_rows(folder: str | os.PathLike, parameters: Mapping[str, Any], restart: bool = False
              ) -> dict[str, dict[str, Any]]:
    """The finished rows of ``folder``'s checkpoint (empty with ``restart`` or none); refuses a
    checkpoint of other parameters or one that cannot be read."""
    path = Path(folder) / CHECKPOINT_NAME
    if restart or not path.exists():
        return {}
    try:
        saved = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise InputError(f"--out: the checkpoint {path} cannot be read ({exc}); rerun with "
                         f"--restart") from None  # fmt: skip
    if saved.get("parameters") != dict(parameters):
        raise InputError(f"--out: {path.parent} holds a run with other parameters "
                         f"({saved.get('parameters')}); use another --out or --restart")
    return dict(saved.get("rows", {}))


def _write_json(path: Path, payload: Mapping[str, Any]) -> None:
    data = json.dumps(payload, indent=1, sort_keys=True).encode()
    atomic_write(path, lambda f: f.write(data))


def table_in(
    folder: str | os.PathLike,
    parameters: Mapping[str, Any],
    *,
    restart: bool = False,
    on_row: Callable[[str, dict[str, Any]], None] | None = None,
    on_resume: Callable[[int, Path], None] | None = None,
):
    """:func:`rgflow.stability.stability_table` of ``parameters`` (:data:`TABLE_PARAMETERS`),
    resumable in ``folder``: each finished row is checkpointed before ``on_row(key, record)``
    is called; ``on_resume(rows, path)`` is called when finished rows are taken from the
    checkpoint.  The resumed table equals an uninterrupted one (every row is a function of
    the parameters and the seed)."""
    out = prepare_folder(folder)
    parameters = dict(parameters)
    checkpoint = out / CHECKPOINT_NAME
    done = load_rows(out, parameters, restart)
    rows = dict(done)
    if done and on_resume is not None:
        on_resume(len(done), checkpoint)

    def save(key: str, record: dict[str, Any]) -> None:
        rows[key] = record
        _write_json(checkpoint, {"parameters": parameters, "rows": rows})
        if on_row is not None:
            on_row(key, record)

    return stability_table(**{name: parameters[name] for name in TABLE_PARAMETERS},
                           completed=done, on_row=save)  # fmt: skip


def write_result(folder: str | os.PathLike, ds, *, kind: str, parameters: Mapping[str, Any],
                 start: str, command: str = "rgflow stability") -> Path:
    """Write ``ds`` as ``folder/stability.nc`` with its provenance (the code state, the
    command, ``kind``, the start and end times and the parameters as JSON); its path."""
    out = prepare_folder(folder)
    ds.attrs.update(code_state())
    ds.attrs.update({"command": command, "kind": kind, "start_time": start,
                     "end_time": time.strftime("%Y-%m-%dT%H:%M:%S"),
                     "parameters": json.dumps(dict(parameters))})  # fmt: skip
    return write_netcdf(out / RESULTS_NAME, ds)
