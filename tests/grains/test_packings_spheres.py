"""Sphere packings (d = 3): the numerics exact on hand-built clusters and lattices, the LAMMPS
read-out of three-dimensional contact forces, and small simulated packings (seconds).

The slow runs (hundreds of spheres at p = 1e-4) belong in ``studies/isostatic_packings.py``.
"""

from __future__ import annotations

import itertools
import subprocess
import sys

import numpy as np
import pytest

from rgflow.errors import InputError
from rgflow.packings.spheres import (
    assemble_spheres,
    contacts_from_spheres,
    rattler_mask,
    sphere_balance,
    sphere_love_weber,
    sphere_pressure,
)


def _cluster():
    # grain 0 at the origin, touched by 1 along +x and by 2 along +z, overlaps 0.02 and 0.04
    r = np.array([0.5, 0.5, 0.5])
    x = np.array([[0.0, 0.0, 0.0], [0.98, 0.0, 0.0], [0.0, 0.0, 0.96]])
    pairs = np.array([[0, 1], [0, 2]])
    f = np.array([[-1.0, 0.3, 0.0], [0.2, 0.0, -2.0]])  # forces on grain 0
    return x, r, pairs, f


def test_love_weber_stress_exact_on_a_hand_built_cluster():
    x, r, pairs, f = _cluster()
    sp = assemble_spheres(x, r, pairs, f, min_contacts=1)
    # contact points at the middle of the overlaps: (0.49, 0, 0) and (0, 0, 0.48)
    np.testing.assert_allclose(sp.contact_points, [[0.49, 0, 0], [0, 0, 0.48]], atol=1e-15)
    v = 4.0 * np.pi * 0.5**3 / 3.0
    by_hand_0 = np.array([[0.49 * -1.0, 0.49 * 0.3, 0.0],
                          [0.0, 0.0, 0.0],
                          [0.48 * 0.2, 0.0, 0.48 * -2.0]]) / v
    # grain 1: arm (0.49 - 0.98, 0, 0) = (-0.49, 0, 0), force minus that on 0
    by_hand_1 = np.array([[-0.49 * 1.0, -0.49 * -0.3, 0.0], [0, 0, 0], [0, 0, 0]]) / v
    # grain 2: arm (0, 0, -0.48), force (-0.2, 0, 2)
    by_hand_2 = np.array([[0, 0, 0], [0, 0, 0], [-0.48 * -0.2, 0.0, -0.48 * 2.0]]) / v
    sig = sphere_love_weber(sp)
    np.testing.assert_allclose(sig[0], by_hand_0, rtol=0, atol=1e-14)
    np.testing.assert_allclose(sig[1], by_hand_1, rtol=0, atol=1e-14)
    np.testing.assert_allclose(sig[2], by_hand_2, rtol=0, atol=1e-14)
    # the volume-weighted sum is the contact sum of branch vectors times forces, whatever the
    # contact point (pair forces): sum_c (x_b - x_a) (x) F_c, F_c the force on a (negative
    # trace for repulsion: compression)
    total = np.einsum("g,gij->ij", np.full(3, v), sig)
    branch = x[pairs[:, 1]] - x[pairs[:, 0]]
    np.testing.assert_allclose(total, np.einsum("ci,cj->ij", branch, f), atol=1e-14)
    assert np.trace(total) < 0
    # the antisymmetric part of grain 0 is its net torque (z component: S_xy - S_yx)
    fb = sphere_balance(sp)
    torque = np.cross([0.49, 0, 0], f[0]) + np.cross([0, 0, 0.48], f[1])
    np.testing.assert_allclose(fb.net_torque[0], torque, atol=1e-15)
    assert (sig[0][0, 1] - sig[0][1, 0]) * v == pytest.approx(torque[2], abs=1e-15)


def test_pressure_of_a_periodic_cluster():
    # a periodic simple-cubic crystal of spheres compressed by delta along every bond:
    # P = -tr(sum S) / (3 V) = 3 N (f_n l) / (3 L^3) with l the bond length
    a, delta, k = 0.98, 0.02, 3
    x = a * np.array(list(itertools.product(range(k), repeat=3)), dtype=float)
    r = np.full(x.shape[0], 0.5)
    cell = np.diag([a * k] * 3)
    pairs = contacts_from_spheres(x, r, cell)
    d = x[pairs[:, 1]] - x[pairs[:, 0]]
    d -= a * k * np.round(d / (a * k))
    n = d / np.linalg.norm(d, axis=1)[:, None]
    f = -delta * n  # Hooke, k_n = 1, repulsive: the force on the first grain points away
    sp = assemble_spheres(x, r, pairs, f, cell=cell)
    assert sphere_pressure(sp) == pytest.approx(3 * x.shape[0] * delta * a / (3 * (a * k) ** 3),
                                                rel=1e-12)
    assert sphere_balance(sp).worst < 1e-12


