"""rgflow.packings numerics and importers (no engine): Love-Weber, z counting, lattice
constraints, round trips through every file format, malformed files named by line and column.
"""

from __future__ import annotations

import numpy as np
import pytest

from rgflow.errors import InputError, MalformedFileError
from rgflow.grains import grain_constraints, honeycomb_packing
from rgflow.grains.io import load_packing_netcdf, save_packing_netcdf
from rgflow.grains.packing import Packing, PackingError
from rgflow.packings import (
    assemble_packing,
    constraint_residual,
    contacts_from_disks,
    fit_constraint,
    force_balance,
    love_weber_stress,
)
from rgflow.packings.importers import (
    read_lammps_dumps,
    read_pegs,
    read_text_pair,
    write_lammps_dumps,
    write_text_pair,
)

S3 = np.sqrt(3.0)


# ---------------------------------------------------------------------------- Love-Weber
def _triangle() -> Packing:
    """Three unit disks touching pairwise; grain 0 at the origin, 1 at (2, 0), 2 at (1, sqrt 3)."""
    cen = np.array([[0.0, 0.0], [2.0, 0.0], [1.0, S3]])
    pairs = np.array([[0, 1], [0, 2], [1, 2]])
    pts = 0.5 * (cen[pairs[:, 0]] + cen[pairs[:, 1]])
    return Packing.build(cen, pts, pairs, radii=np.ones(3),
                         normal_forces=[1.0, 2.0, 3.0], tangential_forces=[0.5, -0.25, 0.0])


def test_love_weber_three_grains_by_hand():
    pk = _triangle()
    sig = love_weber_stress(pk)
    # grain 0: contact 0 at (1, 0), n = (1, 0), t = (0, 1): force on 0 = (-1, 0.5);
    # contact 1 at (1/2, sqrt3/2), n = (1/2, sqrt3/2), t = (-sqrt3/2, 1/2):
    # force on 0 = -2 n - 0.25 t.
    f01 = np.array([-1.0, 0.5])
    n02, t02 = np.array([0.5, S3 / 2]), np.array([-S3 / 2, 0.5])
    f02 = -2.0 * n02 - 0.25 * t02
    s0 = (np.outer([1.0, 0.0], f01) + np.outer([0.5, S3 / 2], f02)) / np.pi
    np.testing.assert_allclose(sig[0], s0, rtol=0, atol=1e-15)
    # grain 2: contact 1 seen from 2 (branch -(1/2, sqrt3/2), force +2 n + 0.25 t) and
    # contact 2 from 1 to 2: n = (-1/2, sqrt3/2), force on 2 = +3 n (no tangential part)
    n12 = np.array([-0.5, S3 / 2])
    s2 = (np.outer([-0.5, -S3 / 2], 2.0 * n02 + 0.25 * t02)
          + np.outer([-0.5 * -1, -S3 / 2], 3.0 * n12)) / np.pi
    np.testing.assert_allclose(sig[2], s2, rtol=0, atol=1e-15)
    # net torque on grain 0 = the antisymmetric part: t_01 x ... = 1 * 0.5 + 1 * (-0.25)
    fb = force_balance(pk)
    assert fb.net_torque[0] == pytest.approx(0.5 - 0.25, abs=1e-15)
    np.testing.assert_allclose(fb.net_force[0], f01 + f02, atol=1e-15)


def test_love_weber_of_balanced_normal_forces_is_isotropic():
    # equal normal forces, no friction, on the triangle: grain 0 feels two unit pushes;
    # its stress has trace -2 * 1 * 1 / pi (branch length 1) and is symmetric
    pk = Packing.build(_triangle().centroids, _triangle().contact_points,
                       _triangle().contact_grains, radii=np.ones(3),
                       normal_forces=np.ones(3), tangential_forces=np.zeros(3))
    sig = love_weber_stress(pk)
    np.testing.assert_allclose(np.trace(sig, axis1=1, axis2=2), -2.0 / np.pi, atol=1e-15)
    np.testing.assert_allclose(sig - np.swapaxes(sig, 1, 2), 0.0, atol=1e-15)


def test_residual_and_fit():
    q = np.array([[1.0, 0.0], [0.0, -1.0]])
    assert constraint_residual(q, np.eye(2)) == pytest.approx(0.0)
    assert constraint_residual(q, q) == pytest.approx(1.0)
    rng = np.random.default_rng(0)
    # stresses obeying q : s = 0 exactly: s = a I + b [[0, 1], [1, 0]]
    s = rng.normal(size=(20, 1, 1)) * np.eye(2) + rng.normal(size=(20, 1, 1)) * np.array(
        [[0.0, 1.0], [1.0, 0.0]])
    fit, res = fit_constraint(s)
    assert res < 1e-12
    assert abs(np.sum(fit * q)) / np.linalg.norm(q) == pytest.approx(1.0, abs=1e-12)


