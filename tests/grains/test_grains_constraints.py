"""Grain constraint tensor (paper eq. 2): the properties the paper states, and torque balance."""

from __future__ import annotations

import numpy as np
import pytest

import rgflow
from rgflow.grains import (
    LEVI_CIVITA_2D,
    Packing,
    grain_constraints,
    honeycomb_packing,
    voronoi_packing,
)

ROT = np.array([[np.cos(0.7), -np.sin(0.7)], [np.sin(0.7), np.cos(0.7)]])


def _rel(a, b) -> float:
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


# ---------------------------------------------------------------------- the periodic lattice
@pytest.mark.parametrize("seed", range(5))
def test_lattice_two_grains_equal_and_opposite(seed):
    rng = np.random.default_rng(seed)
    base = np.array([[0.0, 1.0], [-0.87, -0.5], [0.87, -0.5]])
    bonds = base + 0.15 * rng.normal(size=(3, 2))
    pk = honeycomb_packing(3, 4, bonds=bonds, contact_fraction=rng.uniform(0.3, 0.7, 3),
                           contact_offset=rng.uniform(-0.1, 0.1, 3))
    q = grain_constraints(pk).q
    qa, qb = q[0::2], q[1::2]
    assert np.max(np.abs(qa)) > 1e-2  # a genuine, nonzero constraint
    assert _rel(qa, np.broadcast_to(qa[0], qa.shape)) < 1e-12  # one constraint per sublattice
    assert _rel(qb, -qa) < 1e-12  # the paper: equal results of opposite sign


def test_lattice_loop_centroid_definition_does_not_matter_for_sign_flip(lattice):
    q = grain_constraints(lattice, "area").q
    assert _rel(q[1::2], -q[0::2]) < 1e-12


def test_midpoint_lattice_is_degenerate():
    """Contacts at bond midpoints: inversion through a contact maps A to B and preserves q
    (a 2D inversion is a rotation by pi), while q_A + q_B = 0; hence q = 0."""
    pk = honeycomb_packing(3, 3, contact_fraction=[0.5, 0.5, 0.5])
    q = grain_constraints(pk).q
    assert np.max(np.abs(q)) < 1e-13
    assert np.max(np.abs(grain_constraints(honeycomb_packing(3, 3)).q)) > 0.1


def test_q_equals_S_minus_trace(voronoi):
    gc = grain_constraints(voronoi)
    T = np.zeros((voronoi.n_grains, 2, 2))
    np.add.at(T, gc.corner_grain, gc.r[:, :, None] * gc.R[:, None, :])
    S = T + np.swapaxes(T, -1, -2)
    expected = S - np.trace(S, axis1=1, axis2=2)[:, None, None] * np.eye(2)
    np.testing.assert_allclose(gc.q, expected, atol=1e-13)
    e = LEVI_CIVITA_2D
    p = rgflow.q_to_p(gc.q[:, None])
    # paper eq. 2 literally: p_ijkl = e_ij e_kp S_pq e_ql
    np.testing.assert_allclose(p, np.einsum("ij,kp,gpq,ql->gijkl", e, e, S, e), atol=1e-13)


def test_corner_vectors_close_round_every_grain_and_loop(voronoi):
    gc = grain_constraints(voronoi)
    per_grain = np.zeros((voronoi.n_grains, 2))
    np.add.at(per_grain, gc.corner_grain, gc.r)
    per_loop = np.zeros((voronoi.n_loops, 2))
    np.add.at(per_loop, gc.corner_loop, gc.r)
    assert np.max(np.abs(per_grain)) < 1e-12
    assert np.max(np.abs(per_loop)) < 1e-12


@pytest.mark.parametrize("kind", ["perturbed", "voronoi"])
def test_periodic_sum_vanishes(kind, perturbed, voronoi):
    pk = {"perturbed": perturbed, "voronoi": voronoi}[kind]
    q = grain_constraints(pk).q
    scale = np.sum(np.abs(q))
    assert np.max(np.abs(q.sum(axis=0))) < 1e-13 * scale


def test_grain_centroid_drops_out(voronoi):
    # move every centroid to the mean of its contacts (inside its contact triangle)
    cen = np.array([
        voronoi.centroids[g]
        + voronoi.displacement(voronoi.centroids[g], voronoi.contact_points[gc]).mean(axis=0)
        for g, gc in enumerate(voronoi.grain_contacts)
    ])
    moved = Packing.build(cen, voronoi.contact_points, voronoi.contact_grains,
                          loops=voronoi.loops, cell=voronoi.cell)
    assert np.max(np.abs(moved.centroids - voronoi.centroids)) > 1e-2
    np.testing.assert_allclose(
        grain_constraints(moved).q, grain_constraints(voronoi).q, atol=1e-12
    )


