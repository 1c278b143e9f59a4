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
