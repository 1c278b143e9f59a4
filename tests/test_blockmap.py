"""The numeric block map: closed form against first principles, properties, degenerate pairs."""

from __future__ import annotations

import mpmath
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

import rgflow as rg
from rgflow import blockmap as bm
from rgflow import representation as rep
from tests.helpers import (
    random_p,
    random_q,
    random_rotation,
    random_unit,
    traceless,
    with_identity_row,
)

NORMALS = [(2, 0), (2, 1), (2, "oblique"), (3, 0), (3, 1), (3, 2), (3, "oblique")]


def _normal(rng, dim, spec):
    return random_unit(rng, dim) if spec == "oblique" else spec


@pytest.mark.parametrize(("dim", "spec"), NORMALS)
def test_closed_form_matches_first_principles(dim, spec):
    rng = np.random.default_rng(100 + dim)
    p1 = random_p(rng, 1000, dim)
    p2 = random_p(rng, 1000, dim)
    normal = _normal(rng, dim, spec)
    fast = rg.combine(p1, p2, normal)
    ref = rg.combine_reference(p1, p2, normal)
    assert np.max(np.abs(rg.projector(fast) - rg.projector(ref))) < 1e-10


def _left_null_route(rows1, rows2, tangential):
    """Independent derivation: eliminate D in (s + D, s - D); composite = y^T [Q'; Q'']."""
    m_t = np.concatenate([rows1 @ tangential, -(rows2 @ tangential)], axis=0)  # (2c, c)
    u, sv, _ = np.linalg.svd(m_t)
    rank = int(np.sum(sv > 1e-10 * max(sv[0], 1e-300)))
    y = u[:, rank:]  # left null space of M_T
    comp = y.T @ np.concatenate([rows1, rows2], axis=0)
    return rep.projector_from_rows(comp[np.linalg.norm(comp, axis=1) > 1e-12])


@pytest.mark.parametrize(("dim", "spec"), NORMALS)
def test_first_principles_matches_elimination_route(dim, spec):
    rng = np.random.default_rng(200 + dim)
    p1 = random_p(rng, 50, dim)
    p2 = random_p(rng, 50, dim)
    normal = _normal(rng, dim, spec)
    ref = rg.combine_reference(p1, p2, normal, output="projector")
    tang = rg.tangential_basis(normal, dim)
    r1 = rg.p_to_rows(p1)
    r2 = rg.p_to_rows(p2)
    for i in range(50):
        assert_allclose(ref[i], _left_null_route(r1[i], r2[i], tang), atol=1e-11)


def test_d2_closed_form_is_paper_formula():
    # p = B (p'_tt^{-1} p' + p''_tt^{-1} p''), t the tangent; normal x -> t = y
    rng = np.random.default_rng(3)
    q1 = random_q(rng, 100, 2)[:, 0]
    q2 = random_q(rng, 100, 2)[:, 0]
    for normal, (i, j) in ((0, (1, 1)), (1, (0, 0))):
        paper = q1 / q1[:, i, j, None, None] + q2 / q2[:, i, j, None, None]
        got = rg.combine(rg.q_to_p(q1[:, None]), rg.q_to_p(q2[:, None]), normal)
        assert_allclose(rg.projector(got), rg.projector(rg.q_to_p(paper[:, None])), atol=1e-11)


# ------------------------------------------------------------------------ property tests
def _seeded_pair(seed: int, dim: int, n: int = 20):
    rng = np.random.default_rng(seed)
    return rng, random_q(rng, n, dim), random_q(rng, n, dim)


dims = st.sampled_from([2, 3])
seeds = st.integers(0, 2**31 - 1)