# ---------------------------------------------------------------------- Euclidean covariance
def test_translation_invariance(voronoi):
    q = grain_constraints(voronoi).q
    shifted = voronoi.transformed(translation=[3.3, -17.1])
    np.testing.assert_allclose(grain_constraints(shifted).q, q, atol=1e-12)


@pytest.mark.parametrize("kind", ["lattice", "voronoi"])
def test_rotation_covariance(kind, lattice, voronoi):
    pk = {"lattice": lattice, "voronoi": voronoi}[kind]
    q = grain_constraints(pk).q
    rotated = pk.transformed(rotation=ROT, translation=[0.4, 0.1])
    np.testing.assert_allclose(
        grain_constraints(rotated).q, np.einsum("ia,gab,jb->gij", ROT, q, ROT), atol=1e-12
    )


def test_reflection_flips_sign(voronoi):
    """q is a pseudotensor: a mirror reverses 'counterclockwise' and q -> -M q M^T."""
    mirror = np.diag([1.0, -1.0])
    refl = Packing.build(
        voronoi.centroids @ mirror, voronoi.contact_points @ mirror, voronoi.contact_grains,
        cell=voronoi.cell @ mirror,
    )
    q = grain_constraints(voronoi).q
    np.testing.assert_allclose(
        grain_constraints(refl).q, -np.einsum("ia,gab,jb->gij", mirror, q, mirror), atol=1e-12
    )


# ---------------------------------------------------------------------- torque balance
def _torques_from_loop_forces(pk: Packing, grad: np.ndarray) -> np.ndarray:
    """Torque on every grain from contact forces f = phi(before) - phi(after), phi = grad x.

    Independent of eq. 2: the contact force on grain g at its contact c_k is the difference
    of the loop forces of the loops before and after c_k going counterclockwise round g.
    """
    gc = grain_constraints(pk)
    rho = {}
    for g, ell, R in zip(gc.corner_grain, gc.corner_loop, gc.R, strict=True):
        rho[(int(g), int(ell))] = pk.centroids[g] + R  # loop centroid unwrapped next to g
    torque = np.zeros(pk.n_grains)
    for g, (cs, loops) in enumerate(zip(pk.grain_contacts, pk.corner_loop, strict=True)):
        for k, c in enumerate(cs):
            after, before = loops[k], loops[k - 1]
            force = grad @ (rho[(g, int(before))] - rho[(g, int(after))])
            arm = pk.displacement(pk.centroids[g], pk.contact_points[c])
            torque[g] += arm[0] * force[1] - arm[1] * force[0]
    return torque


def test_torque_balance_is_q_colon_stress(voronoi):
    """With a linear loop-force field phi = G x, the stress is s = e G^T (s_ij = e_ik G_jk)
    and the torque on each grain is q : s / 2 for symmetric s: the grain's torque balance
    is exactly its constraint q : s = 0."""
    rng = np.random.default_rng(0)
    q = grain_constraints(voronoi).q
    e = LEVI_CIVITA_2D
    for _ in range(3):
        s = rng.normal(size=(2, 2))
        s = s + s.T
        grad = (np.linalg.solve(e, s)).T  # s = e G^T
        torque = _torques_from_loop_forces(voronoi, grad)
        np.testing.assert_allclose(torque, 0.5 * np.einsum("gkl,kl->g", q, s), atol=1e-12)
    # a stress obeying grain 0's constraint leaves grain 0 torque-free, and not its neighbours
    q0 = q[0]
    s = np.array([[q0[1, 1], 0.0], [0.0, -q0[0, 0]]])  # q0 : s = 0
    torque = _torques_from_loop_forces(voronoi, np.linalg.solve(e, s).T)
    assert abs(torque[0]) < 1e-13
    assert np.max(np.abs(torque)) > 1e-3


def test_lattice_constraint_is_not_trivial_for_default_geometry(lattice):
    p = rgflow.q_to_p(grain_constraints(lattice).q[:1, None])
    chi = float(rgflow.isotropic_fraction(p)[0])
    assert 0.0 <= chi < 1.0


def test_voronoi_constraints_are_finite_and_nonzero():
    pk = voronoi_packing(60, seed=1)
    q = grain_constraints(pk).q
    assert np.all(np.isfinite(q))
    assert np.min(np.linalg.norm(q, axis=(1, 2))) > 0
