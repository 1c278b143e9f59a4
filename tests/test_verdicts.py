"""The asymptotic verdict procedure (rgflow.verdicts) on series with known answers, and its
landmark distances against the representation's independent projector route."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from numpy.testing import assert_allclose

import rgflow as rg
from rgflow import verdicts as vd
from rgflow.ensembles import draw_ensemble

NOISE = 0.01  # per-generation noise of the synthetic log distances (replica to replica)


def series(curve, generations: int, replicas: int = 4, seed: int = 0, noise: float = NOISE):
    """``curve(g)`` plus independent Gaussian noise per replica and generation."""
    rng = np.random.default_rng(seed)
    g = np.arange(generations + 1, dtype=float)
    return curve(g)[None, :] + noise * rng.standard_normal((replicas, generations + 1))


@pytest.mark.parametrize(
    ("slope", "expected"),
    [(-0.05, "stable"), (0.05, "unstable"), (0.0, "neutral"), (-0.3, "stable")],
)
def test_constant_rates_give_their_class(slope, expected):
    logs = series(lambda g: -3.0 + slope * g, 60)
    quarter = series(lambda g: -3.0 + slope * g, 60, seed=1)
    v = vd.asymptotic_verdict(logs, quarter, cycle=2)
    assert v.asymptotic
    assert v.verdict == expected
    assert v.turnover == ""
    # the late slope estimates the true rate within several standard errors
    assert abs(v.late.mean - slope) < 5 * v.late.se + 1e-3


def _growth_then_decay(g):
    # rises 0.06/gen to a peak at g = 22, then decays 0.03/gen (the d = 3 FPA random-axes shape)
    return np.where(g < 22, -4.6 + 0.06 * g, -4.6 + 0.06 * 22 - 0.03 * (g - 22))


def test_growth_then_decay_is_a_turnover_not_instability():
    logs = series(_growth_then_decay, 120, noise=0.003)
    quarter = series(_growth_then_decay, 120, seed=5, noise=0.006)
    v = vd.asymptotic_verdict(logs, quarter, cycle=3)
    assert v.asymptotic
    assert v.verdict == "stable"
    assert v.turnover == "transient growth then decay"
    assert abs(v.turnover_generation - 22) <= 2
    assert v.early.rate_class == "leaving" and v.late.rate_class == "approaching"


def test_a_short_run_is_transient_whatever_its_slope():
    # the same process seen for 12 generations only: the early growth must not be a verdict
    logs = series(_growth_then_decay, 12, noise=0.003)
    v = vd.asymptotic_verdict(logs, series(_growth_then_decay, 12, seed=3), cycle=3)
    assert not v.asymptotic
    assert v.verdict == "transient"
    assert v.late.rate_class == "leaving"  # the window does see growth


def test_leaving_then_saturating_is_unstable():
    def curve(g):
        return np.minimum(-4.6 + 0.08 * g, -0.2)  # leaves the set, then sits at distance ~0.8

    logs = series(curve, 160)
    v = vd.asymptotic_verdict(logs, series(curve, 160, seed=9), cycle=3)
    assert v.asymptotic and v.late.rate_class == "flat"
    assert v.net_change_low > math.log(2)
    assert v.verdict == "unstable"


def test_approaching_then_floor_is_stable_and_offset_is_neutral():
    def floor(g):
        return np.maximum(-2.0 - 0.35 * g, -9.0)

    v = vd.asymptotic_verdict(series(floor, 60), series(floor, 60, seed=2), cycle=2)
    assert v.asymptotic and v.verdict == "stable"
    flat = vd.asymptotic_verdict(
        series(lambda g: -4.6 + 0 * g, 60), series(lambda g: -4.6 + 0 * g, 60, seed=2), cycle=2
    )
    assert flat.verdict == "neutral"


def test_pool_disagreement_limits_the_trusted_horizon():
    def curve(g):
        return -3.0 - 0.05 * g

    def biased(g):
        return curve(g) + np.where(g > 30, 0.05 * (g - 30), 0.0)

    logs, quarter = series(curve, 60), series(biased, 60, seed=1)
    horizon = vd.trusted_horizon(logs, quarter)
    assert 30 <= horizon <= 36
    v = vd.asymptotic_verdict(logs, quarter, cycle=2)
    assert v.trusted_generations == horizon
    assert v.late.end == horizon
    assert v.verdict == "pool-limited"  # windows over 30 generations are too short


def test_trusted_horizon_rarely_cuts_agreeing_pools():
    # same law at N and N/4: the Bonferroni rule's family-wise false-alarm rate is <= 5 %;
    # 200 trials: a binomial(200, 0.05) count exceeds 20 with probability < 0.001
    cuts = 0
    for trial in range(200):
        a = series(lambda g: -2.0 - 0.1 * g, 40, seed=2 * trial)
        b = series(lambda g: -2.0 - 0.1 * g, 40, seed=2 * trial + 1)
        cuts += vd.trusted_horizon(a, b) < 40
    assert cuts <= 20


def test_verdict_changes_when_the_numbers_do():
    # one late-window mutation flips the verdict: the rule reads the data
    base = series(lambda g: -3.0 - 0.05 * g, 60)
    q = series(lambda g: -3.0 - 0.05 * g, 60, seed=1)
    assert vd.asymptotic_verdict(base, q).verdict == "stable"
    mutated = base.copy()
    mutated[:, 30:] = base[:, 30:] + 0.1 * (np.arange(31) - 0)[None, :]
    assert vd.asymptotic_verdict(mutated, mutated + 0.001).verdict == "unstable"


def test_each_verdict_names_the_number_that_decided_it():
    """The basis is the very number the rule compared: a late-slope verdict carries the late
    window's interval beyond the rate tolerance, a settled one the net change beyond ln 2, a
    neutral offset the net change within ln 2; the reason names the branch."""
    tol = vd.RATE_TOLERANCE
    falling = vd.asymptotic_verdict(series(lambda g: -3.0 - 0.05 * g, 60),
                                    series(lambda g: -3.0 - 0.05 * g, 60, seed=1), cycle=2)
    b = falling.basis
    assert falling.verdict == "stable" and b.quantity.startswith("late slope")
    assert (b.value, b.se, b.low, b.high) == (falling.late.mean, falling.late.se,
                                              falling.late.low, falling.late.high)
    assert b.high < -tol and "shrinks" in falling.reason

    def floor(g):
        return np.maximum(-2.0 - 0.35 * g, -9.0)

    settled = vd.asymptotic_verdict(series(floor, 60), series(floor, 60, seed=2), cycle=2)
    b = settled.basis
    assert settled.verdict == "stable" and b.quantity == "net change of log distance"
    assert b.high < -math.log(2) and b.value == settled.net_change
    assert math.isfinite(b.se) and b.se > 0
    assert "settled on a floor" in settled.reason
    offset = vd.asymptotic_verdict(series(lambda g: -4.6 + 0 * g, 60),
                                   series(lambda g: -4.6 + 0 * g, 60, seed=2), cycle=2)
    b = offset.basis
    assert offset.verdict == "neutral" and -math.log(2) <= b.low <= b.high <= math.log(2)
    assert "less than a factor 2" in offset.reason
    # the account carries the basis with its uncertainty, in a notation that shows its size
    assert f"{b.value:+.3g}"[:4] in offset.describe() and "±" in offset.describe()


def test_a_wide_net_change_says_more_replicas_would_decide():
    """Two replicas of a settled approach: the 95 % interval of the net change (Student-t of
    one degree of freedom) reaches past -ln 2, so the rule answers neutral and says why."""
    g = np.arange(61.0)
    rng = np.random.default_rng(4)
    # two replicas settle on floors 7 and 1.5 below their start (floors of a narrow ensemble
    # scale with its realised spread): a clear approach in each, a wide replica interval
    logs = np.array([np.maximum(-2.0 - 0.35 * g, -9.0), np.maximum(-2.0 - 0.35 * g, -3.5)])
    logs += 0.01 * rng.standard_normal(logs.shape)
    v = vd.asymptotic_verdict(logs, logs + 0.001, cycle=2)
    assert v.asymptotic and v.late.rate_class == "flat"
    assert v.basis.low < -math.log(2) < v.basis.high
    assert v.verdict == "neutral" and "more replicas" in v.reason


def test_short_and_pool_limited_runs_are_decided_by_their_horizon():
    short = vd.asymptotic_verdict(series(_growth_then_decay, 12),
                                  series(_growth_then_decay, 12, seed=3), cycle=3)
    assert short.verdict == "transient" and short.basis.value == 12
    assert "too short" in short.reason
    curve = series(lambda g: -3.0 - 0.05 * g, 60)
    limited = vd.asymptotic_verdict(curve, curve + 0.001, cycle=2, horizon=8)
    assert limited.verdict == "pool-limited"
    assert limited.basis.quantity == "trusted horizon g" and limited.basis.value == 8
    assert "trusted to g = 8 of 60" in limited.reason


def test_landmarks_have_physical_names():
    for dim in (2, 3):
        for name in (*vd.point_landmarks(dim), "start"):
            short, meaning = vd.landmark_meaning(name, dim)
            # a physical name, not a code name such as diagonal_fpa
            assert short != name and not re.fullmatch(r"[a-z0-9]+(_[a-z0-9]+)+", short)
            assert meaning and meaning != name


@pytest.mark.parametrize("dim", [2, 3])
def test_landmark_distances_match_projector_route(dim):
    rows = draw_ensemble(dim, "gaussian", 500, 3)
    for name, landmark in vd.point_landmarks(dim).items():
        mine = vd.distances_to_point(rows, landmark)
        fast = vd.distances_to_point(rows, landmark, orthonormal=True)
        ref = rg.projector_distance(rg.rows_to_p(rows), rg.rows_to_p(landmark[None]))
        assert_allclose(mine, ref, atol=1e-12, err_msg=name)
        assert_allclose(fast, ref, atol=1e-12, err_msg=name)


@pytest.mark.parametrize("dim", [2, 3])
def test_median_constraint_of_a_concentrated_population(dim):
    rows = draw_ensemble(dim, "near_fpa", 2001, 4, eps=1e-6)
    centre = vd.median_constraint(rows)
    spread = vd.distances_to_point(rows, centre)
    assert np.median(spread) < 1e-5
    assert vd.landmark_medians(rows, dim, centre)["start"] < 1e-5


def test_landmarks_are_in_their_classes():
    # lab_fpa is traceless (FPA: chi = 0); pressureless / lab_shear contain the identity
    for dim in (2, 3):
        marks = vd.point_landmarks(dim)
        chi = rg.isotropic_fraction(rg.rows_to_p(marks["lab_fpa"][None]))
        assert_allclose(chi, 0.0, atol=1e-15)
        key = "pressureless" if dim == 2 else "lab_shear"
        assert_allclose(rg.isotropic_fraction(rg.rows_to_p(marks[key][None])), 1.0, atol=1e-15)


def test_pool_limited_points_are_escalated_to_a_larger_pool(monkeypatch):
    """Where the pool cannot go further, run_scan re-runs the point at four times N."""
    from rgflow.scan import dataset as scan_dataset
    from rgflow.scan import fit as scan_fit
    from rgflow.scan import run as scan_run

    original = scan_fit.fit_point

    def fit(point, runs):
        fitted = original(point, runs)
        if point.n == 1024:  # pretend the small pool disagreed with its N/4 check
            fitted.verdict = "pool-limited"
        return fitted

    monkeypatch.setattr(scan_dataset, "fit_point", fit)
    grid = {"dims": [2], "ensembles": ["near_fpa"], "eps": [0.01], "offset": [0.0],
            "n": 1024, "generations": 6, "replicas": 2}
    ds = scan_run.run_scan(escalate=1, **grid)
    assert list(ds.n.values) == [1024, 4096]
    assert list(ds.escalated_from.values) == [-1, 0]
    assert list(ds.verdict.values) == ["pool-limited", "transient"]
    # the escalated point is the grid point's own physics at 4N: its seeds are its own
    again = scan_run.run_scan(**{**grid, "n": 4096}, escalate=0)
    assert np.array_equal(again.chi.values[0], ds.chi.values[1], equal_nan=True)
    assert scan_run.run_scan(escalate=0, **grid).sizes["point"] == 1


def test_window_slopes_of_a_window_that_does_not_exist_are_nan():
    """A run too short for the schedule's cycle gives windows such as (-1, 1): no slope (it
    raised an IndexError inside ``rgflow scan --generations 4`` in d = 3)."""
    series = np.log(np.array([[1.0, 0.5, 0.25, 0.125, 0.0625]] * 3))
    assert np.all(np.isnan(vd.window_slopes(series, -1, 1)))
    assert np.all(np.isnan(vd.window_slopes(series, 3, 2)))
    assert_allclose(vd.window_slopes(series, 0, 4), np.log(0.5), rtol=1e-12)


def test_rate_verdict_threshold_is_student_t_over_the_replicas():
    from scipy import stats

    # 1 % two-sided Student-t with k - 1 degrees of freedom
    for k in (3, 4, 8, 30):
        assert vd.rate_threshold(k) == pytest.approx(stats.t.isf(0.005, k - 1))
    assert vd.rate_threshold(None) == vd.RATE_VERDICT_Z
    # 5 standard errors: unstable by the normal 3 se, not with 3 replicas (9.92 se)
    assert vd.rate_verdict(0.05, 0.01) == "unstable"
    assert vd.rate_verdict(0.05, 0.01, replicas=3) == "neutral"
    assert vd.rate_verdict(0.05, 0.01, replicas=30) == "unstable"
    assert vd.rate_verdict(-0.05, 0.001, replicas=3) == "stable"
    assert vd.rate_verdict(-0.05, 0.001, trusted=False) == "pool-limited"
    assert vd.rate_verdict(float("nan"), 0.001) == "undecided"


def test_law_and_location_views_read_the_one_rule():
    assert vd.law_verdict(-0.3, 0.001, width_final=0.5) == "flows to a point"
    assert vd.law_verdict(0.0, 0.001, width_final=0.5) == "fixed law"
    assert vd.law_verdict(0.0, 0.001, width_final=0.5, ks_over_noise=3.0) == "still evolving"
    assert vd.law_verdict(0.2, 0.001, width_final=0.5) == "broadens"
    assert vd.law_verdict(0.0, 0.001, width_final=0.01) == "a point"
    assert vd.law_verdict(0.2, 0.001, width_final=0.5, trusted=False) == "pool-limited"
    assert vd.location_class(np.array([0.0, 0.01, 0.03])) == "FPA"
    assert vd.location_class(np.array([0.40, 0.41, 0.415])) == "narrow"


def test_trusted_horizon_tolerance_ignores_differences_of_no_consequence():
    rng = np.random.default_rng(1)
    a = 1e-7 * rng.standard_normal((4, 20))
    b = a + 1e-6  # significant (se 1e-7), meaningless
    assert vd.trusted_horizon(a, b) == 0
    assert vd.trusted_horizon(a, b, tolerance=1e-3) == 19


def test_a_neutral_verdict_for_want_of_replicas_says_more_are_needed():
    """README example 6 before its fix: replicas = 2, width rate -0.344 +- 0.008 (exact
    -0.347): the Student-t threshold of one degree of freedom is 63.7 se, so the rule says
    neutral; the reason says that more replicas are needed, and how many (the verdict word
    stays in the vocabulary of rate_verdict's users)."""
    from rgflow import verdicts as vd

    assert vd.rate_threshold(2) == pytest.approx(63.657, abs=1e-3)
    assert vd.rate_verdict(-0.344, 0.008, replicas=2) == "neutral"
    assert vd.replicas_to_decide(-0.344, 0.008, 2) == 3
    reason = vd.rate_verdict_reason(-0.344, 0.008, replicas=2)
    assert reason.startswith("more replicas needed to decide")
    assert "63.7" in reason and "3 replicas" in reason and "would give stable" in reason
    assert vd.rate_verdict_reason(0.3, 0.01, replicas=2).endswith(
        "would give unstable at this standard error")
    # compatible with zero at any number of replicas: plainly neutral, no call for more
    for rate, se in ((0.001, 0.01), (-0.344, 0.2), (5e-5, 1e-9)):
        assert vd.replicas_to_decide(rate, se, 2) is None
        assert vd.rate_verdict_reason(rate, se, replicas=2).startswith("neutral: ")
    # decided verdicts and the others say what decided them
    assert vd.rate_verdict_reason(-0.344, 0.008, replicas=4).startswith("stable: ")
    assert vd.replicas_to_decide(-0.344, 0.008, 4) is None
    assert vd.rate_verdict_reason(0.3, 0.01, replicas=4).startswith("unstable: ")
    assert vd.rate_verdict_reason(0.3, math.nan).startswith("undecided")
    assert vd.rate_verdict_reason(0.3, 0.01, trusted=False).startswith("pool-limited")