@settings(deadline=None, max_examples=25)
@given(dim=dims, seed=seeds, oblique=st.booleans())
def test_gauge_invariance_of_both_inputs(dim, seed, oblique):
    rng, q1, q2 = _seeded_pair(seed, dim)
    c = rep.n_constraints(dim)
    normal = random_unit(rng, dim) if oblique else int(rng.integers(dim))
    g1 = rng.normal(size=(20, c, c))
    g2 = rng.normal(size=(20, c, c))
    base = rg.projector(rg.combine(rg.q_to_p(q1), rg.q_to_p(q2), normal))
    gauged = rg.combine(
        rg.q_to_p(np.einsum("nab,nbkl->nakl", g1, q1)),
        rg.q_to_p(np.einsum("nab,nbkl->nakl", g2, q2)),
        normal,
    )
    assert_allclose(rg.projector(gauged), base, atol=1e-8)


@settings(deadline=None, max_examples=25)
@given(dim=dims, seed=seeds, oblique=st.booleans())
def test_swap_symmetry(dim, seed, oblique):
    rng, q1, q2 = _seeded_pair(seed, dim)
    normal = random_unit(rng, dim) if oblique else int(rng.integers(dim))
    a = rg.combine(rg.q_to_p(q1), rg.q_to_p(q2), normal)
    b = rg.combine(rg.q_to_p(q2), rg.q_to_p(q1), normal)
    assert_allclose(rg.projector(a), rg.projector(b), atol=1e-10)


def _plane_preserving_rotation(rng, n):
    """A random orthogonal map of the joining plane to itself.

    d = 2: the reflection across the line or across its normal (the proper ones, +-I, act
    trivially on a rank-4 tensor).  d = 3: a rotation about n, possibly composed with a half-turn
    that flips n.  Improper maps flip the sign of p in d = 3, which is a gauge change.
    """
    dim = n.shape[0]
    if dim == 2:
        t = np.array([-n[1], n[0]])
        axis = n if rng.random() < 0.5 else t
        return np.eye(2) - 2 * np.outer(axis, axis)
    theta = rng.uniform(0, 2 * np.pi)
    k = np.array([[0, -n[2], n[1]], [n[2], 0, -n[0]], [-n[1], n[0], 0]])
    rot = np.eye(3) + np.sin(theta) * k + (1 - np.cos(theta)) * (k @ k)
    if rng.random() < 0.5:
        t = np.cross(n, np.eye(3)[int(np.argmin(np.abs(n)))])
        t /= np.linalg.norm(t)
        half = 2 * np.outer(t, t) - np.eye(3)  # half-turn about t: n -> -n
        rot = half @ rot
    return rot


@settings(deadline=None, max_examples=25)
@given(dim=dims, seed=seeds)
def test_covariance_under_plane_preserving_rotations(dim, seed):
    rng, q1, q2 = _seeded_pair(seed, dim)
    n = random_unit(rng, dim)
    rot = _plane_preserving_rotation(rng, n)
    assert_allclose(abs(n @ rot @ n), 1.0, atol=1e-12)
    p1, p2 = rg.q_to_p(q1), rg.q_to_p(q2)
    rotated_after = rep.rotate_p(rg.combine(p1, p2, n), rot)
    rotated_before = rg.combine(rep.rotate_p(p1, rot), rep.rotate_p(p2, rot), n)
    assert_allclose(rg.projector(rotated_before), rg.projector(rotated_after), atol=1e-9)


def test_covariance_under_general_rotation_moves_the_normal():
    # a general rotation R maps a join across n to the join across R n
    rng = np.random.default_rng(12)
    for dim in (2, 3):
        p1, p2 = random_p(rng, 200, dim), random_p(rng, 200, dim)
        rot = random_rotation(rng, dim)
        n = random_unit(rng, dim)
        a = rep.rotate_p(rg.combine(p1, p2, n), rot)
        b = rg.combine(rep.rotate_p(p1, rot), rep.rotate_p(p2, rot), rot @ n)
        assert_allclose(rg.projector(a), rg.projector(b), atol=1e-9)


@settings(deadline=None, max_examples=25)
@given(dim=dims, seed=seeds, oblique=st.booleans())
def test_identical_blocks_are_a_fixed_point(dim, seed, oblique):
    rng, q1, _ = _seeded_pair(seed, dim)
    normal = random_unit(rng, dim) if oblique else int(rng.integers(dim))
    p = rg.q_to_p(q1)
    assert_allclose(rg.projector(rg.combine(p, p, normal)), rg.projector(p), atol=1e-9)


