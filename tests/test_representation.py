"""Representation: conversions, gauge, projector, chi, propagation type, compressive stress."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

import rgflow as rg
from rgflow import representation as rep
from tests.helpers import random_p, random_q, random_rotation, traceless, with_identity_row


@pytest.mark.parametrize("dim", [2, 3])
def test_p_q_roundtrip_and_symmetries(dim):
    rng = np.random.default_rng(1)
    q = random_q(rng, 50, dim)
    p = rg.q_to_p(q)
    assert p.shape == (50,) + (dim,) * 4
    assert_allclose(p, -np.swapaxes(p, -4, -3), atol=0)
    assert_allclose(p, np.swapaxes(p, -2, -1), atol=0)
    assert_allclose(rg.p_to_q(p), q, rtol=1e-14, atol=1e-14)


def test_d3_p_is_eps_times_q_elementwise():
    # p_ijkl = eps_ija q_akl written out: p_01kl = q_2kl, p_12kl = q_0kl, p_20kl = q_1kl
    rng = np.random.default_rng(2)
    q = random_q(rng, 1, 3)[0]
    p = rg.q_to_p(q)
    assert_allclose(p[0, 1], q[2])
    assert_allclose(p[1, 2], q[0])
    assert_allclose(p[2, 0], q[1])
    assert_allclose(p[1, 0], -q[2])
    assert_allclose(p[0, 0], 0.0)


@pytest.mark.parametrize("dim", [2, 3])
def test_mandel_makes_frobenius_a_dot_product(dim):
    rng = np.random.default_rng(3)
    a = random_q(rng, 20, dim)[:, 0]
    b = random_q(rng, 20, dim)[:, 0]
    frob = np.einsum("nij,nij->n", a, b)
    assert_allclose(np.sum(rg.to_mandel(a) * rg.to_mandel(b), axis=-1), frob, rtol=1e-13)
    assert_allclose(rg.from_mandel(rg.to_mandel(a)), a, rtol=1e-14)


@pytest.mark.parametrize("dim", [2, 3])
def test_projector_is_gauge_invariant_and_annihilates_solutions(dim):
    rng = np.random.default_rng(4)
    c = rep.n_constraints(dim)
    q = random_q(rng, 30, dim)
    gauge = rng.normal(size=(30, c, c))
    q_gauged = np.einsum("nab,nbkl->nakl", gauge, q)
    proj = rg.projector(rg.q_to_p(q))
    assert_allclose(rg.projector(rg.q_to_p(q_gauged)), proj, atol=1e-11)
    assert_allclose(proj @ proj, proj, atol=1e-12)
    assert_allclose(np.trace(proj, axis1=-2, axis2=-1), c, atol=1e-12)
    # a stress orthogonal to every row (null space by SVD) has zero projection
    rows = rg.to_mandel(q)
    for n in range(5):
        _, _, vt = np.linalg.svd(rows[n])
        s = vt[-1]
        assert_allclose(proj[n] @ s, 0.0, atol=1e-12)


@pytest.mark.parametrize("dim", [2, 3])
def test_canonical_gauge(dim):
    rng = np.random.default_rng(5)
    p = random_p(rng, 40, dim)
    canon = rg.canonical_p(p)
    rows = rg.p_to_rows(canon)
    c = rep.n_constraints(dim)
    assert_allclose(
        rows @ np.swapaxes(rows, -1, -2), np.broadcast_to(np.eye(c), (40, c, c)), atol=1e-13
    )
    assert_allclose(rg.projector(canon), rg.projector(p), atol=1e-12)
    if dim == 2:
        # the canonical representative does not depend on the sign or scale of the input
        assert_allclose(rg.canonical_p(-3.7 * p), canon, atol=1e-14)


@pytest.mark.parametrize("dim", [2, 3])
def test_isotropic_fraction_limits_and_formula(dim):
    rng = np.random.default_rng(6)
    q = random_q(rng, 100, dim)
    assert_allclose(rg.isotropic_fraction(rg.q_to_p(traceless(q))), 0.0, atol=1e-14)
    assert_allclose(rg.isotropic_fraction(rg.q_to_p(with_identity_row(q))), 1.0, atol=1e-13)
    chi = rg.isotropic_fraction(rg.q_to_p(q))
    assert np.all((chi >= 0) & (chi <= 1))
    # first principles: least-squares projection of I/sqrt(d) onto the row space
    rows = rg.to_mandel(q)
    e = rep.isotropic_unit(dim)
    coef, *_ = zip(*[np.linalg.lstsq(r.T, e, rcond=None) for r in rows], strict=False)
    proj_e = np.einsum("nak,na->nk", rows, np.array(coef))
    assert_allclose(chi, np.sum(proj_e**2, axis=-1), rtol=1e-10)
    if dim == 2:
        tr = np.trace(q[:, 0], axis1=-2, axis2=-1)
        assert_allclose(chi, tr**2 / (2 * np.sum(q[:, 0] ** 2, axis=(-2, -1))), rtol=1e-12)


def test_isotropic_fraction_rotation_invariant():
    rng = np.random.default_rng(7)
    for dim in (2, 3):
        p = random_p(rng, 20, dim)
        rot = random_rotation(rng, dim)
        assert_allclose(
            rg.isotropic_fraction(rep.rotate_p(p, rot)), rg.isotropic_fraction(p), atol=1e-12
        )


def test_propagation_type_d2():
    def p_of(q):
        return rg.q_to_p(np.asarray(q, dtype=float)[None, None])[0]

    assert rg.propagation_type(p_of([[1, 0], [0, -1]])) == rep.HYPERBOLIC  # wave equation
    assert rg.propagation_type(p_of([[1, 0], [0, 1]])) == rep.ELLIPTIC  # Laplace (pressureless)
    assert rg.propagation_type(p_of([[1, 0], [0, 0]])) == rep.PARABOLIC
    rng = np.random.default_rng(8)
    q = traceless(random_q(rng, 200, 2))
    assert np.all(rg.propagation_type(rg.q_to_p(q)) == rep.HYPERBOLIC)  # FPA: always hyperbolic


def test_characteristic_directions_d2():
    rng = np.random.default_rng(9)
    q = random_q(rng, 500, 2)
    p = rg.q_to_p(q)
    dirs = rg.characteristic_directions(p)
    hyper = rg.propagation_type(p) == rep.HYPERBOLIC
    assert 0 < hyper.sum() < 500
    qn = q[:, 0] / np.linalg.norm(q[:, 0], axis=(-2, -1))[:, None, None]
    for k in range(2):
        v = dirs[hyper, k]
        assert_allclose(np.linalg.norm(v, axis=-1), 1.0, rtol=1e-12)
        # v^T q v = 0 along a characteristic
        assert_allclose(np.einsum("ni,nij,nj->n", v, qn[hyper], v), 0.0, atol=1e-12)
    assert np.all(np.isnan(dirs[~hyper]))
    # the wave equation q = diag(1,-1): directions (1, 1)/sqrt2 and (-1, 1)/sqrt2
    wave = rg.characteristic_directions(rg.q_to_p(np.diag([1.0, -1.0])[None, None]))[0]
    assert_allclose(wave, np.array([[1, 1], [-1, 1]]) / np.sqrt(2), atol=1e-14)
    # FPA: characteristics orthogonal
    fpa = rg.characteristic_directions(rg.q_to_p(traceless(q)))
    assert_allclose(np.einsum("ni,ni->n", fpa[:, 0], fpa[:, 1]), 0.0, atol=1e-12)


def test_admits_compressive_stress_d2_closed_form_against_sampling():
    rng = np.random.default_rng(10)
    q = random_q(rng, 300, 2)
    got = rg.admits_compressive_stress(rg.q_to_p(q))
    # independent route: q : s = 0 has a PD solution iff some PD s on the solution line exists;
    # the solution space of one equation in 3 components is a plane; scan it densely
    rows = rg.to_mandel(q[:, 0])
    found = np.zeros(300, dtype=bool)
    ang = np.linspace(0, 2 * np.pi, 721)
    for n in range(300):
        _, _, vt = np.linalg.svd(rows[n][None, :])
        plane = vt[1:]
        s = rg.from_mandel(np.cos(ang)[:, None] * plane[0] + np.sin(ang)[:, None] * plane[1])
        ev = np.linalg.eigvalsh(s)
        found[n] = np.any(ev[:, 0] > 1e-9)
    assert np.array_equal(got, found)


def test_admits_compressive_stress_d3_certificates():
    rng = np.random.default_rng(11)
    n = 25
    yes, no = [], []
    for _ in range(n):
        # rows orthogonal to a random PD stress: must admit it
        a = rng.normal(size=(3, 3))
        s0 = rg.to_mandel(a @ a.T + 0.1 * np.eye(3))
        rows = rng.normal(size=(3, 6))
        rows -= np.outer(rows @ s0, s0) / (s0 @ s0)
        yes.append(rg.rows_to_p(rows))
        # a PD row in the span: q_0 : s > 0 for every PD s, so it cannot admit one
        b = rng.normal(size=(3, 3))
        rows2 = rng.normal(size=(3, 6))
        rows2[0] = rg.to_mandel(b @ b.T + 0.1 * np.eye(3))
        no.append(rg.rows_to_p(rows2))
    assert np.all(rg.admits_compressive_stress(np.array(yes)))
    assert not np.any(rg.admits_compressive_stress(np.array(no)))
    # FPA always admits (I/3 + small is PD and traceless rows annihilate I); pressureless never
    q = random_q(rng, 10, 3)
    assert np.all(rg.admits_compressive_stress(rg.q_to_p(traceless(q))))
    assert not np.any(rg.admits_compressive_stress(rg.q_to_p(with_identity_row(q))))


@pytest.mark.parametrize(
    ("bad", "match"),
    [
        (np.zeros((2, 2, 2)), "expected shape"),
        (np.zeros((4, 4, 4, 4)), "expected shape"),
        (np.zeros((2, 2, 2, 3)), "expected shape"),
        (np.zeros((2, 2, 2, 2)), "all-zero"),
        (np.full((2, 2, 2, 2), np.nan), "non-finite"),
        (np.ones((2, 2, 2, 2)), "antisymmetric"),
    ],
)
def test_bad_input_messages(bad, match):
    with pytest.raises(ValueError, match=match):
        rg.isotropic_fraction(bad)


def test_bad_input_symmetry_and_rank():
    p = rg.q_to_p(np.array([[[1.0, 2.0], [2.0, 3.0]]]))
    nonsym = p.copy()
    nonsym[0, 1, 0, 1] += 1e-3
    nonsym[1, 0, 0, 1] -= 1e-3  # keep antisymmetry in ij, break symmetry in kl
    with pytest.raises(ValueError, match="symmetric in its last two"):
        rg.projector(nonsym)
    q3 = np.zeros((3, 3, 3))
    q3[0] = np.eye(3)
    q3[1] = np.eye(3)  # dependent rows, third zero
    with pytest.raises(ValueError, match="independent"):
        rg.isotropic_fraction(rg.q_to_p(q3))
    with pytest.raises(ValueError, match="d = 2 constraints only"):
        rg.propagation_type(rg.q_to_p(random_q(np.random.default_rng(0), 1, 3)))
