"""The compiled first-principles join (``blockmap.first_principles_rows``) against the numpy SVD
reference (``blockmap.reference_projectors``) and a 40-digit computation, on thousands of
doubly degenerate pairs of every kind.

Tolerance: both routes solve a problem whose answer moves by about ``eps / sigma_min(K)`` for
rounding-level changes of the input, ``K = (-Q'_tt; Q''_tt)`` (the pairs here have
``sigma_min(K)`` from 1e-9 to 1), so the projector distance between them is bounded by
``1e-12 / sigma_min(K)`` (observed: <= 1e-13 / sigma_min(K)); against the 40-digit answer
the compiled route stays within ``1e-13 + 1e-15 / sigma_min(K)`` (the numpy SVD reference itself
is off by up to 2e-10 on pool pairs near the lab-aligned FPA attractor).  Ranks agree wherever
``sigma_min(K) > 1e-9`` and for identical blocks; below, the composite is fixed only to
``eps / sigma_min(K)`` by the input and the two routes apply the same relative rank tolerance
(1e-10) to different matrices, so they may disagree on the rank (a few per cent of these
pairs, which occur in a pool with probability of order 1e-10 per pair).
"""

from __future__ import annotations

import mpmath as mp
import numba
import numpy as np
import pytest

from rgflow import blockmap as bm
from rgflow import representation as rep

NORMALS = {
    2: (0, 1, np.array([1.0, 2.0]) / np.sqrt(5.0)),
    3: (0, 2, np.array([1.0, 2.0, 2.0]) / 3.0),
}


def _with_tangential(rng, q, normal, dim, a_new):
    """Rows ``q`` changed so that their tangential matrix is ``a_new``; canonical gauge."""
    t = bm.tangential_basis(normal, dim)
    return rep.canonical_rows(q + (a_new - q @ t) @ t.T)


def mixed_pairs(rng, k, dim, normal):
    """``k`` doubly degenerate pairs: independent near-singular blocks, blocks sharing a
    near-null vector (as near a lab-aligned attractor), exactly shared null vectors (rank
    change in d = 3), identical blocks."""
    c, m = rep.n_constraints(dim), rep.n_components(dim)
    t = bm.tangential_basis(normal, dim)
    q1 = rng.standard_normal((k, c, m))
    q2 = rng.standard_normal((k, c, m))
    a1, a2 = q1 @ t, q2 @ t
    u1, s1, v1 = np.linalg.svd(a1)
    u2, s2, v2 = np.linalg.svd(a2)
    kind = np.arange(k) % 4
    s1[:, -1] = 10.0 ** rng.uniform(-15, -6.5, k)
    s2[:, -1] = 10.0 ** rng.uniform(-15, -6.5, k)
    if dim == 3:
        shared = kind >= 1  # the second block's null vector near (or at) the first one's
        tilt = np.where(kind == 1, 10.0 ** rng.uniform(-9, -1, k), 0.0)
        z = v1[:, -1, :] + tilt[:, None] * rng.standard_normal((k, c))
        z /= np.linalg.norm(z, axis=1, keepdims=True)
        basis = np.linalg.qr(np.concatenate([z[:, :, None], rng.standard_normal((k, c, 2))], 2))[0]
        v2[shared] = np.swapaxes(basis[shared][:, :, ::-1], 1, 2)
        s2[kind == 2, -1] = 0.0
        s1[kind == 2, -1] = 0.0
    b1 = u1 @ (s1[..., None] * v1)
    b2 = u2 @ (s2[..., None] * v2)
    r1 = _with_tangential(rng, q1, normal, dim, b1)
    r2 = _with_tangential(rng, q2, normal, dim, b2)
    r2[kind == 3] = r1[kind == 3]
    return r1, r2


def sigma_min_k(r1, r2, normal, dim):
    t = bm.tangential_basis(normal, dim)
    k = np.concatenate([-(r1 @ t), r2 @ t], axis=1)
    return np.linalg.svd(k, compute_uv=False)[:, -1]