# ---------------------------------------------------------------------------- z of lattices
def _lattice(kind: str, n: int):
    if kind == "triangular":
        a1, a2 = np.array([1.0, 0.0]), np.array([0.5, S3 / 2])
        x = np.array([i * a1 + j * a2 for i in range(n) for j in range(n)])
        cell = np.array([n * a1, n * a2])
    else:
        x = np.array([[i, j] for i in range(n) for j in range(n)], dtype=float)
        cell = np.diag([n, n]).astype(float)
    return x, cell


@pytest.mark.parametrize(("kind", "z"), [("square", 4), ("triangular", 6)])
def test_coordination_of_lattices_exact(kind, z):
    x, cell = _lattice(kind, 6)
    if kind == "triangular":  # contacts_from_disks needs a rectangular box: use 6 x 6 as is
        pairs = _periodic_pairs(x, cell, 1.0)
    else:
        pairs = contacts_from_disks(x, np.full(len(x), 0.5), cell, gap_tolerance=1e-9)
    pk = assemble_packing(x, np.full(len(x), 0.5), pairs, cell=cell)
    assert np.all(pk.coordination == z)
    assert pk.mean_coordination == z
    assert pk.n_rattlers == 0


def _periodic_pairs(x, cell, dist):
    from rgflow.grains.packing import minimum_image

    d = minimum_image(x[None, :, :] - x[:, None, :], cell)
    r = np.linalg.norm(d, axis=-1)
    a, b = np.nonzero(np.triu(np.abs(r - dist) < 1e-9, 1))
    return np.stack([a, b], axis=1)


def test_rattlers_pruned_iteratively():
    # a square-lattice patch plus a chain of two grains hanging off one grain: the end grain
    # has one contact, and once it goes its neighbour has one: both are rattlers
    x, cell = _lattice("square", 4)
    extra = np.array([[0.5, 0.5], [1.2, 0.5]])  # inside the cell, not touching the lattice
    pairs = contacts_from_disks(x, np.full(16, 0.5), cell, gap_tolerance=1e-9)
    allx = np.concatenate([x, extra])
    allpairs = np.concatenate([pairs, [[0, 16], [16, 17]]])
    pk = assemble_packing(allx, np.full(18, 0.5), allpairs, cell=cell)
    assert pk.n_grains == 16 and sorted(pk.rattler_ids.tolist()) == [16, 17]


# ---------------------------------------------------------------------------- lattice constraint
def test_constraint_of_disk_lattice_equals_grains_lattice():
    # a honeycomb of disks A (radius 0.4) and B (0.6) compressed unevenly: bond lengths
    # 1, 0.98, 0.95, so the overlaps are 0, 0.02, 0.05 and the contact (middle of the
    # overlap) sits at t_k = (r_A - r_B + |d_k|) / (2 |d_k|) of bond k from A
    ang = np.deg2rad([90.0, 205.0, 330.0])
    length = np.array([1.0, 0.98, 0.95])
    bonds = length[:, None] * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    t = (0.4 - 0.6 + length) / (2 * length)
    ref = honeycomb_packing(4, 4, bonds=bonds, contact_fraction=t)
    radii = np.where(np.arange(ref.n_grains) % 2 == 0, 0.4, 0.6)
    pairs = _periodic_pairs_general(ref.centroids, ref.cell, radii)
    pk = assemble_packing(ref.centroids, radii, pairs, cell=ref.cell)
    assert pk.n_contacts == ref.n_contacts and np.all(pk.coordination == 3)
    q_ref = grain_constraints(ref).q
    q = grain_constraints(pk).q
    assert np.abs(q_ref).max() > 1e-3  # not a symmetric case with q = 0
    np.testing.assert_allclose(q, q_ref, rtol=0, atol=1e-13)


def _periodic_pairs_general(x, cell, radii):
    from rgflow.grains.packing import minimum_image

    d = minimum_image(x[None, :, :] - x[:, None, :], cell)
    r = np.linalg.norm(d, axis=-1)
    touch = (r <= radii[:, None] + radii[None, :] + 1e-9) & (r > 0)
    a, b = np.nonzero(np.triu(touch, 1))
    return np.stack([a, b], axis=1)


# ---------------------------------------------------------------------------- round trips
@pytest.fixture
def forced_lattice() -> Packing:
    x, cell = _lattice("square", 5)
    rng = np.random.default_rng(1)
    pairs = contacts_from_disks(x, np.full(25, 0.5), cell, gap_tolerance=1e-9)
    x = x + rng.uniform(-0.01, 0.01, x.shape)  # break the symmetry, keep the contacts
    radii = np.full(25, 0.5) + rng.uniform(0.01, 0.02, 25)
    return assemble_packing(x, radii, pairs, rng.uniform(0.5, 1.5, len(pairs)),
                            rng.uniform(-0.3, 0.3, len(pairs)), cell=cell,
                            ids=np.arange(1, 26), provenance={"source": "test", "seed": 1})


