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
import re
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from rgflow.files.netcdf import read_netcdf, write_netcdf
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


# ---------------------------------------------------------------------------- netCDF
#: ``packing_format`` attribute of packing netCDF files.
NETCDF_FORMAT = "rgflow-packing-netcdf-1"


def packing_to_dataset(packing: Packing):
    """The packing as an ``xarray.Dataset`` (loops flattened with offsets; provenance as attrs).

    Optional measured data (radii, forces, walls, rattlers, ids) are variables when present.
    Provenance entries become attributes ``provenance_<key>``.
    """
    loop_sizes = packing.loop_sizes
    data = {
        "centroids": (("grain", "xy"), packing.centroids),
        "contact_points": (("contact", "xy"), packing.contact_points),
        "contact_grains": (("contact", "pair"), packing.contact_grains),
        "loop_contacts": (("loop_entry",), np.concatenate(packing.loops).astype(np.int64)
                          if packing.n_loops else np.zeros(0, np.int64)),
        "loop_sizes": (("loop",), loop_sizes),
    }
    if packing.cell is not None:
        data["cell"] = (("lattice_vector", "xy"), packing.cell)
    dims = {"radii": ("grain",), "normal_forces": ("contact",),
            "tangential_forces": ("contact",), "grain_ids": ("grain",),
            "wall_grains": ("wall",), "wall_points": ("wall", "xy"),
            "wall_forces": ("wall", "xy"), "rattler_ids": ("rattler",),
            "rattler_centroids": ("rattler", "xy"), "rattler_radii": ("rattler",)}
    for name, dim in dims.items():
        value = getattr(packing, name)
        if value is not None:
            data[name] = (dim, np.asarray(value))
    attrs = {"packing_format": NETCDF_FORMAT}
    for key, value in (packing.provenance or {}).items():
        attrs[f"provenance_{key}"] = int(value) if isinstance(value, bool) else value
    attrs["provenance_bool_keys"] = " ".join(
        k for k, v in (packing.provenance or {}).items() if isinstance(v, bool))
    return xr.Dataset(data, attrs=attrs)


def packing_from_dataset(ds, *, source: str = "dataset") -> Packing:
    """Inverse of :func:`packing_to_dataset` (validated by :meth:`Packing.build`)."""
    if ds.attrs.get("packing_format") != NETCDF_FORMAT:
        raise PackingError(f"{source}: not an rgflow packing file (packing_format "
                           f"{ds.attrs.get('packing_format')!r}, expected {NETCDF_FORMAT!r})")
    sizes = np.asarray(ds["loop_sizes"].values, dtype=np.int64)
    flat = np.asarray(ds["loop_contacts"].values, dtype=np.int64)
    loops = np.split(flat, np.cumsum(sizes)[:-1]) if sizes.size else []
    extra = {}
    for name in ("radii", "normal_forces", "tangential_forces", "grain_ids", "wall_grains",
                 "wall_points", "wall_forces", "rattler_ids", "rattler_centroids",
                 "rattler_radii"):
        if name in ds:
            extra[name] = np.asarray(ds[name].values)
    bools = set(str(ds.attrs.get("provenance_bool_keys", "")).split())
    prov = {}
    for key, value in ds.attrs.items():
        if key.startswith("provenance_") and key != "provenance_bool_keys":
            k = key[len("provenance_"):]
            v = value.item() if isinstance(value, np.generic) else value
            prov[k] = bool(v) if k in bools else v
    try:
        return Packing.build(
            ds["centroids"].values, ds["contact_points"].values, ds["contact_grains"].values,
            loops=loops, cell=ds["cell"].values if "cell" in ds else None,
            provenance=prov or None, **extra,
        )
    except PackingError as exc:
        raise PackingError(f"{source}: {exc}") from None


def save_packing_netcdf(packing: Packing, path: str | Path) -> Path:
    """Write a packing as netCDF (h5netcdf), atomically like the project's other results."""
    return write_netcdf(path, packing_to_dataset(packing))


def load_packing_netcdf(path: str | Path) -> Packing:
    """Read a packing written by :func:`save_packing_netcdf` (one-line errors naming the file)."""
    ds = read_netcdf(path, "an rgflow packing")
    return packing_from_dataset(ds, source=str(path))
