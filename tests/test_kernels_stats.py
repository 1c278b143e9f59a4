"""Order statistics and the counter-based random streams."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_array_equal
from scipy import stats

from rgflow.kernels import pool as kpool
from rgflow.kernels import rng
from rgflow.kernels.quantiles import quantiles
from rgflow.kernels.references import column_medians

PROBS = np.array([0.0, 0.01, 0.1, 0.25, 0.5, 0.75, 0.9, 0.99, 1.0])


def _nearest_rank(x, probs):
    s = np.sort(x)
    k = np.floor(probs * (len(x) - 1) + 0.5).astype(int)
    return s[k]


@pytest.mark.parametrize("n", [1, 2, 7, 1000, 200_003])
def test_quantiles_match_sorting(n):
    g = np.random.default_rng(n)
    data = np.stack(
        [
            np.abs(g.standard_cauchy(n)),  # heavy tail
            np.abs(g.normal(size=n)) * 1e-200,  # tiny values
            np.where(g.random(n) < 0.5, 0.0, g.random(n)),  # many exact zeros
            np.round(g.random(n) * 3),  # heavy ties
            np.where(g.random(n) < 0.02, np.inf, g.random(n) * 1e300),  # inf and huge
        ]
    )
    got = quantiles(data, PROBS)
    for row, values in zip(got, data, strict=True):
        assert_array_equal(row, _nearest_rank(values, PROBS))


def test_quantiles_do_not_depend_on_work_split():
    g = np.random.default_rng(3)
    data = np.abs(g.standard_cauchy((2, 100_000)))
    ref = quantiles(data, PROBS, n_chunks=1)
    for chunks in (2, 3, 17, 64):
        assert_array_equal(quantiles(data, PROBS, n_chunks=chunks), ref)


@pytest.mark.parametrize("n", [1, 2, 3, 63, 64, 65, 4096, 4097])
def test_reference_medians_match_numpy(n):
    """The bucket-select medians equal ``np.median`` exactly (mean of the two middle values for
    even n), on columns that defeat a naive digit split: signs, tiny and concentrated values,
    ties, signed zeros."""
    g = np.random.default_rng(n)
    x = np.stack(
        [
            g.standard_cauchy(n),
            g.normal(size=n) * 1e-300,
            1e-3 + 1e-12 * g.normal(size=n),  # every member in one exponent digit
            np.round(g.normal(size=n)),
            np.where(g.random(n) < 0.5, -0.0, 0.0),
            -np.abs(g.normal(size=n)),
            np.full(n, 7.5),
        ],
        axis=1,
    )
    assert_array_equal(column_medians(x), np.median(x, axis=0))


def _median_by_order_keys(col: np.ndarray) -> float:
    """Median in the IEEE total order (``-0.0`` below ``+0.0``) by a numpy sort of the order
    keys: an independent route that fixes the sign of a zero median."""
    bits = col.view(np.int64)
    keys = np.sort(np.where(bits >= 0, bits, bits ^ np.int64(0x7FFFFFFFFFFFFFFF)))
    back = np.where(keys >= 0, keys, keys ^ np.int64(0x7FFFFFFFFFFFFFFF)).view(np.float64)
    lo, hi = (col.size - 1) // 2, col.size // 2
    return back[lo] if keys[lo] == keys[hi] else (back[lo] + back[hi]) / 2.0


@pytest.mark.parametrize("n", [2, 65, 4096, 4097])
def test_reference_medians_fix_the_sign_of_zero(n):
    """Bit patterns, not just values: atoms of signed zeros beside other values, and spans the
    buckets cannot resolve (1e-310 apart, 1e300 apart), give the order-key median."""
    g = np.random.default_rng(100 + n)
    x = np.stack(
        [
            np.where(g.random(n) < 0.5, -0.0, 0.0),
            np.where(g.random(n) < 0.45, -0.0, np.where(g.random(n) < 0.5, 0.0, 1.0)),
            np.where(g.random(n) < 0.5, -1e-310, 1e-310) * g.random(n),
            np.where(g.random(n) < 0.5, -1e300, 1e300) * g.random(n),
            np.round(g.normal(size=n)) * 0.0 - np.round(g.normal(size=n)) * 0.0,
        ],
        axis=1,
    )
    got = column_medians(x)
    want = np.array([_median_by_order_keys(np.ascontiguousarray(x[:, j])) for j in range(5)])
    assert_array_equal(got.view(np.int64), want.view(np.int64))


def test_reference_medians_leave_out_non_finite_entries():
    g = np.random.default_rng(5)
    x = g.normal(size=(1000, 2))
    x[g.random(1000) < 0.3, 0] = np.inf  # singular charts
    x[:, 1] = np.inf
    got = column_medians(x)
    assert got[0] == np.median(x[np.isfinite(x[:, 0]), 0])
    assert got[1] == 0.0  # no finite entry: the documented 0


def test_quantiles_bad_input():
    with pytest.raises(ValueError, match="non-negative"):
        quantiles(np.array([[1.0, -1.0]]), PROBS)
    with pytest.raises(ValueError, match="ascending"):
        quantiles(np.array([[1.0, 2.0]]), np.array([0.5, 0.1]))


def test_streams_are_uniform_and_a_function_of_the_counter_only():
    u = rng.uniforms(7, rng.PURPOSE_PAIRS, 3, 200_000, 0)
    assert stats.kstest(u, "uniform").pvalue > 1e-4
    assert_array_equal(u, rng.uniforms(7, rng.PURPOSE_PAIRS, 3, 200_000, 0))
    # different seed / generation / stream / purpose give different streams
    for other in (
        rng.uniforms(8, rng.PURPOSE_PAIRS, 3, 1000, 0),
        rng.uniforms(7, rng.PURPOSE_PAIRS, 4, 1000, 0),
        rng.uniforms(7, rng.PURPOSE_PAIRS, 3, 1000, 1),
        rng.uniforms(7, rng.PURPOSE_ENSEMBLE, 3, 1000, 0),
    ):
        assert abs(np.corrcoef(u[:1000], other)[0, 1]) < 5 / np.sqrt(1000)
        assert not np.array_equal(u[:1000], other)


def test_normals_are_standard_normal():
    z = rng.normals(11, rng.PURPOSE_ENSEMBLE, 0, 100_000, 2)
    assert stats.kstest(z[:, 0], "norm").pvalue > 1e-4
    assert stats.kstest(z[:, 1], "norm").pvalue > 1e-4
    assert abs(np.corrcoef(z[:, 0], z[:, 1])[0, 1]) < 5 / np.sqrt(100_000)


def test_pair_indices_are_independent():
    """Chi-square tests: the two parents of a member, and parents of neighbouring members and
    of successive generations, are independent and uniform."""
    n = 1 << 20
    bins = 16
    key = rng.generation_key(5, rng.PURPOSE_PAIRS, 1)
    idx = kpool.parent_indices(n, key, 0, n)
    key2 = rng.generation_key(5, rng.PURPOSE_PAIRS, 2)
    idx2 = kpool.parent_indices(n, key2, 0, n)

    def chi2_pvalue(a, b):
        table = np.zeros((bins, bins))
        np.add.at(table, (a * bins // n, b * bins // n), 1)
        return stats.chi2_contingency(table)[1], stats.chisquare(table.ravel())[1]

    pairs = [
        (idx[:, 0], idx[:, 1]),  # two parents of the same member
        (idx[:-1, 0], idx[1:, 0]),  # neighbouring members
        (idx[:, 0], idx2[:, 0]),  # successive generations, same member
    ]
    for a, b in pairs:
        p_indep, p_uniform = chi2_pvalue(a, b)
        assert p_indep > 1e-4 and p_uniform > 1e-4
    # self-pairs occur at the rate 1/N expected with replacement
    assert np.count_nonzero(idx[:, 0] == idx[:, 1]) < 10


def _nasty_rows(g, n):
    return np.stack(
        [
            np.abs(g.standard_cauchy(n)),  # heavy tail
            np.abs(g.normal(size=n)) * 1e-200,  # tiny values
            np.where(g.random(n) < 0.5, 0.0, g.random(n)),  # many exact zeros
            np.round(g.random(n) * 3),  # heavy ties
            np.where(g.random(n) < 0.02, np.inf, g.random(n) * 1e300),  # inf and huge
            np.full(n, 0.25),  # one value: a window of zero span
            1.0 + g.random(n) * 1e-12,  # concentrated: bins of a few ulps
        ]
    )


@pytest.mark.parametrize("n", [5000, 100_003])
def test_fitted_window_selects_exact_order_statistics(n):
    """The statistics' collection plan (a window fitted to a stride sample's brackets,
    ``kernels.statistics.plan_bins``) gives the sorted order statistics; the sample predicts every
    requested rank (no second pass) and the fitted windows collect few members."""
    from rgflow.kernels import statistics as kst
    from rgflow.pool import statistics as st

    g = np.random.default_rng(n)
    keys = np.ascontiguousarray(_nasty_rows(g, n)).view(np.int64)
    k = np.floor(PROBS * (n - 1) + 0.5).astype(np.int64)
    ranks = np.repeat(k[None, :], keys.shape[0], axis=0)
    sample = np.ascontiguousarray(keys[:, :: max(1, n // 4000)])  # n = 5000: all members
    binning, flags = st._flags_from_sample(sample, ranks, n)
    chunks = 3
    hist = np.empty((chunks, keys.shape[0], kst.WINDOW_BINS), dtype=np.int32)
    cand = np.empty((keys.shape[0], n + chunks), dtype=np.int64)
    pos = np.empty((chunks, keys.shape[0]), dtype=np.int64)
    kst.value_pass(keys, binning, flags, hist, cand, pos)
    total, target_bin, target_off, complete = kst.plan_targets(hist, flags, ranks)
    assert complete
    # fitted windows collect little more than the brackets: 29 % of the members for 4000
    # sampled members at 4 standard errors (a 16-bins-per-octave window would collect every
    # member of the concentrated row); with the whole population as the sample, only the
    # target bins
    collected = pos.sum(axis=0) / n
    bound = 0.35 if sample.shape[1] < n else 0.05
    assert collected[0] < bound and collected[6] < bound, collected
    got = kst.select_ranks(
        hist, cand, pos, kst.chunk_bases(n, chunks), binning, total, target_bin, target_off
    )
    assert_array_equal(got, np.sort(keys, axis=1)[:, k])


def test_reference_columns_d3_are_those_of_the_per_member_chart_solve():
    """The tile-wise reference columns (projector upper triangle, chart coordinates of both
    charts) are bit-identical to the per-member route (``_projector_row``, ``chart_d3``),
    singular charts (inf) included, for axis-aligned and oblique normals."""
    import math

    import numba

    from rgflow import representation as rep
    from rgflow.kernels import observables as obs
    from rgflow.pool import statistics as st

    @numba.njit
    def per_member(rows, upper_k, upper_l, tangentials, complements):
        n, k = rows.shape[0], upper_k.shape[0]
        out = np.empty((n, k + 18))
        scratch = np.empty((3, 3, 3))
        x = np.empty((3, 3))
        for i in range(n):
            obs._projector_row(rows, i, upper_k, upper_l, out, 0)
            for h in range(2):
                regular = obs.chart_d3(rows, i, tangentials[h], complements[h], x, scratch)
                for a in range(3):
                    for b in range(3):
                        out[i, k + 9 * h + 3 * a + b] = x[a, b] if regular else math.inf
        return out

    g = np.random.default_rng(11)
    rows = rep.canonical_rows(g.normal(size=(1500, 3, 6)))
    rows[7] = np.eye(6)[:3]  # normal stresses only: Q T singular in every axis chart
    upper = st._upper_triangle(6)
    for normals in ((0, 1), (1, 2), (2, 0), (np.array([0.6, 0.8, 0.0]), 1)):
        tangentials, complements = st.chart_bases(3, *normals)
        got = obs.reference_columns_d3(rows, *upper, tangentials, complements)
        want = per_member(rows, *upper, tangentials, complements)
        if np.ndim(normals[0]) == 0:
            assert np.isinf(got[7, 21:]).all()
        assert_array_equal(got.view(np.int64), want.view(np.int64))