@settings(deadline=None, max_examples=25)
@given(dim=dims, seed=seeds, oblique=st.booleans())
def test_fpa_and_pressureless_sets_are_invariant(dim, seed, oblique):
    rng, q1, q2 = _seeded_pair(seed, dim)
    normal = random_unit(rng, dim) if oblique else int(rng.integers(dim))
    fpa = rg.combine(rg.q_to_p(traceless(q1)), rg.q_to_p(traceless(q2)), normal)
    assert_allclose(rg.isotropic_fraction(fpa), 0.0, atol=1e-12)
    assert_allclose(np.einsum("...ijkk->...ij", fpa), 0.0, atol=1e-12)  # p_ijkk = 0
    pl = rg.combine(rg.q_to_p(with_identity_row(q1)), rg.q_to_p(with_identity_row(q2)), normal)
    assert_allclose(rg.isotropic_fraction(pl), 1.0, atol=1e-12)


# ------------------------------------------------------------------------ degenerate pairs
def test_d2_degenerate_block_limit():
    # q'_tt -> 0: the composite tends to the degenerate block's own constraint
    rng = np.random.default_rng(20)
    q1 = random_q(rng, 1, 2)[0, 0]
    q2 = random_q(rng, 1, 2)[0, 0]
    target = rg.projector(rg.q_to_p(np.array([[[q1[0, 0], q1[0, 1]], [q1[0, 1], 0.0]]])))
    dists = []
    for eps in [1e-1, 1e-3, 1e-6, 1e-9, 1e-12, 1e-15, 0.0]:
        a = np.array([[[q1[0, 0], q1[0, 1]], [q1[0, 1], eps]]])
        p = rg.combine(rg.q_to_p(a), rg.q_to_p(q2[None]), 0)
        dists.append(np.linalg.norm(rg.projector(p) - target))
    # converges linearly in eps, and is exact at eps = 0
    assert dists[-1] < 1e-15
    for eps, dist in zip([1e-1, 1e-3, 1e-6, 1e-9, 1e-12], dists, strict=False):
        assert dist < 10 * eps * (1 + abs(q1[0, 0]) + abs(q1[0, 1])) / abs(q2[1, 1])
    assert dists[0] > dists[2] > dists[4]


def _mp_composite_projector(rows1, rows2, tangential):
    """Q' + Q'_tt Q''_tt^{-1} Q'' in 50-digit arithmetic (Q''_tt well conditioned)."""
    mpmath.mp.dps = 50
    a = mpmath.matrix(rows1.tolist())
    b = mpmath.matrix(rows2.tolist())
    t = mpmath.matrix(tangential.tolist())
    comp = a + (a * t) * mpmath.inverse(b * t) * b
    gram = comp * comp.T
    proj = comp.T * mpmath.inverse(gram) * comp
    return np.array(proj.tolist(), dtype=float)


@pytest.mark.parametrize("normal", [0, 1, 2])
def test_d3_one_block_nearly_singular_keeps_accuracy(normal):
    rng = np.random.default_rng(30 + normal)
    tang = rg.tangential_basis(normal, 3)
    worst = 0.0
    for _ in range(20):
        rows1 = rng.normal(size=(3, 6))
        rows2 = rng.normal(size=(3, 6))
        # force the tangential block of block 1 to have smallest singular value 1e-14
        t1 = rows1 @ tang
        u, s, vt = np.linalg.svd(t1)
        s[-1] = 1e-14 * s[0]
        rows1 = rows1 + (u @ np.diag(s) @ vt - t1) @ tang.T
        assert np.linalg.svd(rows1 @ tang, compute_uv=False)[-1] < 1e-13
        exact = _mp_composite_projector(rows1, rows2, tang)
        got = rg.projector(rg.combine(rg.rows_to_p(rows1), rg.rows_to_p(rows2), normal))
        worst = max(worst, float(np.max(np.abs(got - exact))))
    assert worst < 1e-9


