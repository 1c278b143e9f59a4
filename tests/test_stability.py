"""Growth rates of kicked ensembles against exact values: the chart-mean contraction of the width
(ln(1/sqrt 2) per join), conservation of a mean offset along the FPA set, the exact
second-order drift of the mean (symbolic.drift), and the verdict rules (horizon, linearity)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp

from rgflow import verdicts as vd
from rgflow.errors import InputError
from rgflow.stability import (
    chart_moments,
    fresh_parent_rate,
    growth_rates,
    law_rates,
    replica_seed,
    tree_law_rates,
    tree_rates,
)
from rgflow.stability.growth import linear_verdict
from symbolic.drift import drift_hessians
from symbolic.stability import fpa_chart_d2, pressureless_chart_d2

WIDTH_RATE = math.log(1.0 / math.sqrt(2.0))
S2 = 1.0 / math.sqrt(2.0)


@pytest.mark.parametrize("ensemble", ["near_fpa", "near_pressureless"])
def test_width_of_a_narrow_d2_cloud_shrinks_by_one_over_sqrt2_per_join(ensemble):
    ds = growth_rates(2, ensemble, "alternating", [1e-3], n=4096, generations=16, replicas=4,
                      seed=11, observable="width")
    rate, se = float(ds.rate[0]), float(ds.rate_error[0])
    # sharp enough to tell ln(1/sqrt 2) = -0.347 from e.g. a per-cycle contraction (-0.173)
    assert se < 0.005
    assert abs(rate - WIDTH_RATE) < 4 * se + 1e-4
    # a narrow cloud's width at N = 4096 departs from the exact (tree) law at g = 17 (the
    # calibration's bootstrap interval: 17 - past 24): trusted to within two generations of it
    assert int(ds.horizon[0]) >= 14


def test_mean_offset_along_the_fpa_set_is_conserved():
    # a mean rotation of the principal axes (along FPA) with a narrow cloud around it
    ds = growth_rates(2, "near_fpa", "alternating", [1e-2], n=4096, generations=16,
                      replicas=4, seed=5, observable="offset", eps=1e-3)
    rate, se = float(ds.rate[0]), float(ds.rate_error[0])
    assert se < 1e-3
    assert abs(rate) < 4 * se + 1e-5
    # the observable is the offset itself: axes rotated by 0.01 turn the deviator by 0.02, a
    # projector distance sqrt(2) sin(0.02) at generation 0
    assert math.exp(float(ds.log_observable[0, 0])) == pytest.approx(
        math.sqrt(2) * math.sin(0.02), rel=0.05)


def test_linear_regime_check_fails_when_kicks_are_too_large():
    # eps = 1 is a broad cloud: its width does not contract (Cauchy-like fixed laws)
    ds = growth_rates(2, "near_fpa", "alternating", [1e-4, 1e-2, 1.0], n=4096,
                      generations=12, replicas=3, seed=2, observable="width")
    assert not bool(ds.linear)
    assert list(ds.agrees_with_smallest_kick.values) == [True, True, False]
    small = growth_rates(2, "near_fpa", "alternating", [1e-6, 1e-4, 1e-3], n=4096,
                         generations=12, replicas=3, seed=2, observable="width")
    assert bool(small.linear)


def test_linear_verdict_needs_three_decades_and_agreement():
    kicks = np.array([1e-3, 1e-2])
    rates = np.array([-0.35, -0.35])
    errors = np.array([0.01, 0.01])
    assert linear_verdict(kicks, rates, errors)[0] is False  # one decade only
    kicks = np.array([1e-6, 1e-3])
    assert linear_verdict(kicks, rates, errors)[0] is True
    assert linear_verdict(kicks, np.array([-0.35, -0.25]), errors)[0] is False


def test_heavy_tailed_law_is_cut_by_the_measured_check_and_past_it_is_pool_limited():
    # the d = 2 Cauchy axis law (fpa_random_axes): its pools collapse, and the replicas'
    # disagreement (rgflow.trust.AGREEMENT_RULE) ends the horizon, whatever N vs N/4 of the
    # median says (the calibration against the tree: departure at g ~ 4 - 8 at N = 4096)
    ds = growth_rates(2, "fpa_random_axes", "alternating", [1e-6], n=4096, generations=14,
                      replicas=3, seed=3, observable="distance")
    assert str(ds.horizon_limited_by[0].values) == "agreement"
    assert int(ds.horizon[0]) <= 8
    assert int(ds.horizon_distance[0]) == 14
    assert int(ds.window_stop[0]) <= int(ds.horizon[0])
    assert bool(ds.window_trusted[0])
    past = growth_rates(2, "fpa_random_axes", "alternating", [1e-6], n=4096, generations=14,
                        replicas=3, seed=3, observable="distance", cut_at_horizon=False)
    assert int(past.window_stop[0]) == 14
    assert not bool(past.window_trusted[0])
    assert vd.rate_verdict(float(past.rate[0]), float(past.rate_error[0]),
                           bool(past.window_trusted[0])) == "pool-limited"


def test_tree_route_width_of_a_narrow_cloud_is_exactly_one_over_sqrt2_per_join():
    # no resampling: generation g is the average of 2^g independent draws, so the distance
    # to the set falls as 2^(-g/2) at every g (the pool plateaus at eps / sqrt N instead)
    ds = tree_rates(2, "near_fpa", "alternating", 1e-4, generations=12, members=128,
                    replicas=4, seed=1, window=(1, 12))
    rate, se = float(ds.rate), float(ds.rate_error)
    assert se < 0.01
    assert abs(rate - WIDTH_RATE) < 4 * se + 1e-3
    assert list(ds.members.values[[0, -1]]) == [128 * 2**12, 128]
    assert int(ds.dropped.sum()) == 0
    again = tree_rates(2, "near_fpa", "alternating", 1e-4, generations=12, members=128,
                       replicas=4, seed=1, window=(1, 12))
    np.testing.assert_array_equal(ds.log_observable.values, again.log_observable.values)


def test_tree_route_holds_the_exact_cauchy_axis_law_and_contracts_a_narrow_cloud():
    law = tree_law_rates(2, "fpa_random_axes", "alternating", generations=12, members=1024,
                         replicas=6, seed=2)
    spread = law.sel(observable="pair_distance")
    # an exact fixed law: its width (pair distance) neither grows nor shrinks, and the rate is held
    # within the law verdict's resolution (|r| + t se <= 0.01)
    assert abs(float(spread.rate)) < 5 * float(spread.rate_error) + 2e-3
    assert vd.law_verdict(float(spread.rate), float(spread.rate_error),
                          float(law.final.sel(observable="distance_median")),
                          replicas=6) == "fixed law"
    narrow = tree_law_rates(2, "near_pressureless", "alternating", generations=10,
                            members=128, replicas=4, seed=2, eps=1e-3)
    rate = narrow.sel(observable="pair_distance")
    assert abs(float(rate.rate) - WIDTH_RATE) < 4 * float(rate.rate_error) + 2e-3
    assert vd.law_verdict(float(rate.rate), float(rate.rate_error), 1.0,
                          replicas=4) == "flows to a point"


def test_law_rates_gaussian_law_is_fixed_narrow_cloud_flows_to_a_point():
    fixed = law_rates(2, "gaussian", "alternating", n=8192, generations=12, replicas=4,
                      seed=5)
    width = fixed.sel(observable="width")
    assert vd.rate_verdict(float(width.rate), float(width.rate_error), replicas=4) == "neutral"
    narrow = law_rates(2, "near_pressureless", "alternating", n=8192, generations=12,
                       replicas=4, seed=5, eps=1e-3)
    w = narrow.sel(observable="width")
    assert abs(float(w.rate) - WIDTH_RATE) < 4 * float(w.rate_error) + 2e-3
    assert vd.rate_verdict(float(w.rate), float(w.rate_error), replicas=4) == "stable"


def test_tree_route_refuses_bad_input():
    with pytest.raises(InputError, match="generations"):
        tree_rates(3, "near_fpa", "alternating", 1e-3, generations=41, members=64,
                   replicas=2, seed=0)
    with pytest.raises(InputError, match="members"):
        tree_rates(2, "near_fpa", "alternating", 1e-3, generations=4, members=8,
                   replicas=2, seed=0)
    with pytest.raises(InputError, match="kick"):
        tree_rates(2, "near_fpa", "alternating", -1.0, generations=4, members=64,
                   replicas=2, seed=0)


def test_seeds_are_deterministic_and_distinct():
    seeds = {replica_seed(9, k, r, s) for k in range(3) for r in range(4) for s in range(2)}
    assert len(seeds) == 24
    assert replica_seed(9, 1, 2, 0) == replica_seed(9, 1, 2, 0)
    a = growth_rates(2, "near_fpa", "alternating", [1e-3], n=64, generations=4, replicas=2,
                     seed=4, observable="width")
    b = growth_rates(2, "near_fpa", "alternating", [1e-3], n=64, generations=4, replicas=2,
                     seed=4, observable="width")
    np.testing.assert_array_equal(a.replica_rate.values, b.replica_rate.values)


def test_bad_input_names_the_argument():
    with pytest.raises(InputError, match="observable"):
        growth_rates(2, "near_fpa", "alternating", [1e-3], n=64, generations=4, replicas=2,
                     seed=0, observable="spread")
    with pytest.raises(InputError, match="kicks"):
        growth_rates(2, "near_fpa", "alternating", [0.0], n=64, generations=4, replicas=2,
                     seed=0)
    with pytest.raises(InputError, match="replicas"):
        growth_rates(2, "near_fpa", "alternating", [1e-3], n=64, generations=4, replicas=1,
                     seed=0)


def _accumulated_drift(chart, cov: np.ndarray) -> np.ndarray:
    """Exact second-order mean displacement over the infinite x, y, x, ... sequence.

    Per join ``m' = m + K_a : C`` and ``C' = C / 2`` (symbolic.stability), with ``K_a`` the
    exact Hessians of symbolic.drift; summed: ``4/3 (K_x : C0 + K_y : C0 / 2)``.
    """
    total = np.zeros(cov.shape[0])
    for k, normal in enumerate((0, 1)):
        hess = drift_hessians(chart, normal)
        total += np.array([float(np.sum(np.array(h, dtype=float) * cov)) for h in hess]) / 2**k
    return 4.0 / 3.0 * total


@pytest.mark.parametrize("case", ["fpa", "pressureless"])
def test_mean_drift_matches_the_exact_second_order_recursion(case):
    if case == "fpa":
        ensemble, chart = "near_fpa", fpa_chart_d2(sp.sqrt(2) / 2, 0)
        base, comp = np.array([[S2, -S2, 0.0]]), np.array([[1, 1, 0], [0, 0, math.sqrt(2)]])
    else:
        ensemble, chart = "near_pressureless", pressureless_chart_d2()
        base, comp = np.array([[1.0, 1.0, 0.0]]), np.array([[1, -1, 0], [0, 0, 1.0]])
    exact = np.array(chart.base, dtype=float)
    np.testing.assert_allclose(exact / np.linalg.norm(exact), base / np.linalg.norm(base),
                               atol=1e-15)
    eps, replicas = 0.08, 8
    shifts, preds = [], []
    for r in range(replicas):
        means, covs = chart_moments(2, ensemble, 16384, 20, seed=100 + r, base=base,
                                    complement=comp, eps=eps)
        shifts.append(means[-1] - means[0])
        preds.append(_accumulated_drift(chart, covs[0]))
        ratio = np.diag(covs[-1]) / np.diag(covs[0])  # C_n = C_0 / 2^n
        assert np.all((ratio > 2.0**-21) & (ratio < 2.0**-19))
    shifts, preds = np.array(shifts), np.array(preds)
    se = shifts.std(axis=0, ddof=1) / math.sqrt(replicas)
    pred = preds.mean(axis=0)
    # the first chart coordinate (isotropic part of FPA / normal-stress deviator of
    # pressureless) drifts by O(eps^2), many standard errors from zero: the test can fail
    assert abs(pred[0]) > 5 * se[0]
    # agreement within 4 SE plus the O(eps^3) remainder (eps relative: 8 %)
    assert np.all(np.abs(shifts.mean(axis=0) - pred) < 4 * se + 0.1 * np.abs(pred))


def test_fresh_parent_single_step_matches_the_pool_rate():
    # a centred narrow cloud: its distance to the pressureless point is its width, which one
    # join of fresh pairs contracts by 1/sqrt 2 (independent route: rg.combine on fresh pairs)
    fresh = fresh_parent_rate(2, "near_pressureless", "alternating", 1e-3, n=4096, normals=6,
                              seed=3, observable="distance")
    assert fresh["rate_error"] < 0.01
    assert abs(fresh["rate"] - WIDTH_RATE) < 4 * fresh["rate_error"] + 1e-3
    pool = growth_rates(2, "near_pressureless", "alternating", [1e-3], n=4096, generations=8,
                        replicas=3, seed=3, observable="distance")
    assert abs(float(pool.rate[0]) - fresh["rate"]) < 4 * math.hypot(
        float(pool.rate_error[0]), fresh["rate_error"]) + 1e-3