@pytest.mark.parametrize("lattice, z", [("sc", 6), ("bcc", 8), ("fcc", 12)])
def test_coordination_of_simple_lattices_exact(lattice, z):
    # periodic crystals of equal spheres, each bond overlapping by 1 %: every grain has the
    # lattice's coordination, z exactly, no rattler
    basis = {"sc": [[0, 0, 0]], "bcc": [[0, 0, 0], [0.5, 0.5, 0.5]],
             "fcc": [[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]]}[lattice]
    nn = {"sc": 1.0, "bcc": np.sqrt(3) / 2, "fcc": 1 / np.sqrt(2)}[lattice]  # in cell units
    k = 3
    a = 0.99 / nn  # nearest neighbours at 0.99 diameters
    cells = np.array(list(itertools.product(range(k), repeat=3)), dtype=float)
    x = a * (cells[:, None, :] + np.array(basis, dtype=float)[None]).reshape(-1, 3)
    r = np.full(x.shape[0], 0.5)
    cell = np.diag([a * k] * 3)
    pairs = contacts_from_spheres(x, r, cell)
    sp = assemble_spheres(x, r, pairs, np.zeros((pairs.shape[0], 3)), cell=cell)
    assert sp.n_rattlers == 0
    assert np.all(sp.coordination == z)
    assert sp.mean_coordination == z


def test_rattlers_removed_recursively():
    # a tetrahedron (every grain 3 contacts) with a tail 4-5-6 hanging from grain 3: grain 6
    # has one contact, so 5 then falls to one, then 4 to one; the tetrahedron stays
    pairs = np.array([[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3], [3, 4], [4, 5], [5, 6],
                      [4, 6]])
    # with min_contacts 3: 6 and 5 have 2 contacts, removed; then 4 has 1, removed
    np.testing.assert_array_equal(rattler_mask(7, pairs, 3), [0, 0, 0, 0, 1, 1, 1])
    # with 2: the triangle 4-5-6 is kept
    np.testing.assert_array_equal(rattler_mask(7, pairs, 2), [0] * 7)
    chain = np.array([[0, 1], [1, 2], [2, 3]])
    assert rattler_mask(4, chain, 2).all()  # a chain unravels from both ends


def test_bad_sphere_input_is_named():
    x, r, pairs, f = _cluster()
    with pytest.raises(InputError, match="positions, radii: expected shapes"):
        assemble_spheres(x[:, :2], r, pairs, f)
    with pytest.raises(InputError, match="listed twice"):
        assemble_spheres(x, r, np.array([[0, 1], [1, 0]]), f)
    with pytest.raises(InputError, match="cell: expected a diagonal"):
        assemble_spheres(x, r, pairs, f, cell=np.eye(2))