def test_d2_both_degenerate_has_two_constraints():
    # both q_tt = 0 (normal x, t = y): the jump is free and both equations survive
    q1 = np.array([[[1.0, 0.3], [0.3, 0.0]]])
    q2 = np.array([[[-0.4, 1.0], [1.0, 0.0]]])
    p1, p2 = rg.q_to_p(q1), rg.q_to_p(q2)
    with pytest.raises(rg.DegenerateJoinError, match="2 constraints"):
        rg.combine(p1, p2, 0)
    p, report = rg.combine(p1[None], p2[None], 0, degenerate="report")
    assert report.n_reference == 1
    assert list(report.rank_changed) == [0] and list(report.ranks) == [2]
    assert np.all(np.isnan(p[0]))
    expected = rep.projector_from_rows(rg.to_mandel(np.concatenate([q1, q2])))
    assert_allclose(report.projectors[0], expected, atol=1e-12)
    # and normal y is not degenerate for these blocks
    ok = rg.combine(p1, p2, 1)
    assert np.all(np.isfinite(ok))


def test_d3_both_degenerate_shared_kernel_has_four_constraints():
    rng = np.random.default_rng(40)
    normal = 2
    tang = rg.tangential_basis(normal, 3)
    kernel = random_unit(rng, 3)
    rows = []
    for _ in range(2):
        r = rng.normal(size=(3, 6))
        t = r @ tang
        t -= np.outer(t @ kernel, kernel)  # common null vector of both tangential blocks
        r = r + (t - r @ tang) @ tang.T
        rows.append(r)
    p1, p2 = rg.rows_to_p(rows[0]), rg.rows_to_p(rows[1])
    p, report = rg.combine(p1[None], p2[None], normal, degenerate="report")
    assert list(report.ranks) == [4]
    assert_allclose(report.projectors[0], _left_null_route(rows[0], rows[1], tang), atol=1e-10)
    with pytest.raises(rg.DegenerateJoinError):
        rg.combine_reference(p1, p2, normal)


def test_d3_both_degenerate_distinct_kernels_handled_by_first_principles():
    rng = np.random.default_rng(41)
    normal = 0
    tang = rg.tangential_basis(normal, 3)
    rows = []
    for _ in range(2):
        r = rng.normal(size=(3, 6))
        t = r @ tang
        k = random_unit(rng, 3)
        t -= np.outer(t @ k, k)
        rows.append(r + (t - r @ tang) @ tang.T)
    p, report = rg.combine(
        rg.rows_to_p(rows[0])[None], rg.rows_to_p(rows[1])[None], normal, degenerate="report"
    )
    assert report.n_reference == 1 and report.rank_changed.size == 0
    assert_allclose(rg.projector(p)[0], _left_null_route(rows[0], rows[1], tang), atol=1e-10)


# ------------------------------------------------------------------------ bad input
def test_bad_inputs():
    rng = np.random.default_rng(50)
    p2d = random_p(rng, 3, 2)
    p3d = random_p(rng, 3, 3)
    with pytest.raises(ValueError, match="p2: dimension"):
        rg.combine(p2d, p3d, 0)
    with pytest.raises(ValueError, match="normal: axis index must be in 0..1"):
        rg.combine(p2d, p2d, 2)
    with pytest.raises(ValueError, match="normal: vector must have unit norm"):
        rg.combine(p3d, p3d, [1.0, 1.0, 0.0])
    with pytest.raises(ValueError, match="normal: expected"):
        rg.combine(p3d, p3d, [1.0, 0.0])
    with pytest.raises(ValueError, match="normal: expected"):
        rg.combine(p3d, p3d, True)
    with pytest.raises(ValueError, match="normal: expected"):
        rg.combine(p3d, p3d, [np.nan, 0, 1])
    with pytest.raises(ValueError, match="p2: batch shape"):
        rg.combine(p2d, random_p(rng, 4, 2), 0)
    with pytest.raises(ValueError, match="p1: expected shape"):
        rg.combine(np.zeros((3, 2, 2)), p2d, 0)
    bad = p2d.copy()
    bad[1, 0, 1, 0, 0] = np.inf
    with pytest.raises(ValueError, match="p1: contains non-finite"):
        rg.combine(bad, p2d, 0)
    with pytest.raises(ValueError, match="p2: contains an all-zero"):
        rg.combine(p2d, np.zeros_like(p2d), 0)
    with pytest.raises(ValueError, match="degenerate"):
        rg.combine(p2d, p2d, 0, degenerate="ignore")