def _same(a: Packing, b: Packing, forces: bool = True):
    order_a = np.argsort(a.grain_ids)
    order_b = np.argsort(b.grain_ids)
    np.testing.assert_allclose(a.centroids[order_a], b.centroids[order_b], atol=1e-12)
    np.testing.assert_allclose(a.radii[order_a], b.radii[order_b], atol=1e-15)

    def keyed(p):
        ids = p.grain_ids[p.contact_grains]
        key = [tuple(sorted(k)) for k in ids.tolist()]
        return dict(zip(key, zip(p.normal_forces, p.tangential_forces, strict=True),
                        strict=True))

    ka, kb = keyed(a), keyed(b)
    assert ka.keys() == kb.keys()
    if forces:
        for k in ka:
            np.testing.assert_allclose(ka[k], kb[k], atol=1e-12)
    np.testing.assert_allclose(np.sort(love_weber_stress(a).ravel()),
                               np.sort(love_weber_stress(b).ravel()), atol=1e-12)


def test_netcdf_round_trip(forced_lattice, tmp_path):
    path = save_packing_netcdf(forced_lattice, tmp_path / "p.nc")
    back = load_packing_netcdf(path)
    _same(forced_lattice, back)
    assert back.provenance == forced_lattice.provenance
    assert [lp.tolist() for lp in back.loops] == [lp.tolist() for lp in forced_lattice.loops]
    np.testing.assert_array_equal(back.cell, forced_lattice.cell)


def test_netcdf_foreign_files_refused(tmp_path):
    (tmp_path / "junk.nc").write_bytes(b"not a netCDF file")
    with pytest.raises(InputError, match="junk.nc"):
        load_packing_netcdf(tmp_path / "junk.nc")
    import xarray as xr

    xr.Dataset({"a": ("x", [1.0])}).to_netcdf(tmp_path / "other.nc", engine="h5netcdf")
    with pytest.raises(PackingError, match="not an rgflow packing file"):
        load_packing_netcdf(tmp_path / "other.nc")


def test_text_pair_round_trip(forced_lattice, tmp_path):
    write_text_pair(forced_lattice, tmp_path / "g.txt", tmp_path / "c.txt")
    back = read_text_pair(tmp_path / "g.txt", tmp_path / "c.txt", cell=forced_lattice.cell)
    _same(forced_lattice, back)


def test_lammps_dump_round_trip(forced_lattice, tmp_path):
    write_lammps_dumps(forced_lattice, tmp_path / "atoms.dump", tmp_path / "contacts.dump")
    back = read_lammps_dumps(tmp_path / "atoms.dump", tmp_path / "contacts.dump")
    _same(forced_lattice, back)
    assert back.periodic


def test_pegs_round_trip_with_both_estimates_and_walls(tmp_path):
    # an open 3 x 3 square patch of unit-radius disks in a box of walls, forces known
    x = np.array([[2.0 * i + 1, 2.0 * j + 1] for i in range(3) for j in range(3)])
    pairs = contacts_from_disks(x, np.ones(9), gap_tolerance=1e-9)
    rng = np.random.default_rng(2)
    fn, ft = rng.uniform(1, 2, len(pairs)), rng.uniform(-0.2, 0.2, len(pairs))
    (tmp_path / "centers.txt").write_text(
        "".join(f"{a},{b},1,0\n" for a, b in x))
    rows = []
    for (a, b), n, t in zip(pairs, fn, ft, strict=True):
        # each particle reports the contact; estimates differ by +-0.01 and average out
        rows.append(f"1,{a + 1},{b + 1},{t + 0.01},{n - 0.01}")
        rows.append(f"1,{b + 1},{a + 1},{t - 0.01},{n + 0.01}")
    rows.append("1,1,-1,0.0,1.5")  # grain 1 (corner, bottom-left) on a wall
    (tmp_path / "adj.txt").write_text("\n".join(rows) + "\n")
    pk = read_pegs(tmp_path / "centers.txt", tmp_path / "adj.txt", walls=(0, 6, 0, 6))
    assert pk.n_grains == 9 and pk.n_contacts == len(pairs)
    ref = {tuple(p): (n, t) for p, n, t in zip(pairs.tolist(), fn, ft, strict=True)}
    got = {tuple(sorted(pk.grain_ids[p] - 1)): (n, t) for p, n, t in
           zip(pk.contact_grains, pk.normal_forces, pk.tangential_forces, strict=True)}
    for k in ref:
        np.testing.assert_allclose(got[k], ref[k], atol=1e-12)
    assert pk.provenance["duplicate_force_disagreement"] > 0
    assert pk.wall_grains.size == 1
    # wall at x = 0 or y = 0, both at distance 1 from grain 1; the contact is on the disk
    assert np.linalg.norm(pk.wall_points[0] - pk.centroids[pk.wall_grains[0]]) == 1.0
    # the walls survive a netCDF round trip
    back = load_packing_netcdf(save_packing_netcdf(pk, tmp_path / "pegs.nc"))
    np.testing.assert_array_equal(back.wall_forces, pk.wall_forces)
    assert back.cell is None and back.provenance["flip_y"] is False
    # without walls the wall contact is dropped and counted
    pk2 = read_pegs(tmp_path / "centers.txt", tmp_path / "adj.txt")
    assert pk2.wall_grains is None and pk2.provenance["wall_contacts_without_walls"] == 1