@pytest.mark.parametrize("dim", [2, 3])
def test_compiled_join_matches_reference_on_mixed_degenerate_pairs(dim):
    rng = np.random.default_rng(17 + dim)
    c = rep.n_constraints(dim)
    for normal in NORMALS[dim]:
        r1, r2 = mixed_pairs(rng, 3000, dim, normal)
        rows, ranks, proj = bm.first_principles_rows(r1, r2, normal, dim)
        pref, rref = bm.reference_projectors(r1, r2, bm.normal_vector(normal, dim))
        sk = sigma_min_k(r1, r2, normal, dim)
        identical = np.all(r1 == r2, axis=(1, 2))
        clear = (sk > 1e-9) | identical  # away from the rank tolerance, or exactly one block
        assert np.array_equal(ranks[clear], rref[clear])
        assert np.mean(ranks == rref) > 0.9
        same = ranks == rref
        dist = np.linalg.norm(proj - pref, axis=(1, 2))
        assert np.all(dist[same] <= np.maximum(1e-12 / np.maximum(sk[same], 1e-300), 1e-12))
        # canonical rows of the block constraints span the projector's range
        good = ranks == c
        assert good.sum() > 1000
        assert np.allclose(rep.projector_from_rows(rows[good]), proj[good], atol=1e-13)
        assert np.allclose(rep.canonical_rows(rows[good]), rows[good], atol=1e-14)
        assert np.all(rows[~good] == 0.0)
        if dim == 3:
            assert np.any(ranks > c)  # exactly shared null vectors: rank-changing composites


def _truth_projector(q1, q2, normal, dim):
    """Composite projector in 40-digit arithmetic (span of G^T over the left null space of K)."""
    with mp.workdps(40):
        c, m = rep.n_constraints(dim), rep.n_components(dim)
        t = mp.matrix(bm.tangential_basis(normal, dim).tolist())
        a, b = mp.matrix(q1.tolist()), mp.matrix(q2.tolist())
        at, bt = a * t, b * t
        k = mp.matrix(2 * c, c)
        g = mp.matrix(2 * c, m)
        for r in range(c):
            for j in range(c):
                k[r, j], k[c + r, j] = -at[r, j], bt[r, j]
            for j in range(m):
                g[r, j], g[c + r, j] = a[r, j], b[r, j]
        u, _, _ = mp.svd_r(k, full_matrices=True)
        basis, _ = mp.qr(g.T * u[:, c:])
        basis = basis[:, :c]
        return np.array((basis * basis.T).tolist(), dtype=float)


@pytest.mark.parametrize("dim", [2, 3])
def test_compiled_join_against_40_digit_answer(dim):
    rng = np.random.default_rng(5)
    normal = NORMALS[dim][-1]
    r1, r2 = mixed_pairs(rng, 64, dim, normal)
    _, ranks, proj = bm.first_principles_rows(r1, r2, normal, dim)
    sk = sigma_min_k(r1, r2, normal, dim)
    c = rep.n_constraints(dim)
    checked = 0
    for i in np.flatnonzero((ranks == c) & (sk > 1e-8))[:24]:
        truth = _truth_projector(r1[i], r2[i], normal, dim)
        assert np.linalg.norm(proj[i] - truth) <= 1e-13 + 1e-15 / sk[i]
        checked += 1
    assert checked >= 10


def test_compiled_join_bit_identical_for_any_thread_count():
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs at least 2 numba threads")
    rng = np.random.default_rng(3)
    r1, r2 = mixed_pairs(rng, 2000, 3, 1)
    results = []
    try:
        for threads in (1, 2):
            numba.set_num_threads(threads)
            results.append(bm.first_principles_rows(r1, r2, 1, 3))
    finally:
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    for a, b in zip(*results, strict=True):
        assert np.array_equal(a, b)


def test_combine_uses_compiled_route_for_degenerate_pairs():
    """``combine_rows`` on doubly degenerate pairs: the compiled route's rows, and the
    rank-changing pairs reported with their projectors."""
    rng = np.random.default_rng(9)
    r1, r2 = mixed_pairs(rng, 400, 3, 0)
    t = bm.tangential_basis(0, 3)
    both = (np.abs(np.linalg.det(r1 @ t)) < bm.DEGENERATE_TOL) & (
        np.abs(np.linalg.det(r2 @ t)) < bm.DEGENERATE_TOL
    )
    r1, r2 = r1[both], r2[both]
    assert r1.shape[0] > 300
    out, report = bm.combine_rows(r1, r2, 0, 3)
    rows, ranks, proj = bm.first_principles_rows(r1, r2, 0, 3)
    assert report.n_reference == r1.shape[0]
    assert np.array_equal(report.rank_changed, np.flatnonzero(ranks != 3))
    good = ranks == 3
    assert np.array_equal(out[good], rows[good])
    assert np.all(np.isnan(out[~good]))
    assert np.array_equal(report.projectors, proj[~good])
