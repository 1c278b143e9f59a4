"""``combine`` on full ``p`` arrays takes one compiled pass (``kernels.combine_p``) when both are
float64 C-contiguous arrays of one shape: bit-identical to the separate route (checks, rows,
canonical gauge, join, full tensors), which still takes every other input and names errors."""

from __future__ import annotations

import numpy as np
import pytest

import rgflow as rg
from rgflow import blockmap as bm
from rgflow import representation as rep
from rgflow.errors import InputError
from tests.helpers import random_p


def _separate(p1, p2, normal, **kw):
    """The separate route: a non-contiguous copy of the input bypasses the fused pass."""
    a = np.repeat(np.asarray(p1), 2, axis=0)[::2]
    assert not a.flags.c_contiguous or a.shape[0] <= 1
    return rg.combine(a, p2, normal, **kw)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("normal", [0, 1, "oblique"])
def test_fused_combine_bit_identical_to_separate_route(dim, normal):
    rng = np.random.default_rng(dim)
    if normal == "oblique":
        normal = rng.normal(size=dim)
        normal /= np.linalg.norm(normal)
    p1, p2 = random_p(rng, 3000, dim), random_p(rng, 3000, dim)
    assert np.array_equal(rg.combine(p1, p2, normal), _separate(p1, p2, normal))
    batch1 = p1.reshape(30, 100, *p1.shape[1:])
    batch2 = p2.reshape(30, 100, *p2.shape[1:])
    fused = rg.combine(batch1, batch2, normal)
    assert fused.shape == batch1.shape
    assert np.array_equal(fused.reshape(p1.shape), rg.combine(p1, p2, normal))


def test_fused_combine_degenerate_pairs_as_separate_route():
    """Doubly degenerate pairs (both blocks with a singular tangential matrix) take the
    first-principles route in both."""
    rng = np.random.default_rng(4)
    p1, p2 = random_p(rng, 200, 3), random_p(rng, 200, 3)
    p1[:50] = rep.rows_to_p(rep.canonical_rows(_singular_tt(rng, 50)))
    p2[:50] = rep.rows_to_p(rep.canonical_rows(_singular_tt(rng, 50)))
    p2[50:60] = p1[50:60]  # identical blocks
    fused, report = rg.combine(p1, p2, 0, degenerate="report")
    separate, sep_report = _separate(p1, p2, 0, degenerate="report")
    assert report.n_reference == sep_report.n_reference >= 50
    assert np.array_equal(report.rank_changed, sep_report.rank_changed)
    assert np.array_equal(fused, separate, equal_nan=True)


def _singular_tt(rng, k):
    """``k`` d = 3 row blocks with no yy, zz, yz components (Q_tt = 0 for normal x)."""
    rows = np.zeros((k, 3, 6))
    rows[:, :, [0, 4, 5]] = rng.normal(size=(k, 3, 3))
    return rows


def test_fused_combine_errors_name_the_input():
    rng = np.random.default_rng(1)
    p1, p2 = random_p(rng, 10, 3), random_p(rng, 10, 3)
    bad = p2.copy()
    bad[3, 0, 1, 0, 1] += 1.0  # not antisymmetric any more
    with pytest.raises(InputError, match="p2: not antisymmetric"):
        rg.combine(p1, bad, 0)
    nan = p1.copy()
    nan[7] = np.nan
    with pytest.raises(InputError, match="p1: contains non-finite"):
        rg.combine(nan, p2, 0)
    dependent = rep.p_to_rows(p1)
    dependent[2, 1] = dependent[2, 0]
    with pytest.raises(InputError, match="p1: constraint at flat index 2"):
        rg.combine(rep.rows_to_p(dependent), p2, 0)


def test_combine_rows_is_the_rows_level_entry_point():
    rng = np.random.default_rng(2)
    p1, p2 = random_p(rng, 100, 3), random_p(rng, 100, 3)
    rows1 = rg.canonical_rows(rg.p_to_rows(p1))
    rows2 = rg.canonical_rows(rg.p_to_rows(p2))
    joined, report = rg.combine_rows(rows1, rows2, 0, 3)
    assert report.n_pairs == 100
    assert np.array_equal(rg.rows_to_p(joined), rg.combine(p1, p2, 0))
    assert np.array_equal(joined, bm.combine_rows(rows1, rows2, 0, 3)[0])


@pytest.mark.parametrize("dim", [2, 3])
def test_fused_kernel_codes_are_those_of_check_p(dim):
    """The fused pass detects exactly the members that ``convert.check_p`` flags, with the
    same code (first p1's, then p2's), however a member is broken."""
    from rgflow.kernels import combine_p, convert

    rng = np.random.default_rng(7 + dim)
    n = 400
    p1, p2 = random_p(rng, n, dim), random_p(rng, n, dim)
    flat1 = p1.reshape(n, -1)
    flat2 = p2.reshape(n, -1)
    entries = dim**4
    for i in range(0, n, 3):
        target = flat1 if i % 2 else flat2
        e = int(rng.integers(entries))
        kind = i % 11
        if kind == 0:
            target[i, e] = np.nan
        elif kind == 1:
            target[i, e] = -np.inf
        elif kind == 2:
            target[i] = 0.0
        elif kind == 3:
            target[i, e] += 1e-3 * np.max(np.abs(target[i]))  # breaks a symmetry
        elif kind == 4:
            target[i, e] += 1e-11 * np.max(np.abs(target[i]))  # within the tolerance
        elif kind == 5:
            target[i] *= 1e300  # entries near overflow: sums overflow to inf
        elif kind == 6:
            target[i, :] = 0.0
            target[i, e] = 1.0  # one entry: not antisymmetric (or a diagonal one)
        elif kind == 7:
            target[i] *= 1e-310  # subnormal entries
    codes1 = np.empty(n, dtype=np.int8)
    codes2 = np.empty(n, dtype=np.int8)
    convert.check_p(p1.reshape((n,) + (dim,) * 4), rep.SYMMETRY_TOL, codes1)
    convert.check_p(p2.reshape((n,) + (dim,) * 4), rep.SYMMETRY_TOL, codes2)
    expected = np.where(codes1 != 0, codes1, codes2)
    tangential = bm.tangential_basis(0, dim)
    out = np.empty_like(flat1)
    codes = np.empty(n, dtype=np.int8)
    if dim == 2:
        combine_p.combine_p_d2(
            flat1, flat2, np.ascontiguousarray(tangential[:, 0]), bm.DEGENERATE_TOL,
            rep.SYMMETRY_TOL, out, codes,
        )  # fmt: skip
    else:
        combine_p.combine_p_d3(
            flat1, flat2, tangential, bm.DEGENERATE_TOL, rep.RANK_TOL, rep.SYMMETRY_TOL, out,
            codes,
        )  # fmt: skip
    checked = codes < combine_p.CODE_RANK
    assert np.array_equal(np.where(checked, codes, 0), expected)
    assert np.all(expected[~checked] == 0)
    assert len(set(expected.tolist())) >= 4


@pytest.mark.parametrize("dim", [2, 3])
def test_fused_combine_independent_of_thread_count(dim):
    numba = pytest.importorskip("numba")
    rng = np.random.default_rng(11 + dim)
    p1, p2 = random_p(rng, 5000, dim), random_p(rng, 5000, dim)
    threads = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        single = rg.combine(p1, p2, 0)
    finally:
        numba.set_num_threads(threads)
    assert np.array_equal(single, rg.combine(p1, p2, 0))
