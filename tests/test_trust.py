"""The trust criterion (rgflow.trust) calibrated on laws the map keeps exactly.

Each exactly known law is run at N (8 replicas, for its departure from the exact law) and at
N/4 (4 replicas, with the first 4 at N: the scan's default check).  The criterion's horizon
must end before the generation at which the pool's law departs from the exact one beyond its
noise, and the departure must happen within the run (so a horizon set to the run length
fails).  Narrow clouds, whose width the pool keeps on ``2^(-g/2)``, must not be cut.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest

from rgflow import trust
from rgflow import verdicts as vd
from rgflow.errors import InputError
from rgflow.pool import run_pool
from rgflow.pool.statistics import QUANTILES

LEVELS = [int(np.flatnonzero(np.isclose(QUANTILES, q))[0]) for q in trust.LAW_QUANTILES]
MEDIAN = int(np.flatnonzero(np.isclose(QUANTILES, 0.5))[0])

#: law -> (ensemble, parameters, generations, observables with an exactly known law)
LAWS = {
    # d = 2 Cauchy axis law: an exact fixed law of the map (chi = 0: only the chart spread)
    "cauchy_axis": ("fpa_random_axes", {"isotropic": 0.0, "eps": 0.0}, 32, ("chart_spread",)),
    # angular central Gaussian law: exactly invariant under one join with fresh parents
    "angular_gaussian": ("gaussian", {}, 40, ("chart_spread", "chi")),
    # narrow cloud: chart width exactly 2^(-g/2) (linear regime)
    "narrow_cloud": ("near_fpa", {"eps": 1e-3, "isotropic": 0.0}, 32, ("chart_spread",)),
}


def _runs(law: str, n: int, replicas: int, seed0: int) -> list[dict[str, np.ndarray]]:
    ensemble, params, generations, _ = LAWS[law]
    out = []
    for r in range(replicas):
        ds = run_pool(2, ensemble, n, generations, seed=seed0 + 7919 * r, **params).stats
        out.append({v: ds[v].values for v in ("chart_spread", "chi")})
    return out


def _log_law(law: str, runs: list[dict[str, np.ndarray]]) -> list[np.ndarray]:
    """Log quantile series whose exact values are those of generation 0 (the narrow cloud's
    width rescaled by its exact 2^(g/2))."""
    series = []
    for name in LAWS[law][3]:
        for k in LEVELS:
            x = np.log(np.array([r[name][:, k] for r in runs]))
            if law == "narrow_cloud":
                x = x + 0.5 * math.log(2.0) * np.arange(x.shape[1])
            series.append(x)
    return series


@functools.cache
def _calibrate(law: str, n: int):
    full = _runs(law, n, 8, seed0=11)
    quarter = _runs(law, n // 4, 4, seed0=23)
    horizon = trust.trust_horizon(full[:4], quarter, n)
    departure = trust.departure_generation(_log_law(law, full))
    return law, n, full, horizon, departure


CASES = [
    ("cauchy_axis", 4096),
    ("cauchy_axis", 16384),
    ("angular_gaussian", 4096),
    ("narrow_cloud", 4096),
]


@pytest.fixture(params=CASES, ids=[f"{law}-{n}" for law, n in CASES])
def calibration(request):
    return _calibrate(*request.param)


def test_horizon_ends_before_the_departure_from_the_exact_law(calibration):
    law, n, full, horizon, departure = calibration
    generations = LAWS[law][2]
    if law == "narrow_cloud":
        # no departure, and the criterion does not cut a law the pool keeps
        assert departure > generations
        assert horizon.trusted == generations and not horizon.heavy_tailed
        return
    assert departure <= generations, "the exact law must depart within the run"
    assert horizon.trusted < departure
    assert horizon.heavy_tailed and horizon.limited_by == "genealogy"
    # the old N vs N/4 check of one number alone would have trusted the whole run here
    assert horizon.distance == generations


def test_narrow_cloud_width_stays_on_its_exact_law_within_the_horizon():
    _, _, full, horizon, _ = _calibrate("narrow_cloud", 4096)
    width = np.array([r["chart_spread"][:, MEDIAN] for r in full])
    g = np.arange(horizon.trusted + 1)
    ratio = np.log(width[:, g] / width[:, :1]) + 0.5 * math.log(2.0) * g
    # relative deviation of the replica mean within 5 % (the per-replica scatter of the
    # median of a 4096-member cloud is about 2 %), and no departure beyond its noise
    assert np.all(np.abs(ratio.mean(axis=0)) < 0.05)
    assert trust.departure_generation([ratio], [np.zeros(g.size)]) > horizon.trusted


def test_genealogy_bound_moves_one_generation_per_doubling():
    bounds = [trust.genealogy_horizon(2**k, 60) for k in range(12, 19)]
    assert np.all(np.diff(bounds) == 1)
    # N_eff ~ N / 2^(g+1) >= 128 <=> g <= log2 N - 8
    assert trust.genealogy_horizon(16384, 60) == 6


def test_trust_horizon_reports_which_check_sets_it():
    rng = np.random.default_rng(4)
    gens = 30

    def fake(heavy: bool, replicas: int) -> list[dict[str, np.ndarray]]:
        base = np.array([0.1, 1.0, 2.0, 3.0, 5.0, 20.0 if heavy else 6.0, 60.0])
        return [
            {
                "chart_spread": np.tile(base, (gens + 1, 1))
                * (1 + 0.01 * rng.random((gens + 1, 1))),
                "chi": np.zeros((gens + 1, len(QUANTILES))),
            }
            for _ in range(replicas)
        ]

    heavy = trust.trust_horizon(fake(True, 4), fake(True, 4), 16384)
    assert (heavy.trusted, heavy.limited_by, heavy.law) == (6, "genealogy", gens)
    light = trust.trust_horizon(fake(False, 4), fake(False, 4), 16384)
    assert (light.trusted, light.limited_by) == (gens, "")
    lattice = trust.trust_horizon(fake(True, 4), fake(True, 4), 16384, resampled=False)
    assert lattice.trusted == gens
    # a law that differs at N and N/4 from generation 10 on is cut there by the law check
    shifted = fake(False, 4)
    for r in shifted:
        r["chart_spread"][10:] *= 1.5
    cut = trust.trust_horizon(fake(False, 4), shifted, 16384)
    assert (cut.trusted, cut.limited_by) == (9, "law")


def test_verdict_past_the_horizon_is_pool_limited():
    # a clean approach to the set over 60 generations, but the whole law is trusted to 12 only
    g = np.arange(61)
    logs = -0.05 * g + 0.001 * np.random.default_rng(1).standard_normal((4, 61))
    assert vd.asymptotic_verdict(logs, logs + 0.0, cycle=2).verdict == "stable"
    limited = vd.asymptotic_verdict(logs, logs + 0.0, cycle=2, horizon=12)
    assert limited.verdict == "pool-limited" and limited.trusted_generations == 12
    text = trust.beyond_horizon(2, 16384, 12, 40)
    assert "pool-limited" in text and "tree route" in text and "dask" not in text
    assert trust.beyond_horizon(2, 16384, 40, 40) == ""


def test_lattice_route_fits_its_memory():
    side, reach = trust.lattice_route(2, memory=2 * 1024**3)
    # two buffers of L^2 members of 24 bytes: L = 4096 takes 0.8 GB, 8192 would take 3.2 GB
    assert side == 2**12 and reach == 2 * 12 - 4
    assert 2 * side**2 * 24 <= 2 * 1024**3 < 2 * (2 * side) ** 2 * 24
    side3, reach3 = trust.lattice_route(3)
    assert 2 * side3**3 * 144 <= trust.LATTICE_MEMORY < 2 * (2 * side3) ** 3 * 144
    assert reach3 == 3 * int(math.log2(side3)) - 6
    with pytest.raises(InputError, match="dim"):
        trust.lattice_route(4)


def test_scan_of_the_exact_cauchy_axis_law_is_pool_limited_early():
    # issue 24's case: the N vs N/4 distance check trusted all 60 generations of a law that
    # the pool collapses; the whole-law criterion stops at the genealogy bound
    from rgflow.scan import run_scan

    ds = run_scan(
        dims=[2],
        ensembles=["fpa_random_axes"],
        eps=[0],
        offset=[0],
        n=16384,
        generations=60,
        replicas=2,
        workers=1,
        escalate=1,
    )
    # not re-run at 4 N: two more generations would not reach the 40 a verdict needs
    assert ds.sizes["point"] == 1
    assert ds["trusted_generations"].values[0] <= 12
    assert ds["trusted_distance"].values[0] == 60  # what the old check alone gave
    assert ds["trust_limited_by"].values[0] == "genealogy"
    assert ds["verdict"].values[0] == "pool-limited"
    assert "tree route" in ds["beyond_horizon"].values[0]
    for name in ("trusted_law", "trusted_genealogy", "tail_ratio", "beyond_horizon"):
        assert ds[name].attrs["description"]
    assert "Genealogy bound" in ds.attrs["trust_rules"]


# ------------------------------------------------------------------ the measured check
def _traced_pools(dim, ensemble, n, generations, replicas, schedule="alternating",
                  shared=7, **params):
    from rgflow.pool.trace import member_trace

    stats, traces = [], []
    for r in range(replicas):
        traced = []

        def callback(g, rows, traced=traced):
            traced.append(member_trace(rows, dim))

        res = run_pool(dim, ensemble, n, generations, seed=100 + r, schedule=schedule,
                       schedule_seed=shared, on_generation=callback, reuse_buffers=True,
                       progress=False, **params)
        stats.append({v: res.stats[v].values for v in ("chi", "chart_spread")})
        traces.append(np.array(traced))
    return stats, traces


def _tree_traces(dim, ensemble, generations, schedule, shared=7, **params):
    from rgflow.pool.trace import member_trace
    from rgflow.tree import run_tree

    tr = run_tree(dim, ensemble, 64, generations, seed=50, sample=8192, schedule=schedule,
                  schedule_seed=shared, **params)
    return [member_trace(rows, dim, members=rows.shape[0]) for rows in tr.samples]


def test_agreement_ends_the_exact_cauchy_law_by_generation_12_by_itself():
    # the d = 2 Cauchy axis law, alternating: its pools collapse (replica spreads of factors
    # by g = 14); the measured check alone must see it, whatever the genealogy formula says
    _, traces = _traced_pools(2, "fpa_random_axes", 16384, 16, 4, eps=0.0, isotropic=0.0)
    check = trust.replica_agreement(traces)
    assert 3 <= check.horizon <= 12
    assert check.statistic[check.horizon + 1] > check.critical
    assert check.spread[-1] > 3 * trust.AGREEMENT_TOLERANCE  # a collapse, not a nuance


def test_agreement_does_not_end_a_narrow_cloud_before_its_departure():
    # a narrow cloud's pools share ancestry but keep its law until its distance plateaus
    # (g ~ log2 N - 4 at N = 16384, measured by the tree route: departure 10, bootstrap
    # interval 9 - 11); the check ends the horizon at most two generations before
    _, traces = _traced_pools(2, "near_fpa", 16384, 12, 8, eps=1e-3)
    tree = _tree_traces(2, "near_fpa", 16, "alternating", eps=1e-3)
    departure = trust.tree_departure(traces, tree)
    assert departure is not None and 8 <= departure <= 12
    horizon = trust.replica_agreement(traces[:4]).horizon
    assert departure - 2 <= horizon <= departure


def test_agreement_does_not_end_where_pool_and_tree_agree():
    # the Cauchy axis law under random directions does not collapse: pool and tree agree
    # (no departure) and the check stays silent over the whole run
    _, traces = _traced_pools(2, "fpa_random_axes", 16384, 16, 4,
                              schedule="random_direction", eps=0.0, isotropic=0.0)
    trees = _tree_traces(2, "fpa_random_axes", 16, "random_direction", eps=0.0,
                         isotropic=0.0)
    assert trust.tree_departure(traces, trees) is None
    assert trust.replica_agreement(traces).horizon == 16
    # and the departure can fire: a narrow cloud at N = 1024 plateaus at eps / sqrt N from
    # g ~ 10 on, while the tree's distance keeps falling as 2^(-g/2)
    _, small = _traced_pools(2, "near_fpa", 1024, 16, 4, eps=1e-3)
    departure = trust.tree_departure(small, _tree_traces(2, "near_fpa", 16, "alternating",
                                                         eps=1e-3))
    assert departure is not None and 6 <= departure <= 13


def test_agreement_statistic_fires_on_a_spread_that_matters_only():
    rng = np.random.default_rng(3)
    gens = 6

    def pools(shift, members=4000):
        # four pools of one law; from generation 3 on pool r is scaled by exp(shift * r)
        out = []
        for r in range(4):
            x = rng.lognormal(size=(gens, 3, members))
            x[3:] *= math.exp(shift * r)
            out.append(x)
        return out

    assert trust.replica_agreement(pools(0.0)).horizon == gens - 1
    assert trust.replica_agreement(pools(0.3)).horizon == 2
    # significant (100000 members: error 0.006 in a log quantile) but a spread of 2.6 %,
    # below the tolerance: not a disagreement; with a 1 % tolerance it would be one
    small = pools(0.02, members=100000)
    assert trust.replica_agreement(small).horizon == gens - 1
    assert trust.replica_agreement(small, tolerance=0.01).horizon == 2


def test_growth_rate_fits_the_measured_window_and_agrees_with_the_tree():
    from rgflow.stability import growth_rates, tree_rates

    ds = growth_rates(3, "fpa_random_axes", "random_direction", kicks=[1e-6], n=8192,
                      generations=60, replicas=2, seed=3)
    stop = int(ds.window_stop[0])
    assert str(ds.horizon_limited_by.values[0]) == "agreement"
    assert stop == int(ds.horizon_agreement[0]) and 6 <= stop <= 20
    assert int(ds.horizon_genealogy[0]) < stop  # the formula alone would have cut it
    tree = tree_rates(3, "fpa_random_axes", "random_direction", 1e-6, generations=stop,
                      members=64, replicas=4, seed=3, window=(3, stop))
    rate, se = float(ds.rate[0]), float(ds.rate_error[0])
    assert abs(rate - float(tree.rate)) < 3 * math.hypot(se, float(tree.rate_error)) + 2e-3