# ---------------------------------------------------------------------------- malformed files
def test_malformed_text_pair_names_line_and_column(forced_lattice, tmp_path):
    write_text_pair(forced_lattice, tmp_path / "g.txt", tmp_path / "c.txt")
    lines = (tmp_path / "g.txt").read_text().splitlines()
    lines[3] = lines[3].split()[0] + " 1.0 abc 0.5"
    (tmp_path / "g.txt").write_text("\n".join(lines) + "\n")
    with pytest.raises(MalformedFileError) as exc:
        read_text_pair(tmp_path / "g.txt", tmp_path / "c.txt")
    msg = str(exc.value)
    assert "\n" not in msg and "line 4, column 3" in msg and "g.txt" in msg
    assert isinstance(exc.value, InputError)


def test_malformed_contacts_unknown_grain(forced_lattice, tmp_path):
    write_text_pair(forced_lattice, tmp_path / "g.txt", tmp_path / "c.txt")
    with open(tmp_path / "c.txt", "a") as fh:
        fh.write("1 999 1.0 0.0\n")
    n = len((tmp_path / "c.txt").read_text().splitlines())
    with pytest.raises(MalformedFileError, match=rf"line {n}, column 2: grain id 999"):
        read_text_pair(tmp_path / "g.txt", tmp_path / "c.txt")


def test_malformed_dump_wrong_field_count(forced_lattice, tmp_path):
    write_lammps_dumps(forced_lattice, tmp_path / "a.dump", tmp_path / "c.dump")
    lines = (tmp_path / "c.dump").read_text().splitlines()
    lines[10] = " ".join(lines[10].split()[:-1])
    (tmp_path / "c.dump").write_text("\n".join(lines) + "\n")
    with pytest.raises(MalformedFileError, match=r"c\.dump: line 11: expected 6 fields"):
        read_lammps_dumps(tmp_path / "a.dump", tmp_path / "c.dump")
    with pytest.raises(MalformedFileError, match="no column 'c_x'"):
        write_lammps_dumps(forced_lattice, tmp_path / "a.dump", tmp_path / "c.dump")
        read_lammps_dumps(tmp_path / "a.dump", tmp_path / "c.dump", id1="c_x")


def test_malformed_pegs_rows(tmp_path):
    (tmp_path / "centers.txt").write_text("1,1,1,0\n3,1,1,0\n5,1,-1,0\n")
    (tmp_path / "adj.txt").write_text("1,1,2,0,1\n")
    with pytest.raises(MalformedFileError, match=r"line 3, column 3: radius must be > 0"):
        read_pegs(tmp_path / "centers.txt", tmp_path / "adj.txt")
    (tmp_path / "centers.txt").write_text("1,1,1,0\n3,1,1,0\n")
    (tmp_path / "adj.txt").write_text("1,1,2,0,1\n1,2,1.5,0,1\n")
    with pytest.raises(MalformedFileError, match=r"line 2, column 3: expected an integer"):
        read_pegs(tmp_path / "centers.txt", tmp_path / "adj.txt")


def test_measured_fields_checked():
    pk = _triangle()
    with pytest.raises(PackingError, match="normal_forces: expected shape"):
        Packing.build(pk.centroids, pk.contact_points, pk.contact_grains,
                      normal_forces=[1.0], tangential_forces=[1.0])
    with pytest.raises(PackingError, match="give both or neither"):
        Packing.build(pk.centroids, pk.contact_points, pk.contact_grains,
                      normal_forces=[1.0, 1.0, 1.0])
    moved = pk.transformed(rotation=[[0.0, -1.0], [1.0, 0.0]])
    # forces live in the contact frame: rotating the packing rotates the stress
    rot = np.array([[0.0, -1.0], [1.0, 0.0]])
    np.testing.assert_allclose(love_weber_stress(moved),
                               rot @ love_weber_stress(pk) @ rot.T, atol=1e-15)
