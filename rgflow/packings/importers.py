"""Readers (and writers, for round trips) of measured and simulated contact networks.

Every reader ends in :func:`rgflow.packings.network.assemble_packing`, so rattlers, merged
duplicate contacts and the force frame are handled one way (see that module and
:mod:`rgflow.grains.packing`).  Units are those of the files, stated in the provenance.
Malformed input raises :class:`rgflow.errors.MalformedFileError` naming file, line and column.

Formats
-------
LAMMPS / LIGGGHTS dumps (:func:`read_lammps_dumps`)
    An atom dump (``dump custom ... id x y radius``) and a local dump of the contacts (for
    LAMMPS ``compute property/local patom1 patom2`` and ``compute pair/local fx fy p1 p2``;
    for LIGGGHTS ``compute pair/gran/local id force``).  The column names of the contact
    dump are arguments: ``id1``, ``id2`` and the force *on id1* as one or two pairs of
    columns that are added (LAMMPS granular pair styles put the normal part in ``fx fy`` and
    the tangential part in ``p1 p2``; LIGGGHTS' ``force`` is the total).  The box is read
    from ``ITEM: BOX BOUNDS``; ``pp`` in x and y makes the packing periodic, anything else
    open (wall forces are not in these dumps).  Pairs that do not overlap (neighbours within
    the cut-off) are dropped.  The last snapshot is read unless ``timestep`` is given.
PeGS / PeGS2 (:func:`read_pegs`)
    The particle table, one particle per line ``x, y, r[, edge]`` (commas or blanks; the
    particle id is the 1-based line number, as in PeGS), in pixels; and the adjacency list
    ``frame, id1, id2, f_t, f_n`` (forces in the solver's units, N), ``id2 = -1`` for a wall.
    Each contact appears once per particle that reports it; both estimates are averaged
    (their largest disagreement is in the provenance).  Image coordinates have y pointing
    down, a reflection: pass ``flip_y=True`` to use y up (this flips the sign of every ``q``
    of eq. 2 and of ``f_t``, and leaves ``q : sigma`` residuals unchanged).  The sign of
    ``f_t`` is taken as in :mod:`rgflow.grains.packing` (``t = e_z x n``); check it with
    :func:`rgflow.packings.force_balance` (torque balance fails when it is wrong).  Wall
    contacts need the wall positions ``walls=(x_min, x_max, y_min, y_max)``: the contact is
    then the foot of the perpendicular on the nearest wall; without ``walls`` they are
    dropped and counted in the provenance.
Spheres, d = 3 (:func:`read_lammps_sphere_dumps`, :func:`save_spheres_netcdf` and their inverses)
    The same dumps with ``z`` and three force components per column group
    (:func:`write_lammps_sphere_dumps` writes them); the netCDF file
    (:func:`load_spheres_netcdf` reads it) holds a
    :class:`rgflow.packings.spheres.SpherePacking` with its rattler marks.
Plain text pair (:func:`read_text_pair` / :func:`write_text_pair`)
    Grains ``id x y radius`` and contacts ``id1 id2 f_n f_t`` (blank-separated, ``#``
    comments), forces in the frame of :mod:`rgflow.grains.packing`; the box is an argument.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from rgflow.errors import InputError, MalformedFileError
from rgflow.files.netcdf import read_netcdf, write_netcdf
from rgflow.grains.packing import Packing
from rgflow.packings.network import assemble_packing
from rgflow.packings.spheres import SpherePacking, assemble_spheres

_SPLIT = re.compile(r"[,\s]+")


def _fields(line: str) -> list[str]:
    return [f for f in _SPLIT.split(line.strip()) if f]


def _number(path, lineno: int, col: int, text: str, integer: bool = False) -> float:
    try:
        v = int(text) if integer else float(text)
    except ValueError:
        kind = "an integer" if integer else "a number"
        raise MalformedFileError(path, lineno, col, f"expected {kind}, got {text!r}") from None
    if not integer and not math.isfinite(v):
        raise MalformedFileError(path, lineno, col, f"expected a finite number, got {text!r}")
    return v


def _table(path, min_cols: int, max_cols: int, integer_cols=(), what: str = "row"):
    """Numeric rows of a comment-aware text table, with their line numbers."""
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise InputError(f"{p}: cannot read ({exc.strerror})") from None
    rows, lines = [], []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0]
        f = _fields(line)
        if not f:
            continue
        if not min_cols <= len(f) <= max_cols:
            want = f"{min_cols}" if min_cols == max_cols else f"{min_cols} to {max_cols}"
            raise MalformedFileError(p, lineno, 0, f"expected {want} fields per {what}, got "
                                     f"{len(f)}")
        rows.append([_number(p, lineno, k + 1, v, k in integer_cols) for k, v in enumerate(f)])
        lines.append(lineno)
    if not rows:
        raise MalformedFileError(p, 1, 0, f"no {what}s found")
    return rows, lines


def _index_ids(path, ids, lines) -> dict[int, int]:
    out: dict[int, int] = {}
    for k, (i, ln) in enumerate(zip(ids, lines, strict=True)):
        if i in out:
            raise MalformedFileError(path, ln, 1, f"duplicated id {i}")
        out[int(i)] = k
    return out


def _resolve(path, index, a, ln, col):
    if int(a) not in index:
        raise MalformedFileError(path, ln, col, f"grain id {int(a)} is not in the grain file")
    return index[int(a)]


# ---------------------------------------------------------------------------- plain text pair
def read_text_pair(grains_path, contacts_path, *, cell=None, units: str = "as in the files"
                   ) -> Packing:
    """Packing from ``id x y radius`` and ``id1 id2 f_n f_t`` files (module doc)."""
    rows, lines = _table(grains_path, 4, 4, integer_cols=(0,), what="grain")
    g = np.array(rows, dtype=float)
    ids = g[:, 0].astype(np.int64)
    index = _index_ids(grains_path, ids, lines)
    for k, ln in enumerate(lines):
        if not g[k, 3] > 0:
            raise MalformedFileError(grains_path, ln, 4, f"radius must be > 0, got {g[k, 3]}")
    crow, clines = _table(contacts_path, 4, 4, integer_cols=(0, 1), what="contact")
    c = np.array(crow, dtype=float)
    pairs = np.array([[_resolve(contacts_path, index, a, ln, 1),
                       _resolve(contacts_path, index, b, ln, 2)]
                      for (a, b), ln in zip(c[:, :2], clines, strict=True)], dtype=np.int64)
    for k, ln in enumerate(clines):
        if pairs[k, 0] == pairs[k, 1]:
            raise MalformedFileError(contacts_path, ln, 2, "a grain cannot touch itself")
    return assemble_packing(
        g[:, 1:3], g[:, 3], pairs, c[:, 2], c[:, 3], cell=cell, ids=ids,
        provenance={"source": "text pair", "grains_file": str(grains_path),
                    "contacts_file": str(contacts_path), "units": units},
    )


def write_text_pair(packing: Packing, grains_path, contacts_path) -> None:
    """Write a packing with forces as a text pair readable by :func:`read_text_pair`."""
    ids = packing.grain_ids if packing.grain_ids is not None else np.arange(packing.n_grains)
    with open(grains_path, "w") as fh:
        fh.write("# id x y radius\n")
        for i, x, r in zip(ids, packing.centroids, packing.radii, strict=True):
            fh.write(f"{int(i)} {float(x[0])!r} {float(x[1])!r} {float(r)!r}\n")
        if packing.rattler_ids is not None:
            for i, x, r in zip(packing.rattler_ids, packing.rattler_centroids,
                               packing.rattler_radii, strict=True):
                fh.write(f"{int(i)} {float(x[0])!r} {float(x[1])!r} {float(r)!r}\n")
    with open(contacts_path, "w") as fh:
        fh.write("# id1 id2 f_n f_t\n")
        for (a, b), fn, ft in zip(packing.contact_grains, packing.normal_forces,
                                  packing.tangential_forces, strict=True):
            fh.write(f"{int(ids[a])} {int(ids[b])} {float(fn)!r} {float(ft)!r}\n")


# ---------------------------------------------------------------------------- LAMMPS dumps
def _dump_snapshots(path) -> list[dict]:
    """Snapshots of a LAMMPS text dump: timestep, box, column names, rows with line numbers."""
    p = Path(path)
    try:
        lines = p.read_text().splitlines()
    except OSError as exc:
        raise InputError(f"{p}: cannot read ({exc.strerror})") from None
    snaps: list[dict] = []
    i = 0
    n = len(lines)

    def expect(k: int, head: str) -> None:
        if k >= n or not lines[k].startswith(head):
            got = lines[k][:40] if k < n else "end of file"
            raise MalformedFileError(p, k + 1, 0, f"expected '{head}', got {got!r}")

    while i < n:
        if not lines[i].strip():
            i += 1
            continue
        expect(i, "ITEM: TIMESTEP")
        step = int(_number(p, i + 2, 1, lines[i + 1].strip() if i + 1 < n else "", True))
        expect(i + 2, "ITEM: NUMBER OF")
        count = int(_number(p, i + 4, 1, lines[i + 3].strip() if i + 3 < n else "", True))
        expect(i + 4, "ITEM: BOX BOUNDS")
        flags = lines[i + 4].split()[3:]
        box = []
        for k in range(3):
            f = _fields(lines[i + 5 + k]) if i + 5 + k < n else []
            if len(f) < 2:
                raise MalformedFileError(p, i + 6 + k, 0, "expected box bounds 'lo hi'")
            box.append([_number(p, i + 6 + k, c + 1, f[c]) for c in range(2)])
        head = i + 8
        if head >= n or not (lines[head].startswith("ITEM: ATOMS")
                             or lines[head].startswith("ITEM: ENTRIES")):
            raise MalformedFileError(p, head + 1, 0, "expected 'ITEM: ATOMS' or 'ITEM: ENTRIES'")
        columns = lines[head].split()[2:]
        rows, where = [], []
        for k in range(count):
            ln = head + 1 + k
            if ln >= n:
                raise MalformedFileError(p, ln + 1, 0, f"expected {count} rows, file ends")
            f = lines[ln].split()
            if len(f) != len(columns):
                raise MalformedFileError(p, ln + 1, 0, f"expected {len(columns)} fields "
                                         f"({' '.join(columns)}), got {len(f)}")
            rows.append([_number(p, ln + 1, c + 1, v) for c, v in enumerate(f)])
            where.append(ln + 1)
        snaps.append({"timestep": step, "box": np.array(box), "flags": flags,
                      "columns": columns, "rows": np.array(rows).reshape(count, len(columns)),
                      "lines": where, "header_line": head + 1})
        i = head + 1 + count
    if not snaps:
        raise MalformedFileError(p, 1, 0, "empty dump")
    return snaps


def _pick(path, snaps: list[dict], timestep) -> dict:
    if timestep is None:
        return snaps[-1]
    for s in snaps:
        if s["timestep"] == timestep:
            return s
    raise InputError(f"{path}: timestep {timestep} not found (have "
                     f"{[s['timestep'] for s in snaps][:10]})")


def _column(path, snap: dict, name: str) -> np.ndarray:
    if name not in snap["columns"]:
        raise MalformedFileError(path, snap["header_line"], 0,
                                 f"no column {name!r} (columns: "
                                 f"{' '.join(snap['columns'])})")
    return snap["rows"][:, snap["columns"].index(name)]


def read_lammps_dumps(
    atom_dump,
    contact_dump,
    *,
    id1: str = "c_partners[1]",
    id2: str = "c_partners[2]",
    force: tuple[str, str] = ("c_contacts[1]", "c_contacts[2]"),
    extra_force: tuple[str, str] | None = ("c_contacts[3]", "c_contacts[4]"),
    timestep: int | None = None,
    source: str = "LAMMPS",
) -> Packing:
    """Packing from a LAMMPS / LIGGGHTS atom dump and contact (local) dump (module doc).

    Parameters
    ----------
    atom_dump, contact_dump : path
    id1, id2 : str
        Columns of the atom ids of each contact.
    force : (str, str)
        Columns of the x, y force on ``id1``.
    extra_force : (str, str) or None
        Columns added to ``force`` (LAMMPS granular: tangential ``p1 p2``); ``None`` if
        ``force`` is already the total (LIGGGHTS ``pair/gran/local ... force``).
    timestep : int, optional
        Snapshot to read (default the last); both dumps must have it.
    source : str
        Engine name for the provenance.
    """
    a = _pick(atom_dump, _dump_snapshots(atom_dump), timestep)
    c = _pick(contact_dump, _dump_snapshots(contact_dump), a["timestep"])
    ids = _column(atom_dump, a, "id").astype(np.int64)
    x = np.stack([_column(atom_dump, a, "x"), _column(atom_dump, a, "y")], axis=1)
    r = _column(atom_dump, a, "radius")
    for k in np.flatnonzero(~(r > 0)):
        raise MalformedFileError(atom_dump, a["lines"][k], a["columns"].index("radius") + 1,
                                 f"radius must be > 0, got {r[k]}")
    index = _index_ids(atom_dump, ids, a["lines"])
    periodic = len(a["flags"]) >= 2 and a["flags"][0] == "pp" and a["flags"][1] == "pp"
    lo, hi = a["box"][:, 0], a["box"][:, 1]
    cell = np.diag(hi[:2] - lo[:2]) if periodic else None
    cid1 = _column(contact_dump, c, id1)
    cid2 = _column(contact_dump, c, id2)
    f = np.stack([_column(contact_dump, c, force[0]), _column(contact_dump, c, force[1])], 1)
    if extra_force is not None:
        f = f + np.stack([_column(contact_dump, c, extra_force[0]),
                          _column(contact_dump, c, extra_force[1])], axis=1)
    col1 = c["columns"].index(id1) + 1
    col2 = c["columns"].index(id2) + 1
    pairs = np.array([[_resolve(contact_dump, index, u, ln, col1),
                       _resolve(contact_dump, index, v, ln, col2)]
                      for u, v, ln in zip(cid1, cid2, c["lines"], strict=True)],
                     dtype=np.int64).reshape(-1, 2)
    xs = x - lo[:2]
    d = xs[pairs[:, 1]] - xs[pairs[:, 0]]
    if cell is not None:
        d -= np.diag(cell) * np.round(d / np.diag(cell))
    dist = np.linalg.norm(d, axis=1)
    touching = dist < r[pairs[:, 0]] + r[pairs[:, 1]]
    n = d[touching] / dist[touching, None]
    t = np.stack([-n[:, 1], n[:, 0]], axis=1)
    ft = f[touching]
    return assemble_packing(
        xs, r, pairs[touching], -np.einsum("ki,ki->k", ft, n), np.einsum("ki,ki->k", ft, t),
        cell=cell, ids=ids,
        provenance={"source": f"{source} dumps", "atom_dump": str(atom_dump),
                    "contact_dump": str(contact_dump), "timestep": int(a["timestep"]),
                    "units": "as in the simulation",
                    "box_origin": f"{float(lo[0])!r} {float(lo[1])!r}"},
    )


def write_lammps_dumps(packing: Packing, atom_dump, contact_dump, *, timestep: int = 0) -> None:
    """Write a periodic packing with forces as the dumps :func:`read_lammps_dumps` reads.

    The contact dump has the column layout of :mod:`rgflow.packings.simulate`
    (``c_partners[1..2]`` atom ids, ``c_contacts[1..2]`` normal and ``[3..4]`` tangential
    force on the first atom).
    """
    ids = packing.grain_ids if packing.grain_ids is not None else np.arange(1, packing.n_grains
                                                                            + 1)
    x, r, allids = packing.centroids, packing.radii, ids
    if packing.rattler_ids is not None and packing.rattler_ids.size:
        x = np.concatenate([x, packing.rattler_centroids])
        r = np.concatenate([r, packing.rattler_radii])
        allids = np.concatenate([ids, packing.rattler_ids])
    Lx, Ly = packing.cell[0, 0], packing.cell[1, 1]
    with open(atom_dump, "w") as fh:
        fh.write(f"ITEM: TIMESTEP\n{timestep}\nITEM: NUMBER OF ATOMS\n{x.shape[0]}\n"
                 f"ITEM: BOX BOUNDS pp pp pp\n0 {float(Lx)!r}\n0 {float(Ly)!r}\n-0.5 0.5\n"
                 "ITEM: ATOMS id type x y z radius\n")
        for i, xi, ri in zip(allids, x, r, strict=True):
            fh.write(f"{int(i)} 1 {float(xi[0])!r} {float(xi[1])!r} 0 {float(ri)!r}\n")
    n = packing.contact_normals()
    t = np.stack([-n[:, 1], n[:, 0]], axis=1)
    fn = -packing.normal_forces[:, None] * n
    ftan = packing.tangential_forces[:, None] * t
    with open(contact_dump, "w") as fh:
        fh.write(f"ITEM: TIMESTEP\n{timestep}\nITEM: NUMBER OF ENTRIES\n{packing.n_contacts}\n"
                 f"ITEM: BOX BOUNDS pp pp pp\n0 {float(Lx)!r}\n0 {float(Ly)!r}\n-0.5 0.5\n"
                 "ITEM: ENTRIES c_partners[1] c_partners[2] c_contacts[1] c_contacts[2] "
                 "c_contacts[3] c_contacts[4]\n")
        for (a, b), u, v in zip(packing.contact_grains, fn, ftan, strict=True):
            vals = " ".join(repr(float(z)) for z in (u[0], u[1], v[0], v[1]))
            fh.write(f"{int(ids[a])} {int(ids[b])} {vals}\n")

# ---------------------------------------------------------------------------- spheres (d = 3)
#: ``packing_format`` attribute of sphere-packing netCDF files.
SPHERES_NETCDF_FORMAT = "rgflow-sphere-packing-netcdf-1"


def spheres_to_dataset(sp: SpherePacking):
    """The packing as an ``xarray.Dataset`` (provenance as ``provenance_<key>`` attributes)."""
    data = {
        "centroids": (("grain", "xyz"), sp.centroids),
        "radii": (("grain",), sp.radii),
        "rattlers": (("grain",), sp.rattlers.astype(np.int8)),
        "grain_ids": (("grain",), sp.grain_ids),
        "contact_grains": (("contact", "pair"), sp.contact_grains),
        "contact_points": (("contact", "xyz"), sp.contact_points),
        "forces": (("contact", "xyz"), sp.forces),
    }
    if sp.cell is not None:
        data["cell"] = (("lattice_vector", "xyz"), sp.cell)
    attrs: dict[str, Any] = {"packing_format": SPHERES_NETCDF_FORMAT}
    for key, value in sp.provenance.items():
        attrs[f"provenance_{key}"] = int(value) if isinstance(value, bool) else value
    attrs["provenance_bool_keys"] = " ".join(
        k for k, v in sp.provenance.items() if isinstance(v, bool))
    return xr.Dataset(data, attrs=attrs)


def save_spheres_netcdf(sp: SpherePacking, path: str | Path) -> Path:
    """Write a sphere packing as netCDF (h5netcdf, atomic, like the project's other results)."""
    return write_netcdf(path, spheres_to_dataset(sp))


def load_spheres_netcdf(path: str | Path) -> SpherePacking:
    """Read a file of :func:`save_spheres_netcdf` (one-line errors naming the file)."""
    ds = read_netcdf(path, "an rgflow sphere packing")
    if ds.attrs.get("packing_format") != SPHERES_NETCDF_FORMAT:
        raise InputError(f"{path}: not an rgflow sphere packing (packing_format "
                         f"{ds.attrs.get('packing_format')!r}, expected {SPHERES_NETCDF_FORMAT!r})")
    bools = set(str(ds.attrs.get("provenance_bool_keys", "")).split())
    prov = {}
    for key, value in ds.attrs.items():
        if key.startswith("provenance_") and key != "provenance_bool_keys":
            k = key[len("provenance_"):]
            v = value.item() if isinstance(value, np.generic) else value
            prov[k] = bool(v) if k in bools else v
    v = {k: np.asarray(ds[k].values) for k in ds.data_vars}
    return SpherePacking(v["centroids"], v["radii"], v["contact_grains"].astype(np.int64),
                         v["contact_points"], v["forces"], v["rattlers"].astype(bool),
                         v.get("cell"), v["grain_ids"].astype(np.int64), prov)


def read_lammps_sphere_dumps(
    atom_dump,
    contact_dump,
    *,
    id1: str = "c_partners[1]",
    id2: str = "c_partners[2]",
    force: tuple[str, str, str] = ("c_contacts[1]", "c_contacts[2]", "c_contacts[3]"),
    extra_force: tuple[str, str, str] | None = ("c_contacts[4]", "c_contacts[5]",
                                                "c_contacts[6]"),
    timestep: int | None = None,
    min_contacts: int = 3,
    source: str = "LAMMPS",
) -> SpherePacking:
    """Sphere packing (d = 3) from a LAMMPS / LIGGGHTS atom dump (``id x y z radius``) and a
    contact dump, as :func:`read_lammps_dumps` in d = 2 (``ppp`` bounds: periodic); rattlers
    (``< min_contacts`` contacts, recursively) are marked, :mod:`rgflow.packings.spheres`."""
    a = _pick(atom_dump, _dump_snapshots(atom_dump), timestep)
    c = _pick(contact_dump, _dump_snapshots(contact_dump), a["timestep"])
    ids = _column(atom_dump, a, "id").astype(np.int64)
    x = np.stack([_column(atom_dump, a, k) for k in ("x", "y", "z")], axis=1)
    r = _column(atom_dump, a, "radius")
    for k in np.flatnonzero(~(r > 0)):
        raise MalformedFileError(atom_dump, a["lines"][k], a["columns"].index("radius") + 1,
                                 f"radius must be > 0, got {r[k]}")
    index = _index_ids(atom_dump, ids, a["lines"])
    periodic = len(a["flags"]) >= 3 and all(f == "pp" for f in a["flags"][:3])
    lo, hi = a["box"][:, 0], a["box"][:, 1]
    sides = hi - lo
    f = np.stack([_column(contact_dump, c, k) for k in force], axis=1)
    if extra_force is not None:
        f = f + np.stack([_column(contact_dump, c, k) for k in extra_force], axis=1)
    col1 = c["columns"].index(id1) + 1
    col2 = c["columns"].index(id2) + 1
    pairs = np.array([[_resolve(contact_dump, index, u, ln, col1),
                       _resolve(contact_dump, index, v, ln, col2)]
                      for u, v, ln in zip(_column(contact_dump, c, id1),
                                          _column(contact_dump, c, id2), c["lines"],
                                          strict=True)], dtype=np.int64).reshape(-1, 2)
    xs = x - lo
    d = xs[pairs[:, 1]] - xs[pairs[:, 0]]
    if periodic:
        d -= sides * np.round(d / sides)
    touching = np.linalg.norm(d, axis=1) < r[pairs[:, 0]] + r[pairs[:, 1]]
    return assemble_spheres(
        xs, r, pairs[touching], f[touching], cell=np.diag(sides) if periodic else None, ids=ids,
        min_contacts=min_contacts,
        provenance={"source": f"{source} dumps", "atom_dump": str(atom_dump),
                    "contact_dump": str(contact_dump), "timestep": int(a["timestep"]),
                    "units": "as in the simulation"})


def write_lammps_sphere_dumps(sp: SpherePacking, atom_dump, contact_dump, *,
                              timestep: int = 0) -> None:
    """Write a periodic sphere packing as the dumps :func:`read_lammps_sphere_dumps` reads
    (``c_contacts[1..3]`` the normal and ``[4..6]`` the tangential force on ``id1``)."""
    ids = sp.grain_ids
    sides = sp.sides
    bounds = "".join(f"0 {float(s)!r}\n" for s in sides)
    with open(atom_dump, "w") as fh:
        fh.write(f"ITEM: TIMESTEP\n{timestep}\nITEM: NUMBER OF ATOMS\n{ids.size}\n"
                 f"ITEM: BOX BOUNDS pp pp pp\n{bounds}ITEM: ATOMS id type x y z radius\n")
        for i, xi, ri in zip(ids, sp.centroids, sp.radii, strict=True):
            fh.write(f"{int(i)} 1 {' '.join(repr(float(v)) for v in xi)} {float(ri)!r}\n")
    n = sp.normals
    fn = np.einsum("ci,ci->c", sp.forces, n)[:, None] * n
    ft = sp.forces - fn
    with open(contact_dump, "w") as fh:
        fh.write(f"ITEM: TIMESTEP\n{timestep}\nITEM: NUMBER OF ENTRIES\n"
                 f"{sp.contact_grains.shape[0]}\nITEM: BOX BOUNDS pp pp pp\n{bounds}"
                 "ITEM: ENTRIES c_partners[1] c_partners[2] " +
                 " ".join(f"c_contacts[{k}]" for k in range(1, 7)) + "\n")
        for (a, b), u, v in zip(sp.contact_grains, fn, ft, strict=True):
            vals = " ".join(repr(float(z)) for z in (*u, *v))
            fh.write(f"{int(ids[a])} {int(ids[b])} {vals}\n")


# ---------------------------------------------------------------------------- PeGS / PeGS2
def read_pegs(
    particles_path,
    adjacency_path,
    *,
    frame: int | None = None,
    walls: tuple[float, float, float, float] | None = None,
    flip_y: bool = False,
) -> Packing:
    """Packing from PeGS / PeGS2 particle table and adjacency list (module doc).

    Parameters
    ----------
    particles_path : path
        ``x, y, r[, edge]`` per particle (pixels); id = 1-based line number of data lines.
    adjacency_path : path
        ``frame, id1, id2, f_t, f_n`` rows; ``id2 = -1`` is a wall.
    frame : int, optional
        Frame to read; required if the adjacency list holds several.
    walls : (x_min, x_max, y_min, y_max), optional
        Wall positions (pixels, before ``flip_y``), to place wall contacts.
    flip_y : bool
        Use ``y -> -y`` (image rows grow downwards).
    """
    rows, lines = _table(particles_path, 3, 4, what="particle")
    g = np.array([row[:3] for row in rows], dtype=float)
    for k, ln in enumerate(lines):
        if not g[k, 2] > 0:
            raise MalformedFileError(particles_path, ln, 3, f"radius must be > 0, got {g[k, 2]}")
    ids = np.arange(1, g.shape[0] + 1, dtype=np.int64)
    index = {int(i): k for k, i in enumerate(ids)}
    arow, alines = _table(adjacency_path, 5, 5, integer_cols=(0, 1, 2), what="adjacency row")
    adj = np.array(arow, dtype=float)
    frames = np.unique(adj[:, 0].astype(np.int64))
    if frame is None:
        if frames.size > 1:
            raise InputError(f"frame: {adjacency_path} holds frames {frames[:8].tolist()}; "
                             "pick one with frame=")
        frame = int(frames[0])
    sel = adj[:, 0].astype(np.int64) == frame
    if not sel.any():
        raise InputError(f"frame: {frame} not in {adjacency_path} (frames {frames[:8].tolist()})")
    adj = adj[sel]
    alines = [ln for ln, s in zip(alines, sel, strict=True) if s]
    x = g[:, :2].copy()
    if flip_y:
        x[:, 1] = -x[:, 1]
    r = g[:, 2]
    pairs, fns, fts = [], [], []
    wg, wp, wf = [], [], []
    dropped_walls = 0
    for row, ln in zip(adj, alines, strict=True):
        a = _resolve(adjacency_path, index, row[1], ln, 2)
        f_t, f_n = (-row[3] if flip_y else row[3]), row[4]
        if int(row[2]) == -1:
            if walls is None:
                dropped_walls += 1
                continue
            xmin, xmax, ymin, ymax = walls
            if flip_y:
                ymin, ymax = -ymax, -ymin
            cand = [(x[a, 0] - xmin, np.array([-1.0, 0.0])), (xmax - x[a, 0], np.array([1.0, 0])),
                    (x[a, 1] - ymin, np.array([0.0, -1.0])), (ymax - x[a, 1], np.array([0, 1.0]))]
            gap, nw = min(cand, key=lambda z: z[0])
            tw = np.array([-nw[1], nw[0]])
            wg.append(a)
            wp.append(x[a] + nw * min(gap, r[a]))
            wf.append(-f_n * nw + f_t * tw)
            continue
        b = _resolve(adjacency_path, index, row[2], ln, 3)
        if a == b:
            raise MalformedFileError(adjacency_path, ln, 3, "a particle cannot touch itself")
        pairs.append((a, b))
        fns.append(f_n)
        fts.append(f_t)
    return assemble_packing(
        x, r, np.array(pairs, dtype=np.int64).reshape(-1, 2), np.array(fns), np.array(fts),
        ids=ids,
        wall_grains=np.array(wg, dtype=np.int64) if walls is not None else None,
        wall_points=np.array(wp).reshape(-1, 2) if walls is not None else None,
        wall_forces=np.array(wf).reshape(-1, 2) if walls is not None else None,
        provenance={"source": "PeGS adjacency list", "particles_file": str(particles_path),
                    "adjacency_file": str(adjacency_path), "frame": int(frame),
                    "units": "lengths in pixels, forces as solved (N)",
                    "flip_y": bool(flip_y), "wall_contacts_without_walls": dropped_walls},
    )