def test_netcdf_and_dump_round_trips(tmp_path):
    from rgflow.packings.importers import (
        load_spheres_netcdf,
        read_lammps_sphere_dumps,
        save_spheres_netcdf,
        write_lammps_sphere_dumps,
    )

    rng = np.random.default_rng(1)
    a, k = 0.98, 3
    x = a * np.array(list(itertools.product(range(k), repeat=3)), dtype=float)
    x += rng.normal(0, 1e-3, x.shape)
    r = np.full(x.shape[0], 0.5)
    cell = np.diag([a * k] * 3)
    pairs = contacts_from_spheres(x, r, cell)
    f = rng.normal(size=(pairs.shape[0], 3))
    sp = assemble_spheres(x, r, pairs, f, cell=cell, provenance={"note": "x", "flag": True})
    back = load_spheres_netcdf(save_spheres_netcdf(sp, tmp_path / "s.nc"))
    for name in ("centroids", "radii", "contact_grains", "contact_points", "forces", "rattlers",
                 "cell", "grain_ids"):
        np.testing.assert_array_equal(getattr(back, name), getattr(sp, name))
    assert back.provenance["flag"] is True and back.provenance["note"] == "x"
    write_lammps_sphere_dumps(sp, tmp_path / "atoms", tmp_path / "contacts")
    dumped = read_lammps_sphere_dumps(tmp_path / "atoms", tmp_path / "contacts")
    np.testing.assert_allclose(dumped.forces, sp.forces, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(sphere_love_weber(dumped), sphere_love_weber(sp), atol=1e-13)
    assert dumped.mean_coordination == sp.mean_coordination


# ---------------------------------------------------------------------------- LAMMPS, d = 3
lammps = pytest.importorskip("lammps")


def test_lammps_3d_contact_forces_are_normal_plus_tangential():
    # three spheres in contact, sheared for a few steps (tangential springs loaded), then
    # stopped: the per-atom forces LAMMPS integrates equal the sums of the pair/local
    # read-out (fx fy fz) + (p1 p2 p3) that simulate uses, to rounding
    from rgflow.packings.engine import load_lammps, read_contacts

    mod = load_lammps()
    lmp = mod.lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
    try:
        lmp.commands_string("""
units lj
dimension 3
atom_style sphere
atom_modify map array
boundary p p p
comm_modify vel yes
region box block 0 10 0 10 0 10
create_box 1 box
neighbor 0.2 bin
timestep 0.01
fix integrate all nve/sphere
pair_style granular
pair_coeff * * hooke 1.0 0.5 tangential linear_history 1.0 1.0 10.0 damping mass_velocity
create_atoms 1 single 5 5 5
create_atoms 1 single 5.95 5.1 5.05
create_atoms 1 single 5.4 5.85 5.0
set group all diameter 1.0
set group all density 1.909859
velocity all set 0 0 0
set atom 1 vx 0.1 vy 0.2 vz -0.3
set atom 2 omega 0.3 -0.2 0.0
compute contacts all pair/local dist fx fy fz p1 p2 p3
compute partners all property/local patom1 patom2
run 20
velocity all set 0 0 0
set group all omega 0 0 0
run 0
""")
        order = np.argsort(np.array(lmp.numpy.extract_atom("id")[:3]))  # rows by atom id
        x = np.array(lmp.numpy.extract_atom("x")[:3])[order]
        r = np.array(lmp.numpy.extract_atom("radius")[:3])[order]
        pairs, _, _, f = read_contacts(lmp, mod, x, r, (10.0, 10.0, 10.0))
        assert pairs.shape[0] == 3
        net = np.zeros((3, 3))
        np.add.at(net, pairs[:, 0], f)
        np.add.at(net, pairs[:, 1], -f)
        atom_f = np.array(lmp.numpy.extract_atom("f")[:3])[order]
        np.testing.assert_allclose(net, atom_f, rtol=0, atol=1e-12 * np.abs(atom_f).max())
        # and the tangential part is loaded (else the test would not see p1 p2 p3)
        n = (x[pairs[:, 1]] - x[pairs[:, 0]])
        n /= np.linalg.norm(n, axis=1)[:, None]
        ft = f - np.einsum("ci,ci->c", f, n)[:, None] * n
        assert np.linalg.norm(ft, axis=1).min() > 1e-3 * np.linalg.norm(f, axis=1).max()
    finally:
        lmp.close()


@pytest.fixture(scope="module")
def spheres():
    from rgflow.packings import simulate

    return simulate(64, friction=0.5, pressure=1e-2, seed=3, dim=3)


def test_every_sphere_balanced_below_tolerance(spheres):
    fb = sphere_balance(spheres)
    tol = spheres.provenance["force_tolerance"]
    live = ~spheres.rattlers
    assert fb.force_residual[live].max() < tol
    assert fb.torque_residual[live].max() < tol
    assert np.mean(fb.force_residual[live]) < 0.3 * tol


def test_simulated_spheres_pressure_rattlers_and_coordination(spheres):
    prov = spheres.provenance
    assert prov["dim"] == 3 and prov["engine"] == "LAMMPS"
    assert abs(sphere_pressure(spheres) / 1e-2 - 1) < prov["pressure_tolerance"]
    assert spheres.n_grains + spheres.n_rattlers == 64
    # rattlers < 3 contacts, recursively: every kept grain has >= 3 kept contacts
    assert spheres.coordination[~spheres.rattlers].min() >= 3
    # frictional spheres: rigidity needs z >= 4 (rough limit); 6 frictionless; p = 1e-2 adds
    # a few percent
    assert 4.0 <= spheres.mean_coordination <= 6.5


_DIGEST3 = """
import hashlib, sys
import numpy as np
from rgflow.packings import simulate
pk = simulate(32, friction=0.5, pressure=1e-2, seed=int(sys.argv[1]), dim=3)
h = hashlib.sha256()
for a in (pk.centroids, pk.radii, pk.contact_grains, pk.forces, pk.rattlers):
    a = np.ascontiguousarray(a)
    h.update(str((a.dtype, a.shape)).encode())
    h.update(a.tobytes())
print(h.hexdigest(), pk.provenance["steps"])
"""


def _digest3(seed: int) -> str:
    out = subprocess.run([sys.executable, "-c", _DIGEST3, str(seed)], capture_output=True,
                         text=True, timeout=300, check=True)
    return out.stdout.strip()


def test_same_seed_same_sphere_packing_in_fresh_processes():
    first = _digest3(5)
    assert _digest3(5) == first
    assert _digest3(6) != first
