"""JSON file format for packings (experimental or DEM data).

Format ``rgflow-packing`` version 1, one JSON object::

    {
      "format": "rgflow-packing",
      "version": 1,
      "cell": [[a1x, a1y], [a2x, a2y]],              # or null for an open packing
      "grains":   [{"id": "g0", "centroid": [x, y]}, ...],
      "contacts": [{"id": "c0", "grains": ["g0", "g1"], "point": [x, y]}, ...],
      "loops":    [["c0", "c3", "c5", ...], ...]      # optional
    }

* ``id`` values are strings or integers, unique within grains and within contacts; they are
  what error messages quote.  Order in the file is the index order in the :class:`Packing`.
* ``cell`` rows are the periodic lattice vectors; coordinates are then taken modulo the cell.
* ``loops`` (optional) list contact ids counterclockwise round each cell of the contact
  network.  If absent, loops are derived from the angular order of the contacts round each
  grain; in an open packing the outside is not a loop.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from rgflow.grains.packing import Packing, PackingError

FORMAT_NAME = "rgflow-packing"
FORMAT_VERSION = 1


def packing_to_dict(packing: Packing) -> dict[str, Any]:
    """The JSON-ready dictionary of a packing (integer ids = indices)."""
    return {
        "format": FORMAT_NAME,
        "version": FORMAT_VERSION,
        "cell": None if packing.cell is None else packing.cell.tolist(),
        "grains": [{"id": g, "centroid": x.tolist()} for g, x in enumerate(packing.centroids)],
        "contacts": [
            {"id": c, "grains": [int(a), int(b)], "point": x.tolist()}
            for c, ((a, b), x) in enumerate(
                zip(packing.contact_grains, packing.contact_points, strict=True)
            )
        ],
        "loops": [lp.tolist() for lp in packing.loops],
    }


def packing_from_dict(data: dict[str, Any], *, source: str = "packing") -> Packing:
    """Build a validated :class:`Packing` from a dictionary in the documented format.

    Raises
    ------
    PackingError
        For a wrong format tag or version, missing keys, duplicated or unknown ids, and
        everything :meth:`Packing.build` rejects; messages quote the file's ids.
    """
    if not isinstance(data, dict) or data.get("format") != FORMAT_NAME:
        raise PackingError(f"{source}: not an {FORMAT_NAME!r} document (missing 'format' tag)")
    if data.get("version") != FORMAT_VERSION:
        raise PackingError(f"{source}: unsupported version {data.get('version')!r}")
    for key in ("grains", "contacts"):
        if not isinstance(data.get(key), list):
            raise PackingError(f"{source}: missing list {key!r}")
    grain_ids, centroids = [], []
    for k, item in enumerate(data["grains"]):
        try:
            grain_ids.append(item["id"])
            centroids.append([float(v) for v in item["centroid"]])
        except (KeyError, TypeError, ValueError):
            raise PackingError(
                f"{source}: grain entry {k} needs 'id' and 'centroid' [x, y]"
            ) from None
    gindex = _index(grain_ids, source, "grain")
    contact_ids, points, pairs = [], [], []
    for k, item in enumerate(data["contacts"]):
        try:
            cid = item["id"]
            pt = [float(v) for v in item["point"]]
            ga, gb = item["grains"]
        except (KeyError, TypeError, ValueError):
            raise PackingError(
                f"{source}: contact entry {k} needs 'id', 'point' [x, y] and two 'grains'"
            ) from None
        for g in (ga, gb):
            if g not in gindex:
                raise PackingError(
                    f"{source}: contact {cid!r} references grain {g!r}, which does not exist"
                )
        contact_ids.append(cid)
        points.append(pt)
        pairs.append((gindex[ga], gindex[gb]))
    cindex = _index(contact_ids, source, "contact")
    loops = None
    if data.get("loops") is not None:
        loops = []
        for ell, lp in enumerate(data["loops"]):
            missing = [c for c in lp if c not in cindex]
            if missing:
                raise PackingError(
                    f"{source}: loop {ell} references contact {missing[0]!r}, which does not exist"
                )
            loops.append([cindex[c] for c in lp])
    cell = data.get("cell")
    try:
        return Packing.build(
            np.array(centroids, dtype=float).reshape(-1, 2),
            np.array(points, dtype=float).reshape(-1, 2),
            np.array(pairs, dtype=np.int64).reshape(-1, 2),
            loops=loops,
            cell=None if cell is None else np.array(cell, dtype=float),
        )
    except PackingError as exc:
        raise PackingError(f"{source}: {_with_ids(str(exc), grain_ids, contact_ids)}") from None


def _index(ids: list, source: str, what: str) -> dict:
    out: dict = {}
    for k, i in enumerate(ids):
        if not isinstance(i, (str, int)) or isinstance(i, bool):
            raise PackingError(f"{source}: {what} entry {k} has an id that is not a str or int")
        if i in out:
            raise PackingError(f"{source}: duplicated {what} id {i!r} (entries {out[i]} and {k})")
        out[i] = k
    return out


def _with_ids(message: str, grain_ids: list, contact_ids: list) -> str:
    """Append the file ids of the indices quoted in a validation message."""
    import re

    notes = []
    for word, ids in (("grain", grain_ids), ("contact", contact_ids)):
        for m in re.finditer(rf"\b{word}s? (\d+)", message):
            k = int(m.group(1))
            if 0 <= k < len(ids) and ids[k] != k:
                notes.append(f"{word} {k} = id {ids[k]!r}")
    return message + (f" [{'; '.join(dict.fromkeys(notes))}]" if notes else "")


def save_packing(packing: Packing, path: str | Path) -> None:
    """Write a packing as JSON in the documented format."""
    Path(path).write_text(json.dumps(packing_to_dict(packing), indent=1))


def load_packing(path: str | Path) -> Packing:
    """Read and validate a JSON packing file (see the module docstring for the format)."""
    p = Path(path)
    try:
        data = json.loads(p.read_text())
    except json.JSONDecodeError as exc:
        raise PackingError(f"{p}: not valid JSON ({exc})") from None
    return packing_from_dict(data, source=str(p))