def test_never_nan_on_random_input():
    rng = np.random.default_rng(60)
    for dim in (2, 3):
        p = rg.combine(random_p(rng, 5000, dim), random_p(rng, 5000, dim), 0)
        assert np.all(np.isfinite(p))


def test_reference_rank_tolerance_is_documented_constant():
    assert bm.REFERENCE_RANK_TOL < bm.DEGENERATE_TOL


def _awkward_blocks_d3(g: np.random.Generator, n: int) -> np.ndarray:
    """Raw d = 3 blocks with every kind of trouble a kernel meets: scales over many decades,
    zero blocks, dependent and nearly dependent rows, NaN, inf, negative zeros."""
    rows = g.normal(size=(n, 3, 6)) * np.exp(g.normal(size=(n, 1, 1)) * 3)
    u = g.random(n)
    rows[u < 0.02] = 0.0
    dep = (u > 0.02) & (u < 0.04)
    rows[dep, 2] = rows[dep, 1]
    near = (u > 0.04) & (u < 0.05)
    rows[near, 1] = rows[near, 0] * 1e-9 + rows[near, 1] * 1e-12
    rows[(u > 0.05) & (u < 0.06), 0, 0] = np.nan
    rows[(u > 0.06) & (u < 0.07), 1, 3] = np.inf
    rows[(u > 0.07) & (u < 0.08), 0] = -0.0
    close = (u > 0.08) & (u < 0.12)
    rows[close, 1] = rows[close, 0] * 0.7 + rows[close, 1] * 0.01
    return rows


@pytest.mark.parametrize("n", [1, 5, 33, 1077, 20000])
def test_tiled_pair_join_equals_the_per_pair_join_d3(n):
    """``combine``'s d = 3 kernel (tiles of 32 pairs as structure of arrays) gives the rows and
    statuses of the per-pair kernel bit for bit, on raw blocks with zeros, NaN, inf and
    dependent rows and on canonical blocks with singular tangential parts."""
    from rgflow.kernels import join as kjoin
    from rgflow.kernels import tiles as ktiles

    g = np.random.default_rng(n)
    oblique = np.array([0.3, -0.5, 0.81]) / np.linalg.norm([0.3, -0.5, 0.81])
    raw = (_awkward_blocks_d3(g, n), _awkward_blocks_d3(g, n))
    canon = rep.canonical_rows(g.normal(size=(2 * n, 3, 6)))
    singular = canon.copy()
    singular[::2, :, 0:3] *= 1e-14  # |det Q_tt| far below DEGENERATE_TOL for normal x
    pairs = {"raw": raw, "singular": (singular[:n], rep.canonical_rows(singular[n:]))}
    seen = set()
    for normal in (0, 2, oblique):
        tangential = bm.tangential_basis(normal, 3)
        for a, b in pairs.values():
            a, b = np.ascontiguousarray(a), np.ascontiguousarray(b)
            out = [np.full_like(a, 7.0), np.full_like(a, 7.0)]
            status = [np.empty(n, np.int8), np.empty(n, np.int8)]
            args = (tangential, bm.DEGENERATE_TOL, rep.RANK_TOL)
            kjoin.join_batch_d3(a, b, args[0], out[0], status[0], *args[1:])
            ktiles.join_pairs_d3(a, b, args[0], out[1], status[1], *args[1:])
            np.testing.assert_array_equal(status[1], status[0])
            np.testing.assert_array_equal(out[1].view(np.int64), out[0].view(np.int64))
            seen.update(status[0].tolist())
    if n >= 1077:  # every status is exercised
        assert seen == {kjoin.STATUS_OK, kjoin.STATUS_BOTH_DEGENERATE, kjoin.STATUS_RANK_LOST}
